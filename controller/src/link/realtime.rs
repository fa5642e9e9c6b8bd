//! The interrupt's half: the controller, the changes to apply, the reports to publish.

use heapless::spsc::{Consumer, Producer};

use super::{CHANGE_CAPACITY, Change, Report};
use crate::{Command, Controller, Faults, Measurement, Tuning};

/// What the 10 kHz interrupt owns: the [`Controller`] and its ends of the [`Link`](super::Link).
///
/// [`Realtime::step`] is all the interrupt calls. It installs the waiting tuning, applies the
/// queued [`Change`]s, steps and publishes a [`Report`]; it never builds coefficients,
/// validates, divides, waits or fails.
pub struct Realtime<'a> {
    controller: Controller,
    tuning: Consumer<'a, Tuning>,
    changes: Consumer<'a, Change>,
    reports: Producer<'a, Report>,
    /// What the reports dropped since the last delivered one held.
    gap: Gap,
    dropped: u32,
}

#[derive(Clone, Copy, Debug, Default)]
struct Gap {
    reports: u32,
    faults: Faults,
    unstable: bool,
}

impl<'a> Realtime<'a> {
    pub(super) fn new(
        controller: Controller,
        tuning: Consumer<'a, Tuning>,
        changes: Consumer<'a, Change>,
        reports: Producer<'a, Report>,
    ) -> Self {
        Self {
            controller,
            tuning,
            changes,
            reports,
            gap: Gap::default(),
            dropped: 0,
        }
    }

    /// One control period: installs the tuning waiting (if one is), applies every change
    /// queued (at most [`CHANGE_CAPACITY`], in order), steps the controller, publishes the
    /// step's report. `O(1)`, no allocation, no failure.
    pub fn step(&mut self, m: Measurement) -> Command {
        if let Some(tuning) = self.tuning.dequeue() {
            self.controller.install(tuning);
        }
        for _ in 0..CHANGE_CAPACITY {
            match self.changes.dequeue() {
                Some(change) => self.apply(change),
                None => break,
            }
        }
        let command = self.controller.step(m);
        self.publish();
        command
    }

    fn apply(&mut self, change: Change) {
        match change {
            // refused (a fault latched or a landing began after the background looked):
            // nothing changes, and the next report shows the state
            Change::Enable => {
                let _ = self.controller.enable();
            }
            Change::Land => self.controller.land(),
            Change::ClearFaults => self.controller.clear_faults(),
            Change::SysidStart(exc) => self.controller.start_sysid(exc),
            Change::SysidStop(why) => self.controller.stop_sysid(why),
        }
    }

    fn publish(&mut self) {
        let mut report = Report::of(&self.controller);
        report.dropped_before = self.gap.reports;
        report.faults_since = report.faults().union(self.gap.faults);
        report.stable_throughout &= !self.gap.unstable;
        match self.reports.enqueue(report) {
            Ok(()) => self.gap = Gap::default(),
            Err(lost) => {
                self.gap = Gap {
                    reports: self.gap.reports.saturating_add(1),
                    faults: lost.faults_since,
                    unstable: !lost.stable_throughout,
                };
                self.dropped = self.dropped.wrapping_add(1);
            }
        }
    }

    /// The controller (read-only: a change goes through the background).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Reports dropped at a full queue since the split (wraps).
    pub fn reports_dropped(&self) -> u32 {
        self.dropped
    }

    /// Gives the controller back (the split ends; changes still queued are not applied).
    pub fn into_controller(self) -> Controller {
        self.controller
    }
}
