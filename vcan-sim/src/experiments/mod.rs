//! The paper's results, recomputed on the simulator with the real controller in the loop.
//!
//! Each submodule computes one result; [`crate::experiments::report`] assembles them for `vcan-sim paper`.
//! Windows and amplitudes are named constants here so the tests and the docs can quote them.

pub mod control_doc;
pub mod fig12_fit;
pub mod impacts;
pub mod markdown;
pub mod pid_check;
pub mod rejection;
pub mod report;
pub mod runner;
pub mod sensitivity;
pub mod stability;
pub mod tracking;

use serde::Serialize;

use crate::plant::integrator::Integrator;
use crate::plant::params::PlantParams;
use crate::sim::disturbance::Injection;

/// How an experiment runs its scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunOptions {
    /// No progress bars.
    pub quiet: bool,
    /// The plant's integrator in every run.
    pub integrator: Integrator,
}

impl RunOptions {
    /// Quiet, with `integrator`.
    pub const fn quiet(integrator: Integrator) -> Self {
        Self {
            quiet: true,
            integrator,
        }
    }
}

/// Disturbances start after this settling time (the integrator takes up the bias at offsets), s.
pub const SETTLE_S: f64 = 0.3;

/// Nominal current stiffness the controller's model uses (centre, small signal), N/A.
pub const KIZ_NOMINAL: f64 = 73.46;

/// Amplifier-input equivalent of a disturbance value: volts for `amplifier`, and for a rotor
/// force `F / (Kiz k_wz)` with the nominal centre `Kiz` (the voltage whose current would push
/// with the same force at DC).
pub fn volts_equivalent(injection: Injection, value: f64) -> f64 {
    match injection {
        Injection::Amplifier => value,
        Injection::RotorForce => value / (KIZ_NOMINAL * PlantParams::paper().k_wz()),
    }
}

/// An `f32` setting as the `f64` of its shortest decimal form (`0.02f32` -> `0.02`, not
/// `0.019999999552965164`), for reports.
pub fn dec(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// Mean and standard deviation of repeated runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub std: f64,
}

impl MeanStd {
    /// Of `x` (needs at least one value).
    pub fn of(x: &[f64]) -> Self {
        let (mean, std) = crate::measure::mean_std(x);
        Self { mean, std }
    }
}
