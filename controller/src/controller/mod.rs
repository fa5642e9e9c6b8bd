//! The loop: measurement codes in, amplifier reference out, once per 100 µs.
//!
//! Per step: convert codes to SI, supervise, run both observers (always: they stay warm for a
//! mode switch), form the compensation of the active law, run the PID with saturation and
//! anti-windup, check the result. `O(1)`, no allocation, no fallible path.
//!
//! **Bumpless changes.** The compensation of the active law is `c = wa d1 + wb d2` with weights
//! `(0, 0)` in PID, `(0, 1)` in DOB and `(g_ob, 1 - g_ob)` in CDOB. When the weights change (mode
//! switch, new `g_ob`, fault fallback, clearing faults) the PID integrator is shifted by the
//! change of `c` computed on the *current* estimates, so `u_pid - c` is continuous at the switch;
//! the new law then acts on what follows. In steady state under a constant disturbance this is
//! exactly the new law's own steady state (the integrator had been holding what the observer now
//! supplies). New PID gains are bumpless the same way: the integrator absorbs the difference
//! between the old and new law's output at the first step (a `z_ref` change is not absorbed:
//! the step in the error is what the law demands). New observer time constants keep the DF1
//! restart at rest for the current sample (their outputs are then the quasi-static estimate), and
//! the integrator absorbs the difference from the old observers' compensation at that step.
//! (Keeping the DF1 histories instead made the new filters ring on the old ones' output noise:
//! 1.5 µm p-p after a `tau_b` change 0.3 -> 1 ms, against 0.6 µm with the restart.)
//!
//! **A new `g_ob` slews.** Within CDOB a new `g_ob` is reached at
//! [`G_OB_SLEW_PER_STEP`] per step (0.7 to 0 in 14 ms), the integrator shifted at each step as
//! above. At an offset the two observers disagree by the model error, so a stepped weight is a
//! step in what the law sees; a destabilising `g_ob` then kicked the rotor at once and its
//! rollback kicked it again, which on the 0.4 A plant at -0.1 mm threw it onto the bearing at
//! some phases of the loop (2 of 12 tried). Slewed, the unstable mode grows from the noise and
//! the guard's watch takes it back while it is small. Mode switches and the fault fallback
//! still change the weights at once.
//!
//! **Start-up.** The first valid sample (and the first after a state reset) starts the observers
//! at rest for that sample (`ObserverCoeffs::steady_state`: an f32 multiply by each section's
//! DC gain, built with the coefficients), so their start-up transient never reaches the
//! command or the integrator.
//!
//! **Atomic parameter changes.** [`Tuning::new`] validates and builds every coefficient (f64,
//! `tan` prewarps, divisions: the background context's work); [`Controller::install`] swaps a
//! finished one in between two steps (copies and two comparisons), so no step observes a
//! half-applied set. On a target the two run in different contexts: [`crate::link`] carries the
//! tuning from the background to the interrupt, which installs it at the next period boundary.
//! [`Controller::apply`] does both at once, for callers with no such split (the simulator's
//! paper experiments). No path of [`Controller::step`] does f64 arithmetic or a division: what
//! the step needs (the DC gains of its restart at rest included) is computed when the
//! coefficients are built.

use crate::dob::{Estimates, ObserverCoeffs, ObserverState};
use crate::faults::{self, Faults};
use crate::nominal::NominalModel;
use crate::params::{Mode, ParamError, Params};
use crate::pid::{PidCoeffs, PidState};
use crate::supervisor::{BearingState, Drive, Refusal, Supervisor, Transition};
use crate::sysid::{Excitation, Sums, Sysid};
use crate::units::{self, AdcCode};
use proto::sysid::SysidAbort;

#[cfg(test)]
mod tests;
mod tuning;

use tuning::Coefficients;
pub use tuning::Tuning;

/// How far the CDOB weight `g_ob` in force moves toward a new setting per 100 µs step: the
/// whole range in 20 ms (module docs, "A new `g_ob` slews").
pub const G_OB_SLEW_PER_STEP: f32 = 1.0 / 200.0;

/// One synchronous sample of the two ADC channels (step 1 of the paper's procedure).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Measurement {
    /// Displacement sensor code.
    pub z_code: AdcCode,
    /// Current sensor code.
    pub i_code: AdcCode,
}

impl Measurement {
    /// The codes for a displacement (m) and current (A) (what the plant simulator produces).
    pub fn from_si(z: f32, i: f32) -> Self {
        Self {
            z_code: units::code_from_displacement(z),
            i_code: units::code_from_current(i),
        }
    }
}

/// The amplifier reference computed at step `k`; the plant applies it from `k+1`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    /// Amplifier reference, volts, within `±current_limit / k_wz`.
    pub u_volts: f32,
}

/// The signals of the last step, SI, for telemetry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Steps since construction (wraps).
    pub counter: u32,
    /// Displacement, m.
    pub z: f32,
    /// Coil current, A.
    pub i: f32,
    /// Command, V.
    pub u: f32,
    /// PID output before compensation, V.
    pub u_pid: f32,
    /// DOB A estimate, V at the amplifier input.
    pub d1: f32,
    /// DOB B estimate, V at the amplifier input.
    pub d2: f32,
    /// Fused estimate of the requested law (eq. 8; `d2` in DOB mode), V.
    pub d_hat: f32,
    /// Compensation actually subtracted this step, V (0 in PID or in fallback).
    pub comp: f32,
    /// Law actually in force (PID while a fault fallback is latched).
    pub mode: Mode,
    /// Latched faults.
    pub faults: Faults,
}

/// The axial bearing controller: coefficients, state, parameters and supervision.
#[derive(Clone, Debug)]
pub struct Controller {
    params: Params,
    model: NominalModel,
    coeffs: Coefficients,
    /// PID coefficients replaced by the last `apply`, used once for a bumpless retune.
    retuned_from: Option<PidCoeffs>,
    /// Observer coefficients replaced by the last `apply`, used once for a bumpless retune.
    obs_retuned_from: Option<ObserverCoeffs>,
    pid: PidState,
    obs: ObserverState,
    /// The command computed at the previous step: what the plant applies now.
    u_prev: f32,
    /// Compensation weights `(wa, wb)` used at the previous step.
    weights: (f32, f32),
    /// Whether [`Controller::weights`](Self) were CDOB's (a new `g_ob` then slews to).
    weights_cdob: bool,
    faults: Faults,
    /// False until the observers have been initialised from a valid measurement.
    primed: bool,
    /// Latched drop to PID.
    fallback: bool,
    invalid_run: u32,
    saturated_run: u32,
    sample: Sample,
    /// Landed, lift-off, levitating, landing (`crate::supervisor`).
    supervisor: Supervisor,
    /// The identification's excitation and correlation (`crate::sysid`).
    sysid: Sysid,
}

impl Controller {
    /// A controller for the centre nominal model ([`NominalModel::centre`]), levitating: the
    /// rotor is taken as held at the setpoint from the first step (simulations that start
    /// levitated, tests, benches). A power-up starts [`Controller::landed`].
    pub fn new(params: &Params) -> Result<Self, ParamError> {
        Self::with_model(params, &NominalModel::centre())
    }

    /// A controller whose observers invert `model` (robustness studies).
    pub fn with_model(params: &Params, model: &NominalModel) -> Result<Self, ParamError> {
        let Tuning {
            params,
            model,
            coeffs,
        } = Tuning::new(params, model)?;
        Ok(Self {
            params,
            model,
            coeffs,
            retuned_from: None,
            obs_retuned_from: None,
            pid: PidState::ZERO,
            obs: ObserverState::ZERO,
            u_prev: 0.0,
            weights: (0.0, 0.0),
            weights_cdob: false,
            faults: Faults::empty(),
            primed: false,
            fallback: false,
            invalid_run: 0,
            saturated_run: 0,
            sample: Sample {
                mode: params.mode,
                ..Sample::default()
            },
            supervisor: Supervisor::levitating(),
            sysid: Sysid::IDLE,
        })
    }

    /// This controller at power-up: coil off, the rotor resting on the protective bearing,
    /// waiting for [`Controller::enable`].
    pub fn landed(mut self) -> Self {
        self.supervisor = Supervisor::landed();
        self
    }

    /// Starts a lift-off when landed (a no-op while lifting or levitating). Refused, changing
    /// nothing, while a fault is latched or while landing.
    pub fn enable(&mut self) -> Result<(), Refusal> {
        self.supervisor.enable(self.faults)
    }

    /// Starts a controlled landing on the protective bearing (a no-op when landed or landing).
    pub fn land(&mut self) {
        let was = self.supervisor.state();
        self.supervisor.land(self.params.z_ref, self.sample.z);
        if was == BearingState::Levitating && self.supervisor.state() == BearingState::Landing {
            // the landing ramp's feed-forward appears: the integrator gives it up so the
            // command does not jump
            self.pid
                .shift_integrator(-self.coeffs.ff_per_m * self.params.z_ref);
        }
    }

    /// The bearing's state machine (copied into every [`crate::link::Report`]).
    pub(crate) fn supervisor(&self) -> Supervisor {
        self.supervisor
    }

    /// The tuning in force (tests compare it with what was queued).
    #[cfg(test)]
    pub(crate) fn tuning(&self) -> Tuning {
        Tuning {
            params: self.params,
            model: self.model,
            coeffs: self.coeffs,
        }
    }

    /// Landed, lift-off, levitating or landing.
    pub fn bearing_state(&self) -> BearingState {
        self.supervisor.state()
    }

    /// Levitating and stable (`crate::supervisor`): the interlock a motor drive waits for.
    pub fn levitating_stable(&self) -> bool {
        self.supervisor.stable()
    }

    /// Validates `params`, builds every coefficient, then swaps them in for the next step
    /// ([`Tuning::new`] then [`Controller::install`]). On `Err` nothing changes. A convenience
    /// for callers that own the controller outright (the simulator's paper experiments): the
    /// CAN node builds in the background and hands the tuning over through [`crate::link`].
    pub fn apply(&mut self, params: &Params) -> Result<(), ParamError> {
        let tuning = Tuning::new(params, &self.model)?;
        self.install(tuning);
        Ok(())
    }

    /// Moves the setpoint alone: what [`Controller::apply`] does with `params` differing only
    /// in `z_ref`, without rebuilding the coefficients (none depends on `z_ref`): validated
    /// the same way, and on `Err` nothing changes. For a caller that ramps the setpoint every
    /// step (the simulator's scenarios), where a build per step is most of its cost.
    pub fn set_z_ref(&mut self, z_ref: f32) -> Result<(), ParamError> {
        let params = Params {
            z_ref,
            ..self.params
        };
        params.validate()?;
        self.params = params;
        Ok(())
    }

    /// Swaps in a finished [`Tuning`] for the next step: copies and two comparisons, no
    /// build (what [`crate::link::Realtime`] does at a period boundary). The step after it is
    /// bumpless as after [`Controller::apply`].
    pub fn install(&mut self, tuning: Tuning) {
        let Tuning {
            params,
            model,
            coeffs,
        } = tuning;
        if coeffs.pid != self.coeffs.pid {
            self.retuned_from = Some(self.retuned_from.unwrap_or(self.coeffs.pid));
        }
        if coeffs.obs != self.coeffs.obs {
            self.obs_retuned_from = Some(self.obs_retuned_from.unwrap_or(self.coeffs.obs));
        }
        self.coeffs = coeffs;
        self.model = model;
        self.params = params;
    }

    /// Starts an identification at one frequency: from the next step on, `exc` is added to
    /// the command while levitating (`crate::sysid`); replaces one that runs.
    pub fn start_sysid(&mut self, exc: Excitation) {
        self.sysid.start(exc);
    }

    /// Stops the identification for `why` (a no-op when none runs).
    pub fn stop_sysid(&mut self, why: SysidAbort) {
        self.sysid.abort(why);
    }

    /// The identification's phase and correlation sums.
    pub fn sysid(&self) -> Sums {
        self.sysid.sums()
    }

    /// The parameters in force.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The nominal model the observers invert.
    pub fn model(&self) -> &NominalModel {
        &self.model
    }

    /// The signals of the last step.
    pub fn sample(&self) -> &Sample {
        &self.sample
    }

    /// Latched faults.
    pub fn faults(&self) -> Faults {
        self.faults
    }

    /// Clears the latched faults and the drop to PID; the requested mode resumes bumplessly.
    pub fn clear_faults(&mut self) {
        self.faults = Faults::empty();
        self.fallback = false;
        self.saturated_run = 0;
    }

    /// The command limit, volts (`current_limit / k_wz`).
    pub fn command_limit(&self) -> f32 {
        self.coeffs.u_max
    }

    /// The law in force: the requested mode, or PID during a fault fallback and while not
    /// levitating (lift-off and landing run PID).
    pub fn active_mode(&self) -> Mode {
        if self.fallback || self.supervisor.state() != BearingState::Levitating {
            Mode::Pid
        } else {
            self.params.mode
        }
    }

    /// Whether the active law fuses both observers (CDOB with a healthy current sensor).
    fn cdob_weights(&self) -> bool {
        self.active_mode() == Mode::Cdob && !self.faults.contains(Faults::CURRENT_SENSOR)
    }

    fn weights_for(&self, mode: Mode) -> (f32, f32) {
        match mode {
            Mode::Pid => (0.0, 0.0),
            Mode::Dob => (0.0, 1.0),
            Mode::Cdob if self.faults.contains(Faults::CURRENT_SENSOR) => (0.0, 1.0),
            Mode::Cdob => (self.params.g_ob, 1.0 - self.params.g_ob),
        }
    }

    /// Forgets all dynamic state, including the previous law's compensation (so the next
    /// step does not shift the fresh integrator).
    fn reset_states(&mut self) {
        self.pid = PidState::ZERO;
        self.obs = ObserverState::ZERO;
        self.retuned_from = None;
        self.obs_retuned_from = None;
        self.weights = (0.0, 0.0);
        self.weights_cdob = false;
        self.primed = false;
    }

    fn trip(&mut self, f: Faults) {
        self.faults.insert(f);
        self.fallback = true;
    }

    /// One control step. `O(1)`, no allocation, never fails or panics.
    pub fn step(&mut self, m: Measurement) -> Command {
        let z = units::displacement_from_code(m.z_code);
        let i = units::current_from_code(m.i_code);
        // A current sensor that fails now: this step's DOB A estimate comes from the bad
        // reading, so the hand-over to DOB B is made continuous with the last step's estimates.
        let mut current_failed_now = None;
        if m.i_code.is_rail() || libm::fabsf(i) > faults::CURRENT_TRIP_A {
            if !self.faults.contains(Faults::CURRENT_SENSOR) {
                current_failed_now = Some(Estimates {
                    d1: self.sample.d1,
                    d2: self.sample.d2,
                });
            }
            self.faults.insert(Faults::CURRENT_SENSOR);
        }
        if !units::displacement_code_valid(m.z_code, faults::SENSOR_MARGIN_V) {
            return self.invalid_displacement(z, i);
        }
        self.invalid_run = 0;
        let drive = self.supervisor.begin(z, self.params.z_ref);
        let (z_ref, boost, hold_integrator, u_max) = match drive {
            Drive::CoilOff => {
                // landed, or arming a lift-off: the supervisor counts the step
                let _ = self.supervisor.end(z, z, self.params.z_ref, self.faults);
                return self.coil_off(z, i);
            }
            Drive::Law => (self.params.z_ref, 0.0, false, self.coeffs.u_max),
            Drive::Ramp {
                z_ref,
                boost,
                hold_integrator,
            } => (
                z_ref,
                boost + self.coeffs.ff_per_m * z_ref,
                hold_integrator,
                self.coeffs.u_max.max(self.coeffs.u_lift),
            ),
        };
        if libm::fabsf(z) >= faults::CLEARANCE_TRIP_M && !self.supervisor.contact_expected(z) {
            self.trip(Faults::CLEARANCE);
            // contact forces wind up the integrator and fool the observers; the derivative's
            // history is still true and keeps damping the lift-off
            let pid = self.pid;
            self.reset_states();
            self.pid = pid;
            self.pid.reset_integrator();
        }

        if !self.primed {
            // First valid sample (start-up or after a reset): start the observers at rest for
            // it and take the law as it is; there is no earlier command to be continuous with.
            self.obs = self.coeffs.obs.steady_state(i, z, self.u_prev);
            self.weights = self.weights_for(self.active_mode());
            self.weights_cdob = self.cdob_weights();
            self.primed = true;
        }
        // After an observer retune (once): the old filters' output histories would make the
        // new ones ring (the displacement inverse has a high-frequency gain of ~35 kV/m at
        // 0.3 ms), so the new observers restart at rest for this step's inputs. The integrator
        // takes over what the new observers estimate differently *at rest for the same
        // inputs* (a new model's view of the offset), not the difference to the old filters'
        // running estimate: that one is this step's noise against its filtered history, which
        // the new filters forget within a few τ, and shifted into the integrator it stayed for
        // its integral time (up to 17 µm p-p at −0.1 mm, docs/sysid.md).
        let est_old = self
            .obs_retuned_from
            .take()
            .map(|old| self.restart_observers(&old, i, z));
        let est = self.coeffs.obs.step(&mut self.obs, i, z, self.u_prev);
        let e = z_ref - z;
        self.bumpless(&est, est_old.as_ref().or(current_failed_now.as_ref()), e, z);
        let (wa, wb) = self.weights;
        let comp = wa * est.d1 + wb * est.d2;
        // the lift-off feed-forward and boost add to the command like a negative compensation
        let out = self
            .coeffs
            .pid
            .step(&mut self.pid, e, z, comp - boost, u_max);
        if hold_integrator {
            self.pid.reset_integrator();
        }

        if !(out.u_pid.is_finite() && est.d1.is_finite() && est.d2.is_finite()) {
            self.trip(Faults::NON_FINITE);
            self.reset_states();
            let u = self.u_prev;
            return self.finish(z, i, u, 0.0, Estimates::default(), 0.0);
        }
        if drive == Drive::Law {
            self.supervise_saturation(out.saturated);
        }
        match self
            .supervisor
            .end(z, z_ref, self.params.z_ref, self.faults)
        {
            Transition::None => {}
            // the law takes over: the integrator absorbs the feed-forward it replaces
            Transition::Levitating => self.pid.shift_integrator(boost),
            Transition::CoilOff(f) => {
                if !f.is_empty() {
                    self.trip(f);
                }
                return self.coil_off(z, i);
            }
        }
        // the identification's sine, only under the law (never while lifting or landing)
        let u = if drive == Drive::Law {
            self.sysid.excite(out.u, u_max)
        } else {
            out.u
        };
        self.finish(z, i, u, out.u_pid, est, comp - boost)
    }

    /// The new observers at rest for this step's inputs; returns what the replaced ones
    /// estimate at rest for the same inputs (see the retune in [`Controller::step`]). Once
    /// per retune: kept out of line so the every-step path stays as it was.
    #[cold]
    #[inline(never)]
    fn restart_observers(&mut self, old: &ObserverCoeffs, i: f32, z: f32) -> Estimates {
        let mut at_rest = old.steady_state(i, z, self.u_prev);
        let est = old.step(&mut at_rest, i, z, self.u_prev);
        self.obs = self.coeffs.obs.steady_state(i, z, self.u_prev);
        est
    }

    /// Coil off (landed): command 0 V, every state at rest, except the PID's derivative, which
    /// follows the measurement so a lift-off starts without a derivative kick.
    fn coil_off(&mut self, z: f32, i: f32) -> Command {
        let pid = self.pid;
        self.reset_states();
        self.pid = pid;
        let _ = self
            .coeffs
            .pid
            .step(&mut self.pid, 0.0, z, 0.0, self.coeffs.u_max);
        self.pid.reset_integrator();
        self.saturated_run = 0;
        self.finish(z, i, 0.0, 0.0, Estimates::default(), 0.0)
    }

    /// Shifts the integrator so a change of law, weights, observers or gains does not jump the
    /// command: by the compensation the new law subtracts minus what the old one would have
    /// (`old` = the replaced observers' estimate, `None` if they were not replaced).
    fn bumpless(&mut self, est: &Estimates, old: Option<&Estimates>, e: f32, z: f32) {
        let mut w = self.weights_for(self.active_mode());
        let cdob = self.cdob_weights();
        if cdob && self.weights_cdob {
            // A new g_ob within CDOB: slewed, not stepped (module docs).
            let (oa, ob) = self.weights;
            w.0 = oa + (w.0 - oa).clamp(-G_OB_SLEW_PER_STEP, G_OB_SLEW_PER_STEP);
            w.1 = ob + (w.1 - ob).clamp(-G_OB_SLEW_PER_STEP, G_OB_SLEW_PER_STEP);
        }
        self.weights_cdob = cdob;
        // Nothing changed (the every-step case): no shift to compute.
        if w != self.weights || old.is_some_and(|o| o != est) {
            let old = old.unwrap_or(est);
            let (oa, ob) = self.weights;
            let delta = (w.0 * est.d1 + w.1 * est.d2) - (oa * old.d1 + ob * old.d2);
            if delta.is_finite() {
                self.pid.shift_integrator(delta);
            }
        }
        self.weights = w;
        if let Some(old) = self.retuned_from.take() {
            let delta = old.peek(&self.pid, e, z) - self.coeffs.pid.peek(&self.pid, e, z);
            if delta.is_finite() {
                self.pid.shift_integrator(delta);
            }
        }
    }

    fn supervise_saturation(&mut self, saturated: bool) {
        self.saturated_run = if saturated {
            self.saturated_run.saturating_add(1)
        } else {
            0
        };
        if self.saturated_run >= faults::SATURATION_TRIP_SAMPLES
            && !self.faults.contains(Faults::SATURATION)
        {
            self.trip(Faults::SATURATION);
            self.obs = ObserverState::ZERO;
        }
    }

    /// Displacement reading unusable: hold, then command zero; reset so recovery starts clean.
    fn invalid_displacement(&mut self, z: f32, i: f32) -> Command {
        self.trip(Faults::SENSOR_RANGE);
        self.invalid_run = self.invalid_run.saturating_add(1);
        let u = if self.invalid_run <= faults::SENSOR_HOLD_SAMPLES {
            self.u_prev
        } else {
            // no position, no levitation: the rotor falls onto the protective bearing
            self.reset_states();
            self.supervisor.drop_to_landed();
            0.0
        };
        self.finish(z, i, u, 0.0, Estimates::default(), 0.0)
    }

    fn finish(&mut self, z: f32, i: f32, u: f32, u_pid: f32, est: Estimates, comp: f32) -> Command {
        self.u_prev = u;
        if self.sysid.running() {
            let stop = if !self.faults.is_empty() {
                Some(SysidAbort::Fault)
            } else if self.supervisor.state() != BearingState::Levitating {
                Some(SysidAbort::NotLevitating)
            } else if self.sysid.mode() != Some(self.active_mode()) {
                Some(SysidAbort::ModeChanged)
            } else {
                None
            };
            self.sysid.record(i, z, u, stop);
        }
        let g = if self.params.mode == Mode::Dob {
            0.0
        } else if self.weights_cdob {
            self.weights.0 // the fusion in force, which slews after a new g_ob
        } else {
            self.params.g_ob
        };
        self.sample = Sample {
            counter: self.sample.counter.wrapping_add(1),
            z,
            i,
            u,
            u_pid,
            d1: est.d1,
            d2: est.d2,
            d_hat: est.fuse(g),
            comp,
            mode: self.active_mode(),
            faults: self.faults,
        };
        Command { u_volts: u }
    }
}
