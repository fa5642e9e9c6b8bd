//! Signal measures: least-squares sinusoid fit and peak-to-peak.

use nalgebra::{Matrix3, Vector3};
use num_complex::Complex64;

/// Least-squares fit of `c + a sin(wt) + b cos(wt)` to `(t, y)`; returns the phasor
/// `A e^{jφ}` with `y ≈ c + A sin(wt + φ)` (zero when the samples cannot determine it).
pub fn fit_sine(t: &[f64], y: &[f64], freq_hz: f64) -> Complex64 {
    let w = 2.0 * std::f64::consts::PI * freq_hz;
    // normal equations of the 3-parameter model, solved by Cholesky (they are symmetric and,
    // for samples spanning more than a few degrees of phase, positive definite)
    let mut m = Matrix3::zeros();
    let mut r = Vector3::zeros();
    for (&tk, &yk) in t.iter().zip(y) {
        let phi = Vector3::new((w * tk).sin(), (w * tk).cos(), 1.0);
        r += phi * yk;
        m += phi * phi.transpose();
    }
    let x = m.cholesky().map_or_else(Vector3::zeros, |c| c.solve(&r));
    // a sin + b cos = A sin(wt + φ), A e^{jφ} = a + j b
    Complex64::new(x[0], x[1])
}

/// Peak-to-peak of `y` (0 for an empty slice).
pub fn peak_to_peak(y: &[f64]) -> f64 {
    let (lo, hi) = y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if y.is_empty() { 0.0 } else { hi - lo }
}

/// Mean and sample standard deviation.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = if x.len() > 1 {
        x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_amplitude_and_phase() {
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 1e-4).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| 0.3 + 1.7 * (2.0 * std::f64::consts::PI * 80.0 * t - 0.6).sin())
            .collect();
        let p = fit_sine(&t, &y, 80.0);
        assert!((p.norm() - 1.7).abs() < 1e-9);
        assert!((p.arg() + 0.6).abs() < 1e-9);
        assert!((peak_to_peak(&y) - 3.4).abs() < 1e-3);
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert_eq!((m, s), (2.0, 1.0));
    }

    #[test]
    fn a_degenerate_fit_is_zero() {
        // every sample at the same phase: sin, cos and the constant are not separable
        let t = [0.0, 0.01, 0.02];
        assert_eq!(
            fit_sine(&t, &[1.0, 1.0, 1.0], 100.0),
            Complex64::new(0.0, 0.0)
        );
        assert_eq!(fit_sine(&[], &[], 50.0), Complex64::new(0.0, 0.0));
    }
}
