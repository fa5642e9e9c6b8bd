//! The background's half: the tuner (the background's copy of parameters and model, where
//! coefficients are built), the changes it queues and the reports it reads.

use heapless::spsc::{Consumer, Producer};

use super::{Change, REPORT_CAPACITY, Report};
use crate::supervisor::{BearingState, Refusal};
use crate::{Controller, Faults, NominalModel, ParamError, Params, Sample, Tuning};

/// The change queue is full: nothing was queued, nothing changed; try again after a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QueueFull;

impl core::fmt::Display for QueueFull {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("the loop has not yet taken the changes queued before")
    }
}

impl core::error::Error for QueueFull {}

/// Why [`Background::enable`] queued nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EnableError {
    /// The bearing refuses (a fault latched, or landing).
    Refused(Refusal),
    /// The change queue is full.
    QueueFull,
}

impl core::fmt::Display for EnableError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EnableError::Refused(r) => write!(f, "lift-off refused: {r}"),
            EnableError::QueueFull => QueueFull.fmt(f),
        }
    }
}

impl core::error::Error for EnableError {}

/// What the background (the idle loop, where the CAN node runs) holds of the controller.
///
/// - **The tuner:** the parameters and nominal model in force once the queued changes are
///   applied. [`Background::prepare`] validates and builds a [`Tuning`] from them (f64, `tan`
///   prewarps: here, never in the interrupt), [`Background::install`] queues it.
/// - **The live view** ([`Background::latest`]): the last [`Report`] read, plus the effect of
///   the changes queued since, predicted with the loop's own code (the supervisor's transitions,
///   cleared faults). The loop applies them at its next step, so in the simulator the next report
///   always agrees; on a target an interrupt that preempts the background between a read and a
///   queued change can publish one report from before the change, which the one after corrects.
pub struct Background<'a> {
    tuning: Producer<'a, Tuning>,
    changes: Producer<'a, Change>,
    reports: Consumer<'a, Report>,
    params: Params,
    model: NominalModel,
    live: Report,
}

impl<'a> Background<'a> {
    pub(super) fn new(
        controller: &Controller,
        tuning: Producer<'a, Tuning>,
        changes: Producer<'a, Change>,
        reports: Consumer<'a, Report>,
    ) -> Self {
        Self {
            tuning,
            changes,
            reports,
            params: *controller.params(),
            model: *controller.model(),
            live: Report::of(controller),
        }
    }

    /// The parameters in force once the queued changes are applied.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The nominal model the observers invert.
    pub fn model(&self) -> &NominalModel {
        &self.model
    }

    /// Validates `params` and builds every coefficient for this model: the expensive half of a
    /// parameter change (f64, `tan` prewarps, divisions). Changes nothing.
    pub fn prepare(&self, params: &Params) -> Result<Tuning, ParamError> {
        Tuning::new(params, &self.model)
    }

    /// [`Background::prepare`] for another nominal model: the observers' coefficients rebuilt
    /// from `model` (a `set-model`). Changes nothing.
    pub fn prepare_for(&self, params: &Params, model: &NominalModel) -> Result<Tuning, ParamError> {
        Tuning::new(params, model)
    }

    /// Whether the tuning queued before still waits for the loop: the next one waits too
    /// ([`Background::install`] refuses it), so one period boundary copies at most one.
    pub fn install_pending(&self) -> bool {
        !self.tuning.ready()
    }

    /// Queues `tuning` for the next period boundary; its parameters are [`Background::params`]
    /// from now on. Refused, changing nothing, while the one queued before still waits.
    pub fn install(&mut self, tuning: Tuning) -> Result<(), QueueFull> {
        self.tuning.enqueue(tuning).map_err(|_| QueueFull)?;
        self.params = *tuning.params();
        self.model = *tuning.model();
        Ok(())
    }

    /// Queues a lift-off. Refused, queuing nothing, when the live view says the bearing would
    /// refuse it (a fault latched, landing), or when the queue is full.
    pub fn enable(&mut self) -> Result<(), EnableError> {
        let mut supervisor = self.live.supervisor;
        supervisor
            .enable(self.live.faults())
            .map_err(EnableError::Refused)?;
        self.changes
            .enqueue(Change::Enable)
            .map_err(|_| EnableError::QueueFull)?;
        self.live.supervisor = supervisor;
        Ok(())
    }

    /// Queues a controlled landing (never refused by the bearing).
    pub fn land(&mut self) -> Result<(), QueueFull> {
        self.changes.enqueue(Change::Land).map_err(|_| QueueFull)?;
        let (z_ref, z) = (self.params.z_ref, self.live.sample.z);
        self.live.supervisor.land(z_ref, z);
        Ok(())
    }

    /// Queues clearing the latched faults.
    pub fn clear_faults(&mut self) -> Result<(), QueueFull> {
        self.changes
            .enqueue(Change::ClearFaults)
            .map_err(|_| QueueFull)?;
        self.live.sample.faults = Faults::empty();
        Ok(())
    }

    /// Queues the start of an identification at one frequency (the live view shows it
    /// settling from now on).
    pub fn start_sysid(&mut self, exc: crate::sysid::Excitation) -> Result<(), QueueFull> {
        self.changes
            .enqueue(Change::SysidStart(exc))
            .map_err(|_| QueueFull)?;
        self.live.sysid = crate::sysid::Sums {
            phase: proto::sysid::SysidPhase::Settling,
            ..Default::default()
        };
        Ok(())
    }

    /// Queues stopping the identification for `why` (the live view shows it aborted).
    pub fn stop_sysid(&mut self, why: proto::sysid::SysidAbort) -> Result<(), QueueFull> {
        self.changes
            .enqueue(Change::SysidStop(why))
            .map_err(|_| QueueFull)?;
        if self.live.sysid.phase.running() {
            self.live.sysid.phase = proto::sysid::SysidPhase::Aborted;
            self.live.sysid.abort = why;
        }
        Ok(())
    }

    /// The oldest report not yet read; it becomes the live view.
    pub fn next_report(&mut self) -> Option<Report> {
        let report = self.reports.dequeue()?;
        self.live = report;
        Some(report)
    }

    /// Reports waiting (at most [`REPORT_CAPACITY`]).
    pub fn reports_waiting(&self) -> usize {
        self.reports.len()
    }

    /// The live view: the last report read, with the queued changes' predicted effect.
    pub fn latest(&self) -> &Report {
        &self.live
    }

    /// The signals of the last step read.
    pub fn sample(&self) -> &Sample {
        &self.live.sample
    }

    /// Latched faults (live view).
    pub fn faults(&self) -> Faults {
        self.live.faults()
    }

    /// Landed, lift-off, levitating or landing (live view).
    pub fn bearing_state(&self) -> BearingState {
        self.live.bearing_state()
    }

    /// Levitating and stable (live view).
    pub fn levitating_stable(&self) -> bool {
        self.live.levitating_stable()
    }
}

const _: () = assert!(
    REPORT_CAPACITY >= 100,
    "a poll at least every 100 steps loses none"
);
