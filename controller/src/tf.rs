//! Rational transfer functions with fixed-capacity polynomials (f64, off the loop).
//!
//! Used for the continuous models (`s`) and, in [`crate::analysis`], for discrete ones (`z`).
//! Coefficients are stored in ascending powers: `c[0] + c[1] x + c[2] x² + ...`.

use num_complex::Complex64;

/// Largest polynomial degree + 1 a [`Poly`] can hold.
pub const POLY_CAP: usize = 32;

/// A real polynomial of degree `< POLY_CAP`, ascending powers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poly {
    c: [f64; POLY_CAP],
    len: usize,
}

impl Poly {
    /// The zero polynomial.
    pub const ZERO: Self = Self {
        c: [0.0; POLY_CAP],
        len: 0,
    };

    /// From coefficients in ascending powers. Panics if longer than [`POLY_CAP`]
    /// (a programming error in model code, never reached from the loop).
    pub fn new(coeffs: &[f64]) -> Self {
        assert!(coeffs.len() <= POLY_CAP, "polynomial too long");
        let mut c = [0.0; POLY_CAP];
        c[..coeffs.len()].copy_from_slice(coeffs);
        let mut p = Self {
            c,
            len: coeffs.len(),
        };
        p.trim();
        p
    }

    /// The constant polynomial `k`.
    pub fn constant(k: f64) -> Self {
        Self::new(&[k])
    }

    fn trim(&mut self) {
        while self.len > 0 && self.c[self.len - 1] == 0.0 {
            self.len -= 1;
        }
    }

    /// Coefficients in ascending powers (no trailing zeros).
    pub fn coeffs(&self) -> &[f64] {
        &self.c[..self.len]
    }

    /// Degree (`None` for the zero polynomial).
    pub fn degree(&self) -> Option<usize> {
        self.len.checked_sub(1)
    }

    /// Product.
    pub fn mul(&self, o: &Self) -> Self {
        if self.len == 0 || o.len == 0 {
            return Self::ZERO;
        }
        assert!(
            self.len + o.len - 1 <= POLY_CAP,
            "polynomial product too long"
        );
        let mut c = [0.0; POLY_CAP];
        for (i, a) in self.coeffs().iter().enumerate() {
            for (j, b) in o.coeffs().iter().enumerate() {
                c[i + j] += a * b;
            }
        }
        let mut p = Self {
            c,
            len: self.len + o.len - 1,
        };
        p.trim();
        p
    }

    /// Sum.
    pub fn add(&self, o: &Self) -> Self {
        let mut c = [0.0; POLY_CAP];
        let len = self.len.max(o.len);
        for (k, ck) in c.iter_mut().enumerate().take(len) {
            *ck = self.c[k] + o.c[k];
        }
        let mut p = Self { c, len };
        p.trim();
        p
    }

    /// Scaled by `k`.
    pub fn scale(&self, k: f64) -> Self {
        let mut p = *self;
        for c in &mut p.c[..p.len] {
            *c *= k;
        }
        p.trim();
        p
    }

    /// Value at a complex point (Horner).
    pub fn eval(&self, x: Complex64) -> Complex64 {
        let mut acc = Complex64::new(0.0, 0.0);
        for &c in self.coeffs().iter().rev() {
            acc = acc * x + c;
        }
        acc
    }

    /// True if every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.coeffs().iter().all(|c| c.is_finite())
    }
}

/// A rational transfer function `num / den`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tf {
    /// Numerator.
    pub num: Poly,
    /// Denominator.
    pub den: Poly,
}

impl Tf {
    /// From numerator and denominator coefficients, ascending powers.
    pub fn new(num: &[f64], den: &[f64]) -> Self {
        Self {
            num: Poly::new(num),
            den: Poly::new(den),
        }
    }

    /// The constant gain `k`.
    pub fn gain(k: f64) -> Self {
        Self::new(&[k], &[1.0])
    }

    /// Series connection `self * o`.
    pub fn series(&self, o: &Self) -> Self {
        Self {
            num: self.num.mul(&o.num),
            den: self.den.mul(&o.den),
        }
    }

    /// Parallel connection `self + o`.
    pub fn parallel(&self, o: &Self) -> Self {
        Self {
            num: self.num.mul(&o.den).add(&o.num.mul(&self.den)),
            den: self.den.mul(&o.den),
        }
    }

    /// Inverse `den / num`.
    pub fn inverse(&self) -> Self {
        Self {
            num: self.den,
            den: self.num,
        }
    }

    /// Scaled by `k`.
    pub fn scale(&self, k: f64) -> Self {
        Self {
            num: self.num.scale(k),
            den: self.den,
        }
    }

    /// Value at a complex point.
    pub fn eval(&self, x: Complex64) -> Complex64 {
        self.num.eval(x) / self.den.eval(x)
    }

    /// Continuous frequency response at `w` rad/s (`s = jw`).
    pub fn freq(&self, w: f64) -> Complex64 {
        self.eval(Complex64::new(0.0, w))
    }

    /// Relative degree `deg den - deg num` (negative: improper).
    pub fn relative_degree(&self) -> isize {
        self.den.degree().unwrap_or(0) as isize - self.num.degree().unwrap_or(0) as isize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poly_arithmetic() {
        let a = Poly::new(&[1.0, 1.0]); // 1 + x
        let b = Poly::new(&[-1.0, 1.0]); // -1 + x
        assert_eq!(a.mul(&b).coeffs(), &[-1.0, 0.0, 1.0]);
        assert_eq!(a.add(&b).coeffs(), &[0.0, 2.0]);
        assert_eq!(a.add(&b.scale(-1.0)).coeffs(), &[2.0]);
        assert_eq!(a.mul(&b).eval(Complex64::new(2.0, 0.0)).re, 3.0);
    }

    #[test]
    fn tf_connections() {
        let g = Tf::new(&[1.0], &[1.0, 1.0]); // 1/(s+1)
        let s1 = g.series(&g.inverse());
        let v = s1.freq(3.0);
        assert!((v.re - 1.0).abs() < 1e-12 && v.im.abs() < 1e-12);
        let p = g.parallel(&g).freq(0.0);
        assert!((p.re - 2.0).abs() < 1e-12);
        assert_eq!(Tf::new(&[1.0, 1.0], &[1.0, 0.0, 1.0]).relative_degree(), 1);
    }
}
