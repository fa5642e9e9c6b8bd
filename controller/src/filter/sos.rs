//! Cascades of second-order sections.

use super::{Biquad, Df1};
use num_complex::Complex64;

/// `N` second-order sections in series (coefficients only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sos<const N: usize> {
    stages: [Biquad; N],
}

/// The state of an [`Sos`]: one [`Df1`] per section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SosState<const N: usize> {
    stages: [Df1; N],
}

impl<const N: usize> Default for SosState<N> {
    fn default() -> Self {
        Self::ZERO
    }
}

impl<const N: usize> SosState<N> {
    /// Zero state.
    pub const ZERO: Self = Self {
        stages: [Df1::ZERO; N],
    };

    /// True if every stored value is finite.
    pub fn is_finite(&self) -> bool {
        self.stages.iter().all(Df1::is_finite)
    }
}

impl<const N: usize> Sos<N> {
    /// From sections, applied first to last.
    pub const fn new(stages: [Biquad; N]) -> Self {
        Self { stages }
    }

    /// The sections.
    pub fn stages(&self) -> &[Biquad; N] {
        &self.stages
    }

    /// One step through all sections. Never fails.
    #[inline]
    pub fn process(&self, s: &mut SosState<N>, x: f32) -> f32 {
        let mut y = x;
        for (q, st) in self.stages.iter().zip(s.stages.iter_mut()) {
            y = q.process(st, y);
        }
        y
    }

    /// The cascade as a ratio of polynomials in `z`.
    pub fn tf_z(&self) -> crate::tf::Tf {
        self.stages
            .iter()
            .fold(crate::tf::Tf::gain(1.0), |acc, q| acc.series(&q.tf_z()))
    }

    /// DC gain.
    pub fn dc_gain(&self) -> f64 {
        self.stages.iter().map(Biquad::dc_gain).product()
    }

    /// State at rest for constant input `x`: each section at rest for its input, the previous
    /// section's output. f32 multiplies only (the gains were computed when the sections were
    /// built): the loop calls it.
    #[inline]
    pub fn steady_state(&self, x: f32) -> SosState<N> {
        let mut s = SosState::ZERO;
        let mut v = x;
        for (q, st) in self.stages.iter().zip(s.stages.iter_mut()) {
            *st = q.steady_state(v);
            v *= q.dc();
        }
        s
    }

    /// Frequency response at `w` rad/s, sample period `t`.
    pub fn response(&self, w: f64, t: f64) -> Complex64 {
        self.stages
            .iter()
            .fold(Complex64::new(1.0, 0.0), |acc, q| acc * q.response(w, t))
    }
}

#[cfg(test)]
mod tests {
    use super::super::SAMPLE_PERIOD as T;
    use super::*;

    fn two() -> Sos<2> {
        Sos::new([
            Biquad::tustin([1.0, 1.2e-3, 0.0], [1.0, 6e-4, 9e-8], T, None).unwrap(),
            Biquad::tustin([1.0, 0.0, 0.0], [1.0, 6e-4, 9e-8], T, Some(3333.0)).unwrap(),
        ])
    }

    #[test]
    fn cascade_equals_stages_in_turn() {
        let sos = two();
        let mut s = SosState::ZERO;
        let (mut a, mut b) = (Df1::ZERO, Df1::ZERO);
        for k in 0..500 {
            let x = libm::sinf(k as f32 * 0.07) + if k > 100 { 0.5 } else { 0.0 };
            let y = sos.process(&mut s, x);
            let y2 = sos.stages()[1].process(&mut b, sos.stages()[0].process(&mut a, x));
            assert_eq!(y, y2);
        }
        let w = 2000.0;
        let r = sos.stages()[0].response(w, T) * sos.stages()[1].response(w, T);
        assert!((sos.response(w, T) - r).norm() < 1e-12);
    }

    #[test]
    fn steady_state_is_at_rest() {
        let sos = two();
        let mut s = sos.steady_state(0.25);
        let y0 = sos.process(&mut s, 0.25);
        for _ in 0..10 {
            assert!((sos.process(&mut s, 0.25) - y0).abs() < 1e-6);
        }
        assert!((f64::from(y0) - 0.25 * sos.dc_gain()).abs() < 1e-6);
    }
}
