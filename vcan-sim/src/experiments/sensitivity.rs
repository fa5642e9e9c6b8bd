//! Fig. 11: the sensitivity function of eq. 17 for several `g_ob`.

use serde::Serialize;

use controller::analysis::{sensitivity_eq17, sensitivity_peak};

/// Top of the frequency range `controller::analysis::peak` searches, Hz.
const PEAK_SEARCH_MAX_HZ: f64 = 1e6;

/// `g_ob` values of the report.
pub const G_OB: [f64; 5] = [0.0, 0.3, 0.5, 0.7, 1.0];
/// Section 4.1: `tau_a = tau_b = 0.0003 s`.
pub const TAU: f64 = 3e-4;

/// One row of the eq. 17 table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensitivityRow {
    /// Fusion weight.
    pub g_ob: f64,
    /// `G_LA` time constant, s.
    pub tau_a: f64,
    /// `G_LB` time constant, s.
    pub tau_b: f64,
    /// Peak of `|S|`.
    pub peak: f64,
    /// Frequency of the peak, Hz; null when `|S|` has no resonant peak (its supremum is 1,
    /// approached from below as f → ∞).
    pub peak_hz: Option<f64>,
}

/// The table.
pub fn table() -> Vec<SensitivityRow> {
    G_OB.iter()
        .map(|&g_ob| {
            let peak = sensitivity_peak(g_ob, TAU, TAU);
            let (peak, peak_hz) = (peak.value, peak.hz);
            let resonant = peak_hz < 0.99 * PEAK_SEARCH_MAX_HZ;
            SensitivityRow {
                g_ob,
                tau_a: TAU,
                tau_b: TAU,
                peak,
                peak_hz: resonant.then_some(peak_hz),
            }
        })
        .collect()
}

/// `|S(f)|` curves for the plot, `(g_ob, [(f Hz, |S|)])`.
pub fn curves() -> Vec<(f64, Vec<(f64, f64)>)> {
    G_OB.iter()
        .map(|&g| {
            let pts = (0..400)
                .map(|k| {
                    let f = 1.0 * 1e5f64.powf(f64::from(k) / 399.0);
                    let w = 2.0 * std::f64::consts::PI * f;
                    (f, sensitivity_eq17(g, TAU, TAU, w).norm())
                })
                .collect();
            (g, pts)
        })
        .collect()
}
