//! J1939-73 diagnostic messages from the DTC memory ([`crate::node::uds::dtc`]): DM1 (active
//! DTCs) broadcast, DM2 (previously active) on request, DM11 (clear) on request.
//!
//! **DM1** (PGN 65226, `0x18FECA_nn`) goes out once a second, the first 250 ms after the
//! address claim (J1939-81's contention window), and also at once when its content changes
//! (a DTC becomes active or inactive, a lamp changes) — such a change-triggered DM1 at most
//! once a second, a flapping condition waits for the next periodic one. A Request for PGN
//! 65226 is answered with a DM1 as well. It carries each active DTC (testFailed set) as
//! SPN/FMI/occurrence count; none active is the empty DM1 `00 FF 00 00 00 00 FF FF`.
//!
//! **Lamps** (policy): the amber warning lamp is on while a DTC is active or requests the
//! warning indicator (confirmed, not yet through a passing cycle); the malfunction indicator,
//! red stop and protect lamps are off — a pump fault is not emissions-related and does not by
//! itself call for stopping the vehicle: the fuel-cell system's controller decides that from
//! the DTCs. The lamps never flash (flash byte `0xFF`).
//!
//! **DM2** (PGN 65227) on request: the DTCs that failed since the last clear (occurrence
//! count above 0) and are not active now, with the lamps as in DM1.
//!
//! **DM11** (PGN 65235) on request, answered with an Acknowledgment (PGN 59392) to the global
//! address naming the requester (policy): NACK while the rotor is not landed (a clear
//! releases the latched faults; a service tool clears with the pump stopped), Access Denied
//! while no UDS tester has unlocked SecurityAccess (DM11 carries no authentication; `27` then
//! `14 FF FF FF` is the way; a node without a key never unlocks), else ACK after the
//! same clear as `14 FF FF FF` (the DTC memory and the latched faults behind it).
//!
//! A destination-specific Request for a PGN the node does not serve is NACKed (J1939-21); a
//! global one is not answered. Two or more DTCs go through the BAM transport ([`super::bam`]);
//! a DM1 or DM2 waits while a transfer is in progress. Nothing is sent while the address is
//! lost or `28` switched the broadcasts off; the control loop is never touched.

use embedded_can::{ExtendedId, Frame, Id};
use heapless::Vec;
use proto::RawFrame;
use proto::j1939::{
    Ack, AckControl, DmDtc, GLOBAL_ADDRESS, Lamp, Lamps, OCCURRENCE_NOT_AVAILABLE, PGN_ACK,
    PGN_DM1, PGN_DM2, PRIORITY_DIAGNOSTIC, encode_dm, id,
};
use proto::uds::dtc::{DTCS, FAILED_SINCE_CLEAR, TEST_FAILED, WARNING_INDICATOR};

use super::bam::{BamSender, MAX_MESSAGE};
use crate::BearingState;
use crate::capture::RingStore;
use crate::link::Background;
use crate::node::Node;
use crate::node::storage::Storage;
use crate::node::tx::Lane;
use crate::node::uds::dtc::{DTC_COUNT, Entry};

/// DM1 period, µs.
pub const DM1_PERIOD_US: u64 = 1_000_000;
/// Least time between two DM1 sent because their content changed, µs.
pub const DM1_CHANGE_MIN_US: u64 = 1_000_000;
/// Delay of the first DM1 after the address claim, µs.
pub const DM1_AFTER_CLAIM_US: u64 = 250_000;

/// What a DM1 says, to tell a change of state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Dm1State {
    /// Bit k: DTC k of [`DTCS`] active.
    active: u16,
    lamps: u8,
}

/// The diagnostic messages' schedule and pending requests.
#[derive(Debug, Clone, Copy, Default)]
pub struct DmSchedule {
    bam: BamSender,
    next_dm1_us: Option<u64>,
    last_change_dm1_us: Option<u64>,
    sent: Option<Dm1State>,
    dm1_requested: bool,
    dm2_requested: bool,
    /// A DM11 to answer: the requester's address.
    dm11_from: Option<u8>,
    /// A Request to NACK: the requester and the PGN.
    nack: Option<(u8, u32)>,
    /// DM1 sent (counts wrap).
    pub dm1_sent: u32,
}

impl DmSchedule {
    /// Starts the DM1 schedule at the address claim.
    pub(super) fn on_claim(&mut self, now_us: u64) {
        self.next_dm1_us = Some(now_us + DM1_AFTER_CLAIM_US);
    }

    /// Drops the transfer in progress and every pending answer (the address was lost).
    pub(super) fn silence(&mut self) {
        self.bam.abort();
        self.dm1_requested = false;
        self.dm2_requested = false;
        self.dm11_from = None;
        self.nack = None;
    }

    /// A Request for `pgn` from `sa`, destination-specific or global; `false` when the node
    /// does not serve that PGN.
    pub(super) fn on_request(&mut self, pgn: u32, sa: u8, to_us: bool) -> bool {
        match pgn {
            PGN_DM1 => self.dm1_requested = true,
            PGN_DM2 => self.dm2_requested = true,
            proto::j1939::PGN_DM11 => self.dm11_from = Some(sa),
            _ => {
                if to_us {
                    self.nack = Some((sa, pgn));
                }
                return false;
            }
        }
        true
    }
}

fn lamps(entries: &[Entry; DTC_COUNT]) -> Lamps {
    let warn = entries
        .iter()
        .any(|e| e.status & (TEST_FAILED | WARNING_INDICATOR) != 0);
    Lamps {
        amber_warning: if warn { Lamp::On } else { Lamp::Off },
        ..Lamps::default()
    }
}

/// The DTCs whose entry satisfies `pick`, as DM entries.
fn dm_dtcs(entries: &[Entry; DTC_COUNT], pick: impl Fn(&Entry) -> bool) -> Vec<DmDtc, DTC_COUNT> {
    let mut out = Vec::new();
    for (spec, e) in DTCS.iter().zip(entries) {
        if pick(e) {
            // Capacity DTC_COUNT: every DTC fits.
            let _ = out.push(DmDtc {
                spn: spec.spn,
                fmi: spec.fmi,
                occurrence: e.occurrence.min(OCCURRENCE_NOT_AVAILABLE - 1),
            });
        }
    }
    out
}

fn is_active(e: &Entry) -> bool {
    e.status & TEST_FAILED != 0
}

fn was_active(e: &Entry) -> bool {
    !is_active(e) && e.occurrence > 0 && e.status & FAILED_SINCE_CLEAR != 0
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// The DM1 the node would send now: its bytes in `out`, their length.
    pub fn dm1(&self, out: &mut [u8; MAX_MESSAGE]) -> usize {
        let e = self.dtcs().entries();
        let dtcs = dm_dtcs(e, is_active);
        encode_dm(lamps(e), &dtcs, out).unwrap_or(0) // MAX_MESSAGE holds every DTC
    }

    /// The DM2 the node would send now.
    pub fn dm2(&self, out: &mut [u8; MAX_MESSAGE]) -> usize {
        let e = self.dtcs().entries();
        let dtcs = dm_dtcs(e, was_active);
        encode_dm(lamps(e), &dtcs, out).unwrap_or(0)
    }

    fn dm1_state(&self) -> Dm1State {
        let e = self.dtcs().entries();
        let active = e
            .iter()
            .enumerate()
            .filter(|(_, e)| is_active(e))
            .fold(0u16, |m, (k, _)| m | 1 << k);
        Dm1State {
            active,
            lamps: lamps(e).to_byte(),
        }
    }

    /// DM1 on its schedule, DM2 and DM11 answers, the next transport frame: at most three
    /// frames (an acknowledgment, a transport packet, a DM1 or DM2), O(number of DTCs).
    pub(super) fn poll_dm(&mut self, bg: &mut Background<'_>) {
        if !self.j1939.may_transmit() {
            return;
        }
        if !self.uds.comm().tx {
            self.j1939.dm.bam.abort();
            return;
        }
        let now = self.now_us;
        let sa = self.id.get();
        if let Some(from) = self.j1939.dm.dm11_from.take() {
            let control = self.dm11_clear(bg);
            self.push_ack(control, from, proto::j1939::PGN_DM11);
        }
        if let Some((from, pgn)) = self.j1939.dm.nack.take() {
            self.push_ack(AckControl::Nack, from, pgn);
        }
        if let Some((raw, data)) = self.j1939.dm.bam.poll(sa, now) {
            self.push_j1939(raw, &data);
        }
        if !self.j1939.dm.bam.is_idle() {
            return; // a DM1 or DM2 waits for the transfer in progress
        }
        let Some(next) = self.j1939.dm.next_dm1_us else {
            return; // not claimed yet
        };
        let state = self.dm1_state();
        let d = &self.j1939.dm;
        let changed = d.sent.is_some_and(|s| s != state)
            && d.last_change_dm1_us
                .is_none_or(|t| now >= t + DM1_CHANGE_MIN_US);
        let periodic = now >= next;
        if periodic || changed || d.dm1_requested {
            let d = &mut self.j1939.dm;
            if changed && !periodic {
                d.last_change_dm1_us = Some(now);
            }
            d.dm1_requested = false;
            d.sent = Some(state);
            // On time: the period keeps its phase; late, or sent early: it restarts now.
            d.next_dm1_us = Some(if periodic && now - next < DM1_PERIOD_US {
                next + DM1_PERIOD_US
            } else {
                now + DM1_PERIOD_US
            });
            d.dm1_sent = d.dm1_sent.wrapping_add(1);
            let mut buf = [0u8; MAX_MESSAGE];
            let n = self.dm1(&mut buf);
            self.send_dm(PGN_DM1, &buf[..n]);
        } else if core::mem::take(&mut self.j1939.dm.dm2_requested) {
            let mut buf = [0u8; MAX_MESSAGE];
            let n = self.dm2(&mut buf);
            self.send_dm(PGN_DM2, &buf[..n]);
        }
    }

    /// The DM11 policy (module docs); clears when it allows.
    fn dm11_clear(&mut self, bg: &mut Background<'_>) -> AckControl {
        if bg.bearing_state() != BearingState::Landed {
            return AckControl::Nack;
        }
        // A keyless node can never unlock: it clears nothing, as it serves no write.
        if !self.uds.security_unlocked() {
            return AckControl::AccessDenied;
        }
        self.clear_dtcs_and_faults(bg);
        AckControl::Ack
    }

    fn send_dm(&mut self, pgn: u32, bytes: &[u8]) {
        let now = self.now_us;
        if bytes.len() <= 8 {
            let raw = id(PRIORITY_DIAGNOSTIC, pgn, GLOBAL_ADDRESS, self.id.get());
            self.push_j1939(raw, bytes);
        } else if self.j1939.dm.bam.start(pgn, bytes, now) {
            // The TP.CM goes out now; the packets follow at the J1939-21 pace.
            if let Some((raw, data)) = self.j1939.dm.bam.poll(self.id.get(), now) {
                self.push_j1939(raw, &data);
            }
        }
    }

    fn push_ack(&mut self, control: AckControl, to: u8, pgn: u32) {
        let ack = Ack {
            control,
            group_function: 0xFF,
            address: to,
            pgn,
        };
        let raw = id(PRIORITY_DIAGNOSTIC, PGN_ACK, GLOBAL_ADDRESS, self.id.get());
        self.push_j1939(raw, &ack.to_bytes());
    }

    pub(super) fn push_j1939(&mut self, raw: u32, data: &[u8]) {
        if let Some(ext) = ExtendedId::new(raw)
            && let Some(f) = RawFrame::new(Id::Extended(ext), data)
        {
            self.tx.push(f, Lane::Event);
        }
    }
}
