//! The bearing's operating states: landed, lift-off, levitating, landing, and the "levitating
//! and stable" interlock a motor drive waits for.
//!
//! At power-up the rotor rests on the protective bearing (±0.3 mm): without current the
//! bearing's negative stiffness holds it there. [`crate::Controller::enable`] starts a lift-off,
//! [`crate::Controller::land`] a controlled set-down. Every phase is a count of control steps,
//! so the supervisor does no division and no floating-point work beyond a few multiplications
//! per step (the lift-off profile is a fifth-order polynomial).
//!
//! | state | coil | reference | leaves on |
//! | --- | --- | --- | --- |
//! | [`BearingState::Landed`] | off (0 V) | none | `enable` with no fault latched |
//! | [`BearingState::LiftOff`] | PID, up to [`LIFTOFF_CURRENT_A`] | see below | the ramp's end (levitating); any fault or a tracking failure (landed, [`crate::Faults::LIFTOFF`]) |
//! | [`BearingState::Levitating`] | the requested law | `z_ref` | `land`; on the protective bearing for [`STUCK_ON_BEARING_SAMPLES`] (landed, [`crate::Faults::CLEARANCE`]) |
//! | [`BearingState::Landing`] | PID, up to [`LIFTOFF_CURRENT_A`] | ramp to the bearing | contact for [`TOUCHDOWN_SAMPLES`] or the ramp's end + [`TOUCHDOWN_SAMPLES`]; any fault (landed) |
//!
//! **Lift-off** in four phases:
//! 1. *arm* ([`ARM_SAMPLES`], coil off): the PID's derivative learns the resting position;
//! 2. *break-away*: the reference is the catch point, [`CATCH_M`] from the centre on the
//!    resting side, where the shipped PID holds the rotor; the integrator is held at zero and a
//!    boost command rises at [`BOOST_V_PER_S`] until the rotor has moved [`BREAKAWAY_M`] (at the
//!    bearing the simulated plant needs 0.6-1.0 A and its current stiffness has fallen to
//!    6-8 N/A, so no linear law holds the rotor there: it has to be lifted through that zone);
//!    the boost then decays with [`BOOST_DECAY`] per step (1 ms) while the PID catches the rotor;
//! 3. *catch* ([`CATCH_SAMPLES`]): the rotor settles at the catch point;
//! 4. *ramp* ([`LIFT_RAMP_SAMPLES`]): a minimum-jerk profile from the catch point to `z_ref`.
//!
//! Throughout lift-off and landing the law is PID alone (the observers run and are engaged
//! bumplessly on the hand-over) with the nominal model's holding command `-Kxz z_r/(Kiz k_wz)`
//! as feed-forward. A rotor that does not follow (off the reference by more than
//! [`TRACK_BAND_M`] for [`TRACK_SAMPLES`], or no break-away within [`BREAKAWAY_SAMPLES`]) trips
//! [`crate::Faults::LIFTOFF`] and the coil is switched off.
//!
//! **Stable** (the interlock): levitating, no fault latched, and `|z - z_ref| <=`
//! [`STABLE_BAND_M`] on every one of the last [`STABLE_SAMPLES`] steps.

use crate::faults::{CLEARANCE_TRIP_M, Faults};

/// Coil current limit during lift-off and landing, A (the command limit is this over `k_wz`).
pub const LIFTOFF_CURRENT_A: f32 = 1.2;
/// Steps with the coil off before the break-away (10 ms).
pub const ARM_SAMPLES: u32 = 100;
/// Rise of the break-away boost, V/s of amplifier reference.
pub const BOOST_V_PER_S: f32 = 10.0;
/// Movement from the resting position that counts as break-away, m.
pub const BREAKAWAY_M: f32 = 10e-6;
/// Steps allowed for the break-away before [`crate::Faults::LIFTOFF`] (0.3 s).
pub const BREAKAWAY_SAMPLES: u32 = 3000;
/// Decay of the boost per step after break-away: `exp(-T / 1 ms)`.
pub const BOOST_DECAY: f32 = 0.904_837_4;
/// Distance of the catch point from the centre, m (on the resting side).
pub const CATCH_M: f32 = 0.12e-3;
/// Steps at the catch point before the ramp (30 ms).
pub const CATCH_SAMPLES: u32 = 300;
/// Steps of the lift-off ramp from the catch point to `z_ref` (0.1 s).
pub const LIFT_RAMP_SAMPLES: u32 = 1000;
/// Steps of the landing ramp from `z_ref` to the protective bearing (0.2 s).
pub const LAND_RAMP_SAMPLES: u32 = 2000;
/// Position of the protective bearing, m (the landing ramp's end, on the landing side).
pub const BEARING_M: f32 = 0.3e-3;
/// Steps in contact (or after the landing ramp) before the coil is switched off (10 ms).
pub const TOUCHDOWN_SAMPLES: u32 = 100;
/// Consecutive steps on the protective bearing while levitating before the coil is switched
/// off (20 ms): there the law cannot lift the rotor (see the lift-off's break-away), so a
/// rotor that stays there lands, and a lift-off (`crate::node::recovery`) takes it up again.
pub const STUCK_ON_BEARING_SAMPLES: u32 = 200;
/// Tracking band during lift-off and landing, m.
pub const TRACK_BAND_M: f32 = 0.1e-3;
/// Consecutive steps off the band that fail a lift-off (20 ms).
pub const TRACK_SAMPLES: u32 = 200;
/// Band around `z_ref` of the "levitating and stable" interlock, m.
pub const STABLE_BAND_M: f32 = 20e-6;
/// Consecutive steps within the band before the interlock is given (0.1 s).
pub const STABLE_SAMPLES: u32 = 1000;

const SAMPLE_PERIOD_S: f32 = 1.0e-4;
const BOOST_STEP_V: f32 = BOOST_V_PER_S * SAMPLE_PERIOD_S;
const INV_LIFT_RAMP: f32 = 1.0 / LIFT_RAMP_SAMPLES as f32;
const INV_LAND_RAMP: f32 = 1.0 / LAND_RAMP_SAMPLES as f32;

/// Operating state of the bearing: `proto`'s, the one of the workspace (its index is the
/// `bearing_state` parameter).
pub use proto::BearingState;

/// Why an enable request was refused (nothing changed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Refusal {
    /// A fault is latched: read and clear the faults first.
    FaultLatched,
    /// The bearing is landing: wait until it has landed.
    Landing,
}

impl core::fmt::Display for Refusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::FaultLatched => "a fault is latched: clear the faults first",
            Self::Landing => "the bearing is landing: enable once it has landed",
        })
    }
}

impl core::error::Error for Refusal {}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Rest,
    Arm,
    BreakAway,
    Catch,
    LiftRamp,
    Hold,
    LandRamp,
    Touchdown,
}

/// What the loop does at this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Drive {
    /// Command 0 V (landed, arming).
    CoilOff,
    /// Track `z_ref` with the requested law (levitating).
    Law,
    /// Track a supervisor reference in PID with feed-forward.
    Ramp {
        /// Reference, m.
        z_ref: f32,
        /// Extra command added to the PID's, V (break-away boost).
        boost: f32,
        /// Hold the integrator at zero (break-away).
        hold_integrator: bool,
    },
}

/// What the loop must do after the step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Transition {
    /// Nothing.
    None,
    /// The lift-off has ended: the requested law takes over (remove the feed-forward).
    Levitating,
    /// Switch the coil off now (landed), tripping `fault` (may be empty).
    CoilOff(Faults),
}

/// The state machine (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Supervisor {
    state: BearingState,
    phase: Phase,
    /// Resting side: -1 or +1.
    side: f32,
    /// Position at which the break-away is measured, m.
    rest_z: f32,
    /// Start of the current ramp, m.
    from: f32,
    /// Steps in the current phase.
    k: u32,
    boost: f32,
    off_track: u32,
    in_band: u32,
}

impl Supervisor {
    /// Landed, coil off (power-up).
    pub const fn landed() -> Self {
        Self {
            state: BearingState::Landed,
            phase: Phase::Rest,
            side: -1.0,
            rest_z: 0.0,
            from: 0.0,
            k: 0,
            boost: 0.0,
            off_track: 0,
            in_band: 0,
        }
    }

    /// Levitating at the setpoint (runs that start with the rotor held there).
    pub const fn levitating() -> Self {
        Self {
            state: BearingState::Levitating,
            phase: Phase::Hold,
            ..Self::landed()
        }
    }

    /// The state.
    pub fn state(&self) -> BearingState {
        self.state
    }

    /// Levitating and stable: the motor drive's interlock.
    pub fn stable(&self) -> bool {
        self.state == BearingState::Levitating && self.in_band >= STABLE_SAMPLES
    }

    /// Starts a lift-off from `Landed`; a no-op while lifting or levitating.
    pub(crate) fn enable(&mut self, faults: Faults) -> Result<(), Refusal> {
        match self.state {
            BearingState::Landed if !faults.is_empty() => Err(Refusal::FaultLatched),
            BearingState::Landed => {
                self.enter(BearingState::LiftOff, Phase::Arm);
                Ok(())
            }
            BearingState::LiftOff | BearingState::Levitating => Ok(()),
            BearingState::Landing => Err(Refusal::Landing),
        }
    }

    /// Starts a landing from the reference `z_now` (m) at position `z` (m); never refused.
    pub(crate) fn land(&mut self, z_now: f32, z: f32) {
        match (self.state, self.phase) {
            (BearingState::Landed | BearingState::Landing, _) => {}
            // not yet off the bearing: just switch off
            (BearingState::LiftOff, Phase::Arm | Phase::BreakAway) => {
                self.enter(BearingState::Landed, Phase::Rest);
            }
            (BearingState::LiftOff, _) => {
                self.from = z_now;
                self.enter(BearingState::Landing, Phase::LandRamp);
            }
            _ => {
                if self.phase == Phase::Hold && z.abs() > BREAKAWAY_M {
                    // never lifted here (started levitated): land on the side it is on
                    self.side = if z > 0.0 { 1.0 } else { -1.0 };
                }
                self.from = z_now;
                self.enter(BearingState::Landing, Phase::LandRamp);
            }
        }
    }

    /// Drops to landed (coil off) whatever the state: the rotor has fallen.
    pub(crate) fn drop_to_landed(&mut self) {
        self.enter(BearingState::Landed, Phase::Rest);
    }

    fn enter(&mut self, state: BearingState, phase: Phase) {
        self.state = state;
        self.phase = phase;
        self.k = 0;
        self.off_track = 0;
        self.in_band = 0;
        if phase != Phase::BreakAway && phase != Phase::Catch {
            self.boost = 0.0;
        }
    }

    /// True if contact with the protective bearing at `z` is expected now (the resting or
    /// landing side while landed, lifting or landing): no clearance trip for it.
    pub(crate) fn contact_expected(&self, z: f32) -> bool {
        match self.state {
            BearingState::Landed => true,
            BearingState::LiftOff | BearingState::Landing => z * self.side > 0.0,
            BearingState::Levitating => false,
        }
    }

    /// Before the law: what to do at this step, from the measured `z` and the setpoint `z_set`.
    pub(crate) fn begin(&mut self, z: f32, z_set: f32) -> Drive {
        match self.phase {
            Phase::Rest => Drive::CoilOff,
            Phase::Arm => {
                self.rest_z = z;
                Drive::CoilOff
            }
            Phase::Hold => Drive::Law,
            Phase::BreakAway => {
                self.boost -= self.side * BOOST_STEP_V;
                Drive::Ramp {
                    z_ref: self.side * CATCH_M,
                    boost: self.boost,
                    hold_integrator: true,
                }
            }
            Phase::Catch => {
                self.boost *= BOOST_DECAY;
                Drive::Ramp {
                    z_ref: self.from,
                    boost: self.boost,
                    hold_integrator: false,
                }
            }
            Phase::LiftRamp => {
                let s = min_jerk(self.k as f32 * INV_LIFT_RAMP);
                Drive::Ramp {
                    z_ref: self.from + (z_set - self.from) * s,
                    boost: 0.0,
                    hold_integrator: false,
                }
            }
            Phase::LandRamp => {
                let s = min_jerk(self.k as f32 * INV_LAND_RAMP);
                let to = self.side * BEARING_M;
                Drive::Ramp {
                    z_ref: self.from + (to - self.from) * s,
                    boost: 0.0,
                    hold_integrator: false,
                }
            }
            Phase::Touchdown => Drive::Ramp {
                z_ref: self.side * BEARING_M,
                boost: 0.0,
                hold_integrator: false,
            },
        }
    }

    /// After the law: advances the phase from the measured `z`, the reference the step used,
    /// the setpoint and the latched faults.
    pub(crate) fn end(&mut self, z: f32, z_ref: f32, z_set: f32, faults: Faults) -> Transition {
        self.k = self.k.saturating_add(1);
        let lifting_or_landing =
            matches!(self.state, BearingState::LiftOff | BearingState::Landing);
        if lifting_or_landing && !faults.is_empty() {
            self.drop_to_landed();
            return Transition::CoilOff(Faults::empty());
        }
        let tracked = libm::fabsf(z - z_ref) <= TRACK_BAND_M;
        match self.phase {
            Phase::Rest => {}
            Phase::Arm => {
                if self.k >= ARM_SAMPLES {
                    self.side = if self.rest_z > 0.0 { 1.0 } else { -1.0 };
                    if libm::fabsf(self.rest_z) <= CATCH_M {
                        // not on the bearing (e.g. held by something): ramp from where it is
                        self.from = self.rest_z;
                        self.enter(BearingState::LiftOff, Phase::LiftRamp);
                    } else {
                        self.enter(BearingState::LiftOff, Phase::BreakAway);
                    }
                }
            }
            Phase::BreakAway => {
                if libm::fabsf(z - self.rest_z) > BREAKAWAY_M {
                    self.from = self.side * CATCH_M;
                    let boost = self.boost;
                    self.enter(BearingState::LiftOff, Phase::Catch);
                    self.boost = boost;
                } else if self.k >= BREAKAWAY_SAMPLES {
                    self.drop_to_landed();
                    return Transition::CoilOff(Faults::LIFTOFF);
                }
            }
            Phase::Catch | Phase::LiftRamp | Phase::LandRamp => {
                self.off_track = if tracked { 0 } else { self.off_track + 1 };
                if self.off_track >= TRACK_SAMPLES {
                    self.drop_to_landed();
                    return Transition::CoilOff(Faults::LIFTOFF);
                }
                let done = match self.phase {
                    Phase::Catch => CATCH_SAMPLES,
                    Phase::LiftRamp => LIFT_RAMP_SAMPLES,
                    _ => LAND_RAMP_SAMPLES,
                };
                let contact =
                    self.state == BearingState::Landing && z * self.side >= CLEARANCE_TRIP_M;
                if contact {
                    self.enter(BearingState::Landing, Phase::Touchdown);
                } else if self.k >= done {
                    match self.phase {
                        Phase::Catch => self.enter(BearingState::LiftOff, Phase::LiftRamp),
                        Phase::LiftRamp => {
                            self.enter(BearingState::Levitating, Phase::Hold);
                            return Transition::Levitating;
                        }
                        _ => self.enter(BearingState::Landing, Phase::Touchdown),
                    }
                }
            }
            Phase::Touchdown => {
                if self.k >= TOUCHDOWN_SAMPLES {
                    self.drop_to_landed();
                    return Transition::CoilOff(Faults::empty());
                }
            }
            Phase::Hold => {
                // `off_track` counts the steps on the bearing here (no reference to track).
                self.off_track = if libm::fabsf(z) >= CLEARANCE_TRIP_M {
                    self.off_track + 1
                } else {
                    0
                };
                if self.off_track >= STUCK_ON_BEARING_SAMPLES {
                    self.drop_to_landed();
                    return Transition::CoilOff(Faults::CLEARANCE);
                }
                let in_band = faults.is_empty() && libm::fabsf(z - z_set) <= STABLE_BAND_M;
                self.in_band = if in_band {
                    self.in_band.saturating_add(1)
                } else {
                    0
                };
            }
        }
        Transition::None
    }
}

/// Minimum-jerk profile `10x³ - 15x⁴ + 6x⁵` on `x` clamped to `0..=1`: zero velocity and
/// acceleration at both ends.
fn min_jerk(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_ends_at_rest() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-6);
        let h = 1e-3;
        for x in [0.0f32, 1.0 - h] {
            let slope = (min_jerk(x + h) - min_jerk(x)) / h;
            // f32 differences: ~1e-4 of rounding; mid-way the slope is 1.875
            assert!(slope.abs() < 1e-3, "{x}: {slope}");
        }
    }

    #[test]
    fn enable_is_refused_with_a_fault_or_while_landing() {
        let mut s = Supervisor::landed();
        assert_eq!(s.enable(Faults::SENSOR_RANGE), Err(Refusal::FaultLatched));
        assert_eq!(s.state(), BearingState::Landed);
        assert_eq!(s.enable(Faults::empty()), Ok(()));
        assert_eq!(s.state(), BearingState::LiftOff);
        let mut s = Supervisor::levitating();
        assert_eq!(s.enable(Faults::empty()), Ok(()));
        assert_eq!(s.state(), BearingState::Levitating);
        s.land(0.0, 0.0);
        assert_eq!(s.state(), BearingState::Landing);
        assert_eq!(s.enable(Faults::empty()), Err(Refusal::Landing));
        assert_eq!(s.state(), BearingState::Landing);
    }

    #[test]
    fn a_levitating_rotor_held_on_the_bearing_lands_and_a_passing_contact_does_not() {
        let on_bearing = -(CLEARANCE_TRIP_M + 10e-6);
        let mut s = Supervisor::levitating();
        // Contacts that end before the limit (a bounce the law recovers from) change nothing.
        for _ in 0..3 {
            for _ in 0..STUCK_ON_BEARING_SAMPLES - 1 {
                assert_eq!(
                    s.end(on_bearing, 0.0, 0.0, Faults::CLEARANCE),
                    Transition::None
                );
            }
            assert_eq!(s.end(0.0, 0.0, 0.0, Faults::CLEARANCE), Transition::None);
        }
        assert_eq!(s.state(), BearingState::Levitating);
        for k in 1..=STUCK_ON_BEARING_SAMPLES {
            let t = s.end(on_bearing, 0.0, 0.0, Faults::CLEARANCE);
            if k < STUCK_ON_BEARING_SAMPLES {
                assert_eq!(t, Transition::None, "step {k}");
            } else {
                assert_eq!(t, Transition::CoilOff(Faults::CLEARANCE));
            }
        }
        assert_eq!(s.state(), BearingState::Landed);
    }
}
