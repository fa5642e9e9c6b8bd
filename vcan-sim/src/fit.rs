//! Signal measures: least-squares sinusoid fit and peak-to-peak.

use num_complex::Complex64;

/// Least-squares fit of `c + a sin(wt) + b cos(wt)` to `(t, y)`; returns the phasor
/// `A e^{jφ}` with `y ≈ c + A sin(wt + φ)`.
pub fn fit_sine(t: &[f64], y: &[f64], freq_hz: f64) -> Complex64 {
    let w = 2.0 * std::f64::consts::PI * freq_hz;
    // normal equations of the 3-parameter model
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for (&tk, &yk) in t.iter().zip(y) {
        let phi = [(w * tk).sin(), (w * tk).cos(), 1.0];
        for i in 0..3 {
            r[i] += phi[i] * yk;
            for j in 0..3 {
                m[i][j] += phi[i] * phi[j];
            }
        }
    }
    let x = solve3(m, r);
    // a sin + b cos = A sin(wt + φ), A e^{jφ} = a + j b
    Complex64::new(x[0], x[1])
}

fn solve3(mut m: [[f64; 3]; 3], mut r: [f64; 3]) -> [f64; 3] {
    for c in 0..3 {
        let p = (c..3)
            .max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))
            .unwrap_or(c);
        m.swap(c, p);
        r.swap(c, p);
        let d = m[c][c];
        if d == 0.0 {
            return [0.0; 3];
        }
        for row in 0..3 {
            if row != c {
                let f = m[row][c] / d;
                let pivot = m[c];
                for (x, p) in m[row].iter_mut().zip(pivot) {
                    *x -= f * p;
                }
                r[row] -= f * r[c];
            }
        }
    }
    [r[0] / m[0][0], r[1] / m[1][1], r[2] / m[2][2]]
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
}
