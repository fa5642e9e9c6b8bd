//! Keeping the designed loop across a change of nominal model (docs/sysid.md, "Keeping the
//! designed loop").
//!
//! Within the observers' band the loop follows `C + 1/G_n`, not `C G_p` (with `Q → 1`,
//! `z/d → (1 − Q)/(C + 1/G_n)`): the nominal model the observers invert is part of the
//! controller. A PID designed with one model `G_n` and run with another `G_n'` is therefore a
//! different loop. [`keep_loop`] retunes the PID so that `C' + 1/G_n' = C + 1/G_n` in the terms
//! a PID can match.
//!
//! `1/G_n(s) = (m s² − Kxz)(s + ω_pz) / (Kiz k_wz ω_pz) = a0 + a1 s + a2 s² + a3 s³` with
//! `a0 = −Kxz/(Kiz k_wz)`, `a1 = a0/ω_pz`, `a2 = m/(Kiz k_wz)`, `a3 = a2/ω_pz`. So
//! `C' = C + Δ`, `Δ = 1/G_n − 1/G_n'` is a polynomial: its constant goes to the proportional
//! gain, its `s` term to the derivative (eq. 5's `kp kd s/(kf s + 1)`, exact below `1/kf`),
//! and the integral `kp/(ki s)` is kept. The `s²`, `s³` terms (the mass over the current gain)
//! cannot be matched by a PID; [`loop_mismatch`] says what is left.

use crate::nominal::NominalModel;
use num_complex::Complex64;

/// Eq. 5's gains: `C(s) = kp (1 + 1/(ki s) + kd s / (kf s + 1))`, kp V/m, ki/kd/kf seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains {
    /// Proportional gain, V/m.
    pub kp: f64,
    /// Integral time, s.
    pub ki: f64,
    /// Derivative time, s.
    pub kd: f64,
    /// Derivative filter time constant, s.
    pub kf: f64,
}

impl PidGains {
    /// `C(jω)`, V/m (continuous eq. 5).
    pub fn response(&self, w: f64) -> Complex64 {
        let s = Complex64::new(0.0, w);
        self.kp * (1.0 + 1.0 / (self.ki * s) + self.kd * s / (self.kf * s + 1.0))
    }
}

/// The polynomial coefficients `[a0, a1, a2, a3]` of `1/G_n(s)`, V/m.
pub fn inverse_model_terms(m: &NominalModel) -> [f64; 4] {
    let a0 = -m.kxz / (m.kiz * m.k_wz);
    let a2 = m.mass / (m.kiz * m.k_wz);
    [a0, a0 / m.w_pz, a2, a2 / m.w_pz]
}

/// The PID for the nominal model `new` that keeps the loop `pid` made with `old`: the
/// constant and `s` terms of `1/G_n − 1/G_n'` added to the proportional and derivative
/// parts, the integral part `kp/ki` and the filter `kf` kept. Not checked against any range:
/// the caller checks the gains (a design far from the old model can ask for a gain out of
/// the catalogue, or a non-positive one).
pub fn keep_loop(pid: &PidGains, old: &NominalModel, new: &NominalModel) -> PidGains {
    let (a, b) = (inverse_model_terms(old), inverse_model_terms(new));
    let kp = pid.kp + (a[0] - b[0]);
    let integral = pid.kp / pid.ki; // V/(m s): the 1/s coefficient, unchanged
    let derivative = pid.kp * pid.kd + (a[1] - b[1]); // V s/m
    PidGains {
        kp,
        ki: kp / integral,
        kd: derivative / kp,
        kf: pid.kf,
    }
}

/// `|C' + 1/G_n' − (C + 1/G_n)| / |C + 1/G_n|` at `freq_hz` (continuous): how far the loop
/// with `new_pid` and `new` is from the loop with `pid` and `old` in the observers' band.
pub fn loop_mismatch(
    pid: &PidGains,
    old: &NominalModel,
    new_pid: &PidGains,
    new: &NominalModel,
    freq_hz: f64,
) -> f64 {
    let w = 2.0 * core::f64::consts::PI * freq_hz;
    let inv = |m: &NominalModel| {
        let s = Complex64::new(0.0, w);
        let [a0, a1, a2, a3] = inverse_model_terms(m);
        a0 + s * (a1 + s * (a2 + s * a3))
    };
    let designed = pid.response(w) + inv(old);
    (new_pid.response(w) + inv(new) - designed).norm() / designed.norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nominal::PhysicalParams;

    const SHIPPED: PidGains = PidGains {
        kp: 2050.0,
        ki: 0.05,
        kd: 1.3e-3,
        kf: 5e-5,
    };

    fn offset_model() -> NominalModel {
        NominalModel {
            kxz: 69557.0,
            kiz: 74.244,
            w_pz: 4345.7,
            ..NominalModel::centre()
        }
    }

    #[test]
    fn the_inverse_terms_are_the_model_inverse() {
        let m = offset_model();
        let w = 2.0 * core::f64::consts::PI * 50.0;
        let g = m.g_n().freq(w);
        let [a0, a1, a2, a3] = inverse_model_terms(&m);
        let s = Complex64::new(0.0, w);
        let poly = a0 + a1 * s + a2 * s * s + a3 * s * s * s;
        assert!((poly * g - 1.0).norm() < 1e-12, "{}", poly * g);
    }

    #[test]
    fn the_same_model_keeps_the_gains() {
        let c = NominalModel::centre();
        let k = keep_loop(&SHIPPED, &c, &c);
        for (a, b) in [(k.kp, 2050.0), (k.ki, 0.05), (k.kd, 1.3e-3), (k.kf, 5e-5)] {
            assert!((a - b).abs() <= 1e-12 * b, "{a} vs {b}");
        }
    }

    /// A stiffer model (larger Kxz/Kiz) takes stiffness from the loop: the PID gives it back,
    /// the integral coefficient kp/ki stays, and the loop matches to the mass terms.
    #[test]
    fn a_stiffer_model_raises_kp_and_keeps_the_integral() {
        let (c, m) = (NominalModel::centre(), offset_model());
        let k = keep_loop(&SHIPPED, &c, &m);
        let d0 = m.kxz / (m.kiz * m.k_wz) - c.kxz / (c.kiz * c.k_wz);
        assert!(d0 > 40.0, "{d0}");
        assert!((k.kp - (2050.0 + d0)).abs() < 1e-9);
        assert!((k.kp / k.ki - 2050.0 / 0.05).abs() < 1e-6);
        let before = loop_mismatch(&SHIPPED, &c, &SHIPPED, &m, 50.0);
        let after = loop_mismatch(&SHIPPED, &c, &k, &m, 50.0);
        assert!(before > 0.015, "{before}");
        assert!(after < 0.1 * before, "{after} vs {before}");
        // and keeping it back to the first model gives the first gains
        let back = keep_loop(&k, &m, &c);
        assert!((back.kp - 2050.0).abs() < 1e-9 && (back.kd - 1.3e-3).abs() < 1e-15);
        // the plant's own model at -0.1 mm (with 0.4 A) gives gains a PID can have
        let p = PhysicalParams::SIX[4].1.model();
        let k = keep_loop(&SHIPPED, &c, &p);
        assert!(k.kp > 0.0 && k.ki > 0.0 && k.kd > 0.0, "{k:?}");
    }
}
