//! The DTC memory: for each DTC of [`proto::uds::dtc::DTCS`] its ISO 14229-1 status byte over
//! operation cycles, its failing-cycle and aging counters, and snapshots of its first and most
//! recent failure. Fixed size, no heap; updated once per poll (O(number of DTCs)).
//!
//! **Operation cycle** = power-up to power-down. A power-down is never seen (the supply just
//! goes), so the previous cycle is closed at the next power-up ([`DtcMemory::restore`]): a DTC
//! whose test completed in it without failing loses `pendingDTC` and its warning indicator,
//! and, when confirmed, counts one aging cycle; after [`AGING_CYCLES`] such cycles in a row it
//! ages out (its entry cleared). A DTC is confirmed (and requests the warning indicator) in
//! the [`CONFIRM_CYCLES`]th cycle with a failure.
//!
//! **Non-volatile.** The memory is the DTC record of the node's A/B storage
//! ([`RecordKind::Dtc`], power-fail safe): read at boot, saved from the poll when something
//! changed (a new failure, a test's first completion in a cycle, a clear), at most once per
//! [`SAVE_INTERVAL_US`] so a flapping condition cannot wear the flash. A record that does not
//! decode is ignored (a fresh memory). Snapshots are stored at the sensors' resolution or
//! finer: z in 0.1 µm, i in 0.1 mA, `g_ob` in 1e-4.

use proto::NodeState;
use proto::uds::dtc::{
    AGING_CYCLES, CONFIRM_CYCLES, CONFIRMED, DTCS, FAILED_SINCE_CLEAR, NOT_COMPLETED_SINCE_CLEAR,
    NOT_COMPLETED_THIS_CYCLE, PENDING, SNAPSHOT_DATA_LEN, STATUS_AFTER_CLEAR, Source, TEST_FAILED,
    TEST_FAILED_THIS_CYCLE, WARNING_INDICATOR,
};

use crate::capture::RingStore;
use crate::link::Background;
use crate::node::Node;
use crate::node::storage::{self, RecordKind, Storage};

/// Number of DTCs.
pub const DTC_COUNT: usize = DTCS.len();
/// Bytes of a stored snapshot (z i16, i i16, mode u8, g_ob u16, uptime u32).
const STORED_SNAPSHOT_LEN: usize = 11;
const ENTRY_LEN: usize = 4 + 2 * STORED_SNAPSHOT_LEN;
/// Bytes of the stored record: layout version, count, entries.
pub const RECORD_LEN: usize = 2 + DTC_COUNT * ENTRY_LEN;
const VERSION: u8 = 1;
/// Uptime value of a stored snapshot that is absent.
const ABSENT: u32 = u32::MAX;
/// Least time between two saves of the DTC record, µs.
pub const SAVE_INTERVAL_US: u64 = 1_000_000;

/// What a snapshot holds (`19 04`): the signals when a failure was first seen in a poll.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Snapshot {
    /// Displacement, m.
    pub z: f32,
    /// Coil current, A.
    pub i: f32,
    /// Control law in force.
    pub mode: u8,
    /// `g_ob` in force.
    pub g_ob: f32,
    /// Uptime, s.
    pub uptime_s: u32,
}

impl Snapshot {
    /// The record data in [`proto::uds::dtc::SNAPSHOT_DIDS`] order, big-endian.
    pub fn encode(&self) -> [u8; SNAPSHOT_DATA_LEN] {
        let mut o = [0u8; SNAPSHOT_DATA_LEN];
        o[0..4].copy_from_slice(&self.z.to_bits().to_be_bytes());
        o[4..8].copy_from_slice(&self.i.to_bits().to_be_bytes());
        o[8] = self.mode;
        o[9..13].copy_from_slice(&self.g_ob.to_bits().to_be_bytes());
        o[13..17].copy_from_slice(&self.uptime_s.to_be_bytes());
        o
    }

    /// The stored form (quantised, see the module docs); `None` stores as absent.
    fn store(s: Option<Snapshot>, o: &mut [u8]) {
        let Some(s) = s else {
            o.fill(0);
            o[7..11].copy_from_slice(&ABSENT.to_le_bytes());
            return;
        };
        let q = |v: f32, scale: f32| ((v * scale) as i32).clamp(-32768, 32767) as i16;
        o[0..2].copy_from_slice(&q(s.z, 1e7).to_le_bytes());
        o[2..4].copy_from_slice(&q(s.i, 1e4).to_le_bytes());
        o[4] = s.mode;
        let g = (s.g_ob * 1e4) as i32;
        o[5..7].copy_from_slice(&(g.clamp(0, 65535) as u16).to_le_bytes());
        o[7..11].copy_from_slice(&s.uptime_s.min(ABSENT - 1).to_le_bytes());
    }

    fn load(b: &[u8]) -> Option<Snapshot> {
        let uptime_s = u32::from_le_bytes([b[7], b[8], b[9], b[10]]);
        (uptime_s != ABSENT).then(|| Snapshot {
            z: f32::from(i16::from_le_bytes([b[0], b[1]])) * 1e-7,
            i: f32::from(i16::from_le_bytes([b[2], b[3]])) * 1e-4,
            mode: b[4],
            g_ob: f32::from(u16::from_le_bytes([b[5], b[6]])) * 1e-4,
            uptime_s,
        })
    }
}

/// One DTC's memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// ISO 14229-1 status byte.
    pub status: u8,
    /// Cycles with a failure since the last clear or aging (confirmation counts these).
    pub failed_cycles: u8,
    /// Occurrence counter: cycles with a failure, saturating.
    pub occurrence: u8,
    /// Completed cycles without a failure since the last failure.
    pub aging: u8,
    /// The first failure since the last clear.
    pub first: Option<Snapshot>,
    /// The most recent failure.
    pub latest: Option<Snapshot>,
}

impl Entry {
    const CLEAR: Entry = Entry {
        status: STATUS_AFTER_CLEAR,
        failed_cycles: 0,
        occurrence: 0,
        aging: 0,
        first: None,
        latest: None,
    };

    /// Closes the previous cycle and opens a new one (power-up).
    fn new_cycle(&mut self) {
        let completed = self.status & NOT_COMPLETED_THIS_CYCLE == 0;
        let failed = self.status & TEST_FAILED_THIS_CYCLE != 0;
        if completed && !failed {
            self.status &= !(PENDING | WARNING_INDICATOR);
            if self.status & CONFIRMED != 0 || self.occurrence > 0 {
                self.aging = self.aging.saturating_add(1);
                if self.aging >= AGING_CYCLES {
                    *self = Entry {
                        status: self.status & !(CONFIRMED | FAILED_SINCE_CLEAR),
                        ..Entry::CLEAR
                    };
                }
            }
        }
        self.status = (self.status & !TEST_FAILED_THIS_CYCLE) | NOT_COMPLETED_THIS_CYCLE;
    }

    /// Applies one test result; `true` when something changed.
    fn report(&mut self, failing: bool, snapshot: impl FnOnce() -> Snapshot) -> bool {
        let before = *self;
        self.status &= !(NOT_COMPLETED_THIS_CYCLE | NOT_COMPLETED_SINCE_CLEAR);
        if !failing {
            self.status &= !TEST_FAILED;
            return *self != before;
        }
        if self.status & TEST_FAILED == 0 {
            let s = snapshot();
            self.first.get_or_insert(s);
            self.latest = Some(s);
        }
        if self.status & TEST_FAILED_THIS_CYCLE == 0 {
            self.failed_cycles = self.failed_cycles.saturating_add(1);
            self.occurrence = self.occurrence.saturating_add(1);
            self.aging = 0;
            self.status |= TEST_FAILED_THIS_CYCLE | PENDING;
            if self.failed_cycles >= CONFIRM_CYCLES {
                self.status |= CONFIRMED | WARNING_INDICATOR;
            }
        }
        self.status |= TEST_FAILED | FAILED_SINCE_CLEAR;
        *self != before
    }
}

/// The memory of every DTC.
#[derive(Debug, Clone)]
pub struct DtcMemory {
    entries: [Entry; DTC_COUNT],
    dirty: bool,
    /// No save before this time (µs).
    next_save_us: u64,
}

impl Default for DtcMemory {
    fn default() -> Self {
        let mut m = DtcMemory {
            entries: [Entry::CLEAR; DTC_COUNT],
            dirty: false,
            next_save_us: 0,
        };
        m.entries.iter_mut().for_each(Entry::new_cycle);
        m
    }
}

impl DtcMemory {
    /// The entries, in [`DTCS`] order.
    pub fn entries(&self) -> &[Entry; DTC_COUNT] {
        &self.entries
    }

    /// Reads a stored record and starts a new operation cycle; `false` (and a fresh memory)
    /// when the record does not decode.
    pub fn restore(&mut self, record: &[u8]) -> bool {
        let ok =
            record.len() == RECORD_LEN && record[0] == VERSION && record[1] as usize == DTC_COUNT;
        *self = DtcMemory::default();
        if !ok {
            return false;
        }
        for (e, b) in self
            .entries
            .iter_mut()
            .zip(record[2..].chunks_exact(ENTRY_LEN))
        {
            *e = Entry {
                status: b[0],
                failed_cycles: b[1],
                occurrence: b[2],
                aging: b[3],
                first: Snapshot::load(&b[4..]),
                latest: Snapshot::load(&b[4 + STORED_SNAPSHOT_LEN..]),
            };
            e.new_cycle();
        }
        self.dirty = true; // the new cycle's bits
        true
    }

    /// The stored record.
    pub fn encode(&self, out: &mut [u8; RECORD_LEN]) {
        out[..2].copy_from_slice(&[VERSION, DTC_COUNT as u8]);
        for (e, b) in self
            .entries
            .iter()
            .zip(out[2..].chunks_exact_mut(ENTRY_LEN))
        {
            b[..4].copy_from_slice(&[e.status, e.failed_cycles, e.occurrence, e.aging]);
            Snapshot::store(e.first, &mut b[4..4 + STORED_SNAPSHOT_LEN]);
            Snapshot::store(e.latest, &mut b[4 + STORED_SNAPSHOT_LEN..]);
        }
    }

    /// The memory kept in `storage` (a fresh one when there is none or it does not decode),
    /// in a new operation cycle.
    pub fn boot<S: Storage>(storage: &mut S) -> DtcMemory {
        let mut m = DtcMemory::default();
        let mut buf = [0u8; RECORD_LEN];
        if let Ok(n) = storage::load_record(storage, RecordKind::Dtc, &mut buf)
            && n > 0
        {
            m.restore(&buf[..n]);
        }
        m
    }

    /// Clears every DTC (`14 FF FF FF`).
    pub fn clear(&mut self) {
        self.entries = [Entry::CLEAR; DTC_COUNT];
        self.dirty = true;
    }
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// The DTC memory.
    pub fn dtcs(&self) -> &DtcMemory {
        &self.uds.dtcs
    }

    /// Saves the DTC memory when it changed, at most once per [`SAVE_INTERVAL_US`]; a failed
    /// save is retried at the next interval.
    pub(super) fn save_dtcs_if_due(&mut self) {
        let m = &mut self.uds.dtcs;
        if !m.dirty || self.now_us < m.next_save_us {
            return;
        }
        m.next_save_us = self.now_us + SAVE_INTERVAL_US;
        let mut buf = [0u8; RECORD_LEN];
        m.encode(&mut buf);
        if storage::save_record(&mut self.storage, RecordKind::Dtc, &buf).is_ok() {
            self.uds.dtcs.dirty = false;
        }
    }

    /// Runs every DTC's test against the state now (each poll; nothing while `85 02` holds
    /// DTC setting off).
    pub(super) fn update_dtcs(&mut self, bg: &Background<'_>) {
        if !self.uds.state.dtc_setting_on {
            return;
        }
        let s = bg.sample();
        let snapshot = Snapshot {
            z: s.z,
            i: s.i,
            mode: s.mode as u8,
            g_ob: bg.params().g_ob,
            uptime_s: self.uptime_s(),
        };
        let faults = bg.faults().bits();
        let lockout = self.uds.guard.lockout_result(self.now_us);
        for (spec, e) in DTCS.iter().zip(self.uds.dtcs.entries.iter_mut()) {
            let result = match spec.source {
                Source::Fault(bit) => Some(faults & bit != 0),
                Source::CommTimeout if self.flags & NodeState::FLAG_COMM_TIMEOUT != 0 => Some(true),
                Source::CommTimeout => self.session.is_open().then_some(false),
                Source::StorageDefaulted => Some(self.flags & NodeState::FLAG_STORE_DEFAULTED != 0),
                Source::SecurityLockout => lockout,
            };
            if let Some(failing) = result
                && e.report(failing, || snapshot)
            {
                self.uds.dtcs.dirty = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(uptime_s: u32) -> Snapshot {
        Snapshot {
            uptime_s,
            ..Snapshot::default()
        }
    }

    #[test]
    fn status_over_cycles_confirmation_and_aging() {
        let mut e = Entry::CLEAR;
        e.new_cycle();
        assert_eq!(e.status, 0x50);
        assert!(e.report(true, || snap(1)));
        assert_eq!(
            e.status,
            TEST_FAILED | TEST_FAILED_THIS_CYCLE | PENDING | FAILED_SINCE_CLEAR
        );
        assert_eq!((e.first, e.latest), (Some(snap(1)), Some(snap(1))));
        e.report(false, || snap(2));
        assert_eq!(e.status & TEST_FAILED, 0);
        e.report(true, || snap(3));
        assert_eq!(e.latest, Some(snap(3)));
        assert_eq!(e.first, Some(snap(1)));
        assert_eq!(e.occurrence, 1, "one failing cycle");
        e.new_cycle();
        assert_ne!(e.status & PENDING, 0, "failed last cycle: still pending");
        e.report(true, || snap(4));
        assert_ne!(e.status & CONFIRMED, 0, "second failing cycle confirms");
        assert_ne!(e.status & WARNING_INDICATOR, 0);
        e.report(false, || snap(5));
        // Aging: 40 completed passing cycles after the failing one.
        for n in 1..=AGING_CYCLES {
            e.new_cycle(); // closes the failing cycle, then passing cycles 1..n-1
            assert_ne!(e.status & CONFIRMED, 0, "cycle {n}");
            if n > 1 {
                assert_eq!(e.status & (PENDING | WARNING_INDICATOR), 0, "cycle {n}");
            }
            assert_eq!(e.aging, n - 1);
            e.report(false, || snap(6));
        }
        e.new_cycle();
        assert_eq!(e.status & (CONFIRMED | FAILED_SINCE_CLEAR), 0, "aged out");
        assert_eq!((e.occurrence, e.first), (0, None));
    }

    #[test]
    fn a_cycle_without_a_completed_test_does_not_age() {
        let mut e = Entry::CLEAR;
        e.new_cycle();
        e.report(true, || snap(1));
        e.new_cycle();
        e.new_cycle(); // not tested: pending stays
        assert_ne!(e.status & PENDING, 0);
        assert_eq!(e.aging, 0);
    }

    #[test]
    fn record_round_trip_and_corruption() {
        let mut m = DtcMemory::default();
        let s = Snapshot {
            z: 12.3e-6,
            i: -0.4,
            mode: 2,
            g_ob: 0.7,
            uptime_s: 7,
        };
        m.entries[2].report(true, || s);
        let mut rec = [0u8; RECORD_LEN];
        m.encode(&mut rec);
        let mut back = DtcMemory::default();
        assert!(back.restore(&rec));
        let got = back.entries[2].latest.unwrap();
        assert!(
            (got.z - s.z).abs() <= 1e-7 && (got.i - s.i).abs() <= 1e-4,
            "{got:?}"
        );
        assert!((got.g_ob - s.g_ob).abs() <= 1e-4 && (got.mode, got.uptime_s) == (2, 7));
        assert_eq!(back.entries[3].first, None);
        assert_eq!(back.entries[2].occurrence, 1);
        // The new cycle: this-cycle bits reset.
        assert_eq!(back.entries[2].status & TEST_FAILED_THIS_CYCLE, 0);
        assert_ne!(back.entries[2].status & NOT_COMPLETED_THIS_CYCLE, 0);
        rec[0] ^= 1;
        assert!(!back.restore(&rec));
        assert_eq!(back.entries[2], DtcMemory::default().entries[2]);
    }
}
