//! Lift-off again after a landing nobody asked for: a fault switched the coil off (the
//! displacement reading lost, a lift-off that failed) or the rotor stayed on the protective
//! bearing while levitating (`crate::supervisor::STUCK_ON_BEARING_SAMPLES`). A pump in a
//! vehicle has no operator at hand; with `levitate_at_power_up` set (the owner wants the
//! bearing levitating without being asked, the default) the node clears the latched faults and
//! lifts off again after [`RELIFT_DELAY_US`], at most [`MAX_RELIFTS`] times in
//! [`RELIFT_WINDOW_US`]: a condition that keeps coming back then keeps the rotor landed,
//! its fault latched, for a host to look at (`faults`, the DTCs) and `enable`.
//!
//! A landing someone asked for (a host's `Land`, or local code's `Background::land`) is
//! never undone here; a host's next `Enable` hands the bearing back to this policy.

use crate::link::Background;
use crate::supervisor::BearingState;

/// Time landed before a lift-off again, µs: the rotor comes to rest on the bearing (a
/// lift-off arms on a rotor at rest) and a passing condition (a glitch, a burst) is over.
pub const RELIFT_DELAY_US: u64 = 500_000;
/// Lift-offs this policy makes within [`RELIFT_WINDOW_US`] before it gives up.
pub const MAX_RELIFTS: u8 = 3;
/// The window of [`MAX_RELIFTS`], µs, from its first lift-off.
pub const RELIFT_WINDOW_US: u64 = 60_000_000;

/// The re-lift policy's state (one per node).
#[derive(Debug, Clone, Default)]
pub struct Recovery {
    last_state: Option<BearingState>,
    host_landed: bool,
    landed_at_us: Option<u64>,
    window_start_us: Option<u64>,
    in_window: u8,
    relifts: u32,
}

impl Recovery {
    /// A host asked for a landing: it stays landed until the host enables.
    pub fn host_landed(&mut self) {
        self.host_landed = true;
        self.landed_at_us = None;
    }

    /// A host enabled the bearing: unrequested landings are this policy's again.
    pub fn host_enabled(&mut self) {
        self.host_landed = false;
    }

    /// Lift-offs this policy started since power-up.
    pub fn relifts(&self) -> u32 {
        self.relifts
    }

    /// Each report, in order: notes a landing with a fault latched straight from levitating
    /// or lifting off (the coil switched off by a fault; a controlled landing, which someone
    /// asked for, passes through `Landing` and is left alone).
    pub fn note(&mut self, state: BearingState, faults_latched: bool, now_us: u64) {
        let was = self.last_state.replace(state);
        let fell = matches!(was, Some(BearingState::Levitating | BearingState::LiftOff));
        if state != BearingState::Landed {
            self.landed_at_us = None;
        } else if fell && faults_latched {
            self.landed_at_us = (!self.host_landed).then_some(now_us);
        }
    }

    /// Once per poll, after the reports: when a noted landing is due and `wanted`
    /// (`levitate_at_power_up`), clears the faults and lifts off.
    pub fn poll(&mut self, bg: &mut Background<'_>, now_us: u64, wanted: bool) {
        let Some(at) = self.landed_at_us else {
            return;
        };
        if !wanted
            || bg.bearing_state() != BearingState::Landed
            || now_us.saturating_sub(at) < RELIFT_DELAY_US
        {
            return;
        }
        let start = *self.window_start_us.get_or_insert(now_us);
        if now_us.saturating_sub(start) >= RELIFT_WINDOW_US {
            (self.window_start_us, self.in_window) = (Some(now_us), 0);
        }
        if self.in_window >= MAX_RELIFTS {
            self.landed_at_us = None; // given up: the host's turn
            return;
        }
        if bg.clear_faults().is_ok() && bg.enable().is_ok() {
            self.landed_at_us = None;
            // The lift-off is under way: a fall back to landed is a new landing.
            self.last_state = Some(BearingState::LiftOff);
            self.in_window += 1;
            self.relifts = self.relifts.wrapping_add(1);
        }
    }
}
