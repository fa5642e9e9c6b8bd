//! Stability of PID, DOB and CDOB on the six plants, by closed-loop simulation: the rotor is
//! started at its operating point, a small step disturbance hits it, and the loop must settle
//! without touchdown or controller fault.

use controller::Mode;
use serde::Serialize;

use super::RunOptions;
use super::SETTLE_S;
use super::runner::{progress, run_all};
use crate::plant::cases::PlantCase;
use crate::sim::disturbance::{Disturbances, Injection, Signal};
use crate::sim::scenario::{Outcome, Scenario};

/// Step disturbance at the amplifier input, V (about 20 mA, 1.4 N).
pub const STEP_V: f64 = 0.02;
/// Run length, s.
pub const DURATION_S: f64 = SETTLE_S + 0.4;
/// Settled: the rms of the displacement's error from the setpoint over the last 0.1 s is below
/// this, m (it counts both a residual oscillation and an offset from the setpoint).
pub const SETTLED_RMS_M: f64 = 3e-6;

/// Linear closed-loop stability of the three laws (poles of the discrete loop, from
/// `controller::analysis`, plant with back-EMF and the one-sample delay).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearStability {
    /// PID.
    pub pid: bool,
    /// DOB.
    pub dob: bool,
    /// CDOB.
    pub cdob: bool,
}

/// One row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StabilityRow {
    /// Plant.
    pub plant: &'static str,
    /// PID stable (simulated: settles, no touchdown, no fault).
    pub pid: bool,
    /// DOB stable (simulated).
    pub dob: bool,
    /// CDOB stable (simulated).
    pub cdob: bool,
    /// The alternative PID of `pid_check::ALTERNATIVE` stable (simulated, PID mode).
    pub pid_alternative: bool,
    /// Linear check on the tabulated point (`Kxz`, `Kiz`, `L` of section 3.1 as printed).
    pub linear_tabulated: LinearStability,
    /// Linear check on the simulated plant linearised at its operating point (with the
    /// stiffness the bias current adds through `∂Kiz/∂z`).
    pub linear_operating_point: LinearStability,
    /// Eq. 13-14 on the operating-point plant against the nominal model, shipped `tau`.
    pub eq13_14: Eq1314,
}

/// The two norms of eq. 13-14 (each must be ≤ 1 for its observer's stability).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Eq1314 {
    /// `||G_LA Δw||∞` (DOB A, eq. 13).
    pub dob_a_norm: f64,
    /// `||G_LB Δn||∞` (DOB B, eq. 14).
    pub dob_b_norm: f64,
}

/// Eq. 13-14 for `p` with the shipped time constants.
pub fn eq13_14(p: &controller::nominal::PhysicalParams) -> Eq1314 {
    let s = controller::Params::default();
    let r = controller::analysis::eq13_14_for(
        &controller::NominalModel::centre(),
        p,
        s.tau_a.into(),
        s.tau_b.into(),
    );
    Eq1314 {
        dob_a_norm: r.dob_a.value,
        dob_b_norm: r.dob_b.value,
    }
}

/// Linear stability of the shipped laws around `p`.
pub fn linear(p: &controller::nominal::PhysicalParams) -> LinearStability {
    use controller::analysis::{DiscretePlant, Law, is_stable};
    let plant = DiscretePlant::new(p, true, controller::filter::SAMPLE_PERIOD);
    let model = controller::NominalModel::centre();
    let ok = |mode| {
        let law = Law::new(
            &controller::Params {
                mode,
                ..controller::Params::default()
            },
            &model,
        )
        .expect("shipped settings");
        is_stable(&law, &plant)
    };
    LinearStability {
        pid: ok(Mode::Pid),
        dob: ok(Mode::Dob),
        cdob: ok(Mode::Cdob),
    }
}

/// The scenario for one plant and mode.
pub fn scenario(case: PlantCase, mode: Mode) -> Scenario {
    Scenario {
        disturbances: Disturbances::single(
            Injection::Amplifier,
            Signal::Step {
                amplitude: STEP_V,
                t0: SETTLE_S,
            },
        ),
        ..Scenario::new(case, mode, DURATION_S)
    }
}

/// Stable, and settled at `setpoint_m` (the case's offset): the rms of `z − setpoint` over
/// the last 0.1 s is below [`SETTLED_RMS_M`]. A rotor that never reached its setpoint, or
/// oscillates about it, is not settled.
pub fn settled(o: &Outcome, setpoint_m: f64) -> bool {
    let w = o.recorder.window(DURATION_S - 0.1, DURATION_S);
    o.stable() && !w.is_empty() && rms_error(w, setpoint_m) < SETTLED_RMS_M
}

fn rms_error(w: &[crate::sim::recorder::Record], setpoint_m: f64) -> f64 {
    let sq: f64 = w.iter().map(|r| (r.z - setpoint_m).powi(2)).sum();
    (sq / w.len() as f64).sqrt()
}

/// The table.
pub fn table(run: RunOptions) -> Vec<StabilityRow> {
    let mut scenarios = Vec::new();
    for case in PlantCase::ALL {
        for mode in Mode::ALL {
            scenarios.push(scenario(case, mode));
        }
        let alt = super::pid_check::ALTERNATIVE;
        let mut s = scenario(case, Mode::Pid);
        s.params = controller::Params {
            kp: alt.kp as f32,
            ki: alt.ki as f32,
            kd: alt.kd as f32,
            kf: alt.kf as f32,
            ..s.params
        };
        scenarios.push(s);
    }
    let pb = progress(scenarios.len(), "stability", run.quiet);
    let ok = run_all(&scenarios, run.integrator, &pb, |sc, o| {
        settled(&o, sc.case.offset_m())
    });
    pb.finish_and_clear();
    PlantCase::ALL
        .iter()
        .enumerate()
        .map(|(k, c)| StabilityRow {
            plant: c.name(),
            pid: ok[4 * k],
            dob: ok[4 * k + 1],
            cdob: ok[4 * k + 2],
            pid_alternative: ok[4 * k + 3],
            linear_tabulated: linear(&controller::nominal::PhysicalParams::SIX[k].1),
            linear_operating_point: linear(&c.operating_point()),
            eq13_14: eq13_14(&c.operating_point()),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::ContactReport;
    use crate::sim::recorder::{Record, Recorder};

    fn still_at(z: f64) -> Outcome {
        let mut recorder = Recorder::default();
        for k in 0..=7000 {
            recorder.push(Record {
                t: k as f64 * 1e-4,
                z,
                z_meas: z,
                i: 0.0,
                i_meas: 0.0,
                u_applied: 0.0,
                u_cmd: 0.0,
                amplifier_v: 0.0,
                rotor_force_n: 0.0,
                d1: 0.0,
                d2: 0.0,
                d_hat: 0.0,
                faulted: false,
            });
        }
        Outcome {
            recorder,
            contact: ContactReport::default(),
            faulted_at: None,
            faults: Vec::new(),
        }
    }

    #[test]
    fn a_rotor_still_at_the_centre_has_not_settled_at_an_offset() {
        let o = still_at(0.0);
        assert!(settled(&o, 0.0));
        assert!(!settled(&o, 100e-6));
        assert!(!settled(&o, -100e-6));
        // an error just inside the bound still counts as settled
        assert!(settled(&still_at(-100e-6 + 0.9 * SETTLED_RMS_M), -100e-6));
    }
}
