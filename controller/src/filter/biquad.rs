//! One second-order section and its direct-form-I state.

use super::FilterError;
use num_complex::Complex64;

/// Coefficients of one second-order section,
/// `H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)`, f32 as the loop runs them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// `[b0, b1, b2, a1, a2]`.
    ba: [f32; 5],
    /// DC gain `H(1)`, computed (in f64) when the section is built, so starting the section at
    /// rest in the loop is one f32 multiply, not f64 arithmetic with a division.
    dc: f32,
}

/// Direct-form-I state of one section: the last two inputs and outputs.
///
/// DF1 keeps the signal history itself (not a mix of coefficients and signals as DF2T does), so a
/// coefficient swap between two steps continues from the true recent past.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Df1 {
    x: [f32; 2],
    y: [f32; 2],
}

impl Df1 {
    /// Zero state.
    pub const ZERO: Self = Self {
        x: [0.0; 2],
        y: [0.0; 2],
    };

    /// True if every stored value is finite.
    pub fn is_finite(&self) -> bool {
        self.x.iter().chain(self.y.iter()).all(|v| v.is_finite())
    }

    /// The last output.
    pub fn last_output(&self) -> f32 {
        self.y[0]
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn degree(p: &[f64; 3]) -> Option<usize> {
    (0..3).rev().find(|&k| p[k] != 0.0)
}

/// Continuous denominator of degree <= 2 has all roots in the open left half plane.
fn hurwitz(a: &[f64; 3]) -> bool {
    match degree(a) {
        None => false,
        Some(0) => true,
        Some(1) => a[0] * a[1] > 0.0,
        Some(_) => a[0] * a[2] > 0.0 && a[1] * a[2] > 0.0,
    }
}

impl Biquad {
    /// The identity section.
    pub const IDENTITY: Self = Self {
        ba: [1.0, 0.0, 0.0, 0.0, 0.0],
        dc: 1.0,
    };

    /// A pure gain.
    pub fn gain(k: f32) -> Result<Self, FilterError> {
        if !k.is_finite() {
            return Err(FilterError::NonFinite);
        }
        Ok(Self::from_normalised([k, 0.0, 0.0, 0.0, 0.0]))
    }

    /// From discrete coefficients `b = [b0, b1, b2]`, `a = [a0, a1, a2]` (normalised by `a0`).
    /// Refuses non-finite values, `a0 = 0`, and poles on or outside the unit circle.
    pub fn from_coefficients(b: [f64; 3], a: [f64; 3]) -> Result<Self, FilterError> {
        if !finite(&b) || !finite(&a) {
            return Err(FilterError::NonFinite);
        }
        if a[0] == 0.0 {
            return Err(FilterError::Unrealisable);
        }
        let (a1, a2) = (a[1] / a[0], a[2] / a[0]);
        // Jury test for z² + a1 z + a2.
        if !(a2.abs() < 1.0 && a1.abs() < 1.0 + a2) {
            return Err(FilterError::Unstable);
        }
        let ba = [b[0] / a[0], b[1] / a[0], b[2] / a[0], a1, a2].map(|v| v as f32);
        if ba.iter().any(|v| !v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        Ok(Self::from_normalised(ba))
    }

    /// The section for normalised f32 coefficients (already checked), with its DC gain.
    fn from_normalised(ba: [f32; 5]) -> Self {
        let [b0, b1, b2, a1, a2] = ba.map(f64::from);
        // Stable sections (Jury) have 1 + a1 + a2 > 0, so the gain is finite.
        let dc = ((b0 + b1 + b2) / (1.0 + a1 + a2)) as f32;
        Self { ba, dc }
    }

    /// Tustin (bilinear) discretisation of the continuous section
    /// `(n0 + n1 s + n2 s²) / (d0 + d1 s + d2 s²)` (ascending powers) at sample period `t`.
    ///
    /// With `prewarp = Some(w0)` (rad/s) the discrete response equals the continuous one
    /// exactly at `w0` (`s = w0 / tan(w0 t / 2) · (z - 1)/(z + 1)`); DC is exact either way.
    /// Errors: non-finite input, `t <= 0` or `w0` outside `(0, π/t)`, an improper or vanishing
    /// section, a denominator with a root in the closed right half plane.
    pub fn tustin(
        num: [f64; 3],
        den: [f64; 3],
        t: f64,
        prewarp: Option<f64>,
    ) -> Result<Self, FilterError> {
        if !finite(&num) || !finite(&den) || !t.is_finite() {
            return Err(FilterError::NonFinite);
        }
        if t <= 0.0 {
            return Err(FilterError::OutOfRange);
        }
        let c = match prewarp {
            None => 2.0 / t,
            Some(w0) if !w0.is_finite() => return Err(FilterError::NonFinite),
            Some(w0) if w0 <= 0.0 || w0 * t >= core::f64::consts::PI => {
                return Err(FilterError::OutOfRange);
            }
            Some(w0) => w0 / libm::tan(w0 * t / 2.0),
        };
        let dd = degree(&den).ok_or(FilterError::Unrealisable)?;
        if degree(&num).is_some_and(|dn| dn > dd) {
            return Err(FilterError::Unrealisable);
        }
        if !hurwitz(&den) {
            return Err(FilterError::Unstable);
        }
        if dd <= 1 {
            // First order: p(s) with s = c (z-1)/(z+1), times (z+1): coefficients of z¹, z⁰.
            // (Multiplying by (z+1)² would add a cancelling pole at z = -1, on the unit circle.)
            let map1 = |p: &[f64; 3]| [p[1] * c + p[0], p[0] - p[1] * c, 0.0];
            return Self::from_coefficients(map1(&num), map1(&den));
        }
        // p(s) with s = c (z-1)/(z+1), times (z+1)²: coefficients of z², z¹, z⁰.
        let map = |p: &[f64; 3]| {
            let c2 = p[2] * c * c;
            let c1 = p[1] * c;
            [c2 + c1 + p[0], 2.0 * (p[0] - c2), c2 - c1 + p[0]]
        };
        Self::from_coefficients(map(&num), map(&den))
    }

    /// Coefficients `[b0, b1, b2, a1, a2]`.
    pub fn ba(&self) -> [f32; 5] {
        self.ba
    }

    /// One step: DF1, five multiplies. Never fails.
    #[inline]
    pub fn process(&self, s: &mut Df1, x: f32) -> f32 {
        let [b0, b1, b2, a1, a2] = self.ba;
        let y = b0 * x + b1 * s.x[0] + b2 * s.x[1] - a1 * s.y[0] - a2 * s.y[1];
        s.x = [x, s.x[0]];
        s.y = [y, s.y[0]];
        y
    }

    /// The section as a ratio of polynomials in `z` (first-order sections without the common
    /// factor `z`).
    pub fn tf_z(&self) -> crate::tf::Tf {
        let [b0, b1, b2, a1, a2] = self.ba.map(f64::from);
        if b2 == 0.0 && a2 == 0.0 {
            crate::tf::Tf::new(&[b1, b0], &[a1, 1.0])
        } else {
            crate::tf::Tf::new(&[b2, b1, b0], &[a2, a1, 1.0])
        }
    }

    /// DC gain `H(1)` in f64, from the coefficients (analysis; the loop uses [`Biquad::dc`]).
    pub fn dc_gain(&self) -> f64 {
        let [b0, b1, b2, a1, a2] = self.ba.map(f64::from);
        (b0 + b1 + b2) / (1.0 + a1 + a2)
    }

    /// DC gain `H(1)` as the loop uses it: f32, computed when the section was built.
    pub fn dc(&self) -> f32 {
        self.dc
    }

    /// A state at rest with constant input `x` (output `dc · x`): initialises the section
    /// consistently instead of from zero. One f32 multiply: the loop calls it.
    #[inline]
    pub fn steady_state(&self, x: f32) -> Df1 {
        let y = self.dc * x;
        Df1 {
            x: [x, x],
            y: [y, y],
        }
    }

    /// Frequency response at `w` rad/s for sample period `t` (`z = e^{jwt}`), f64.
    pub fn response(&self, w: f64, t: f64) -> Complex64 {
        let [b0, b1, b2, a1, a2] = self.ba.map(f64::from);
        let zi = Complex64::from_polar(1.0, -w * t);
        let zi2 = zi * zi;
        (b0 + zi * b1 + zi2 * b2) / (1.0 + zi * a1 + zi2 * a2)
    }
}

#[cfg(test)]
mod tests {
    use super::super::SAMPLE_PERIOD as T;
    use super::*;
    use crate::tf::Tf;

    fn db(x: f64) -> f64 {
        20.0 * libm::log10(x)
    }

    #[test]
    fn hand_derived_first_order_lowpass() {
        // 1/(tau s + 1), tau = 3e-4, T = 1e-4: c = 2e4, c tau = 6.
        // num (z+1) -> [1, 1], den 6(z-1) + (z+1) = 7z - 5 -> b = [1, 1]/7, a1 = -5/7.
        let q = Biquad::tustin([1.0, 0.0, 0.0], [1.0, 3e-4, 0.0], T, None).unwrap();
        let [b0, b1, b2, a1, a2] = q.ba();
        let ulp = 4.0 * f32::EPSILON;
        assert!((b0 - 1.0 / 7.0).abs() <= ulp);
        assert!((b1 - 1.0 / 7.0).abs() <= ulp);
        assert!((a1 + 5.0 / 7.0).abs() <= ulp);
        assert_eq!((b2, a2), (0.0, 0.0));
    }

    #[test]
    fn hand_derived_second_order() {
        // (2 tau s + 1)/(tau s + 1)², tau = 3e-4: c tau = 6.
        // num: z²: 12+1 = 13, z: 2(1) = 2, 1: -12+1 = -11
        // den: z²: 36+12+1 = 49, z: 2(1-36) = -70, 1: 36-12+1 = 25
        let q = Biquad::tustin([1.0, 6e-4, 0.0], [1.0, 6e-4, 9e-8], T, None).unwrap();
        let want = [
            13.0 / 49.0,
            2.0 / 49.0,
            -11.0 / 49.0,
            -70.0 / 49.0,
            25.0 / 49.0,
        ];
        for (g, w) in q.ba().iter().zip(want) {
            assert!(
                (f64::from(*g) - w).abs() <= 4.0 * f64::from(f32::EPSILON),
                "{g} vs {w}"
            );
        }
    }

    #[test]
    fn matches_continuous_response() {
        let tau = 3e-4;
        let num = [1.0, 2.0 * tau, 0.0];
        let den = [1.0, 2.0 * tau, tau * tau];
        let cont = Tf::new(&num, &den);
        let w0 = 1.0 / tau;
        let q = Biquad::tustin(num, den, T, Some(w0)).unwrap();
        assert!((q.dc_gain() - 1.0).abs() < 1e-6);
        let c = w0 / libm::tan(w0 * T / 2.0);
        for hz in [5.0, 80.0, 300.0, 530.5, 1000.0, 3000.0] {
            let w = 2.0 * core::f64::consts::PI * hz;
            let hd = q.response(w, T);
            // Tustin maps w to c tan(wT/2): exact there (up to f32 coefficients)
            let hw = cont.freq(c * libm::tan(w * T / 2.0));
            assert!((hd - hw).norm() < 2e-5 * hw.norm(), "{hz} Hz: {hd} vs {hw}");
            // and close to the continuous response itself below the corner
            if hz <= 530.5 {
                let hc = cont.freq(w);
                let dmag = (db(hd.norm()) - db(hc.norm())).abs();
                let dph = (hd / hc).arg().to_degrees().abs();
                assert!(dmag < 0.05 && dph < 0.5, "{hz} Hz: {dmag} dB, {dph} deg");
            }
        }
        // exact at the prewarp frequency
        let hd = q.response(w0, T);
        let hc = cont.freq(w0);
        assert!((hd - hc).norm() < 1e-5, "{hd} vs {hc}");
    }

    #[test]
    fn step_settles_to_dc_gain() {
        let q = Biquad::tustin([2.0, 0.0, 0.0], [1.0, 1e-3, 0.0], T, None).unwrap();
        let mut s = Df1::ZERO;
        let mut y = 0.0;
        for _ in 0..1000 {
            y = q.process(&mut s, 1.5);
        }
        assert!((y - 3.0).abs() < 1e-5);
        let ss = q.steady_state(1.5);
        let mut s2 = ss;
        assert!((q.process(&mut s2, 1.5) - 3.0).abs() < 1e-5);
    }

    #[test]
    fn every_constructor_starts_at_rest() {
        // The DC gain the loop uses is built with the coefficients: a section started at rest
        // must stay there, whichever constructor made it.
        let sections = [
            Biquad::IDENTITY,
            Biquad::gain(-2.5).unwrap(),
            Biquad::from_coefficients([0.2, 0.1, 0.05], [1.0, -1.2, 0.5]).unwrap(),
            Biquad::tustin([1.0, 6e-4, 0.0], [1.0, 6e-4, 9e-8], T, Some(3333.0)).unwrap(),
            Biquad::tustin([-892.0, 0.0, 0.08], [1.0, 6e-4, 9e-8], T, None).unwrap(),
        ];
        for q in sections {
            assert_eq!(q.dc(), q.dc_gain() as f32, "{q:?}");
            let x = 0.37;
            let mut s = q.steady_state(x);
            let y = q.process(&mut s, x);
            let want = q.dc() * x;
            // the DF1 sum's own rounding (large, cancelling coefficients in the second case)
            let [b0, b1, b2, a1, a2] = q.ba().map(f32::abs);
            let tol = 8.0 * f32::EPSILON * ((b0 + b1 + b2) * x + (1.0 + a1 + a2) * want.abs());
            assert!((y - want).abs() <= tol, "{q:?}: {y} vs {want}");
        }
    }

    #[test]
    fn builders_refuse_bad_input() {
        use FilterError::*;
        let ok = [1.0, 0.0, 0.0];
        let den = [1.0, 1e-3, 0.0];
        assert_eq!(
            Biquad::tustin([f64::NAN, 0.0, 0.0], den, T, None),
            Err(NonFinite)
        );
        assert_eq!(Biquad::tustin(ok, den, f64::INFINITY, None), Err(NonFinite));
        assert_eq!(Biquad::tustin(ok, den, -T, None), Err(OutOfRange));
        assert_eq!(Biquad::tustin(ok, den, T, Some(40_000.0)), Err(OutOfRange));
        assert_eq!(Biquad::tustin(ok, den, T, Some(0.0)), Err(OutOfRange));
        assert_eq!(
            Biquad::tustin([0.0, 0.0, 1.0], den, T, None),
            Err(Unrealisable)
        );
        assert_eq!(Biquad::tustin(ok, [0.0; 3], T, None), Err(Unrealisable));
        assert_eq!(
            Biquad::tustin(ok, [-1.0, 1e-3, 0.0], T, None),
            Err(Unstable)
        );
        assert_eq!(Biquad::tustin(ok, [1.0, 0.0, 1e-6], T, None), Err(Unstable));
        assert_eq!(
            Biquad::from_coefficients(ok, [1.0, -2.0, 1.0]),
            Err(Unstable)
        );
        assert_eq!(Biquad::gain(f32::NAN), Err(NonFinite));
    }
}
