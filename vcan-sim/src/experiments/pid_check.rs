//! The PID of eq. 5 (the controller's shipped gains) checked on the six plants: margins of the
//! loop with the zero-order hold and the one-sample computation delay, by
//! `controller::analysis` (the controller's own Tustin PID on the exactly discretised plant,
//! linearised at each case's operating point).

use controller::Params;
use controller::analysis::{DiscretePlant, pid_margins};
use controller::filter::SAMPLE_PERIOD;
use controller::pid::PidCoeffs;
use serde::Serialize;

use crate::plant::cases::PlantCase;

/// PID gains of eq. 5: `kp (1 + 1/(ki s) + kd s/(kf s + 1))`, `kp` in V/m, times in s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PidGains {
    /// Proportional gain, V/m.
    pub kp: f64,
    /// Integral time, s.
    pub ki: f64,
    /// Derivative time, s.
    pub kd: f64,
    /// Derivative filter time constant, s.
    pub kf: f64,
}

/// Stability margins of a loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Margins {
    /// Phase margin at the (highest) gain crossover, degrees.
    pub phase_margin_deg: f64,
    /// Gain crossover, Hz.
    pub crossover_hz: f64,
    /// Upper gain margin (how much the gain may grow), dB; `None` if no phase crossover above.
    pub gain_margin_up_db: Option<f64>,
    /// Lower gain margin (how much the gain may shrink: the unstable plant needs a minimum
    /// gain), dB, negative; `None` if no phase crossover below the gain crossover.
    pub gain_margin_down_db: Option<f64>,
    /// Peak of the sensitivity `|1/(1+L)|`.
    pub sensitivity_peak: f64,
}

/// Margins of `pid` on the plant of `case`.
pub fn margins(pid: &PidGains, case: PlantCase) -> Margins {
    let coeffs = PidCoeffs::new(pid.kp, pid.ki, pid.kd, pid.kf, SAMPLE_PERIOD)
        .expect("the report's PID gains are valid");
    let plant = DiscretePlant::new(&case.operating_point(), true, SAMPLE_PERIOD);
    let m = pid_margins(&coeffs, &plant);
    let finite = |db: f64| db.is_finite().then_some(db);
    Margins {
        phase_margin_deg: m.phase_margin_deg,
        crossover_hz: m.crossover_hz,
        gain_margin_up_db: finite(m.gain_margin_db),
        gain_margin_down_db: finite(m.lower_gain_margin_db),
        sensitivity_peak: m.sensitivity_peak,
    }
}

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
            margins: margins(&pid, c),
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
