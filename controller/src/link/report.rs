//! What the interrupt tells the background after every step.

use crate::supervisor::{BearingState, Supervisor};
use crate::{Controller, Faults, Sample};

/// One step's result, published by [`Realtime::step`](super::Realtime::step): what the
/// node needs for telemetry, fault events and live-value reads. `Copy`, about 80 bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// The signals of the step (SI), its counter, the law in force and the latched faults.
    pub sample: Sample,
    /// The bearing's state machine after the step (a copy: the background predicts from it
    /// what an `Enable` or `Land` will do, with the same code the loop runs).
    pub(crate) supervisor: Supervisor,
    /// Reports dropped at a full queue just before this one.
    pub dropped_before: u32,
    /// Faults latched in this step or in any dropped just before it.
    pub faults_since: Faults,
    /// The interlock held in this step and in every one dropped just before it.
    pub stable_throughout: bool,
    /// The identification's phase and correlation sums after the step (a dropped report
    /// loses nothing: the next carries the sums so far).
    pub sysid: crate::sysid::Sums,
}

impl Report {
    /// The state of `ctl` as a report (no gap before it).
    pub(crate) fn of(ctl: &Controller) -> Self {
        let supervisor = ctl.supervisor();
        Self {
            sample: *ctl.sample(),
            supervisor,
            dropped_before: 0,
            faults_since: ctl.sample().faults,
            stable_throughout: supervisor.stable(),
            sysid: ctl.sysid(),
        }
    }

    /// Latched faults after the step.
    pub fn faults(&self) -> Faults {
        self.sample.faults
    }

    /// Landed, lift-off, levitating or landing.
    pub fn bearing_state(&self) -> BearingState {
        self.supervisor.state()
    }

    /// Levitating and stable: the motor drive's interlock.
    pub fn levitating_stable(&self) -> bool {
        self.supervisor.stable()
    }
}
