//! The link between the two halves of the controller on a target: the 10 kHz interrupt
//! ([`Realtime`]) and the background ([`Background`], where the CAN node runs).
//!
//! On a microcontroller the step runs in the sample interrupt and everything else (requests,
//! building new coefficients, storage) in the idle loop; the two cannot share
//! `&mut Controller`. So the [`Controller`] moves into [`Realtime`], and the two halves talk
//! through three lock-free single-producer single-consumer queues (`heapless::spsc`):
//!
//! ```text
//!   background (idle loop)                          interrupt (10 kHz)
//!   Node::poll ── Background ── Tuning (1 slot) ──►  Realtime::step: install, apply the
//!   (requests, Tuning::new:      ── Change queue ───►  changes, step, publish the report
//!    f64; telemetry, heartbeat)  ◄── Report queue ───
//! ```
//!
//! - **background → interrupt**, applied at the next period boundary, before the step: a
//!   [`Tuning`] (every coefficient, built and validated in the background: the f64 work never
//!   reaches the interrupt) in a one-slot queue, the double buffer of the coefficients, and the
//!   small [`Change`]s ([`Change::Enable`], [`Change::Land`], [`Change::ClearFaults`]) in a queue
//!   of [`CHANGE_CAPACITY`]. At a boundary the interrupt installs the waiting tuning first (a
//!   copy of a few hundred bytes), then applies the waiting changes in the order they were
//!   queued (all of them: a queued change is in effect from the next step on). A second tuning
//!   waits in the background until the loop has taken the first.
//! - **interrupt → background: one [`Report`] per step** (the [`Sample`](crate::Sample), the
//!   bearing's state, the interlock), from which the node makes telemetry and fault events and
//!   answers live-value reads. The queue holds [`REPORT_CAPACITY`] reports, 12.7 ms at 10 kHz,
//!   more than the longest gap between polls any caller uses (`vcan-sim run --poll-every` is at
//!   most 100 steps). A report that finds the queue full is dropped and counted; the next one
//!   delivered carries the union of the dropped ones' faults and whether the interlock was down
//!   in any of them, so a drop never hides a fault edge or an interlock fall.
//!
//! **What the interrupt waits for:** nothing. The queues are wait-free on either side (an
//! atomic load and store per operation); the interrupt's work per step is at most one tuning
//! copy and [`CHANGE_CAPACITY`] small changes, the step and one report copy.
//! `tools/step-asm-check` walks [`Realtime::step`]'s machine code on `thumbv7em-none-eabihf`:
//! no division, no f64, no libm, no panic, and none of the coefficient builders is reachable
//! from it.
//!
//! **A `'static` split without `unsafe` in this crate.** [`Link::split`] borrows the link for
//! as long as the halves live. In a test or the simulator the link is a local. On a target it
//! lives in a static the firmware crate hands out once, e.g. with
//! `cortex_m::singleton!(: Link = Link::new()).unwrap()` or `static_cell::StaticCell<Link>`:
//! `&'static mut Link` gives `(Realtime<'static>, Background<'static>)`; the `Realtime` moves
//! into the interrupt's resource (an RTIC local resource, or a
//! `cortex_m::interrupt::Mutex<RefCell<Option<..>>>` taken once), the `Background` stays with
//! the node in the idle loop. Both are `Send` (the queue ends are).

mod background;
mod realtime;
mod report;

#[cfg(test)]
mod tests;

use heapless::spsc::Queue;

use crate::{Controller, Tuning};
pub use background::{Background, EnableError, QueueFull};
pub use realtime::Realtime;
pub use report::Report;

/// Small changes the background can have waiting for the interrupt.
pub const CHANGE_CAPACITY: usize = 8;
/// Reports the interrupt can have waiting for the background (12.7 ms of steps).
pub const REPORT_CAPACITY: usize = 127;

/// A small change the background hands the interrupt, applied at the next period boundary
/// (after the tuning waiting there, if one is).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Change {
    /// Start a lift-off ([`Controller::enable`]; refused there, changing nothing, if a fault
    /// latched or a landing began since the background looked).
    Enable,
    /// Start a controlled landing ([`Controller::land`]).
    Land,
    /// Clear the latched faults ([`Controller::clear_faults`]).
    ClearFaults,
    /// Start an identification at one frequency ([`Controller::start_sysid`]).
    SysidStart(crate::sysid::Excitation),
    /// Stop the identification ([`Controller::stop_sysid`]).
    SysidStop(proto::sysid::SysidAbort),
}

/// The queues between the halves. Owns no controller: [`Link::split`] moves one in.
pub struct Link {
    // heapless's spsc queue of N slots holds N - 1
    tuning: Queue<Tuning, 2>,
    changes: Queue<Change, { CHANGE_CAPACITY + 1 }>,
    reports: Queue<Report, { REPORT_CAPACITY + 1 }>,
}

impl Default for Link {
    fn default() -> Self {
        Self::new()
    }
}

impl Link {
    /// Empty queues (`const`: it can initialise a static).
    pub const fn new() -> Self {
        Self {
            tuning: Queue::new(),
            changes: Queue::new(),
            reports: Queue::new(),
        }
    }

    /// Splits the link into the interrupt's half, which owns `controller`, and the
    /// background's, which starts with a copy of its parameters, model and state. Whatever an
    /// earlier split left in the queues is dropped (a restart begins with nothing queued).
    pub fn split(&mut self, controller: Controller) -> (Realtime<'_>, Background<'_>) {
        *self = Self::new();
        let (tuning_tx, tuning_rx) = self.tuning.split();
        let (change_tx, change_rx) = self.changes.split();
        let (report_tx, report_rx) = self.reports.split();
        let background = Background::new(&controller, tuning_tx, change_tx, report_rx);
        let realtime = Realtime::new(controller, tuning_rx, change_rx, report_tx);
        (realtime, background)
    }
}
