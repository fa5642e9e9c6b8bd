//! DOB A, DOB B and the fusion of eq. 8.
//!
//! Both observers estimate the disturbance `d` referred to the amplifier input, in volts (the
//! paper's lumped `d`: the plant sees `u_applied + d`):
//! - DOB A (current channel): `d1 = G_w⁻¹ G_LA · i - G_LA · u_applied` (eq. 7, first line).
//!   `G_w⁻¹ G_LA = (s + w_pz)(2 τa s + 1) / (k_wz w_pz (τa s + 1)²)` is one biproper section.
//! - DOB B (displacement channel): `d2 = G_n⁻¹ G_LB · z - G_LB · u_applied` (eq. 7, second line).
//!   `G_n⁻¹ G_LB = (m s² - Kxz)(s + w_pz)(4 τb s + 1) / (Kiz k_wz w_pz (τb s + 1)⁴)`, two
//!   biproper sections; `G_LB` two more.
//! - Fusion: `d̂ = g_ob d1 + (1 - g_ob) d2` (eq. 8).
//!
//! Interpretations the paper leaves open (and why):
//! - **What `e` is** in eq. 6-7: the signal that enters the plant together with `d`, i.e. the
//!   command after the compensation. Expanding `G_L (G_n⁻¹ y - e)` with `y = G_o (e + d)` gives
//!   eq. 7 exactly, so `e` must be the plant input, not the PID output or the position error.
//! - **`u_applied`**: with the one-sample computation delay the command computed at step `k`
//!   is applied from `k+1`, so the command the plant is seeing while `i(k)`, `z(k)` are sampled
//!   is the one computed at `k-1`. The observers subtract that one (not the command being
//!   computed, which the plant has not seen). The remaining mismatch is the zero-order hold's
//!   half sample (the samples respond to the held command with about 1.5 samples of delay);
//!   at 80 Hz that is 1.4°, included in `analysis::tracking`.
//! - **Where the estimate is subtracted**: at the amplifier command, `u = sat(u_pid - d̂)`.
//! - **Which filter belongs to which channel**: the paper's signal list swaps them ("`G_LA`,
//!   `G_LB`: filters in the displacement and current channels"), but eq. 15-16 fix `G_LA` as
//!   2nd order for the relative-degree-1 amplifier and `G_LB` as 4th order for the
//!   relative-degree-3 plant, so `G_LA` is the current channel.
//! - **Discretisation**: Tustin, prewarped at the filter corner `1/τ` (the frequency that shapes
//!   eq. 17's peak); both paths of one observer share the mapping, so with an exact model they
//!   cancel identically.

use crate::filter::{Biquad, FilterError, Sos, SosState};
use crate::nominal::NominalModel;
use num_complex::Complex64;

/// Coefficients of both observers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverCoeffs {
    a_i: Biquad,
    a_u: Biquad,
    b_z: Sos<2>,
    b_u: Sos<2>,
}

/// State of both observers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObserverState {
    a_i: crate::filter::Df1,
    a_u: crate::filter::Df1,
    b_z: SosState<2>,
    b_u: SosState<2>,
}

impl ObserverState {
    /// Zero state.
    pub const ZERO: Self = Self {
        a_i: crate::filter::Df1::ZERO,
        a_u: crate::filter::Df1::ZERO,
        b_z: SosState::ZERO,
        b_u: SosState::ZERO,
    };
}

/// The two estimates of one step, volts at the amplifier input.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimates {
    /// DOB A (current channel).
    pub d1: f32,
    /// DOB B (displacement channel).
    pub d2: f32,
}

impl Estimates {
    /// Eq. 8: `g_ob d1 + (1 - g_ob) d2`.
    pub fn fuse(&self, g_ob: f32) -> f32 {
        g_ob * self.d1 + (1.0 - g_ob) * self.d2
    }
}

/// `G_LA(s) = (2 τ s + 1) / (τ s + 1)²` (eq. 16).
pub fn g_la(tau: f64) -> crate::tf::Tf {
    crate::tf::Tf::new(&[1.0, 2.0 * tau], &[1.0, 2.0 * tau, tau * tau])
}

/// `G_LB(s) = (4 τ s + 1) / (τ s + 1)⁴` (eq. 16).
pub fn g_lb(tau: f64) -> crate::tf::Tf {
    let d = crate::tf::Tf::new(&[1.0], &[1.0, 2.0 * tau, tau * tau]);
    crate::tf::Tf::new(&[1.0, 4.0 * tau], &[1.0, 2.0 * tau, tau * tau]).series(&d)
}

impl ObserverCoeffs {
    /// Builds both observers for `model` with eq. 16's time constants (s) at sample period `t`.
    pub fn new(model: &NominalModel, tau_a: f64, tau_b: f64, t: f64) -> Result<Self, FilterError> {
        if !tau_a.is_finite() || !tau_b.is_finite() {
            return Err(FilterError::NonFinite);
        }
        if tau_a <= 0.0 || tau_b <= 0.0 || !model.is_valid() {
            return Err(FilterError::OutOfRange);
        }
        let NominalModel {
            mass: m,
            kxz,
            kiz,
            k_wz: k,
            w_pz: w,
        } = *model;
        let den = |tau: f64| [1.0, 2.0 * tau, tau * tau];
        let (pa, pb) = (Some(1.0 / tau_a), Some(1.0 / tau_b));
        let kw = k * w;
        let a_i = Biquad::tustin(
            [w / kw, (1.0 + 2.0 * tau_a * w) / kw, 2.0 * tau_a / kw],
            den(tau_a),
            t,
            pa,
        )?;
        let a_u = Biquad::tustin([1.0, 2.0 * tau_a, 0.0], den(tau_a), t, pa)?;
        let b_z = Sos::new([
            Biquad::tustin([-kxz / kiz, 0.0, m / kiz], den(tau_b), t, pb)?,
            Biquad::tustin(
                [w / kw, (1.0 + 4.0 * tau_b * w) / kw, 4.0 * tau_b / kw],
                den(tau_b),
                t,
                pb,
            )?,
        ]);
        let b_u = Sos::new([
            Biquad::tustin([1.0, 4.0 * tau_b, 0.0], den(tau_b), t, pb)?,
            Biquad::tustin([1.0, 0.0, 0.0], den(tau_b), t, pb)?,
        ]);
        Ok(Self { a_i, a_u, b_z, b_u })
    }

    /// One step of both observers: measured current `i` (A) and displacement `z` (m), and the
    /// command the plant is applying now, `u_applied` (V). Never fails.
    #[inline]
    pub fn step(&self, s: &mut ObserverState, i: f32, z: f32, u_applied: f32) -> Estimates {
        let d1 = self.a_i.process(&mut s.a_i, i) - self.a_u.process(&mut s.a_u, u_applied);
        let d2 = self.b_z.process(&mut s.b_z, z) - self.b_u.process(&mut s.b_u, u_applied);
        Estimates { d1, d2 }
    }

    /// The state at rest for constant inputs: starts the observers without the filters' own
    /// start-up transient (their output is then the steady-state estimate for these inputs).
    /// The step calls it after a reset and a retune: f32 multiplies by DC gains computed when
    /// the coefficients were built, no f64 and no division.
    #[inline]
    pub fn steady_state(&self, i: f32, z: f32, u_applied: f32) -> ObserverState {
        ObserverState {
            a_i: self.a_i.steady_state(i),
            a_u: self.a_u.steady_state(u_applied),
            b_z: self.b_z.steady_state(z),
            b_u: self.b_u.steady_state(u_applied),
        }
    }

    /// The implemented filters as ratios of polynomials in `z`:
    /// `[G_w⁻¹G_LA, G_LA, G_n⁻¹G_LB, G_LB]` (each pair shares its denominator).
    pub fn tf_z(&self) -> [crate::tf::Tf; 4] {
        [
            self.a_i.tf_z(),
            self.a_u.tf_z(),
            self.b_z.tf_z(),
            self.b_u.tf_z(),
        ]
    }

    /// Discrete responses at `w` rad/s, sample period `t`:
    /// `(G_w⁻¹G_LA, G_LA, G_n⁻¹G_LB, G_LB)` as implemented.
    pub fn responses(&self, w: f64, t: f64) -> [Complex64; 4] {
        [
            self.a_i.response(w, t),
            self.a_u.response(w, t),
            self.b_z.response(w, t),
            self.b_u.response(w, t),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::SAMPLE_PERIOD as T;
    use core::f64::consts::PI;

    fn obs() -> (NominalModel, ObserverCoeffs) {
        let m = NominalModel::centre();
        (m, ObserverCoeffs::new(&m, 3e-4, 3e-4, T).unwrap())
    }

    #[test]
    fn discrete_filters_match_continuous() {
        let (m, o) = obs();
        let cont = [
            m.g_w().inverse().series(&g_la(3e-4)),
            g_la(3e-4),
            m.g_n().inverse().series(&g_lb(3e-4)),
            g_lb(3e-4),
        ];
        // DC gains: G_LA(0) = G_LB(0) = 1, inverses 1/G(0).
        let dc = [1.0 / m.k_wz, 1.0, -m.kxz / (m.kiz * m.k_wz), 1.0];
        let d = o.responses(0.0, T);
        for k in 0..4 {
            assert!(
                (d[k].re - dc[k]).abs() < 1e-4 * dc[k].abs(),
                "{k}: {}",
                d[k]
            );
        }
        // Below the corner within 0.15 dB / 1° (frequency warping grows above it).
        for hz in [5.0, 80.0, 200.0, 530.5] {
            let w = 2.0 * PI * hz;
            let d = o.responses(w, T);
            for k in 0..4 {
                let c = cont[k].freq(w);
                let dmag = 20.0 * libm::log10(d[k].norm() / c.norm());
                let dph = (d[k] / c).arg().to_degrees();
                assert!(
                    dmag.abs() < 0.15 && dph.abs() < 1.0,
                    "{k} {hz} Hz: {dmag} dB {dph}°"
                );
            }
        }
    }

    #[test]
    fn nominal_constant_disturbance_is_estimated() {
        // Drive the observers with the nominal plant's steady state for a constant d at the
        // amplifier input and zero command: i = k_wz d, z = G_n(0) d.
        let (m, o) = obs();
        let d = 0.05_f32;
        let i = (m.k_wz as f32) * d;
        let z = (-m.kiz * m.k_wz / m.kxz) as f32 * d;
        let mut s = ObserverState::ZERO;
        let mut e = Estimates::default();
        for _ in 0..2000 {
            e = o.step(&mut s, i, z, 0.0);
        }
        assert!((e.d1 - d).abs() < 1e-5, "{}", e.d1);
        assert!((e.d2 - d).abs() < 1e-5, "{}", e.d2);
        assert!((e.fuse(0.7) - d).abs() < 1e-5);
    }

    #[test]
    fn refuses_bad_tau() {
        let m = NominalModel::centre();
        assert_eq!(
            ObserverCoeffs::new(&m, f64::NAN, 3e-4, T),
            Err(FilterError::NonFinite)
        );
        assert_eq!(
            ObserverCoeffs::new(&m, -1.0, 3e-4, T),
            Err(FilterError::OutOfRange)
        );
        // tau so small that 1/tau exceeds Nyquist: the prewarp is refused
        assert_eq!(
            ObserverCoeffs::new(&m, 1e-5, 3e-4, T),
            Err(FilterError::OutOfRange)
        );
    }
}
