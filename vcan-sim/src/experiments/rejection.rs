//! Fig. 13 and its numbers: a 50 Hz disturbance scaled so PID gives 200 µm peak-to-peak at the
//! centre; then DOB and CDOB on the three positions, at both injection points.

use controller::{Mode, Params};
use serde::Serialize;

use super::RunOptions;
use super::SETTLE_S;
use super::runner::{progress, run_all};
use crate::plant::cases::PlantCase;
use crate::plant::integrator::Integrator;
use crate::sim::disturbance::{Disturbances, Injection, Signal};
use crate::sim::recorder::Record;
use crate::sim::scenario::Scenario;

/// Disturbance frequency, Hz.
pub const FREQ_HZ: f64 = 50.0;
/// Peak-to-peak PID is scaled to, µm (Fig. 13).
pub const PID_TARGET_PP_UM: f64 = 200.0;
/// Measurement window after the disturbance starts, s.
pub const WINDOW_S: (f64, f64) = (0.4, 0.7);
/// Fig. 13: CDOB switched on at this time, s.
pub const FIG13_SWITCH_S: f64 = 1.5;
/// Fig. 13: length of the run, s.
pub const FIG13_DURATION_S: f64 = 3.0;

/// One row of the 50 Hz rejection table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RejectionRow {
    /// Injection point.
    pub injection: Injection,
    /// Plant.
    pub plant: &'static str,
    /// Disturbance amplitude (N or V by injection).
    pub amplitude: f64,
    /// PID peak-to-peak, µm (null if unstable).
    pub pid_pp_um: Option<f64>,
    /// DOB peak-to-peak, µm.
    pub dob_pp_um: Option<f64>,
    /// CDOB peak-to-peak, µm.
    pub cdob_pp_um: Option<f64>,
}

fn scenario(case: PlantCase, mode: Mode, injection: Injection, amplitude: f64) -> Scenario {
    Scenario {
        disturbances: Disturbances::single(injection, Signal::sine(amplitude, FREQ_HZ, SETTLE_S)),
        ..Scenario::new(case, mode, SETTLE_S + WINDOW_S.1)
    }
}

fn pp(o: &crate::sim::scenario::Outcome) -> Option<f64> {
    o.pp_um(SETTLE_S + WINDOW_S.0, SETTLE_S + WINDOW_S.1)
}

/// Amplitude that makes PID give [`PID_TARGET_PP_UM`] at the centre within 0.5 % (up to six
/// secant iterations: the plant is mildly nonlinear).
pub fn calibrate(injection: Injection, run: RunOptions) -> f64 {
    let mut a = match injection {
        Injection::Amplifier => 0.05,
        Injection::RotorForce => 2.0,
    };
    let pb = progress(6, "calibrate", run.quiet);
    for _ in 0..6 {
        let s = [scenario(PlantCase::Centre, Mode::Pid, injection, a)];
        let p = run_all(&s, run.integrator, &pb, |_, o| pp(&o))[0].unwrap_or(f64::NAN);
        if p.is_finite() && p > 0.0 {
            if (p / PID_TARGET_PP_UM - 1.0).abs() < 0.005 {
                break;
            }
            a *= PID_TARGET_PP_UM / p;
        } else {
            a *= 0.5;
        }
    }
    pb.finish_and_clear();
    a
}

/// The table for both injections, the calibrated amplitudes.
pub fn table(run: RunOptions) -> Vec<RejectionRow> {
    let mut rows = Vec::new();
    for injection in Injection::ALL {
        let a = calibrate(injection, run);
        let mut scenarios = Vec::new();
        for case in PlantCase::POSITIONS {
            for mode in Mode::ALL {
                scenarios.push(scenario(case, mode, injection, a));
            }
        }
        let pb = progress(scenarios.len(), "50 Hz", run.quiet);
        let pps = run_all(&scenarios, run.integrator, &pb, |_, o| pp(&o));
        pb.finish_and_clear();
        for (k, case) in PlantCase::POSITIONS.iter().enumerate() {
            rows.push(RejectionRow {
                injection,
                plant: case.name(),
                amplitude: a,
                pid_pp_um: pps[3 * k],
                dob_pp_um: pps[3 * k + 1],
                cdob_pp_um: pps[3 * k + 2],
            });
        }
    }
    rows
}

/// Fig. 13: PID, then CDOB from 1.5 s, under the calibrated 50 Hz disturbance.
#[derive(Debug, Clone, Serialize)]
pub struct Fig13 {
    /// Injection point.
    pub injection: Injection,
    /// Amplitude (N or V).
    pub amplitude: f64,
    /// Peak-to-peak in the 0.5 s before the switch, µm.
    pub pp_before_um: Option<f64>,
    /// Peak-to-peak in the last 0.5 s, µm.
    pub pp_after_um: Option<f64>,
    /// Rotor stayed clear of the protective bearing and the controller unfaulted.
    pub stable: bool,
    /// `(t, z_meas µm)` decimated to 1 kHz, for the plot.
    #[serde(skip)]
    pub trace: Vec<(f64, f64)>,
}

/// The Fig. 13 scenario at `injection` with amplitude `amplitude` (the disturbance from 0 s).
pub fn fig13_scenario(injection: Injection, amplitude: f64) -> Scenario {
    Scenario {
        params: Params {
            mode: Mode::Pid,
            ..Params::default()
        },
        switches: vec![(FIG13_SWITCH_S, Mode::Cdob)],
        disturbances: Disturbances::single(injection, Signal::sine(amplitude, FREQ_HZ, 0.0)),
        ..Scenario::new(PlantCase::Centre, Mode::Pid, FIG13_DURATION_S)
    }
}

/// Run Fig. 13 with the plant integrated by `integrator`.
pub fn fig13(injection: Injection, amplitude: f64, integrator: Integrator) -> Fig13 {
    let o = Scenario {
        integrator,
        ..fig13_scenario(injection, amplitude)
    }
    .run()
    .expect("shipped settings are valid");
    let pp = |a: f64, b: f64| o.stable().then(|| o.recorder.z_pp(a, b) * 1e6);
    let trace = o
        .recorder
        .records()
        .iter()
        .step_by(10)
        .map(|r: &Record| (r.t, r.z_meas * 1e6))
        .collect();
    Fig13 {
        injection,
        amplitude,
        pp_before_um: pp(FIG13_SWITCH_S - 0.5, FIG13_SWITCH_S),
        pp_after_um: pp(FIG13_DURATION_S - 0.5, FIG13_DURATION_S),
        stable: o.stable(),
        trace,
    }
}
