//! Scenarios: a plant case, controller settings with timed mode switches, disturbances, and a
//! run with the real controller in the loop.

use controller::{Controller, Mode, ParamError, Params};

use crate::plant::ContactReport;
use crate::plant::cases::PlantCase;
use crate::plant::integrator::Integrator;
use crate::plant::params::PlantParams;
use crate::plant::sensor::SensorNoise;
use crate::sim::disturbance::Disturbances;
use crate::sim::recorder::Recorder;
use crate::sim::{SimConfig, Simulation, Start, StepReport};

/// A closed-loop run to make.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Plant (its offset becomes the controller's `z_ref`).
    pub case: PlantCase,
    /// Controller settings at the start (`z_ref` is overwritten by the case's offset).
    pub params: Params,
    /// Mode switches `(time s, mode)`, in time order.
    pub switches: Vec<(f64, Mode)>,
    /// Disturbances.
    pub disturbances: Disturbances,
    /// Length of the run, s.
    pub duration_s: f64,
    /// Sensor noise.
    pub noise: SensorNoise,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Record every n-th step.
    pub record_every: u32,
    /// Model the coil's back-EMF (true: physical; false: the paper's eq. 1-4).
    pub back_emf: bool,
    /// How the plant is integrated.
    pub integrator: Integrator,
    /// The rotor starts at rest at the centre and the setpoint `z_ref` ramps to the case's
    /// offset over this time (s), with the law of `params.mode` in force from the start.
    ///
    /// At power-up the observers' filter states are zero, which is consistent only with the
    /// rotor at rest at the centre (z = 0, i = 0, u = 0). Starting at an offset instead would
    /// feed the whole offset into the nominal-plant inverse of DOB B as a step and throw the rotor
    /// onto the protective bearing. So, as in the paper's tests, the rotor is levitated at the
    /// centre and moved to the offset in closed loop.
    pub ramp_s: f64,
    /// How the rotor starts. Levitated (the paper's scenarios, so their figures stay as
    /// published) or landed: then [`Scenario::build`] gives the controller at power-up
    /// (landed, waiting for `enable`), [`Scenario::run`] enables it at once, and the lift-off
    /// of `controller::supervisor` brings the rotor to `z_ref` (no `ramp_s` ramp).
    pub start: Start,
    /// The plant's parameters instead of the case's (the sweep's pumps); the case still gives
    /// the operating position.
    pub plant: Option<PlantParams>,
    /// Gain error of the displacement sensor (1: nominal; see [`SimConfig::z_sensor_gain`]).
    pub z_sensor_gain: f64,
}

/// Default setpoint ramp time of [`Scenario::ramp_s`], s.
pub const RAMP_S: f64 = 0.15;

impl Scenario {
    /// A run of `case` in `mode` with the shipped settings, no disturbance, default noise.
    pub fn new(case: PlantCase, mode: Mode, duration_s: f64) -> Self {
        Self {
            case,
            params: Params {
                mode,
                ..Params::default()
            },
            switches: Vec::new(),
            disturbances: Disturbances::none(),
            duration_s,
            noise: SensorNoise::default(),
            seed: 0,
            record_every: 1,
            back_emf: true,
            integrator: Integrator::default(),
            ramp_s: RAMP_S,
            start: Start::Levitated,
            plant: None,
            z_sensor_gain: 1.0,
        }
    }

    /// The simulation of this scenario, at t = 0.
    pub fn build(&self) -> Result<Simulation<Controller>, ParamError> {
        let z_ref = if self.ramp_s > 0.0 && !self.start.is_landed() {
            0.0
        } else {
            self.case.offset_m()
        };
        let params = Params {
            z_ref: z_ref as f32,
            ..self.params
        };
        let mut ctl = Controller::new(&params)?;
        if self.start.is_landed() {
            ctl = ctl.landed();
        }
        let config = SimConfig {
            start: self.start,
            plant: PlantParams {
                back_emf_scale: if self.back_emf { 1.0 } else { 0.0 },
                ..self.plant.clone().unwrap_or_else(|| self.case.params())
            },
            z0: z_ref,
            noise: self.noise,
            noise_seed: self.seed,
            integrator: self.integrator,
            disturbances: self.disturbances.clone(),
            record_every: self.record_every,
            z_sensor_gain: self.z_sensor_gain,
        };
        Ok(Simulation::new(config, ctl))
    }

    /// Run it to the end.
    pub fn run(&self) -> Result<Outcome, ParamError> {
        self.run_observed(|_, _| {})
    }

    /// Run it to the end, handing every step's report and the controller after it to
    /// `observe` (metrics computed on the fly, without recording).
    pub fn run_observed(
        &self,
        mut observe: impl FnMut(&StepReport, &Controller),
    ) -> Result<Outcome, ParamError> {
        let mut sim = self.build()?;
        if self.start.is_landed() {
            // a fresh controller has no fault latched: the enable cannot be refused
            let _ = sim.law_mut().enable();
        }
        let mut switches = self.switches.iter().peekable();
        let offset = self.case.offset_m();
        let mut faulted_at = None;
        while sim.time() + 0.5 * crate::sim::CONTROL_PERIOD_S < self.duration_s {
            while let Some(&&(t, mode)) = switches.peek() {
                if sim.time() + 1e-9 < t {
                    break;
                }
                let p = Params {
                    mode,
                    ..*sim.law().params()
                };
                sim.law_mut().apply(&p)?;
                switches.next();
            }
            if offset != 0.0
                && self.ramp_s > 0.0
                && !self.start.is_landed()
                && sim.time() <= self.ramp_s + 0.5 * crate::sim::CONTROL_PERIOD_S
            {
                let z_ref = (offset * (sim.time() / self.ramp_s).min(1.0)) as f32;
                // `apply` with only `z_ref` changed, without a coefficient build per step
                sim.law_mut().set_z_ref(z_ref)?;
            }
            let report = sim.step();
            observe(&report, sim.law());
            if faulted_at.is_none() && !sim.law().faults().is_empty() {
                faulted_at = Some(sim.time());
            }
        }
        let faults = sim.law().faults().names().map(str::to_owned).collect();
        Ok(Outcome {
            contact: sim.contact(),
            faulted_at,
            faults,
            recorder: sim.take_recorder(),
        })
    }
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Recorded signals.
    pub recorder: Recorder,
    /// Touchdowns on the protective bearing.
    pub contact: ContactReport,
    /// Time of the first controller fault, s.
    pub faulted_at: Option<f64>,
    /// Names of the faults latched at the end.
    pub faults: Vec<String>,
}

impl Outcome {
    /// Stable: no touchdown and no controller fault during the run.
    pub fn stable(&self) -> bool {
        self.contact.touchdowns == 0 && self.faulted_at.is_none()
    }

    /// Peak-to-peak of the measured displacement over `[t0, t1)`, µm, or `None` if unstable.
    pub fn pp_um(&self, t0: f64, t1: f64) -> Option<f64> {
        self.stable().then(|| self.recorder.z_pp(t0, t1) * 1e6)
    }
}
