//! The incomplete-differential PID of eq. 5 with output saturation and anti-windup.
//!
//! `C(s) = kp (1 + 1/(ki s) + kd s / (kf s + 1))`: `ki` is the integral time, `kd` the derivative
//! time, `kf` the derivative filter time constant (expanding this gives eq. 5's printed ratio).
//! Error `e = z_ref - z` (m), output volts at the amplifier reference.
//!
//! Discretisation (Tustin, not prewarped: the design in `analysis` is done on this discrete law,
//! so the stated margins are the implemented ones):
//! - P: `kp e`;
//! - I: trapezoidal `I += kp T/(2 ki) (e + e_prev)`;
//! - D: the filtered derivative of `-z` (derivative on measurement). From `z` to `u` this is the
//!   same transfer function as eq. 5 on `e`, so margins and disturbance response are eq. 5's; a
//!   setpoint step just does not kick the derivative (it would saturate the amplifier for a
//!   sample at every `z_ref` change).
//!
//! Anti-windup: conditional integration (clamping). The integrator keeps its previous value
//! whenever the final command `u = sat(u_pid - c)` is saturated and the integration would push
//! it further into saturation; its magnitude is also bounded by twice the command limit.
//! Clamping was chosen over back-calculation because it needs no tracking gain to tune and cannot
//! make the integrator move opposite to the error.

use crate::filter::{Biquad, Df1, FilterError};
use num_complex::Complex64;

/// Coefficients of the discrete PID.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidCoeffs {
    kp: f32,
    /// `kp T / (2 ki)`.
    ki_t: f32,
    /// `kp kd s / (kf s + 1)` by Tustin.
    deriv: Biquad,
}

/// State of the PID.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PidState {
    integ: f32,
    e_prev: f32,
    d: Df1,
}

/// Result of one PID step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidOut {
    /// PID output before the compensation, volts.
    pub u_pid: f32,
    /// Final command `sat(u_pid - c)`, volts.
    pub u: f32,
    /// True if `u` was limited.
    pub saturated: bool,
}

impl PidState {
    /// Zero state.
    pub const ZERO: Self = Self {
        integ: 0.0,
        e_prev: 0.0,
        d: Df1::ZERO,
    };

    /// The integrator, volts.
    pub fn integrator(&self) -> f32 {
        self.integ
    }

    /// Empties the integrator (keeps the derivative's history).
    pub fn reset_integrator(&mut self) {
        self.integ = 0.0;
    }

    /// Adds `delta` volts to the integrator (bumpless transfer between laws).
    pub fn shift_integrator(&mut self, delta: f32) {
        self.integ += delta;
    }

    /// True if every stored value is finite.
    pub fn is_finite(&self) -> bool {
        self.integ.is_finite() && self.e_prev.is_finite() && self.d.is_finite()
    }
}

impl PidCoeffs {
    /// Builds the discrete PID from eq. 5's gains (kp V/m, ki/kd/kf seconds) at sample period `t`.
    pub fn new(kp: f64, ki: f64, kd: f64, kf: f64, t: f64) -> Result<Self, FilterError> {
        if ![kp, ki, kd, kf, t].iter().all(|v| v.is_finite()) {
            return Err(FilterError::NonFinite);
        }
        if kp <= 0.0 || ki <= 0.0 || kd < 0.0 || kf <= 0.0 || t <= 0.0 {
            return Err(FilterError::OutOfRange);
        }
        let deriv = Biquad::tustin([0.0, kp * kd, 0.0], [1.0, kf, 0.0], t, None)?;
        Ok(Self {
            kp: kp as f32,
            ki_t: (kp * t / (2.0 * ki)) as f32,
            deriv,
        })
    }

    /// Output `u_pid` for error `e`, without changing the state.
    pub fn peek(&self, s: &PidState, e: f32, z: f32) -> f32 {
        let mut d = s.d;
        let integ = s.integ + self.ki_t * (e + s.e_prev);
        self.kp * e + integ + self.deriv.process(&mut d, -z)
    }

    /// One step: error `e = z_ref - z`, measurement `z` (for the derivative), compensation `c`
    /// (volts, subtracted), limit `u_max` (volts, > 0). Never fails.
    #[inline]
    pub fn step(&self, s: &mut PidState, e: f32, z: f32, c: f32, u_max: f32) -> PidOut {
        let d = self.deriv.process(&mut s.d, -z);
        let inc = self.ki_t * (e + s.e_prev);
        s.e_prev = e;
        let pd = self.kp * e + d;
        let bound = 2.0 * u_max;
        let integ = saturate(s.integ + inc, bound);
        let mut u_pid = pd + integ;
        let raw = u_pid - c;
        let saturated = raw > u_max || raw < -u_max;
        // Conditional integration: refuse an increment that deepens the saturation.
        if (raw > u_max && inc > 0.0) || (raw < -u_max && inc < 0.0) {
            u_pid = pd + s.integ;
        } else {
            s.integ = integ;
        }
        PidOut {
            u_pid,
            u: saturate(raw, u_max),
            saturated,
        }
    }

    /// The implemented law from `e` to `u` as a ratio of polynomials in `z`:
    /// `kp + kp T/(2 ki) (z + 1)/(z - 1) + D(z)`.
    pub fn tf_z(&self) -> crate::tf::Tf {
        let kp = crate::tf::Tf::gain(f64::from(self.kp));
        let i = crate::tf::Tf::new(&[1.0, 1.0], &[-1.0, 1.0]).scale(f64::from(self.ki_t));
        kp.parallel(&i).parallel(&self.deriv.tf_z())
    }

    /// Discrete frequency response `C(e^{jwt})` of the implemented law from `e` to `u`.
    pub fn response(&self, w: f64, t: f64) -> Complex64 {
        let zi = Complex64::from_polar(1.0, -w * t);
        let one = Complex64::new(1.0, 0.0);
        Complex64::new(f64::from(self.kp), 0.0)
            + f64::from(self.ki_t) * (one + zi) / (one - zi)
            + self.deriv.response(w, t)
    }
}

/// `x` limited to `±lim`. Unlike `f32::clamp` it has no panic path (clamp checks its bounds at
/// run time), so the step has none; NaN passes through for the step's non-finite check.
#[inline]
fn saturate(x: f32, lim: f32) -> f32 {
    if x > lim {
        lim
    } else if x < -lim {
        -lim
    } else {
        x
    }
}

/// Eq. 5 as a continuous transfer function, from the gains.
pub fn continuous(kp: f64, ki: f64, kd: f64, kf: f64) -> crate::tf::Tf {
    // kp [ki (kf + kd) s² + (kf + ki) s + 1] / (ki kf s² + ki s)
    crate::tf::Tf::new(
        &[kp, kp * (kf + ki), kp * ki * (kf + kd)],
        &[0.0, ki, ki * kf],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::SAMPLE_PERIOD as T;

    fn pid() -> PidCoeffs {
        PidCoeffs::new(2000.0, 0.02, 2e-3, 1.5e-4, T).unwrap()
    }

    #[test]
    fn discrete_matches_eq5() {
        let c = pid();
        let cont = continuous(2000.0, 0.02, 2e-3, 1.5e-4);
        for hz in [1.0, 10.0, 100.0, 300.0] {
            let w = 2.0 * core::f64::consts::PI * hz;
            let (a, b) = (c.response(w, T), cont.freq(w));
            let dmag = 20.0 * libm::log10(a.norm() / b.norm());
            let dph = (a / b).arg().to_degrees();
            assert!(
                dmag.abs() < 0.2 && dph.abs() < 2.0,
                "{hz}: {dmag} dB {dph} deg"
            );
        }
    }

    #[test]
    fn proportional_and_integral_by_hand() {
        let c = pid();
        let mut s = PidState::ZERO;
        // constant error, z = 0: derivative stays 0
        let e = 1e-5;
        let o = c.step(&mut s, e, 0.0, 0.0, 10.0);
        // P = 0.02 V, I = kp T/(2 ki) e = 2000*1e-4/0.04*1e-5 = 5e-5 V
        assert!((o.u - (0.02 + 5e-5)).abs() < 1e-7, "{}", o.u);
        let o = c.step(&mut s, e, 0.0, 0.0, 10.0);
        assert!((o.u - (0.02 + 1.5e-4)).abs() < 1e-7);
    }

    #[test]
    fn anti_windup_holds_integrator_in_saturation() {
        let c = pid();
        let mut s = PidState::ZERO;
        for _ in 0..10_000 {
            let o = c.step(&mut s, 1e-3, 0.0, 0.0, 0.4);
            assert!(o.saturated && o.u == 0.4);
        }
        // P alone (2 V) saturates, so the integrator never started.
        assert_eq!(s.integrator(), 0.0);
        // once the error reverses the output leaves saturation at once
        let o = c.step(&mut s, -1e-4, 0.0, 0.0, 0.4);
        assert!(!o.saturated && o.u < 0.0);
    }

    #[test]
    fn derivative_acts_on_measurement() {
        let c = pid();
        let mut s = PidState::ZERO;
        // setpoint step: e jumps, z does not move: no derivative kick
        let o = c.step(&mut s, 1e-4, 0.0, 0.0, 10.0);
        assert!((o.u_pid - (0.2 + 5e-4)).abs() < 1e-6);
        // measurement step: derivative kick kp kd/kf·(2kf/(2kf+T))-ish, negative
        let mut s = PidState::ZERO;
        let o = c.step(&mut s, -1e-4, 1e-4, 0.0, 10.0);
        assert!(o.u_pid < -0.2 - 1.0, "{}", o.u_pid);
    }

    #[test]
    fn refuses_bad_gains() {
        assert_eq!(
            PidCoeffs::new(f64::NAN, 0.02, 1e-3, 1e-4, T),
            Err(FilterError::NonFinite)
        );
        assert_eq!(
            PidCoeffs::new(1.0, 0.0, 1e-3, 1e-4, T),
            Err(FilterError::OutOfRange)
        );
    }
}
