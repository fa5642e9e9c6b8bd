//! Fig. 12: how well the fused estimate `d_hat` tracks a sinusoidal disturbance, measured in
//! closed-loop simulation by fitting sinusoids to the disturbance and to `d_hat`.

use controller::{Mode, Params};
use serde::Serialize;

use super::RunOptions;
use super::fig12_fit::{self, Constraint, Fit};
use super::runner::{progress, run_all};
use super::{SETTLE_S, dec, volts_equivalent};
use crate::measure::fit_sine;
use crate::plant::cases::PlantCase;
use crate::sim::disturbance::{Disturbances, Injection, Signal};
use crate::sim::scenario::{Outcome, Scenario};

/// Frequencies of Fig. 12, Hz.
pub const FREQS_HZ: [f64; 2] = [5.0, 80.0];
/// Disturbance amplitude, volts at the amplifier input (or its force equivalent).
pub const AMPLITUDE_V: f64 = 0.1;
/// Fit window after the disturbance starts: `[SETTLE_S + 0.2, SETTLE_S + 1.2)` s (5 and 80
/// whole periods).
pub const FIT_WINDOW_S: (f64, f64) = (0.2, 1.2);

/// A named observer setting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setting {
    /// Name in the report.
    pub name: &'static str,
    /// Controller settings (mode CDOB).
    pub params: Params,
}

/// The shipped setting (Table 2's `g_ob = 0.7`, section 4.1's `tau = 0.3 ms`), then one per
/// distinct setting of `fits` (`fig12_fit::fits()`), named after its figure and search.
pub fn settings(fits: &[Fit]) -> Vec<Setting> {
    let mut out = vec![Setting {
        name: "shipped",
        params: Params {
            mode: Mode::Cdob,
            ..Params::default()
        },
    }];
    for f in fits {
        let s = setting_of(f);
        if !out.iter().any(|o| o.params == s.params) {
            out.push(s);
        }
    }
    out
}

/// The controller setting of a fit (mode CDOB, everything else shipped).
pub fn setting_of(fit: &Fit) -> Setting {
    let name = match (fit.figure.name, fit.constraint) {
        ("untuned", Constraint::PaperGob) => "untuned_fit_g0.7",
        ("untuned", Constraint::FreeGob) => "untuned_fit",
        ("untuned", Constraint::EqualTaus) => "untuned_fit_equal_tau",
        (_, Constraint::PaperGob) => "tuned_fit_g0.7",
        (_, Constraint::FreeGob) => "tuned_fit",
        (_, Constraint::EqualTaus) => "tuned_fit_equal_tau",
    };
    Setting {
        name,
        params: Params {
            mode: Mode::Cdob,
            g_ob: fit.g_ob as f32,
            tau_a: fit.tau_a as f32,
            tau_b: fit.tau_b as f32,
            ..Params::default()
        },
    }
}

/// One row of the tracking table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackingRow {
    /// Disturbance frequency, Hz.
    pub freq_hz: f64,
    /// Fusion weight.
    pub g_ob: f64,
    /// `G_LA` time constant, s.
    pub tau_a: f64,
    /// `G_LB` time constant, s.
    pub tau_b: f64,
    /// Injection point.
    pub injection: Injection,
    /// Setting name (see [`settings`]).
    pub setting: &'static str,
    /// `|d_hat| / |d|` (d as volts at the amplifier input).
    pub amplitude_ratio: f64,
    /// Phase of `d_hat` relative to `d`, degrees (negative: lag).
    pub phase_deg: f64,
    /// Same for DOB A's `d1` alone.
    pub d1_ratio: f64,
    /// Same for DOB B's `d2` alone.
    pub d2_ratio: f64,
    /// Closed loop stayed stable.
    pub stable: bool,
}

/// A time trace for the plot: `(t, d, d_hat)`, volts.
pub type Trace = Vec<(f64, f64, f64)>;

fn scenario(setting: &Setting, injection: Injection, f: f64) -> Scenario {
    let amp = AMPLITUDE_V / volts_equivalent(injection, 1.0);
    Scenario {
        params: setting.params,
        disturbances: Disturbances::single(injection, Signal::sine(amp, f, SETTLE_S)),
        ..Scenario::new(PlantCase::Centre, Mode::Cdob, SETTLE_S + FIT_WINDOW_S.1)
    }
}

fn measure(setting: &Setting, injection: Injection, f: f64, o: &Outcome) -> (TrackingRow, Trace) {
    let w = o
        .recorder
        .window(SETTLE_S + FIT_WINDOW_S.0, SETTLE_S + FIT_WINDOW_S.1);
    let t: Vec<f64> = w.iter().map(|r| r.t).collect();
    let d: Vec<f64> = w.iter().map(|r| r.disturbance_volts(injection)).collect();
    let pick =
        |g: fn(&crate::sim::recorder::Record) -> f64| -> Vec<f64> { w.iter().map(g).collect() };
    let pd = fit_sine(&t, &d, f);
    let ph = fit_sine(&t, &pick(|r| r.d_hat), f);
    let p1 = fit_sine(&t, &pick(|r| r.d1), f);
    let p2 = fit_sine(&t, &pick(|r| r.d2), f);
    let rel = ph / pd;
    let p = &setting.params;
    let row = TrackingRow {
        freq_hz: f,
        g_ob: dec(p.g_ob),
        tau_a: dec(p.tau_a),
        tau_b: dec(p.tau_b),
        injection,
        setting: setting.name,
        amplitude_ratio: rel.norm(),
        phase_deg: rel.arg().to_degrees(),
        d1_ratio: (p1 / pd).norm(),
        d2_ratio: (p2 / pd).norm(),
        stable: o.stable(),
    };
    // the last 0.4 s (5 Hz) or 4 periods (80 Hz) for the plot
    let span = if f < 20.0 { 0.4 } else { 0.05 };
    let end = SETTLE_S + FIT_WINDOW_S.1;
    let trace = o
        .recorder
        .window(end - span, end)
        .iter()
        .map(|r| (r.t, r.disturbance_volts(injection), r.d_hat))
        .collect();
    (row, trace)
}

/// The table (every setting, both frequencies, both injections) and the traces.
pub fn table(settings: &[Setting], run: RunOptions) -> Vec<(TrackingRow, Trace)> {
    let mut jobs = Vec::new();
    for injection in Injection::ALL {
        for f in FREQS_HZ {
            for s in settings {
                jobs.push((*s, injection, f));
            }
        }
    }
    let scenarios: Vec<Scenario> = jobs.iter().map(|(s, i, f)| scenario(s, *i, *f)).collect();
    let pb = progress(scenarios.len(), "tracking", run.quiet);
    let out = run_all(&scenarios, run.integrator, &pb, |_, o| o);
    pb.finish_and_clear();
    jobs.iter()
        .zip(out)
        .map(|((s, i, f), o)| measure(s, *i, *f, &o))
        .collect()
}

/// Closed-loop tracking at one fit's setting, 80 Hz, one injection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClosedLoop {
    /// Injection point.
    pub injection: Injection,
    /// `|d_hat/d|`.
    pub ratio: f64,
    /// Phase, degrees.
    pub phase_deg: f64,
    /// Closed loop stayed stable.
    pub stable: bool,
}

/// One row of the Fig. 12 comparison: the paper's figure, the setting a search found, what
/// eq. 8/16 gives there, and what the closed loop measures there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fig12Row {
    /// The search and its result.
    pub fit: Fit,
    /// Setting name in the tracking table.
    pub setting: &'static str,
    /// Closed loop at 80 Hz, per injection ([`Injection::ALL`] order).
    pub closed_loop: Vec<ClosedLoop>,
}

/// Pair each fit with the closed-loop rows at its setting (80 Hz).
pub fn compare(fits: &[Fit], rows: &[TrackingRow]) -> Vec<Fig12Row> {
    fits.iter()
        .map(|fit| {
            let p = setting_of(fit).params;
            let at_setting: Vec<&TrackingRow> = rows
                .iter()
                .filter(|r| {
                    r.freq_hz == fig12_fit::FREQ_HZ
                        && r.g_ob == dec(p.g_ob)
                        && r.tau_a == dec(p.tau_a)
                        && r.tau_b == dec(p.tau_b)
                })
                .collect();
            Fig12Row {
                fit: *fit,
                setting: at_setting.first().map_or("", |r| r.setting),
                closed_loop: at_setting
                    .iter()
                    .map(|r| ClosedLoop {
                        injection: r.injection,
                        ratio: r.amplitude_ratio,
                        phase_deg: r.phase_deg,
                        stable: r.stable,
                    })
                    .collect(),
            }
        })
        .collect()
}
