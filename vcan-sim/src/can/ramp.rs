//! The setpoint ramp of `vcan-sim run`'s levitated start at an offset: the rotor starts at rest
//! at the centre and the setpoint moves to the case's offset in closed loop, as in the paper's
//! scenarios ([`crate::sim::scenario::Scenario::ramp_s`]: the observers' zero initial state
//! is consistent only with the rotor at the centre; started at an offset, DOB B's nominal
//! inverse sees the whole offset as a step and the 0.4 A plants fault into the PID fallback).
//!
//! The ramp is the board's own setpoint command, not a bus request: it goes through the
//! background half of the link like the node's changes ([`Background::prepare`],
//! [`Background::install`]), so the node's view of the parameters in force stays the
//! controller's, and it waits while a change the node queued is still pending.

use controller::Params;
use controller::link::Background;

/// Simulated seconds between two setpoint steps of the ramp (the paper's scenarios: every
/// step; here one rebuild a millisecond).
pub const STEP_S: f64 = 1e-3;

/// A ramp of `z_ref` from 0 to `offset_m` over `ramp_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointRamp {
    offset_m: f64,
    ramp_s: f64,
    next_s: f64,
    done: bool,
}

impl SetpointRamp {
    /// From the centre to `offset_m` (m) over `ramp_s` (s) of simulated time from 0.
    pub fn new(offset_m: f64, ramp_s: f64) -> Self {
        Self {
            offset_m,
            ramp_s: ramp_s.max(STEP_S),
            next_s: 0.0,
            done: false,
        }
    }

    /// Whether the setpoint has reached the offset.
    pub fn done(&self) -> bool {
        self.done
    }

    /// At simulated time `t_s`: queues the ramp's setpoint for `t_s` through `bg` when a step
    /// is due (a pending change of the node's: at the next call). Bounded: one rebuild.
    pub fn apply(&mut self, t_s: f64, bg: &mut Background<'_>) {
        if self.done || t_s + 1e-9 < self.next_s || bg.install_pending() {
            return;
        }
        let last = t_s >= self.ramp_s;
        let z_ref = (self.offset_m * (t_s / self.ramp_s).min(1.0)) as f32;
        let params = Params {
            z_ref,
            ..*bg.params()
        };
        let Ok(tuning) = bg.prepare(&params) else {
            self.done = true; // cannot happen: only the setpoint changes, within ±0.1 mm
            return;
        };
        if bg.install(tuning).is_ok() {
            self.next_s = t_s + STEP_S;
            self.done = last;
        }
    }
}
