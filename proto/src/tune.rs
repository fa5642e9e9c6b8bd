//! Guarded and transactional tuning on the wire: the verdict of the node's stability guard,
//! the answer to a commit, and the node's audit log (docs/tuning.md, "Guarded changes").
//!
//! A host stages parameters one `Op::Stage` at a time (each one authenticated like every
//! write), then sends `Op::Commit`: the node checks the whole staged set, installs it at one
//! period boundary and, with a watch window, restores the previous set by itself when the
//! vibration grows or a fault trips. Every commit, refusal and rollback is an [`AuditRecord`].

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::value::{ParamId, Raw};
use crate::wire::{U16Le, U32Le};

/// Parameters one commit may stage at most.
pub const MAX_STAGED: usize = 8;

/// Audit records the node keeps (the oldest is dropped first).
pub const AUDIT_CAPACITY: usize = 16;

/// Longest watch window a commit may ask for, ms.
pub const MAX_WATCH_MS: u16 = 60_000;

/// The plant index that stands for the nominal sensitivity of eq. 17 (no plant of the set).
pub const PLANT_EQ17: u8 = 0xFF;

/// Names of the node's uncertainty set, by plant index (`controller::nominal::PhysicalParams::SIX`
/// in the same order; a controller test checks it).
pub const PLANT_NAMES: [&str; 6] = [
    "centre",
    "minus100um",
    "plus100um",
    "centre_0.4A",
    "minus100um_0.4A",
    "plus100um_0.4A",
];

/// The name of plant index `plant` (`"eq17"` for [`PLANT_EQ17`]).
pub fn plant_name(plant: u8) -> &'static str {
    match PLANT_NAMES.get(plant as usize) {
        Some(n) => n,
        None if plant == PLANT_EQ17 => "eq17",
        None => "unknown",
    }
}

/// Which check of the guard a verdict is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum GuardCheck {
    /// Closed-loop poles of the discrete loop on one plant: `value` is the largest pole
    /// magnitude, `limit` the largest allowed (below 1: stable).
    PoleRadius,
    /// Peak of eq. 17's sensitivity `|S|` with the nominal model against `guard_peak_limit`.
    SensitivityPeak,
}

/// The guard's finding on a candidate parameter set: the worst check (a refusal names the
/// first failing one). `value` and `limit` are f32 bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct GuardVerdict {
    /// Plant index of the uncertainty set ([`PLANT_NAMES`]), or [`PLANT_EQ17`].
    pub plant: u8,
    /// Which check.
    pub check: GuardCheck,
    /// What the check found (f32 bits).
    pub value: Raw,
    /// What it must not exceed (f32 bits).
    pub limit: Raw,
}

impl GuardVerdict {
    /// The finding as f32.
    pub fn value(&self) -> f32 {
        f32::from_bits(self.value.bits())
    }

    /// The limit as f32.
    pub fn limit(&self) -> f32 {
        f32::from_bits(self.limit.bits())
    }

    /// Whether the check passed (`value <= limit` for the peak, `<` for the radius).
    pub fn passed(&self) -> bool {
        match self.check {
            GuardCheck::PoleRadius => self.value() < self.limit(),
            GuardCheck::SensitivityPeak => self.value() <= self.limit(),
        }
    }
}

/// What became of a change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum Outcome {
    /// Checked and in force (no watch, or its window passed quietly).
    Applied,
    /// In force, the watch window still running.
    Watching,
    /// Refused by the guard: nothing changed.
    Refused,
    /// Forced past a failing guard, in force under a watch.
    ForcedWatching,
    /// The watch restored the previous set: the vibration grew beyond `watch_ratio`.
    RolledBackVibration,
    /// The watch restored the previous set: a fault tripped.
    RolledBackFault,
    /// Another change took over during the watch (the comm-timeout fallback, a UDS write).
    Superseded,
}

impl Outcome {
    /// Whether the change was taken back.
    pub fn rolled_back(self) -> bool {
        matches!(
            self,
            Outcome::RolledBackVibration | Outcome::RolledBackFault
        )
    }

    /// Whether a watch still runs.
    pub fn watching(self) -> bool {
        matches!(self, Outcome::Watching | Outcome::ForcedWatching)
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Applied => "applied",
            Outcome::Watching => "watching",
            Outcome::Refused => "refused",
            Outcome::ForcedWatching => "forced_watching",
            Outcome::RolledBackVibration => "rolled_back_vibration",
            Outcome::RolledBackFault => "rolled_back_fault",
            Outcome::Superseded => "superseded",
        }
    }
}

/// One parameter of a change: key and value bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Change {
    /// Parameter key.
    pub id: ParamId,
    /// Value bits, typed by the catalogue.
    pub raw: Raw,
}

impl Default for Change {
    fn default() -> Self {
        Change {
            id: ParamId(0),
            raw: Raw::from_bits(0),
        }
    }
}

/// Answer to `Op::Commit`: the change is in force (`Reply::GuardRefused` otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct CommitReply {
    /// Number of the audit record that follows this change ([`AuditRecord::number`]).
    pub audit: U16Le,
    /// [`Outcome::Applied`], [`Outcome::Watching`] or [`Outcome::ForcedWatching`].
    pub outcome: Outcome,
    /// The guard's worst finding (the failing one when forced).
    pub verdict: GuardVerdict,
}

/// One entry of the node's audit log.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct AuditRecord {
    /// Running number since power-up (wraps).
    pub number: U16Le,
    /// When the change was asked for, ms since start.
    pub at_ms: U32Le,
    /// When the outcome was decided (applied, refused, rolled back), ms since start.
    pub decided_ms: U32Le,
    /// What became of it.
    pub outcome: Outcome,
    /// The guard's worst finding (the failing one for a refusal or a forced change).
    pub verdict: GuardVerdict,
    /// Vibration during the watch over the level before, f32 bits (0 without a watch).
    pub ratio: Raw,
    /// Controller fault bits that tripped during the watch.
    pub faults: U16Le,
    /// The watch window asked for, ms (0: none).
    pub watch_ms: U16Le,
    /// Parameters changed (the first `count` of `changes`).
    pub count: u8,
    /// The changes.
    pub changes: [Change; MAX_STAGED],
}

impl AuditRecord {
    /// The changes that are set.
    pub fn changes(&self) -> &[Change] {
        &self.changes[..(self.count as usize).min(MAX_STAGED)]
    }

    /// The vibration ratio as f32.
    pub fn ratio(&self) -> f32 {
        f32::from_bits(self.ratio.bits())
    }
}
