//! Linear models for analysis: the plant linearised at an operating point (with the coil's
//! back-EMF), the discrete PID of eq. 5, the loop with the one-sample computation delay and the
//! zero-order hold, margins, and the sensitivity function of eq. 17.

use num_complex::Complex64;
use serde::Serialize;

use crate::cases::PlantCase;
use crate::maps::BearingMaps;

/// Control period, s.
pub const T_S: f64 = 1.0 / 10_000.0;

/// The plant linearised at a rest point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearPlant {
    /// Rotor mass, kg.
    pub mass: f64,
    /// Local displacement stiffness, N/m.
    pub kxz: f64,
    /// Local current stiffness (and back-EMF constant), N/A.
    pub kiz: f64,
    /// Inductance, H.
    pub inductance: f64,
    /// `R + k_amp k_is`, Ω.
    pub r_eff: f64,
    /// Amplifier forward gain, V/V.
    pub k_amp: f64,
}

impl LinearPlant {
    /// Linearise `case` at its rest point (position `z0`, equilibrium current).
    pub fn of_case(case: PlantCase) -> Self {
        let p = case.params();
        let maps = BearingMaps::new(&p);
        let z0 = case.offset_m();
        let i0 = maps.equilibrium_current(z0);
        let (hz, hi) = (1e-8, 1e-6);
        Self {
            mass: p.mass_kg,
            kxz: (maps.force(z0 + hz, i0) - maps.force(z0 - hz, i0)) / (2.0 * hz),
            kiz: (maps.force(z0, i0 + hi) - maps.force(z0, i0 - hi)) / (2.0 * hi),
            inductance: maps.inductance(z0),
            r_eff: p.r_eff(),
            k_amp: p.k_amp,
        }
    }

    /// The same operating point as the controller's analysis takes it.
    pub fn physical(&self) -> controller::nominal::PhysicalParams {
        let p = crate::params::PlantParams::paper();
        controller::nominal::PhysicalParams {
            mass: self.mass,
            kxz: self.kxz,
            kiz: self.kiz,
            inductance: self.inductance,
            resistance: p.resistance_ohm,
            k_amp: p.k_amp,
            k_is: p.k_is,
        }
    }

    /// `z/u`, m/V, with back-EMF: `Kiz k_amp / ((L s + R_eff)(m s² − Kxz) + Kiz² s)`.
    pub fn z_over_u(&self, s: Complex64) -> Complex64 {
        let mech = self.mass * s * s - self.kxz;
        self.kiz * self.k_amp
            / ((self.inductance * s + self.r_eff) * mech + self.kiz * self.kiz * s)
    }

    /// `z/u` of the paper's model without back-EMF (eq. 2-4).
    pub fn z_over_u_no_emf(&self, s: Complex64) -> Complex64 {
        self.kiz * self.k_amp
            / ((self.inductance * s + self.r_eff) * (self.mass * s * s - self.kxz))
    }

    /// Unstable pole of the mechanics, Hz.
    pub fn unstable_pole_hz(&self) -> f64 {
        (self.kxz / self.mass).sqrt() / (2.0 * std::f64::consts::PI)
    }
}

/// PID gains of eq. 5: `kp (1 + 1/(ki s) + kd s/(kf s + 1))`, `kp` in V/m, times in s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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
    /// Response of the PID discretised by Tustin at `T_S`, at `w` rad/s.
    pub fn discrete(&self, w: f64) -> Complex64 {
        // Tustin maps z = e^{jwT} to s = j (2/T) tan(wT/2)
        let s = Complex64::new(0.0, 2.0 / T_S * (w * T_S / 2.0).tan());
        self.kp * (1.0 + 1.0 / (self.ki * s) + self.kd * s / (self.kf * s + 1.0))
    }
}

/// Loop gain `C · ZOH · delay · G` at `w` rad/s (negative feedback on `e = z_ref − z`).
pub fn loop_gain(pid: &PidGains, plant: &LinearPlant, w: f64) -> Complex64 {
    let jw = Complex64::new(0.0, w);
    let zoh = (1.0 - (-jw * T_S).exp()) / (jw * T_S);
    let delay = (-jw * T_S).exp();
    pid.discrete(w) * zoh * delay * plant.z_over_u(jw)
}

/// Stability margins of a loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Margins {
    /// Phase margin at the (highest) gain crossover, degrees.
    pub phase_margin_deg: f64,
    /// Gain crossover, Hz.
    pub crossover_hz: f64,
    /// Upper gain margin (how much the gain may grow), dB; `None` if no phase crossover above.
    pub gain_margin_up_db: Option<f64>,
    /// Lower gain margin (how much the gain may shrink: the unstable plant needs a minimum
    /// gain), dB, negative; `None` if no phase crossover below the gain crossover.
    pub gain_margin_down_db: Option<f64>,
    /// Peak of the sensitivity `|1/(1+L)|`.
    pub sensitivity_peak: f64,
}

/// Margins of `pid` on `plant`, from a dense sweep of 1 Hz to Nyquist.
pub fn margins(pid: &PidGains, plant: &LinearPlant) -> Margins {
    let n = 20_000;
    let (f0, f1) = (1.0f64, 0.5 / T_S * 0.999);
    let freqs: Vec<f64> = (0..n)
        .map(|k| f0 * (f1 / f0).powf(k as f64 / (n - 1) as f64))
        .collect();
    let l: Vec<Complex64> = freqs
        .iter()
        .map(|f| loop_gain(pid, plant, 2.0 * std::f64::consts::PI * f))
        .collect();
    let mut crossover = None;
    let mut sens_peak: f64 = 0.0;
    let mut phase_crossings = Vec::new();
    for k in 0..n {
        sens_peak = sens_peak.max(1.0 / (1.0 + l[k]).norm());
        if k == 0 {
            continue;
        }
        if (l[k - 1].norm() - 1.0) * (l[k].norm() - 1.0) <= 0.0 {
            crossover = Some(k);
        }
        // phase crossing of -180°: L crosses the negative real axis
        if l[k - 1].im * l[k].im <= 0.0 && l[k].re < 0.0 && l[k - 1].im != l[k].im {
            phase_crossings.push(k);
        }
    }
    let kc = crossover.unwrap_or(n - 1);
    let pm = 180.0 + l[kc].arg().to_degrees();
    let pm = if pm > 180.0 { pm - 360.0 } else { pm };
    let up = phase_crossings
        .iter()
        .find(|&&k| k > kc)
        .map(|&k| -20.0 * l[k].norm().log10());
    let down = phase_crossings
        .iter()
        .rev()
        .find(|&&k| k < kc)
        .map(|&k| -20.0 * l[k].norm().log10());
    Margins {
        phase_margin_deg: pm,
        crossover_hz: freqs[kc],
        gain_margin_up_db: up,
        gain_margin_down_db: down,
        sensitivity_peak: sens_peak,
    }
}

/// `G_LA(s) = (2τs + 1)/(τ²s² + 2τs + 1)` (eq. 16).
pub fn g_la(tau: f64, s: Complex64) -> Complex64 {
    (2.0 * tau * s + 1.0) / ((tau * s + 1.0) * (tau * s + 1.0))
}

/// `G_LB(s) = (4τs + 1)/(τs + 1)⁴` (eq. 16).
pub fn g_lb(tau: f64, s: Complex64) -> Complex64 {
    (4.0 * tau * s + 1.0) / (tau * s + 1.0).powi(4)
}

/// Eq. 17: `S = 1 − [g_ob G_LA + (1 − g_ob) G_LB]`.
pub fn sensitivity_eq17(g_ob: f64, tau_a: f64, tau_b: f64, s: Complex64) -> Complex64 {
    1.0 - (g_ob * g_la(tau_a, s) + (1.0 - g_ob) * g_lb(tau_b, s))
}

/// Upper end of the eq. 17 sweep, Hz.
pub const EQ17_SWEEP_MAX_HZ: f64 = 1e6;

/// Supremum of `|S|` of eq. 17 over 0.1 Hz to 1 MHz and where it is reached (Hz). When it is
/// reached at the top of the sweep, `|S|` has no resonant peak: it tends to 1 from below.
pub fn sensitivity_eq17_peak(g_ob: f64, tau_a: f64, tau_b: f64) -> (f64, f64) {
    let n = 40_000;
    (0..n)
        .map(|k| {
            let f = 0.1 * (EQ17_SWEEP_MAX_HZ / 0.1).powf(k as f64 / (n - 1) as f64);
            let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
            (sensitivity_eq17(g_ob, tau_a, tau_b, s).norm(), f)
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq17_peak_at_g_ob_zero_is_1_61() {
        let (peak, f) = sensitivity_eq17_peak(0.0, 3e-4, 3e-4);
        assert!((peak - 1.61).abs() < 0.02, "{peak} at {f} Hz");
        let (p1, _) = sensitivity_eq17_peak(1.0, 3e-4, 3e-4);
        assert!(p1 < peak);
    }

    #[test]
    fn linearised_centre_plant() {
        let p = LinearPlant::of_case(PlantCase::Centre);
        assert!((p.kxz - 65.58e3).abs() < 1.0);
        assert!((p.kiz - 73.46).abs() < 1e-3);
        assert!((p.unstable_pole_hz() - 139.0).abs() < 0.5);
        // DC gain of z/u: -Kiz k_wz / Kxz (negative: the unstable plant)
        let dc = p.z_over_u(Complex64::new(1e-9, 0.0));
        assert!((dc.re + 73.46 * 232.0 / 236.0 / 65.58e3).abs() < 1e-8);
        let q = LinearPlant::of_case(PlantCase::Plus100um04A);
        assert!((q.kiz - 43.39).abs() < 0.5, "{}", q.kiz);
    }

    #[test]
    fn tustin_pid_matches_continuous_at_low_frequency() {
        let pid = PidGains {
            kp: 3000.0,
            ki: 0.01,
            kd: 0.001,
            kf: 1e-4,
        };
        let w = 2.0 * std::f64::consts::PI * 10.0;
        let s = Complex64::new(0.0, w);
        let c = pid.kp * (1.0 + 1.0 / (pid.ki * s) + pid.kd * s / (pid.kf * s + 1.0));
        assert!((pid.discrete(w) - c).norm() / c.norm() < 1e-3);
    }
}
