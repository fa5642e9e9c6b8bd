//! The sweep's TOML file, parsed and validated into a [`Spec`].
//!
//! ```toml
//! name = "robustness"
//! [run]
//! duration_s = 1.3         # each run; required
//! settle_s = 0.3           # disturbances start and the metrics window opens here
//! runs_per_cell = 4        # Monte-Carlo runs in every grid cell
//! seed = 1
//! [plant]                  # factors on the paper's pump
//! case = ["centre", "minus100um", "plus100um"]
//! kxz = { uniform = [0.9, 1.1] }
//! [controller]
//! mode = "cdob"
//! g_ob = { range = [0.0, 1.0, 0.1] }
//! tau_ms = { range = [0.1, 1.0, 0.1] }   # tau_a = tau_b
//! [disturbance]
//! injection = "rotor_force"
//! impact_rate_hz = 40.0
//! impact_median = 4.0      # N (rotor_force) or V (amplifier)
//! [heatmap]
//! x = "g_ob"
//! y = "tau_ms"
//! ```
//!
//! Every key is known or refused; see `docs/sweep.md` for the full list.

use controller::{Mode, Params};
use serde::{Deserialize, Serialize};

use super::param::{Domain, Param, Section};
use super::values::{Choice, Named, Values};
use crate::plant::cases::PlantCase;
use crate::plant::integrator::Integrator;
use crate::sim::CONTROL_PERIOD_S;
use crate::sim::disturbance::Injection;

/// Most runs one sweep may have.
pub const MAX_RUNS: u64 = 100_000_000;

/// A spec that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// Not valid TOML, an unknown key, a malformed value (with the line).
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    /// A value outside what its quantity accepts, or inconsistent settings.
    #[error("{0}")]
    Invalid(String),
}

impl Named for PlantCase {
    const WHAT: &'static str = "plant case";
    const ALL: &'static [(&'static str, Self)] = &[
        ("centre", PlantCase::Centre),
        ("minus100um", PlantCase::Minus100um),
        ("plus100um", PlantCase::Plus100um),
        ("centre_0.4A", PlantCase::Centre04A),
        ("minus100um_0.4A", PlantCase::Minus100um04A),
        ("plus100um_0.4A", PlantCase::Plus100um04A),
    ];
}

impl Named for Mode {
    const WHAT: &'static str = "mode";
    const ALL: &'static [(&'static str, Self)] =
        &[("pid", Mode::Pid), ("dob", Mode::Dob), ("cdob", Mode::Cdob)];
}

impl Named for Integrator {
    const WHAT: &'static str = "integrator";
    const ALL: &'static [(&'static str, Self)] = &[
        ("rk4", Integrator::REFERENCE),
        ("exponential", Integrator::Exponential),
    ];
}

impl Named for Injection {
    const WHAT: &'static str = "injection point";
    const ALL: &'static [(&'static str, Self)] = &[
        ("rotor_force", Injection::RotorForce),
        ("amplifier", Injection::Amplifier),
    ];
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    name: Option<String>,
    run: RawRun,
    #[serde(default)]
    plant: RawPlant,
    #[serde(default)]
    controller: RawController,
    #[serde(default)]
    disturbance: RawDisturbance,
    heatmap: Option<RawHeatmap>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    duration_s: f64,
    settle_s: Option<f64>,
    runs_per_cell: Option<u32>,
    seed: Option<u64>,
    sensor_noise: Option<bool>,
    integrator: Option<Choice<Integrator>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    case: Option<Choice<PlantCase>>,
    back_emf: Option<bool>,
    kxz: Option<Values>,
    kxz_minus: Option<Values>,
    kxz_centre: Option<Values>,
    kxz_plus: Option<Values>,
    kiz: Option<Values>,
    kiz_minus: Option<Values>,
    kiz_centre: Option<Values>,
    kiz_plus: Option<Values>,
    inductance: Option<Values>,
    inductance_minus: Option<Values>,
    inductance_centre: Option<Values>,
    inductance_plus: Option<Values>,
    mass: Option<Values>,
    sensor_gain: Option<Values>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawController {
    mode: Option<Choice<Mode>>,
    g_ob: Option<Values>,
    tau_ms: Option<Values>,
    tau_a_ms: Option<Values>,
    tau_b_ms: Option<Values>,
    kp: Option<Values>,
    ki_s: Option<Values>,
    kd_s: Option<Values>,
    kf_s: Option<Values>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawDisturbance {
    injection: Option<Choice<Injection>>,
    sine_amplitude: Option<Values>,
    sine_freq_hz: Option<Values>,
    impact_rate_hz: Option<Values>,
    impact_median: Option<Values>,
    impact_log_sigma: Option<Values>,
    impact_pulse_ms: Option<Values>,
    impact_positive_fraction: Option<Values>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeatmap {
    x: String,
    y: String,
    facet: Option<String>,
    pp_quantile: Option<f64>,
}

/// How a numeric quantity is set, and which grid axis or random stream feeds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    /// Its values.
    pub values: Values,
    /// Name of the grid axis it reads (its key, or `tau_ms` for both time constants).
    pub axis: &'static str,
    /// Random stream of its draws (`tau_ms` draws once for both).
    pub stream: u64,
}

/// One grid axis: its name and the labels of its values.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Axis {
    /// The key that makes it a grid (`case`, `mode`, `injection`, a quantity's key, `tau_ms`).
    pub name: &'static str,
    /// Its values as the outputs write them.
    pub labels: Vec<String>,
}

/// The two axes of the heatmaps, and the p-p statistic they show.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Heatmap {
    /// Axis across.
    pub x: &'static str,
    /// Axis up.
    pub y: &'static str,
    /// A third axis: one pair of heatmaps per value of it, beside the pair over all runs.
    pub facet: Option<&'static str>,
    /// Quantile of the stable runs' p-p a cell shows (1: the worst).
    pub pp_quantile: f64,
}

/// A validated sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spec {
    /// Name in the outputs.
    pub name: String,
    /// Length of each run, s.
    pub duration_s: f64,
    /// Disturbances start, and the metrics window opens, at this time, s.
    pub settle_s: f64,
    /// Monte-Carlo runs in every grid cell.
    pub runs_per_cell: u32,
    /// Seed of the whole sweep.
    pub seed: u64,
    /// Sensor noise on (the default) or quantisation only.
    pub sensor_noise: bool,
    /// Model the coil's back-EMF.
    pub back_emf: bool,
    /// Plant integrators.
    #[serde(serialize_with = "names")]
    pub integrators: Vec<Integrator>,
    /// Plant cases.
    #[serde(serialize_with = "names")]
    pub cases: Vec<PlantCase>,
    /// Control laws.
    #[serde(serialize_with = "names")]
    pub modes: Vec<Mode>,
    /// Injection points of the disturbance.
    #[serde(serialize_with = "names")]
    pub injections: Vec<Injection>,
    /// Every numeric quantity, in [`Param::ALL`] order.
    pub settings: Vec<Setting>,
    /// The grid axes, in cell order (the last varies fastest).
    pub axes: Vec<Axis>,
    /// Heatmap axes (none if the grid has fewer than two axes).
    pub heatmap: Option<Heatmap>,
}

fn names<T: Named, S: serde::Serializer>(v: &[T], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(|x| x.name()))
}

impl Spec {
    /// Parse and validate a spec.
    pub fn parse(text: &str) -> Result<Self, SpecError> {
        let raw: RawSpec = toml::from_str(text)?;
        Self::validate(raw).map_err(SpecError::Invalid)
    }

    fn validate(raw: RawSpec) -> Result<Self, String> {
        let run = raw.run;
        let duration_s = run.duration_s;
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(format!(
                "run.duration_s = {duration_s}: give a positive duration"
            ));
        }
        if duration_s > 1e5 {
            return Err(format!(
                "run.duration_s = {duration_s}: at most 100000 s a run"
            ));
        }
        let settle_s = run.settle_s.unwrap_or(crate::experiments::SETTLE_S);
        if !(settle_s.is_finite() && settle_s >= 0.0 && settle_s + CONTROL_PERIOD_S <= duration_s) {
            return Err(format!(
                "run.settle_s = {settle_s}: give 0 <= settle_s < duration_s ({duration_s})"
            ));
        }
        let runs_per_cell = run.runs_per_cell.unwrap_or(1);
        if runs_per_cell == 0 {
            return Err("run.runs_per_cell = 0: give at least 1".into());
        }

        let p = raw.plant;
        let c = raw.controller;
        let d = raw.disturbance;
        if c.tau_ms.is_some() && (c.tau_a_ms.is_some() || c.tau_b_ms.is_some()) {
            return Err(
                "controller.tau_ms sets both tau_a_ms and tau_b_ms: give either tau_ms or those"
                    .into(),
            );
        }
        let tau_linked = c.tau_ms.is_some();
        let given: Vec<(Param, Option<Values>)> = vec![
            (Param::Kxz, p.kxz),
            (Param::KxzMinus, p.kxz_minus),
            (Param::KxzCentre, p.kxz_centre),
            (Param::KxzPlus, p.kxz_plus),
            (Param::Kiz, p.kiz),
            (Param::KizMinus, p.kiz_minus),
            (Param::KizCentre, p.kiz_centre),
            (Param::KizPlus, p.kiz_plus),
            (Param::Inductance, p.inductance),
            (Param::InductanceMinus, p.inductance_minus),
            (Param::InductanceCentre, p.inductance_centre),
            (Param::InductancePlus, p.inductance_plus),
            (Param::Mass, p.mass),
            (Param::SensorGain, p.sensor_gain),
            (Param::GOb, c.g_ob),
            (Param::TauAMs, c.tau_ms.clone().or(c.tau_a_ms)),
            (Param::TauBMs, c.tau_ms.or(c.tau_b_ms)),
            (Param::Kp, c.kp),
            (Param::KiS, c.ki_s),
            (Param::KdS, c.kd_s),
            (Param::KfS, c.kf_s),
            (Param::SineAmplitude, d.sine_amplitude),
            (Param::SineFreqHz, d.sine_freq_hz),
            (Param::ImpactRateHz, d.impact_rate_hz),
            (Param::ImpactMedian, d.impact_median),
            (Param::ImpactLogSigma, d.impact_log_sigma),
            (Param::ImpactPulseMs, d.impact_pulse_ms),
            (Param::ImpactPositiveFraction, d.impact_positive_fraction),
        ];
        let mut settings = Vec::with_capacity(Param::COUNT);
        for (k, (param, values)) in given.into_iter().enumerate() {
            debug_assert_eq!(param.index(), k);
            let linked = tau_linked && matches!(param, Param::TauAMs | Param::TauBMs);
            let values = values.unwrap_or_else(|| Values::Fixed(param.default_value()));
            check_domain(param, &values, linked)?;
            settings.push(Setting {
                values,
                axis: if linked { "tau_ms" } else { param.key() },
                stream: if linked {
                    Param::TauAMs.index() as u64
                } else {
                    k as u64
                },
            });
        }

        let cases = p.case.map_or(vec![PlantCase::Centre], |c| c.0);
        let modes = c.mode.map_or(vec![Params::SHIPPED.mode], |c| c.0);
        let injections = d.injection.map_or(vec![Injection::RotorForce], |c| c.0);

        let mut axes = Vec::new();
        let integrators = run.integrator.map_or(vec![Integrator::default()], |c| c.0);
        let mut push_choice = |name: &'static str, labels: Vec<String>| {
            if labels.len() > 1 {
                axes.push(Axis { name, labels });
            }
        };
        push_choice(
            "integrator",
            integrators.iter().map(|c| c.name().to_owned()).collect(),
        );
        push_choice("case", cases.iter().map(|c| c.name().to_owned()).collect());
        push_choice("mode", modes.iter().map(|c| c.name().to_owned()).collect());
        push_choice(
            "injection",
            injections.iter().map(|c| c.name().to_owned()).collect(),
        );
        for s in &settings {
            if let Some(g) = s.values.grid()
                && !axes.iter().any(|a| a.name == s.axis)
            {
                axes.push(Axis {
                    name: s.axis,
                    labels: g.iter().map(|v| v.to_string()).collect(),
                });
            }
        }
        let cells: u64 = axes.iter().map(|a| a.labels.len() as u64).product();
        let runs = cells.saturating_mul(u64::from(runs_per_cell));
        if runs > MAX_RUNS {
            return Err(format!(
                "{cells} grid cells × {runs_per_cell} runs = {runs} runs (at most {MAX_RUNS})"
            ));
        }

        let heatmap = match raw.heatmap {
            Some(h) => {
                let find = |name: &str| {
                    axes.iter().find(|a| a.name == name).map(|a| a.name).ok_or_else(|| {
                        let names: Vec<&str> = axes.iter().map(|a| a.name).collect();
                        format!(
                            "heatmap axis `{name}` is not a grid axis of this sweep (its grid axes: {})",
                            if names.is_empty() { "none".into() } else { names.join(", ") }
                        )
                    })
                };
                let (x, y) = (find(&h.x)?, find(&h.y)?);
                if x == y {
                    return Err(format!("heatmap: x and y are both `{x}`"));
                }
                let facet = h.facet.as_deref().map(find).transpose()?;
                if facet.is_some_and(|f| f == x || f == y) {
                    return Err("heatmap: the facet must be a third axis, not x or y".into());
                }
                let pp_quantile = h.pp_quantile.unwrap_or(1.0);
                if !(0.0..=1.0).contains(&pp_quantile) {
                    return Err(format!(
                        "heatmap.pp_quantile = {pp_quantile}: give a quantile in [0, 1]"
                    ));
                }
                Some(Heatmap {
                    x,
                    y,
                    facet,
                    pp_quantile,
                })
            }
            None if axes.len() >= 2 => Some(Heatmap {
                x: axes[axes.len() - 1].name,
                y: axes[axes.len() - 2].name,
                facet: None,
                pp_quantile: 1.0,
            }),
            None => None,
        };

        Ok(Self {
            name: raw.name.unwrap_or_else(|| "sweep".into()),
            duration_s,
            settle_s,
            runs_per_cell,
            seed: run.seed.unwrap_or(0),
            sensor_noise: run.sensor_noise.unwrap_or(true),
            back_emf: p.back_emf.unwrap_or(true),
            integrators,
            cases,
            modes,
            injections,
            settings,
            axes,
            heatmap,
        })
    }

    /// Number of grid cells.
    pub fn cells(&self) -> u64 {
        self.axes.iter().map(|a| a.labels.len() as u64).product()
    }

    /// Number of runs: cells × runs per cell.
    pub fn runs(&self) -> u64 {
        self.cells() * u64::from(self.runs_per_cell)
    }

    /// The setting of `param`.
    pub fn setting(&self, param: Param) -> &Setting {
        &self.settings[param.index()]
    }

    /// The value index on each axis of `cell`.
    pub fn cell_coordinates(&self, cell: u64) -> Vec<usize> {
        let mut rest = cell;
        let mut out = vec![0; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            let n = a.labels.len() as u64;
            out[k] = (rest % n) as usize;
            rest /= n;
        }
        out
    }

    /// Position of the axis called `name`.
    pub fn axis_index(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }
}

/// Every value `param` can take must be in its domain; the controller's are checked by the
/// controller's own validation (each extreme with the other settings at their defaults: the
/// controller validates each field on its own range).
fn check_domain(param: Param, values: &Values, linked: bool) -> Result<(), String> {
    let info = param.info();
    let key = if linked { "tau_ms" } else { info.key };
    let section = match info.section {
        Section::Plant => "plant",
        Section::Controller => "controller",
        Section::Disturbance => "disturbance",
    };
    let (lo, hi) = values.bounds();
    for v in [lo, hi] {
        let ok = match info.domain {
            Domain::Controller => controller_accepts(param, v),
            d => d.contains(v).then_some(()).ok_or_else(|| d.describe()),
        };
        if let Err(why) = ok {
            return Err(format!(
                "{section}.{key}: {v} is a value runs could take, but {key} must be {why}"
            ));
        }
    }
    Ok(())
}

fn controller_accepts(param: Param, v: f64) -> Result<(), String> {
    let mut p = Params::SHIPPED;
    let x = v as f32;
    match param {
        Param::GOb => p.g_ob = x,
        Param::TauAMs => p.tau_a = x * 1e-3,
        Param::TauBMs => p.tau_b = x * 1e-3,
        Param::Kp => p.kp = x,
        Param::KiS => p.ki = x,
        Param::KdS => p.kd = x,
        Param::KfS => p.kf = x,
        _ => unreachable!("not a controller setting"),
    }
    p.validate()
        .map_err(|e| format!("accepted by the controller ({e})"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"
        [run]
        duration_s = 0.5
        [controller]
        g_ob = [0.0, 1.0]
        tau_ms = { range = [0.2, 0.4, 0.1] }
        [plant]
        case = ["centre", "plus100um"]
        kxz = { uniform = [0.9, 1.1] }
    "#;

    #[test]
    fn a_spec_parses_into_axes_and_cells() {
        let s = Spec::parse(SMALL).unwrap();
        let names: Vec<&str> = s.axes.iter().map(|a| a.name).collect();
        assert_eq!(names, ["case", "g_ob", "tau_ms"]);
        assert_eq!(s.cells(), 2 * 2 * 3);
        assert_eq!(s.runs(), 12);
        assert_eq!(s.axes[2].labels, ["0.2", "0.3", "0.4"]);
        assert_eq!(s.cell_coordinates(0), [0, 0, 0]);
        assert_eq!(s.cell_coordinates(4), [0, 1, 1]);
        assert_eq!(s.cell_coordinates(11), [1, 1, 2]);
        // tau_ms feeds both time constants from one axis and one stream
        assert_eq!(s.setting(Param::TauAMs), s.setting(Param::TauBMs));
        // the default heatmap: the last two axes
        let h = s.heatmap.unwrap();
        assert_eq!((h.x, h.y), ("tau_ms", "g_ob"));
        assert_eq!(s.settle_s, crate::experiments::SETTLE_S);
    }

    #[test]
    fn bad_files_get_clear_errors() {
        for (text, says) in [
            ("[run]\nduration_s = -1.0", "give a positive duration"),
            (
                "[run]\nduration_s = 0.5\nsettle_s = 0.5",
                "settle_s < duration_s",
            ),
            ("[run]\nduration_s = 0.5\nrunz = 3", "unknown field `runz`"),
            ("[run]\nduration_s = 0.5\nruns_per_cell = 0", "at least 1"),
            ("[plant]\nkxz = 1.0", "missing field `run`"),
            (
                "[run]\nduration_s = 0.5\n[plant]\nkxx = 1.0",
                "unknown field `kxx`",
            ),
            ("[run]\nduration_s = 0.5\n[plant]\nkxz = []", "empty grid"),
            (
                "[run]\nduration_s = 0.5\n[plant]\nkxz = { uniform = [-0.1, 1.1] }",
                "plant.kxz: -0.1 is a value runs could take",
            ),
            (
                "[run]\nduration_s = 0.5\n[plant]\ncase = \"middle\"",
                "unknown plant case `middle`",
            ),
            (
                "[run]\nduration_s = 0.5\n[controller]\ng_ob = { normal = [0.9, 0.1] }",
                "controller.g_ob: 1.2",
            ),
            (
                "[run]\nduration_s = 0.5\n[controller]\ntau_ms = 0.3\ntau_a_ms = 0.3",
                "either tau_ms",
            ),
            (
                "[run]\nduration_s = 0.5\n[controller]\nmode = []",
                "empty grid",
            ),
            (
                "[run]\nduration_s = 0.5\n[controller]\ng_ob = [0.0, 1.0]\n[heatmap]\nx = \"g_ob\"\ny = \"kp\"",
                "heatmap axis `kp` is not a grid axis",
            ),
            (
                "[run]\nduration_s = 0.5\n[controller]\ng_ob = [0.0, 1.0]\ntau_ms = [0.3, 0.4]\n[heatmap]\nx = \"g_ob\"\ny = \"tau_ms\"\nfacet = \"g_ob\"",
                "the facet must be a third axis",
            ),
            (
                "[run]\nduration_s = 0.5\n[disturbance]\nsine_freq_hz = 6000.0",
                "disturbance.sine_freq_hz: 6000",
            ),
            (
                "[run]\nduration_s = 0.5\n[plant]\nkxz={range=[0.5,1.5,0.001]}\nkiz={range=[0.5,1.5,0.001]}\nmass={range=[0.5,1.5,0.001]}",
                "at most 100000000",
            ),
        ] {
            let e = Spec::parse(text).expect_err(text).to_string();
            assert!(e.contains(says), "{text}\n--> {e}");
        }
    }

    #[test]
    fn a_controller_setting_is_checked_by_the_controller() {
        // tau far below what the observers accept
        let e = Spec::parse("[run]\nduration_s = 0.5\n[controller]\ntau_ms = [0.3, 1e-6]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("accepted by the controller"), "{e}");
    }
}
