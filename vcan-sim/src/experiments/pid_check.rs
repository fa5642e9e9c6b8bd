//! The PID of eq. 5 (the controller's shipped gains) checked on the six plants: margins of the
//! loop with the zero-order hold and the one-sample computation delay.

use controller::Params;
use serde::Serialize;

use crate::cases::PlantCase;
use crate::linear::{LinearPlant, Margins, PidGains, margins};

/// Margins on one plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlantMargins {
    /// Plant name.
    pub plant: &'static str,
    /// Margins.
    #[serde(flatten)]
    pub margins: Margins,
}

/// The `pid` entry of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PidReport {
    /// Proportional gain, V/m.
    pub kp: f64,
    /// Integral time, s.
    pub ki: f64,
    /// Derivative time, s.
    pub kd: f64,
    /// Derivative filter time, s.
    pub kf: f64,
    /// Phase margin on the centre plant, degrees.
    pub phase_margin_deg: f64,
    /// Gain crossover on the centre plant, Hz.
    pub crossover_hz: f64,
    /// Upper gain margin on the centre plant, dB.
    pub gain_margin_up_db: Option<f64>,
    /// Lower gain margin on the centre plant, dB.
    pub gain_margin_down_db: Option<f64>,
    /// Margins on each of the six plants.
    pub plants: Vec<PlantMargins>,
}

/// The gains of a parameter set.
pub fn gains(p: &Params) -> PidGains {
    PidGains {
        kp: crate::experiments::dec(p.kp),
        ki: crate::experiments::dec(p.ki),
        kd: crate::experiments::dec(p.kd),
        kf: crate::experiments::dec(p.kf),
    }
}

/// Check `pid` on the six plants.
pub fn check(pid: PidGains) -> PidReport {
    let plants: Vec<PlantMargins> = PlantCase::ALL
        .iter()
        .map(|&c| PlantMargins {
            plant: c.name(),
            margins: margins(&pid, &LinearPlant::of_case(c)),
        })
        .collect();
    let centre = plants[0].margins;
    PidReport {
        kp: pid.kp,
        ki: pid.ki,
        kd: pid.kd,
        kf: pid.kf,
        phase_margin_deg: centre.phase_margin_deg,
        crossover_hz: centre.crossover_hz,
        gain_margin_up_db: centre.gain_margin_up_db,
        gain_margin_down_db: centre.gain_margin_down_db,
        plants,
    }
}

/// An alternative PID that keeps all six operating-point plants stable under PID alone, at the
/// price of centre phase margin (found by a grid search over eq. 5 with `kf >= T/2`, maximising
/// the centre phase margin subject to every plant's phase margin above 10° and lower gain margin
/// below -1 dB; see `docs/paper-results.md`).
pub const ALTERNATIVE: PidGains = PidGains {
    kp: 2600.0,
    ki: 0.05,
    kd: 1.0e-3,
    kf: 5e-5,
};
