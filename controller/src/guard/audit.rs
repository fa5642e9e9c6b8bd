//! The node's audit log: what changed, when, and what became of it (applied, refused by the
//! guard, rolled back), in a fixed ring of [`AUDIT_CAPACITY`] records (the oldest goes first),
//! readable over the bus with `ReadAudit`. Lost at power-down (RAM only).

use heapless::Deque;
use proto::Raw;
use proto::U16Le;
use proto::U32Le;
use proto::tune::{AUDIT_CAPACITY, AuditRecord, Change, GuardVerdict, MAX_STAGED, Outcome};

/// The ring of records.
#[derive(Debug, Default)]
pub struct AuditLog {
    records: Deque<AuditRecord, AUDIT_CAPACITY>,
    next_number: u16,
}

impl AuditLog {
    /// Appends a record of `changes` asked for at `at_ms` and decided now; returns its number.
    pub fn push(
        &mut self,
        at_ms: u32,
        decided_ms: u32,
        changes: &[Change],
        outcome: Outcome,
        verdict: GuardVerdict,
        watch_ms: u16,
    ) -> u16 {
        let number = self.next_number;
        self.next_number = self.next_number.wrapping_add(1);
        let mut all = [Change::default(); MAX_STAGED];
        let count = changes.len().min(MAX_STAGED);
        all[..count].copy_from_slice(&changes[..count]);
        if self.records.is_full() {
            self.records.pop_front();
        }
        let _ = self.records.push_back(AuditRecord {
            number: U16Le(number),
            at_ms: U32Le(at_ms),
            decided_ms: U32Le(decided_ms),
            outcome,
            verdict,
            ratio: Raw::from_bits(0.0f32.to_bits()),
            faults: U16Le(0),
            watch_ms: U16Le(watch_ms),
            count: count as u8,
            changes: all,
        });
        number
    }

    /// Settles the record `number` (a watch's end): its outcome, when, the vibration ratio
    /// and the faults that tripped. `false` if it has left the ring.
    pub fn settle(
        &mut self,
        number: u16,
        outcome: Outcome,
        decided_ms: u32,
        ratio: f32,
        faults: u16,
    ) -> bool {
        match self.records.iter_mut().rev().find(|r| r.number.0 == number) {
            Some(r) => {
                r.outcome = outcome;
                r.decided_ms = U32Le(decided_ms);
                r.ratio = Raw::from_bits(ratio.to_bits());
                r.faults = U16Le(faults);
                true
            }
            None => false,
        }
    }

    /// The record `back` places from the newest (0: the newest).
    pub fn get(&self, back: u8) -> Option<&AuditRecord> {
        let n = self.records.len();
        let i = n.checked_sub(1 + back as usize)?;
        self.records.iter().nth(i)
    }

    /// Records held.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::ParamId;
    use proto::tune::GuardCheck;

    fn verdict() -> GuardVerdict {
        GuardVerdict {
            plant: 0,
            check: GuardCheck::PoleRadius,
            value: Raw::from_bits(0.99f32.to_bits()),
            limit: Raw::from_bits(0.9999f32.to_bits()),
        }
    }

    #[test]
    fn newest_first_and_bounded() {
        let mut log = AuditLog::default();
        let c = [Change {
            id: ParamId(2),
            raw: Raw::from_bits(1),
        }];
        for k in 0..(AUDIT_CAPACITY as u32 + 3) {
            log.push(k, k, &c, Outcome::Applied, verdict(), 0);
        }
        assert_eq!(log.len(), AUDIT_CAPACITY);
        assert_eq!(log.get(0).unwrap().number.0, AUDIT_CAPACITY as u16 + 2);
        assert_eq!(log.get(AUDIT_CAPACITY as u8 - 1).unwrap().number.0, 3);
        assert!(log.get(AUDIT_CAPACITY as u8).is_none());
        assert!(log.settle(5, Outcome::RolledBackVibration, 99, 3.0, 0));
        assert!(!log.settle(0, Outcome::Applied, 1, 0.0, 0), "left the ring");
        let r = log.get(AUDIT_CAPACITY as u8 + 2 - 5).unwrap();
        assert_eq!(
            (r.number.0, r.outcome, r.ratio()),
            (5, Outcome::RolledBackVibration, 3.0)
        );
        assert_eq!(r.changes(), &c);
    }
}
