//! The sensitivity of eq. 17 and the robust-stability conditions of eq. 13-14 (continuous).

use crate::dob::{g_la, g_lb};
use crate::nominal::{NominalModel, PhysicalParams};
use num_complex::Complex64;

/// A peak of a magnitude response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Peak magnitude (absolute, not dB).
    pub value: f64,
    /// Where, Hz.
    pub hz: f64,
}

/// Peak of `|f(w)|` over 0.1 Hz - 1 MHz: log grid, then golden-section refinement.
pub fn peak(f: impl Fn(f64) -> f64) -> Peak {
    let tau = 2.0 * core::f64::consts::PI;
    let (lo, hi) = (libm::log10(0.1 * tau), libm::log10(1e6 * tau));
    let n = 4000;
    let at = |k: usize| libm::pow(10.0, lo + (hi - lo) * k as f64 / n as f64);
    let mut best = 0;
    let mut bv = f64::MIN;
    for k in 0..=n {
        let v = f(at(k));
        if v > bv {
            bv = v;
            best = k;
        }
    }
    let (mut a, mut b) = (at(best.saturating_sub(1)), at((best + 1).min(n)));
    let g = 0.5 * (libm::sqrt(5.0) - 1.0);
    for _ in 0..80 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let w = 0.5 * (a + b);
    Peak {
        value: f(w).max(bv),
        hz: w / tau,
    }
}

/// Eq. 17: `S(jw) = 1 - [g_ob G_LA(jw) + (1 - g_ob) G_LB(jw)]`.
pub fn sensitivity_eq17(g_ob: f64, tau_a: f64, tau_b: f64, w: f64) -> Complex64 {
    1.0 - (g_ob * g_la(tau_a).freq(w) + (1.0 - g_ob) * g_lb(tau_b).freq(w))
}

/// Peak of `|S|` of eq. 17.
pub fn sensitivity_peak(g_ob: f64, tau_a: f64, tau_b: f64) -> Peak {
    peak(|w| sensitivity_eq17(g_ob, tau_a, tau_b, w).norm())
}

/// Multiplicative amplifier uncertainty `Δ_w = G_a / G_w - 1` of `actual` against `nominal`.
pub fn delta_w(nominal: &NominalModel, actual: &PhysicalParams, w: f64) -> Complex64 {
    actual.model().g_w().freq(w) / nominal.g_w().freq(w) - 1.0
}

/// Multiplicative plant uncertainty `Δ_n = G_o / G_n - 1` (eq. 10).
pub fn delta_n(nominal: &NominalModel, actual: &PhysicalParams, w: f64) -> Complex64 {
    actual.model().g_n().freq(w) / nominal.g_n().freq(w) - 1.0
}

/// The two norms of eq. 13-14; each must be `<= 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustCheck {
    /// `||G_LA Δ_w||∞` (eq. 13).
    pub dob_a: Peak,
    /// `||G_LB Δ_n||∞` (eq. 14).
    pub dob_b: Peak,
}

impl RobustCheck {
    /// True if both conditions hold.
    pub fn holds(&self) -> bool {
        self.dob_a.value <= 1.0 && self.dob_b.value <= 1.0
    }
}

/// Eq. 13-14 for given uncertainty bounds `|Δ_w(jw)| <= bound_w(w)`, `|Δ_n(jw)| <= bound_n(w)`.
pub fn eq13_14(
    tau_a: f64,
    tau_b: f64,
    bound_w: impl Fn(f64) -> f64,
    bound_n: impl Fn(f64) -> f64,
) -> RobustCheck {
    let (la, lb) = (g_la(tau_a), g_lb(tau_b));
    RobustCheck {
        dob_a: peak(|w| la.freq(w).norm() * bound_w(w)),
        dob_b: peak(|w| lb.freq(w).norm() * bound_n(w)),
    }
}

/// Eq. 13-14 with the uncertainty of one actual plant against the nominal model.
pub fn eq13_14_for(
    nominal: &NominalModel,
    actual: &PhysicalParams,
    tau_a: f64,
    tau_b: f64,
) -> RobustCheck {
    eq13_14(
        tau_a,
        tau_b,
        |w| delta_w(nominal, actual, w).norm(),
        |w| delta_n(nominal, actual, w).norm(),
    )
}
