//! Fig. 12's 80 Hz figures as settings of the controller: which `g_ob`, `tau_a`, `tau_b` make
//! the ideal estimate of eq. 7-8 with the filters of eq. 16,
//! `d_hat/d = g_ob G_LA(tau_a) + (1 − g_ob) G_LB(tau_b)` (nominal plant), equal the paper's
//! untuned (0.582, −36°) and tuned (≈ 1, −14°) figures at 80 Hz.
//!
//! The two time constants are searched independently over the range the controller accepts
//! (`Field::TauA.range()`, 0.1-10 ms): a log grid, then a pattern search from the best grid
//! point. `g_ob` is either held at Table 2's 0.7 or free; when free, the search takes the
//! `g_ob` nearest 0.7 (steps of 0.01) that hits the figure within [`HIT_TOLERANCE`]: the paper
//! tuned "the low-pass filter parameters and observer output gain" from its 0.7 without
//! saying to what, and the figure alone does not single out one setting (a curve of settings
//! hits it). The restricted search `tau_a = tau_b` of earlier revisions is kept for the record.

use num_complex::Complex64;
use serde::Serialize;

use controller::dob::{g_la, g_lb};

/// Frequency of the figures, Hz.
pub const FREQ_HZ: f64 = 80.0;
/// Table 2's fusion weight.
pub const PAPER_G_OB: f64 = 0.7;
/// A setting hits a figure when `|d_hat/d − target|` (complex) is at most this: 0.005 is
/// 0.5 % of unity gain, or 0.3° of phase at unity gain.
pub const HIT_TOLERANCE: f64 = 0.005;
/// Grid points per time constant (log-spaced over the allowed range).
const GRID: usize = 201;

/// One of the paper's 80 Hz figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Figure {
    /// `untuned` or `tuned`.
    pub name: &'static str,
    /// `|d_hat/d|`.
    pub ratio: f64,
    /// Phase of `d_hat` relative to `d`, degrees.
    pub phase_deg: f64,
}

impl Figure {
    fn complex(&self) -> Complex64 {
        Complex64::from_polar(self.ratio, self.phase_deg.to_radians())
    }
}

/// "An amplitude attenuation of approximately 41.8 % and a phase lag of about 36°".
pub const UNTUNED: Figure = Figure {
    name: "untuned",
    ratio: 0.582,
    phase_deg: -36.0,
};
/// "The amplitude attenuation … was nearly eliminated, and the phase lag was reduced to
/// approximately 14°".
pub const TUNED: Figure = Figure {
    name: "tuned",
    ratio: 1.0,
    phase_deg: -14.0,
};

/// How the search constrains the setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraint {
    /// `g_ob` = 0.7 (Table 2), `tau_a` and `tau_b` free.
    PaperGob,
    /// `g_ob` free (nearest 0.7 that hits), `tau_a` and `tau_b` free.
    FreeGob,
    /// `tau_a = tau_b`, `g_ob` free (best miss): the search of earlier revisions.
    EqualTaus,
}

impl Constraint {
    /// All, in report order.
    pub const ALL: [Constraint; 3] = [Self::PaperGob, Self::FreeGob, Self::EqualTaus];

    /// Description for the tables.
    pub const fn label(self) -> &'static str {
        match self {
            Self::PaperGob => "g_ob = 0.7, tau_a and tau_b free",
            Self::FreeGob => "g_ob nearest 0.7 that hits, tau_a and tau_b free",
            Self::EqualTaus => "tau_a = tau_b, g_ob free",
        }
    }
}

/// The setting a search found and what eq. 8/16 gives there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// The paper's figure searched for.
    pub figure: Figure,
    /// The constraint of the search.
    pub constraint: Constraint,
    /// Fusion weight found.
    pub g_ob: f64,
    /// `G_LA` time constant found, s (3 significant digits: the value run in closed loop).
    pub tau_a: f64,
    /// `G_LB` time constant found, s (3 significant digits).
    pub tau_b: f64,
    /// `|d_hat/d|` of eq. 8/16 at the rounded setting.
    pub ratio: f64,
    /// Its phase, degrees.
    pub phase_deg: f64,
    /// `|d_hat/d − figure|` (complex).
    pub miss: f64,
    /// `miss <= HIT_TOLERANCE`.
    pub hits: bool,
}

/// Ideal estimate `d_hat/d = g G_LA(tau_a) + (1 − g) G_LB(tau_b)` at `f` Hz.
pub fn ideal_estimate(g_ob: f64, tau_a: f64, tau_b: f64, f: f64) -> Complex64 {
    let w = 2.0 * std::f64::consts::PI * f;
    g_ob * g_la(tau_a).freq(w) + (1.0 - g_ob) * g_lb(tau_b).freq(w)
}

/// The allowed time-constant range, as natural logs.
fn log_tau_range() -> (f64, f64) {
    let (lo, hi) = controller::Field::TauA.range();
    (f64::from(lo).ln(), f64::from(hi).ln())
}

/// Best `(miss, tau_a, tau_b)` at a fixed `g_ob` (`equal`: one tau for both).
fn best_taus(figure: &Figure, g_ob: f64, equal: bool) -> (f64, f64, f64) {
    let (lo, hi) = log_tau_range();
    let target = figure.complex();
    let w = 2.0 * std::f64::consts::PI * FREQ_HZ;
    let miss = |x: f64, y: f64| {
        let y = if equal { x } else { y };
        (g_ob * g_la(x.exp()).freq(w) + (1.0 - g_ob) * g_lb(y.exp()).freq(w) - target).norm()
    };
    let at = |k: usize| lo + (hi - lo) * k as f64 / (GRID - 1) as f64;
    let a: Vec<Complex64> = (0..GRID)
        .map(|k| g_ob * g_la(at(k).exp()).freq(w))
        .collect();
    let b: Vec<Complex64> = (0..GRID)
        .map(|k| (1.0 - g_ob) * g_lb(at(k).exp()).freq(w))
        .collect();
    let mut best = (f64::INFINITY, lo, lo);
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            if equal && i != j {
                continue;
            }
            let e = (ai + bj - target).norm();
            if e < best.0 {
                best = (e, at(i), at(j));
            }
        }
    }
    // pattern search in log tau from the best grid point, kept inside the range
    let (mut e, mut x, mut y) = best;
    let mut step = (hi - lo) / (GRID - 1) as f64;
    let dirs: &[(f64, f64)] = if equal {
        &[(1.0, 1.0), (-1.0, -1.0)]
    } else {
        &[
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 1.0),
            (0.0, -1.0),
            (1.0, 1.0),
            (-1.0, -1.0),
            (1.0, -1.0),
            (-1.0, 1.0),
        ]
    };
    while step > 1e-9 {
        let moved = dirs.iter().find_map(|(dx, dy)| {
            let (nx, ny) = ((x + dx * step).clamp(lo, hi), (y + dy * step).clamp(lo, hi));
            let m = miss(nx, ny);
            (m < e).then_some((m, nx, ny))
        });
        match moved {
            Some(m) => (e, x, y) = m,
            None => step /= 2.0,
        }
    }
    let y = if equal { x } else { y };
    (e, x.exp(), y.exp())
}

/// `x` to 3 significant digits (the settings as a person would type them).
fn round3(x: f64) -> f64 {
    let scale = 10f64.powf(2.0 - x.abs().log10().floor());
    (x * scale).round() / scale
}

fn fit_at(figure: &Figure, constraint: Constraint, g_ob: f64, equal: bool) -> Fit {
    let (_, ta, tb) = best_taus(figure, g_ob, equal);
    let (tau_a, tau_b) = (round3(ta), round3(tb));
    let h = ideal_estimate(g_ob, tau_a, tau_b, FREQ_HZ);
    let miss = (h - figure.complex()).norm();
    Fit {
        figure: *figure,
        constraint,
        g_ob,
        tau_a,
        tau_b,
        ratio: h.norm(),
        phase_deg: h.arg().to_degrees(),
        miss,
        hits: miss <= HIT_TOLERANCE,
    }
}

/// `g_ob` from 0 to 1 in steps of 0.01, ordered by distance from 0.7 (then lower first).
fn g_ob_nearest_paper_first() -> Vec<f64> {
    let mut g: Vec<i32> = (0..=100).collect();
    g.sort_by_key(|k| ((k - 70).abs(), *k));
    g.into_iter().map(|k| f64::from(k) / 100.0).collect()
}

/// The setting closest to `figure` under `constraint`.
pub fn fit(figure: &Figure, constraint: Constraint) -> Fit {
    match constraint {
        Constraint::PaperGob => fit_at(figure, constraint, PAPER_G_OB, false),
        Constraint::FreeGob => {
            let mut best: Option<Fit> = None;
            for g in g_ob_nearest_paper_first() {
                let f = fit_at(figure, constraint, g, false);
                if f.hits {
                    return f;
                }
                if best.is_none_or(|b| f.miss < b.miss) {
                    best = Some(f);
                }
            }
            best.expect("at least one g_ob")
        }
        Constraint::EqualTaus => g_ob_nearest_paper_first()
            .into_iter()
            .map(|g| fit_at(figure, constraint, g, true))
            .min_by(|a, b| a.miss.total_cmp(&b.miss))
            .expect("at least one g_ob"),
    }
}

/// Every figure under every constraint: untuned first, in [`Constraint::ALL`] order.
pub fn fits() -> Vec<Fit> {
    [UNTUNED, TUNED]
        .iter()
        .flat_map(|f| Constraint::ALL.map(|c| fit(f, c)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ideal_estimate_is_eq_8_of_eq_16() {
        // at DC both filters are 1, so the fused estimate is exact for any weight
        let h = ideal_estimate(0.3, 1e-3, 2e-3, 0.0);
        assert!((h - 1.0).norm() < 1e-12);
        // g_ob = 1 is G_LA alone: (2τs + 1)/(τs + 1)² at τω = 1 is (1 + 2j)/(2j) = 1 − 0.5j
        let w = 2.0 * std::f64::consts::PI * FREQ_HZ;
        let h = ideal_estimate(1.0, 1.0 / w, 5e-3, FREQ_HZ);
        assert!((h - Complex64::new(1.0, -0.5)).norm() < 1e-12, "{h}");
    }

    #[test]
    fn round3_keeps_three_significant_digits() {
        assert_eq!(round3(7.5681e-3), 7.57e-3);
        assert_eq!(round3(3.2090e-4), 3.21e-4);
    }

    #[test]
    fn free_g_ob_search_starts_at_the_papers_weight() {
        let g = g_ob_nearest_paper_first();
        assert_eq!(&g[..3], &[0.7, 0.69, 0.71]);
        assert_eq!(g.len(), 101);
    }
}
