//! The closed loop: plant, sensors and a control law stepped at 10 kHz.
//!
//! One [`Simulation::step`] is one control period `T = 100 µs`:
//! 1. sample `z` and `i` at `t_k` (ADC codes, with noise);
//! 2. the control law computes `u_k` from them;
//! 3. the plant integrates over `[t_k, t_k + T]` with the command of the *previous* step
//!    `u_{k−1}` held (the one-sample computation delay of the DSP: the command computed from
//!    the samples of step `k` is written to the PWM at the start of step `k + 1`).
//!
//! The law is generic ([`ControlLaw`]) so the loop can be tested on its own; in the product it
//! is the real controller (see `crate::sim::control_law`): a `controller::Controller` the caller owns
//! outright (the paper's experiments change its parameters between steps through
//! [`Simulation::law_mut`]), or, with the CAN node beside it, the interrupt's half
//! `controller::link::Realtime` as on the target ([`Simulation::map_law`] moves the controller
//! into it; the node reaches it only through the link).

pub mod control_law;
pub mod disturbance;
pub mod faults;
pub mod recorder;
pub mod scenario;

use serde::Serialize;

use crate::plant::integrator::Integrator;
use crate::plant::params::PlantParams;
use crate::plant::sensor::{Codes, SensorNoise, Sensors};
use crate::plant::{ContactReport, Plant, PlantState};
use crate::sim::disturbance::Disturbances;
use crate::sim::recorder::{Record, Recorder};

/// Control period, s.
pub const CONTROL_PERIOD_S: f64 = 1.0 / 10_000.0;
pub use crate::plant::integrator::DEFAULT_SUBSTEPS;

/// Disturbance estimates and status a law reports after its step (volts at the amplifier input).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LawReport {
    /// DOB A (current channel) estimate, V.
    pub d1: f64,
    /// DOB B (displacement channel) estimate, V.
    pub d2: f64,
    /// Fused estimate subtracted from the command, V.
    pub d_hat: f64,
    /// True while the law is in a fault state.
    pub faulted: bool,
}

/// A discrete control law at the sampling rate: ADC codes in, amplifier reference out.
pub trait ControlLaw {
    /// One control step: the command `u` (V) from the codes sampled at this step.
    fn control(&mut self, codes: Codes) -> f64;
    /// Estimates and status of the last step.
    fn report(&self) -> LawReport;
}

/// How the rotor starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// At rest at `z0`, holding its equilibrium current (the paper's scenarios).
    #[default]
    Levitated,
    /// Resting on the protective bearing at -0.3 mm, coil current zero (a power-up).
    LandedMinus,
    /// Resting on the protective bearing at +0.3 mm.
    LandedPlus,
}

impl Start {
    /// Whether the rotor starts on the protective bearing.
    pub fn is_landed(self) -> bool {
        self != Start::Levitated
    }
}

/// How to build a [`Simulation`].
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Plant parameters.
    pub plant: PlantParams,
    /// How the rotor starts.
    pub start: Start,
    /// Initial position when levitated, m (the rotor starts at rest there with its
    /// equilibrium current).
    pub z0: f64,
    /// Sensor noise.
    pub noise: SensorNoise,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
    /// How the plant is integrated.
    pub integrator: Integrator,
    /// Disturbances.
    pub disturbances: Disturbances,
    /// Record every `n`-th step (0: record nothing).
    pub record_every: u32,
    /// Gain error of the displacement sensor: it reads `z_sensor_gain · z` (1: nominal), while
    /// the controller converts codes with the nominal sensitivity.
    pub z_sensor_gain: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            plant: PlantParams::paper(),
            start: Start::Levitated,
            z0: 0.0,
            noise: SensorNoise::default(),
            noise_seed: 0,
            integrator: Integrator::default(),
            disturbances: Disturbances::none(),
            record_every: 1,
            z_sensor_gain: 1.0,
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Time at the end of the step, s.
    pub t: f64,
    /// Plant state at the end of the step.
    pub state: PlantState,
    /// The command computed at this step (applied from the next), V.
    pub u: f64,
    /// True if the rotor touched the protective bearing during the step.
    pub touched: bool,
}

/// Plant, sensors and law in the loop.
#[derive(Debug, Clone)]
pub struct Simulation<C> {
    plant: Plant,
    sensors: Sensors,
    law: C,
    disturbances: Disturbances,
    u_applied: f64,
    t: f64,
    steps: u64,
    record_every: u32,
    recorder: Recorder,
    contact_total: ContactReport,
    injector: Option<faults::Injector>,
}

impl<C: ControlLaw> Simulation<C> {
    /// A loop of `law` on the plant of `config`.
    pub fn new(config: SimConfig, law: C) -> Self {
        Self {
            plant: match config.start {
                Start::Levitated => Plant::new(config.plant, config.z0),
                Start::LandedMinus => Plant::landed(config.plant, -1.0),
                Start::LandedPlus => Plant::landed(config.plant, 1.0),
            }
            .with_integrator(config.integrator),
            sensors: Sensors::new(config.noise, config.noise_seed)
                .with_z_gain(config.z_sensor_gain),
            law,
            disturbances: config.disturbances,
            u_applied: 0.0,
            t: 0.0,
            steps: 0,
            record_every: config.record_every,
            recorder: Recorder::default(),
            contact_total: ContactReport::default(),
            injector: None,
        }
    }

    /// Advance one control period.
    pub fn step(&mut self) -> StepReport {
        let s = self.plant.state();
        let t0 = self.t;
        let mut codes = self.sensors.sample(s.z, s.i);
        if let Some(inj) = self.injector.as_mut() {
            codes = inj.codes(t0, codes);
        }
        let u = self.law.control(codes);
        if self.record_every > 0 && self.steps.is_multiple_of(u64::from(self.record_every)) {
            let d = self.disturbances.value(t0);
            let r = self.law.report();
            self.recorder.push(Record {
                t: t0,
                z: s.z,
                z_meas: crate::plant::sensor::code_to_z(codes.z),
                i: s.i,
                i_meas: crate::plant::sensor::code_to_i(codes.i),
                u_applied: self.u_applied,
                u_cmd: u,
                amplifier_v: d.amplifier_v,
                rotor_force_n: d.rotor_force_n,
                d1: r.d1,
                d2: r.d2,
                d_hat: r.d_hat,
                faulted: r.faulted,
            });
        }
        self.plant
            .step_period(t0, self.u_applied, &self.disturbances);
        // What reaches the amplifier: the law's command, or a failed amplifier's rail.
        self.u_applied = self.injector.as_ref().map_or(u, |inj| inj.command(t0, u));
        self.steps += 1;
        self.t = self.steps as f64 * CONTROL_PERIOD_S;
        let c = self.plant.take_contact();
        self.contact_total.touchdowns += c.touchdowns;
        self.contact_total.max_penetration_m = self
            .contact_total
            .max_penetration_m
            .max(c.max_penetration_m);
        StepReport {
            t: self.t,
            state: self.plant.state(),
            u,
            touched: c.touchdowns > 0 || self.plant.in_contact(),
        }
    }

    /// Advance until `t_end` (s).
    pub fn run_until(&mut self, t_end: f64) {
        while self.t + 0.5 * CONTROL_PERIOD_S < t_end {
            self.step();
        }
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The law.
    pub fn law(&self) -> &C {
        &self.law
    }

    /// The law, mutably (between steps: parameter changes, mode switches).
    pub fn law_mut(&mut self) -> &mut C {
        &mut self.law
    }

    /// The same loop, state and record with the law replaced by `f(law)` (e.g. a controller
    /// moved into the interrupt's half of its link, and back).
    pub fn map_law<D: ControlLaw>(self, f: impl FnOnce(C) -> D) -> Simulation<D> {
        Simulation {
            plant: self.plant,
            sensors: self.sensors,
            law: f(self.law),
            disturbances: self.disturbances,
            u_applied: self.u_applied,
            t: self.t,
            steps: self.steps,
            record_every: self.record_every,
            recorder: self.recorder,
            contact_total: self.contact_total,
            injector: self.injector,
        }
    }

    /// Injects the sensor and amplifier faults of `injector` from the next step
    /// ([`faults`]; an empty one is the same as none).
    pub fn set_injector(&mut self, injector: faults::Injector) {
        self.injector = (!injector.is_empty()).then_some(injector);
    }

    /// The disturbances, mutably (change them between steps).
    pub fn disturbances_mut(&mut self) -> &mut Disturbances {
        &mut self.disturbances
    }

    /// The recorded signals.
    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    /// Take the recorded signals, leaving an empty recorder.
    pub fn take_recorder(&mut self) -> Recorder {
        core::mem::take(&mut self.recorder)
    }

    /// Touchdowns and deepest penetration since the start.
    pub fn contact(&self) -> ContactReport {
        self.contact_total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::sensor::code_to_z;

    /// Records the codes it sees and outputs a ramp, to check the step's ordering.
    struct Probe {
        k: u32,
    }

    impl ControlLaw for Probe {
        fn control(&mut self, _codes: Codes) -> f64 {
            self.k += 1;
            f64::from(self.k) * 1e-3
        }
        fn report(&self) -> LawReport {
            LawReport::default()
        }
    }

    #[test]
    fn command_of_step_k_is_applied_from_k_plus_1() {
        let config = SimConfig {
            noise: SensorNoise::NONE,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(config, Probe { k: 0 });
        for _ in 0..3 {
            sim.step();
        }
        let r = sim.recorder().records();
        assert_eq!(r[0].u_applied, 0.0);
        assert_eq!(r[0].u_cmd, 1e-3);
        assert_eq!(r[1].u_applied, 1e-3);
        assert_eq!(r[2].u_applied, 2e-3);
        assert!((sim.time() - 3e-4).abs() < 1e-15);
    }

    /// A plain PD on the codes (no integral) to check the loop closes and the sign chain holds.
    struct Pd {
        last: f64,
    }

    impl ControlLaw for Pd {
        fn control(&mut self, codes: Codes) -> f64 {
            let z = code_to_z(codes.z);
            let dz = (z - self.last) / CONTROL_PERIOD_S;
            self.last = z;
            -(2400.0 * z + 2400.0 * 1.2e-3 * dz)
        }
        fn report(&self) -> LawReport {
            LawReport::default()
        }
    }

    #[test]
    fn a_pd_levitates_the_rotor_from_an_offset() {
        let config = SimConfig {
            z0: 30e-6,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(config, Pd { last: 30e-6 });
        sim.run_until(0.2);
        assert!(
            sim.plant().state().z.abs() < 5e-6,
            "{:?}",
            sim.plant().state()
        );
        assert_eq!(sim.contact().touchdowns, 0);
    }
}
