//! One run of a sweep: a pure function of the spec and the run's index.
//!
//! Index `n` is run `rep = n mod runs_per_cell` of grid cell `n div runs_per_cell`. The random
//! draws of a run (its pump's drawn quantities, sensor noise, impact train) come from the
//! sweep's seed and `rep` alone, never from the cell: repetition `rep` is the same pump under
//! the same disturbance in every cell (common random numbers), so cells differ only by their
//! grid values and a comparison between them is paired. Each drawn quantity has a random stream
//! of its own, so drawing one more quantity leaves the others' draws unchanged.

use controller::{Controller, Mode, Params};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::param::Param;
use super::spec::Spec;
use super::values::Named;
use crate::plant::cases::PlantCase;
use crate::plant::integrator::Integrator;
use crate::plant::params::{PlantParams, ThreePoint};
use crate::plant::sensor::SensorNoise;
use crate::sim::disturbance::{Disturbances, ImpactSpec, ImpactTrain, Injection, Signal};
use crate::sim::scenario::Scenario;
use crate::sim::{CONTROL_PERIOD_S, StepReport};

/// SplitMix64's finaliser of `a` and `b`: independent-looking seeds from structured inputs.
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const NOISE_STREAM: u64 = 1000;
const IMPACT_STREAM: u64 = 1001;

/// What a run is: its place in the sweep and every value it uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Run index in the sweep.
    pub index: u64,
    /// Grid cell.
    pub cell: u64,
    /// Repetition in the cell.
    pub rep: u32,
    /// The run's seed (from the sweep's seed and `rep`).
    pub seed: u64,
    /// The plant's integrator.
    pub integrator: Integrator,
    /// Plant case (operating position and current-stiffness model).
    pub case: PlantCase,
    /// Control law.
    pub mode: Mode,
    /// Injection point of the disturbance.
    pub injection: Injection,
    /// Every numeric quantity, in [`Param::ALL`] order.
    pub values: [f64; Param::COUNT],
}

impl Point {
    /// Run `index` of `spec` (`index < spec.runs()`).
    pub fn of(spec: &Spec, index: u64) -> Self {
        let per = u64::from(spec.runs_per_cell);
        let (cell, rep) = (index / per, (index % per) as u32);
        let coords = spec.cell_coordinates(cell);
        let at = |name: &str| spec.axis_index(name).map_or(0, |k| coords[k]);
        let seed = mix(spec.seed, u64::from(rep));
        let mut values = [0.0; Param::COUNT];
        for (v, s) in values.iter_mut().zip(&spec.settings) {
            let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, s.stream));
            *v = s.values.value(at(s.axis), &mut rng);
        }
        Self {
            index,
            cell,
            rep,
            seed,
            integrator: spec.integrators[at("integrator")],
            case: spec.cases[at("case")],
            mode: spec.modes[at("mode")],
            injection: spec.injections[at("injection")],
            values,
        }
    }

    /// The value of `param`.
    pub fn get(&self, param: Param) -> f64 {
        self.values[param.index()]
    }

    /// The pump of this run: the case's plant with the drawn factors.
    pub fn plant(&self) -> PlantParams {
        let scale = |t: ThreePoint, all: Param, m: Param, c: Param, p: Param| ThreePoint {
            minus: t.minus * self.get(all) * self.get(m),
            centre: t.centre * self.get(all) * self.get(c),
            plus: t.plus * self.get(all) * self.get(p),
        };
        let base = self.case.params();
        let kiz = |t| {
            scale(
                t,
                Param::Kiz,
                Param::KizMinus,
                Param::KizCentre,
                Param::KizPlus,
            )
        };
        PlantParams {
            mass_kg: base.mass_kg * self.get(Param::Mass),
            kxz: scale(
                base.kxz,
                Param::Kxz,
                Param::KxzMinus,
                Param::KxzCentre,
                Param::KxzPlus,
            ),
            kiz_small: kiz(base.kiz_small),
            kiz_04a: kiz(base.kiz_04a),
            inductance: scale(
                base.inductance,
                Param::Inductance,
                Param::InductanceMinus,
                Param::InductanceCentre,
                Param::InductancePlus,
            ),
            ..base
        }
    }

    /// The controller's settings of this run.
    pub fn params(&self) -> Params {
        let f = |p| self.get(p) as f32;
        Params {
            mode: self.mode,
            g_ob: f(Param::GOb),
            tau_a: f(Param::TauAMs) * 1e-3,
            tau_b: f(Param::TauBMs) * 1e-3,
            kp: f(Param::Kp),
            ki: f(Param::KiS),
            kd: f(Param::KdS),
            kf: f(Param::KfS),
            ..Params::SHIPPED
        }
    }

    /// The disturbances: from `settle_s` on, a sine and a train of impacts (either may be
    /// absent: zero amplitude, zero rate).
    pub fn disturbances(&self, spec: &Spec) -> Disturbances {
        let mut d = Disturbances::none();
        let amplitude = self.get(Param::SineAmplitude);
        if amplitude > 0.0 {
            d.push(
                self.injection,
                Signal::sine(amplitude, self.get(Param::SineFreqHz), spec.settle_s),
            );
        }
        let rate_hz = self.get(Param::ImpactRateHz);
        if rate_hz > 0.0 {
            let impacts = ImpactSpec {
                rate_hz,
                pulse_s: self.get(Param::ImpactPulseMs) * 1e-3,
                median: self.get(Param::ImpactMedian),
                log_sigma: self.get(Param::ImpactLogSigma),
                positive_fraction: self.get(Param::ImpactPositiveFraction),
            };
            let train = ImpactTrain::generate(
                impacts,
                spec.settle_s,
                spec.duration_s,
                mix(self.seed, IMPACT_STREAM),
            );
            d.push(self.injection, Signal::Impacts(train));
        }
        d
    }

    /// The closed-loop run: the real controller on this run's pump.
    pub fn scenario(&self, spec: &Spec) -> Scenario {
        Scenario {
            params: self.params(),
            disturbances: self.disturbances(spec),
            noise: if spec.sensor_noise {
                SensorNoise::default()
            } else {
                SensorNoise::NONE
            },
            seed: mix(self.seed, NOISE_STREAM),
            record_every: 0,
            back_emf: spec.back_emf,
            plant: Some(self.plant()),
            z_sensor_gain: self.get(Param::SensorGain),
            integrator: self.integrator,
            ..Scenario::new(self.case, self.mode, spec.duration_s)
        }
    }
}

/// What one run gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// No touchdown and no controller fault in the whole run.
    pub stable: bool,
    /// Touchdowns on the protective bearing.
    pub touchdowns: u32,
    /// Time of the first touchdown, s.
    pub first_touchdown_s: Option<f64>,
    /// Faults latched at the end (names joined by `+`, empty if none).
    pub faults: String,
    /// Peak-to-peak of the rotor's true displacement over the window, µm.
    pub pp_um: f64,
    /// RMS of the rotor's true displacement about its mean over the window, µm.
    pub rms_um: f64,
    /// Time the command sat at the controller's limit within the window, s.
    pub saturation_s: f64,
}

/// The displacement statistics of the window `[settle_s, duration_s)`, on the fly.
#[derive(Debug, Clone, Default)]
struct Window {
    n: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
    saturated_steps: u64,
}

impl Window {
    fn push(&mut self, z: f64, saturated: bool) {
        if self.n == 0 {
            (self.min, self.max) = (z, z);
        }
        self.n += 1;
        let d = z - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (z - self.mean);
        self.min = self.min.min(z);
        self.max = self.max.max(z);
        self.saturated_steps += u64::from(saturated);
    }
}

/// Run `point` of `spec` to the end and measure it. The rotor's true displacement is measured
/// (a sensor-gain error scales what the sensor reads, not how the rotor moves); the window is
/// the steps that start at or after `settle_s`.
pub fn run(spec: &Spec, point: &Point) -> Result<Metrics, controller::ParamError> {
    let mut w = Window::default();
    let mut first_touchdown_s = None;
    let settle_s = spec.settle_s;
    let outcome = point
        .scenario(spec)
        .run_observed(|r: &StepReport, ctl: &Controller| {
            if r.touched && first_touchdown_s.is_none() {
                first_touchdown_s = Some(r.t);
            }
            if r.t - CONTROL_PERIOD_S + 0.5 * CONTROL_PERIOD_S >= settle_s {
                let limit = ctl.command_limit();
                w.push(r.state.z, (r.u as f32).abs() >= limit);
            }
        })?;
    Ok(Metrics {
        stable: outcome.stable(),
        touchdowns: outcome.contact.touchdowns,
        first_touchdown_s,
        faults: outcome.faults.join("+"),
        pp_um: (w.max - w.min) * 1e6,
        rms_um: (w.m2 / w.n.max(1) as f64).sqrt() * 1e6,
        saturation_s: w.saturated_steps as f64 * CONTROL_PERIOD_S,
    })
}

/// The name of a point's categorical values, for the outputs.
pub fn labels(point: &Point) -> [&'static str; 4] {
    [
        Named::name(point.integrator),
        Named::name(point.case),
        Named::name(point.mode),
        Named::name(point.injection),
    ]
}
