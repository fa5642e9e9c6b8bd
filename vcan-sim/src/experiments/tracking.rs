//! Fig. 12: how well the fused estimate `d_hat` tracks a sinusoidal disturbance, measured in
//! closed-loop simulation by fitting sinusoids to the disturbance and to `d_hat`.

use controller::{Mode, Params};
use serde::Serialize;

use super::runner::{progress, run_all};
use super::{SETTLE_S, volts_equivalent};
use crate::cases::PlantCase;
use crate::disturbance::{Disturbances, Injection, Signal};
use crate::fit::fit_sine;
use crate::scenario::{Outcome, Scenario};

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

/// The paper's untuned setting (Table 2's `g_ob = 0.7`, section 4.1's `tau = 0.3 ms`) and the
/// shipped default.
pub fn settings() -> [Setting; 2] {
    let shipped = Params {
        mode: Mode::Cdob,
        ..Params::default()
    };
    [
        Setting {
            name: "paper_untuned",
            params: Params {
                g_ob: 0.7,
                tau_a: 3e-4,
                tau_b: 3e-4,
                ..shipped
            },
        },
        Setting {
            name: "shipped",
            params: shipped,
        },
    ]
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
    /// Setting name (`paper_untuned` or `shipped`).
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
    let pick = |g: fn(&crate::recorder::Record) -> f64| -> Vec<f64> { w.iter().map(g).collect() };
    let pd = fit_sine(&t, &d, f);
    let ph = fit_sine(&t, &pick(|r| r.d_hat), f);
    let p1 = fit_sine(&t, &pick(|r| r.d1), f);
    let p2 = fit_sine(&t, &pick(|r| r.d2), f);
    let rel = ph / pd;
    let p = &setting.params;
    let row = TrackingRow {
        freq_hz: f,
        g_ob: crate::experiments::dec(p.g_ob),
        tau_a: crate::experiments::dec(p.tau_a),
        tau_b: crate::experiments::dec(p.tau_b),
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

/// The table (both settings, both frequencies, both injections) and the traces.
pub fn table(quiet: bool) -> Vec<(TrackingRow, Trace)> {
    let mut jobs = Vec::new();
    for injection in Injection::ALL {
        for f in FREQS_HZ {
            for s in settings() {
                jobs.push((s, injection, f));
            }
        }
    }
    let scenarios: Vec<Scenario> = jobs.iter().map(|(s, i, f)| scenario(s, *i, *f)).collect();
    let pb = progress(scenarios.len(), "tracking", quiet);
    let out = run_all(&scenarios, &pb, |_, o| o);
    pb.finish_and_clear();
    jobs.iter()
        .zip(out)
        .map(|((s, i, f), o)| measure(s, *i, *f, &o))
        .collect()
}

/// The paper's 80 Hz untuned figure: amplitude 0.582 (41.8 % attenuation), phase −36°.
pub const PAPER_80HZ_UNTUNED: (f64, f64) = (0.582, -36.0);

/// Can eq. 8 with the filters of eq. 16 produce the paper's 80 Hz untuned figure at all?
/// The closest `g_ob G_LA(τ) + (1 − g_ob) G_LB(τ)` (one τ for both, 0.1-10 ms, any g_ob) at
/// 80 Hz, with the ideal estimate `d_hat/d = g G_LA + (1 − g) G_LB` of eq. 7 (nominal plant).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Consistency {
    /// Target `(ratio, phase deg)`.
    pub paper: (f64, f64),
    /// Best `g_ob`.
    pub g_ob: f64,
    /// Best τ, s.
    pub tau: f64,
    /// Its ratio.
    pub ratio: f64,
    /// Its phase, degrees.
    pub phase_deg: f64,
}

/// Search the closest filter setting to [`PAPER_80HZ_UNTUNED`].
pub fn paper_80hz_consistency() -> Consistency {
    let target =
        num_complex::Complex64::from_polar(PAPER_80HZ_UNTUNED.0, PAPER_80HZ_UNTUNED.1.to_radians());
    let s = num_complex::Complex64::new(0.0, 2.0 * std::f64::consts::PI * 80.0);
    let mut best = (
        f64::INFINITY,
        0.0,
        0.0,
        num_complex::Complex64::new(0.0, 0.0),
    );
    for kt in 0..=400 {
        let tau = 1e-4 * 100f64.powf(f64::from(kt) / 400.0);
        for kg in 0..=100 {
            let g = f64::from(kg) / 100.0;
            let h = g * crate::linear::g_la(tau, s) + (1.0 - g) * crate::linear::g_lb(tau, s);
            let e = (h - target).norm();
            if e < best.0 {
                best = (e, g, tau, h);
            }
        }
    }
    Consistency {
        paper: PAPER_80HZ_UNTUNED,
        g_ob: best.1,
        tau: best.2,
        ratio: best.3.norm(),
        phase_deg: best.3.arg().to_degrees(),
    }
}
