//! Pole radius by the Schur-Cohn test: whether every root of a polynomial lies inside a circle
//! of radius `ρ`, in `O(n²)` real operations and no iteration to converge, so the node's guard
//! does a bounded, small amount of f64 work per poll (root finding, `analysis::roots`, takes
//! hundreds of iterations on the loop's clustered poles: tens of milliseconds on the target).

use crate::tf::{POLY_CAP, Poly};

/// Whether every root of `p` lies strictly inside `|z| < rho`: the Schur-Cohn recursion on
/// `p(rho z)`. A polynomial with a zero leading coefficient has no roots to judge: `false`.
pub fn roots_inside(p: &Poly, rho: f64) -> bool {
    let Some(n) = p.degree() else { return false };
    let mut c = [0.0f64; POLY_CAP];
    let mut scale = 1.0;
    for (k, v) in p.coeffs()[..=n].iter().enumerate() {
        c[k] = v * scale;
        if k < n {
            scale *= rho;
        }
    }
    let mut k = n;
    while k > 0 {
        let (c0, ck) = (c[0], c[k]);
        if c0.abs() >= ck.abs() || c0.is_nan() || ck.is_nan() {
            return false;
        }
        // T p(z) = (c_k p(z) - c_0 p*(z)) / z, normalised to a monic leading coefficient
        let lead = ck * ck - c0 * c0;
        let mut next = [0.0f64; POLY_CAP];
        for (i, e) in next.iter_mut().enumerate().take(k) {
            *e = (ck * c[i + 1] - c0 * c[k - 1 - i]) / lead;
        }
        c = next;
        k -= 1;
    }
    true
}

/// The largest root magnitude of `p`, to within `(hi - lo) / 2^steps`, by bisection on
/// [`roots_inside`]: at most `lo` or `hi` when it lies outside `[lo, hi]`.
pub fn radius(p: &Poly, mut lo: f64, mut hi: f64, steps: u32) -> f64 {
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        if roots_inside(p, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::roots::spectral_radius;

    #[test]
    fn agrees_with_the_roots() {
        // (z - 0.5)(z + 0.9)(z² - 1.6 z + 0.8): |complex pair| = sqrt(0.8) = 0.894
        let p = Poly::new(&[-0.5, 1.0])
            .mul(&Poly::new(&[0.9, 1.0]))
            .mul(&Poly::new(&[0.8, -1.6, 1.0]));
        assert!(roots_inside(&p, 0.91));
        assert!(!roots_inside(&p, 0.899));
        assert!((radius(&p, 0.0, 2.0, 40) - 0.9).abs() < 1e-9);
        assert!((radius(&p, 0.0, 2.0, 40) - spectral_radius(&p)).abs() < 1e-9);
        // a root outside
        let q = p.mul(&Poly::new(&[-1.01, 1.0]));
        assert!(!roots_inside(&q, 1.0));
        assert!((radius(&q, 0.0, 2.0, 40) - 1.01).abs() < 1e-9);
    }
}
