//! Polynomial roots (Aberth-Ehrlich), for closed-loop pole locations.

use crate::tf::{POLY_CAP, Poly};
use num_complex::Complex64;

/// The roots of `p` (degree `n` gives `n` roots in `out[..n]`), returned with their count.
/// Repeated roots come out with reduced accuracy (about `eps^(1/multiplicity)`), enough to
/// decide stability with a margin.
pub fn roots(p: &Poly, out: &mut [Complex64; POLY_CAP]) -> usize {
    let c = p.coeffs();
    let Some(n) = p.degree() else { return 0 };
    // strip roots at zero
    let lead = c[n];
    let mut zeros = 0;
    while zeros < n && c[zeros] == 0.0 {
        out[zeros] = Complex64::new(0.0, 0.0);
        zeros += 1;
    }
    let m = n - zeros;
    if m == 0 {
        return n;
    }
    let a: [f64; POLY_CAP] =
        core::array::from_fn(|k| if k <= m { c[k + zeros] / lead } else { 0.0 });
    // Cauchy bound for the initial circle
    let r = 1.0 + a[..m].iter().fold(0.0_f64, |acc, v| acc.max(v.abs()));
    let mut z = [Complex64::new(0.0, 0.0); POLY_CAP];
    for (k, zk) in z.iter_mut().enumerate().take(m) {
        let th = 2.0 * core::f64::consts::PI * k as f64 / m as f64 + 0.4;
        *zk = Complex64::from_polar(0.5 * r, th);
    }
    let eval = |x: Complex64| {
        let mut pv = Complex64::new(1.0, 0.0);
        let mut dv = Complex64::new(0.0, 0.0);
        for k in (0..m).rev() {
            dv = dv * x + pv;
            pv = pv * x + a[k];
        }
        (pv, dv)
    };
    for _ in 0..500 {
        let mut moved = 0.0_f64;
        for k in 0..m {
            let (pv, dv) = eval(z[k]);
            if pv.norm() == 0.0 {
                continue;
            }
            let ratio = pv / dv;
            let mut s = Complex64::new(0.0, 0.0);
            for j in 0..m {
                if j != k {
                    s += 1.0 / (z[k] - z[j]);
                }
            }
            let w = ratio / (1.0 - ratio * s);
            if w.is_finite() {
                z[k] -= w;
                moved = moved.max(w.norm() / (1.0 + z[k].norm()));
            }
        }
        if moved < 1e-14 {
            break;
        }
    }
    out[zeros..n].copy_from_slice(&z[..m]);
    n
}

/// Largest root magnitude of `p` (1.0 or more: unstable as a discrete characteristic polynomial).
pub fn spectral_radius(p: &Poly) -> f64 {
    let mut r = [Complex64::new(0.0, 0.0); POLY_CAP];
    let n = roots(p, &mut r);
    r[..n].iter().fold(0.0, |acc, z| acc.max(z.norm()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_known_roots() {
        // (z - 0.5)(z + 0.25)(z² + 1) = ...
        let p = Poly::new(&[-0.5, 1.0])
            .mul(&Poly::new(&[0.25, 1.0]))
            .mul(&Poly::new(&[1.0, 0.0, 1.0]));
        let mut r = [Complex64::new(0.0, 0.0); POLY_CAP];
        let n = roots(&p, &mut r);
        assert_eq!(n, 4);
        for want in [
            Complex64::new(0.5, 0.0),
            Complex64::new(-0.25, 0.0),
            Complex64::new(0.0, 1.0),
        ] {
            assert!(r[..n].iter().any(|z| (z - want).norm() < 1e-9), "{want}");
        }
        assert!((spectral_radius(&p) - 1.0).abs() < 1e-9);
        // quadruple root
        let q = Poly::new(&[-0.7, 1.0]);
        let q4 = q.mul(&q).mul(&q).mul(&q);
        assert!((spectral_radius(&q4) - 0.7).abs() < 1e-3);
    }
}
