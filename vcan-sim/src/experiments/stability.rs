//! Stability of PID, DOB and CDOB on the six plants, by closed-loop simulation: the rotor is
//! started at its operating point, a small step disturbance hits it, and the loop must settle
//! without touchdown or controller fault.

use controller::Mode;
use serde::Serialize;

use super::SETTLE_S;
use super::runner::{progress, run_all};
use crate::cases::PlantCase;
use crate::disturbance::{Disturbances, Injection, Signal};
use crate::scenario::{Outcome, Scenario};

/// Step disturbance at the amplifier input, V (about 20 mA, 1.4 N).
pub const STEP_V: f64 = 0.02;
/// Run length, s.
pub const DURATION_S: f64 = SETTLE_S + 0.4;
/// Settled: the rms of the displacement over the last 0.1 s is below this, m.
pub const SETTLED_RMS_M: f64 = 3e-6;

/// One row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StabilityRow {
    /// Plant.
    pub plant: &'static str,
    /// PID stable.
    pub pid: bool,
    /// DOB stable.
    pub dob: bool,
    /// CDOB stable.
    pub cdob: bool,
}

/// The scenario for one plant and mode.
pub fn scenario(case: PlantCase, mode: Mode) -> Scenario {
    Scenario {
        disturbances: Disturbances::single(Injection::Amplifier, Signal::Step { amplitude: STEP_V, t0: SETTLE_S }),
        ..Scenario::new(case, mode, DURATION_S)
    }
}

/// Stable and settled.
pub fn settled(o: &Outcome) -> bool {
    let w = o.recorder.window(DURATION_S - 0.1, DURATION_S);
    let z: Vec<f64> = w.iter().map(|r| r.z).collect();
    let (_, std) = crate::fit::mean_std(&z);
    o.stable() && std < SETTLED_RMS_M
}

/// The table.
pub fn table(quiet: bool) -> Vec<StabilityRow> {
    let mut scenarios = Vec::new();
    for case in PlantCase::ALL {
        for mode in Mode::ALL {
            scenarios.push(scenario(case, mode));
        }
    }
    let pb = progress(scenarios.len(), "stability", quiet);
    let ok = run_all(&scenarios, &pb, |_, o| settled(&o));
    pb.finish_and_clear();
    PlantCase::ALL
        .iter()
        .enumerate()
        .map(|(k, c)| StabilityRow { plant: c.name(), pid: ok[3 * k], dob: ok[3 * k + 1], cdob: ok[3 * k + 2] })
        .collect()
}
