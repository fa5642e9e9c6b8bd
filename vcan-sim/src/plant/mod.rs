//! The continuous plant: rotor, bearing force, coil circuit with back-EMF behind a
//! current-controlled amplifier, and the protective bearing; integrated by fixed-step RK4 (the
//! reference) or the exponential integrator of [`crate::plant::exponential`]
//! ([`crate::plant::integrator::Integrator`]).
//!
//! State `x = [z, ż, i]` (m, m/s, A). Equations (SI):
//! ```text
//! m z̈          = F(z, i) + F_contact(z, ż) + F_d(t)
//! v            = sat(k_amp (u + d(t) − k_is i), ±V_supply)
//! dλ/dt        = L(z, i) di/dt + Kiz(z, i) ż = v − R i      (back-EMF)
//! ```
//! `F`, `Kiz = ∂F/∂i = ∂λ/∂z` and `L = ∂λ/∂i` all come from one flux map
//! ([`crate::plant::flux`]), so the bearing conserves energy.
//! `F_d` is the `rotor_force` disturbance, `d` the `amplifier` disturbance. The amplifier's
//! chopper also limits the current to ±`current_limit_a`.

pub mod cases;
pub mod exponential;
pub mod flux;
pub mod integrator;
pub mod linear;
pub mod params;
pub mod sensor;

use crate::plant::exponential::{ExponentialStepper, FALLBACK_SUBSTEPS, StepResult};
use crate::plant::flux::FluxMap;
use crate::plant::integrator::Integrator;
use crate::plant::params::PlantParams;
use crate::sim::CONTROL_PERIOD_S;
use crate::sim::disturbance::Disturbances;

/// Separation from the protective bearing after which a new contact counts as a new
/// touchdown, m: a rotor leaving the bearing slowly (a lift-off) chatters on the contact
/// spring's last fraction of a micrometre without an impact.
pub const CONTACT_SEPARATION_M: f64 = 1e-6;

/// Plant state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Axial displacement, m (+ toward the side positive current pulls to).
    pub z: f64,
    /// Axial velocity, m/s.
    pub v: f64,
    /// Coil (control) current, A.
    pub i: f64,
}

/// Inputs held over one integration interval, and the disturbances as functions of time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantInput {
    /// Amplifier reference from the controller, V (zero-order hold).
    pub u_volts: f64,
}

/// Disturbance values at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DisturbanceValue {
    /// Force on the rotor, N.
    pub rotor_force_n: f64,
    /// Voltage added at the amplifier input, V.
    pub amplifier_v: f64,
}

/// Contact with the protective bearing, accumulated since the last [`Plant::take_contact`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactReport {
    /// Number of separate touchdowns (entries into contact).
    pub touchdowns: u32,
    /// Largest penetration into the protective bearing, m.
    pub max_penetration_m: f64,
}

/// The plant and its integrator.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    flux: FluxMap,
    state: PlantState,
    in_contact: bool,
    contact: ContactReport,
    integrator: Integrator,
    // boxed: taken out and put back every period, a pointer moves, not the stepper
    exponential: Option<Box<ExponentialStepper>>,
}

impl Plant {
    /// A plant at rest at `z0` holding its equilibrium current.
    pub fn new(params: PlantParams, z0: f64) -> Self {
        let flux = FluxMap::fit(&params);
        let i = flux.equilibrium_current(z0);
        Self {
            params,
            flux,
            state: PlantState { z: z0, v: 0.0, i },
            in_contact: false,
            contact: ContactReport::default(),
            integrator: Integrator::default(),
            exponential: None,
        }
    }

    /// A plant at rest on the protective bearing on the side of `side` (its sign), coil
    /// current zero: where the bearing's negative stiffness holds an unpowered rotor. The
    /// resting contact is not counted as a touchdown.
    pub fn landed(params: PlantParams, side: f64) -> Self {
        let flux = FluxMap::fit(&params);
        let c = params.clearance_m.copysign(side);
        // the contact spring balances the magnetic pull: penetration F_z(z) / k_contact
        let mut z = c;
        for _ in 0..3 {
            z = c + flux.force_z(z) / params.contact_stiffness;
        }
        Self {
            params,
            flux,
            state: PlantState { z, v: 0.0, i: 0.0 },
            in_contact: true,
            contact: ContactReport::default(),
            integrator: Integrator::default(),
            exponential: None,
        }
    }

    /// The same plant integrated by `integrator` in [`Plant::step_period`].
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self.exponential = match integrator {
            Integrator::Exponential => Some(Box::new(ExponentialStepper::new(
                CONTROL_PERIOD_S,
                &self.params,
            ))),
            Integrator::Rk4 { .. } => None,
        };
        self
    }

    /// The exponential integrator with a period other than the control period (convergence
    /// tests: [`Plant::step_period`] then steps by `period`).
    #[cfg(test)]
    pub(crate) fn with_exponential_period(mut self, period: f64) -> Self {
        self.integrator = Integrator::Exponential;
        self.exponential = Some(Box::new(ExponentialStepper::new(period, &self.params)));
        self
    }

    /// The integrator of [`Plant::step_period`].
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// With the exponential integrator: `(periods stepped, of which integrated by the
    /// reference RK4 because they were near a kink)`.
    pub fn exponential_counts(&self) -> Option<(u64, u64)> {
        self.exponential.as_ref().map(|e| e.counts())
    }

    /// Advance one control period (100 µs) from `t0` with the command `u` held, by the
    /// plant's integrator, under the disturbances `dist`.
    pub fn step_period(&mut self, t0: f64, u: f64, dist: &Disturbances) {
        let Some(mut stepper) = self.exponential.take() else {
            let substeps = match self.integrator {
                Integrator::Rk4 { substeps } => substeps,
                Integrator::Exponential => FALLBACK_SUBSTEPS,
            };
            self.advance(t0, CONTROL_PERIOD_S, substeps, u, &|t| dist.value(t));
            return;
        };
        match stepper.step(self, t0, u, dist) {
            StepResult::Done(s) => {
                self.state = s;
                self.track_contact();
            }
            StepResult::Fallback => {
                let h = stepper.period();
                self.advance(t0, h, FALLBACK_SUBSTEPS, u, &|t| dist.value(t));
            }
        }
        self.exponential = Some(stepper);
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The bearing's flux map: force, current stiffness, inductance and the local
    /// linearisation ([`FluxMap::local`]) at any `(z, i)`.
    pub fn flux(&self) -> &FluxMap {
        &self.flux
    }

    /// The current state.
    pub fn state(&self) -> PlantState {
        self.state
    }

    /// Overwrite the state (tests, initial conditions).
    pub fn set_state(&mut self, s: PlantState) {
        self.state = s;
        if let Some(e) = &mut self.exponential {
            e.reset();
        }
    }

    /// True while the rotor touches the protective bearing (until it has separated by
    /// [`CONTACT_SEPARATION_M`]).
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Contact since the last call, and reset the tally.
    pub fn take_contact(&mut self) -> ContactReport {
        core::mem::take(&mut self.contact)
    }

    /// Contact since construction or the last [`Plant::take_contact`], without resetting.
    pub fn contact(&self) -> ContactReport {
        self.contact
    }

    /// Voltage the amplifier puts on the coil, V.
    pub fn amplifier_voltage(&self, u: f64, d: f64, i: f64) -> f64 {
        let p = &self.params;
        (p.k_amp * (u + d - p.k_is * i)).clamp(-p.supply_v, p.supply_v)
    }

    /// Force of the protective bearing, N (pushes only, never pulls).
    fn contact_force(&self, z: f64, v: f64) -> f64 {
        let c = self.params.clearance_m;
        let pen = if z > c {
            z - c
        } else if z < -c {
            z + c
        } else {
            return 0.0;
        };
        let f = -self.params.contact_stiffness * pen - self.params.contact_damping * v;
        if pen > 0.0 { f.min(0.0) } else { f.max(0.0) }
    }

    /// Time derivative of the state.
    pub fn derivative(&self, s: &PlantState, u: f64, d: DisturbanceValue) -> PlantState {
        self.derivative_and_gain(s, u, d).0
    }

    /// The time derivative, and `∂(di/dt)/∂u` there when the amplifier is inside its supply
    /// (`k_amp / L(z, i)`: the derivative is affine in the command with this slope).
    pub(crate) fn derivative_and_gain(
        &self,
        s: &PlantState,
        u: f64,
        d: DisturbanceValue,
    ) -> (PlantState, f64) {
        let p = &self.params;
        let (magnetic, kiz, inductance) = self.flux.force_kiz_inductance(s.z, s.i);
        let force = magnetic + self.contact_force(s.z, s.v) + d.rotor_force_n;
        let vcoil = self.amplifier_voltage(u, d.amplifier_v, s.i);
        let emf = p.back_emf_scale * kiz * s.v;
        let mut di = (vcoil - p.resistance_ohm * s.i - emf) / inductance;
        // chopper current limit: the current cannot grow past the limit
        if (s.i >= p.current_limit_a && di > 0.0) || (s.i <= -p.current_limit_a && di < 0.0) {
            di = 0.0;
        }
        let derivative = PlantState {
            z: s.v,
            v: force / p.mass_kg,
            i: di,
        };
        (derivative, p.k_amp / inductance)
    }

    /// Advance by `dt` seconds in `substeps` RK4 steps, with `u` held and the disturbance
    /// evaluated at each RK4 stage through `dist(t)`; `t0` is the time at the start.
    pub fn advance(
        &mut self,
        t0: f64,
        dt: f64,
        substeps: u32,
        u: f64,
        dist: &impl Fn(f64) -> DisturbanceValue,
    ) {
        if let Some(e) = &mut self.exponential {
            e.reset();
        }
        let h = dt / f64::from(substeps.max(1));
        let mut t = t0;
        // Each disturbance value is evaluated once: the midpoint serves k2 and k3, and the end
        // of one substep (t + h, the very float `t` becomes) is the start of the next.
        let mut d_start = dist(t);
        for _ in 0..substeps.max(1) {
            let s = self.state;
            let d_mid = dist(t + 0.5 * h);
            let d_end = dist(t + h);
            let k1 = self.derivative(&s, u, d_start);
            let k2 = self.derivative(&add(&s, &k1, 0.5 * h), u, d_mid);
            let k3 = self.derivative(&add(&s, &k2, 0.5 * h), u, d_mid);
            let k4 = self.derivative(&add(&s, &k3, h), u, d_end);
            d_start = d_end;
            let mut n = PlantState {
                z: s.z + h / 6.0 * (k1.z + 2.0 * k2.z + 2.0 * k3.z + k4.z),
                v: s.v + h / 6.0 * (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v),
                i: s.i + h / 6.0 * (k1.i + 2.0 * k2.i + 2.0 * k3.i + k4.i),
            };
            n.i =
                n.i.clamp(-self.params.current_limit_a, self.params.current_limit_a);
            self.state = n;
            t += h;
            self.track_contact();
        }
    }

    fn track_contact(&mut self) {
        let pen = self.state.z.abs() - self.params.clearance_m;
        if pen > 0.0 {
            if !self.in_contact {
                self.contact.touchdowns += 1;
            }
            self.in_contact = true;
            self.contact.max_penetration_m = self.contact.max_penetration_m.max(pen);
        } else if pen < -CONTACT_SEPARATION_M {
            self.in_contact = false;
        }
    }
}

fn add(s: &PlantState, k: &PlantState, h: f64) -> PlantState {
    PlantState {
        z: s.z + h * k.z,
        v: s.v + h * k.v,
        i: s.i + h * k.i,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-4;

    fn no_dist(_: f64) -> DisturbanceValue {
        DisturbanceValue::default()
    }

    /// Small-signal current response of the amplifier with the rotor clamped (v = 0): the
    /// -3 dB frequency must be `(R + k_amp k_is) / (2π L)`: 764 Hz at -0.1 mm, 821 Hz at +0.1 mm.
    fn bandwidth_hz(z: f64) -> f64 {
        let mut params = PlantParams::paper();
        params.mass_kg = 1e12; // clamp the rotor: only the electrical circuit responds
        let mut p = Plant::new(params, z);
        p.set_state(PlantState { z, v: 0.0, i: 0.0 });
        // small: the inductance depends on the current (a 1 mA step moves it by 0.1 %)
        let u = 0.001;
        // time constant from the step response: i reaches 63.2 % at t = 1/w
        let target = (1.0 - (-1.0f64).exp()) * (p.params().k_wz() * u);
        let dt = 1e-7;
        let mut t = 0.0;
        while p.state().i < target {
            p.advance(t, dt, 1, u, &no_dist);
            t += dt;
            assert!(t < 1e-2);
        }
        1.0 / (2.0 * std::f64::consts::PI * t)
    }

    #[test]
    fn amplifier_bandwidth_spans_764_to_821_hz() {
        let lo = bandwidth_hz(-0.1e-3);
        let mid = bandwidth_hz(0.0);
        let hi = bandwidth_hz(0.1e-3);
        assert!((lo - 764.5).abs() < 3.0, "{lo}");
        assert!((hi - 820.8).abs() < 3.0, "{hi}");
        assert!(mid > lo && mid < hi);
    }

    #[test]
    fn amplifier_saturates_at_supply() {
        let p = Plant::new(PlantParams::paper(), 0.0);
        assert_eq!(p.amplifier_voltage(10.0, 0.0, 0.0), 24.0);
        assert_eq!(p.amplifier_voltage(-10.0, 0.0, 0.0), -24.0);
        assert!((p.amplifier_voltage(0.01, 0.0, 0.0) - 2.32).abs() < 1e-12);
    }

    #[test]
    fn open_loop_is_unstable_at_139_hz() {
        // with the coil current held (huge inductance), z grows like cosh(p t), p = sqrt(Kxz/m)
        let mut params = PlantParams::paper();
        params.inductance = crate::plant::params::ThreePoint {
            minus: 1e9,
            centre: 1e9,
            plus: 1e9,
        };
        let mut p = Plant::new(params, 0.0);
        p.set_state(PlantState {
            z: 1e-9,
            v: 0.0,
            i: 0.0,
        });
        let dt = 1e-4;
        for k in 0..20 {
            p.advance(k as f64 * dt, dt, 10, 0.0, &no_dist);
        }
        let pole = (65.58e3f64 / 0.086).sqrt();
        let expect = 1e-9 * (pole * 20.0 * dt).cosh();
        assert!(
            (p.state().z / expect - 1.0).abs() < 0.01,
            "{} vs {expect}",
            p.state().z
        );
        assert!((pole / (2.0 * std::f64::consts::PI) - 139.0).abs() < 1.0);
    }

    #[test]
    fn back_emf_opposes_motion() {
        let p = Plant::new(PlantParams::paper(), 0.0);
        let s = PlantState {
            z: 0.0,
            v: 0.01,
            i: 0.0,
        };
        let d = p.derivative(&s, 0.0, DisturbanceValue::default());
        // di/dt = -Kiz v / L
        assert!((d.i - (-73.46 * 0.01 / 47.32e-3)).abs() < 1e-9);
    }

    #[test]
    fn protective_bearing_stops_the_rotor_and_reports_touchdown() {
        let mut p = Plant::new(PlantParams::paper(), 0.0);
        p.set_state(PlantState {
            z: 0.29e-3,
            v: 0.2,
            i: 0.0,
        });
        let mut peak: f64 = 0.0;
        for k in 0..100 {
            p.advance(k as f64 * T, T, 20, 0.0, &no_dist);
            peak = peak.max(p.state().z);
        }
        let c = p.take_contact();
        assert!(c.touchdowns >= 1);
        assert!(
            c.max_penetration_m > 0.0 && c.max_penetration_m < 0.05e-3,
            "{c:?}"
        );
        assert!(peak < 0.35e-3);
        assert_eq!(p.take_contact().touchdowns, 0, "tally resets");
    }

    #[test]
    fn a_landed_rotor_rests_on_the_bearing() {
        for side in [-1.0, 1.0] {
            let mut p = Plant::landed(PlantParams::paper(), side);
            let z0 = p.state().z;
            assert!(z0 * side > 0.3e-3 && z0 * side < 0.302e-3, "{z0}");
            for k in 0..100 {
                p.advance(k as f64 * T, T, 10, 0.0, &no_dist);
            }
            assert!((p.state().z - z0).abs() < 1e-9, "{:?}", p.state());
            assert_eq!(p.take_contact().touchdowns, 0, "resting is not a touchdown");
        }
    }

    #[test]
    fn current_limit_holds() {
        let mut p = Plant::new(PlantParams::paper(), 0.0);
        p.set_state(PlantState {
            z: 0.0,
            v: 0.0,
            i: 0.0,
        });
        let mut params = p.params().clone();
        params.mass_kg = 1e12;
        let mut p = Plant::new(params, 0.0);
        for k in 0..200 {
            p.advance(k as f64 * T, T, 10, 5.0, &no_dist);
        }
        assert!((p.state().i - 1.5).abs() < 1e-12);
    }

    /// RK4 at the default 10 substeps agrees with 80 substeps on a large-motion case with
    /// back-EMF inside both amplifier limits (the amplifier stays linear: its peaks are asserted
    /// below the supply and the current limit) and between the flux map's kinks in position
    /// (its profiles are piecewise in z at 0 and ±0.1 mm): the error falls like h^4.
    #[test]
    fn rk4_converges_against_a_finer_step() {
        let run = |n: u32| {
            let mut p = Plant::new(PlantParams::paper(), 0.0);
            p.set_state(PlantState {
                z: 20e-6,
                v: 0.0,
                i: 0.0,
            });
            let dist = |t: f64| DisturbanceValue {
                rotor_force_n: 3.0 * (300.0 * t).sin(),
                amplifier_v: 0.0,
            };
            let (mut v_peak, mut i_peak) = (0.0f64, 0.0f64);
            let (mut z_min, mut z_max) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..25 {
                // a crude PD on the true state, so the run stays in range
                let s = p.state();
                let u = -(1.2e4 * s.z + 15.0 * s.v) / 232.0 * 236.0 / 73.46;
                p.advance(k as f64 * T, T, n, u, &dist);
                let s = p.state();
                v_peak = v_peak.max(p.amplifier_voltage(u, 0.0, s.i).abs());
                i_peak = i_peak.max(s.i.abs());
                z_min = z_min.min(s.z);
                z_max = z_max.max(s.z);
            }
            (p.state(), v_peak, i_peak, (z_min, z_max))
        };
        let (fine, v_peak, i_peak, (z_min, z_max)) = run(80);
        assert!(
            z_min > 0.0 && z_max < 0.1e-3,
            "clear of the flux map's kinks in z (0 and ±0.1 mm): {z_min} .. {z_max}"
        );
        let p = PlantParams::paper();
        assert!(
            v_peak < 0.5 * p.supply_v && i_peak < 0.5 * p.current_limit_a,
            "the linear case stays inside the limits: {v_peak} V, {i_peak} A"
        );
        let e10 = (run(10).0.z - fine.z).abs();
        let e20 = (run(20).0.z - fine.z).abs();
        assert!(fine.z.abs() > 50e-6, "the case must move the rotor far");
        assert!(e10 < 1e-9 * fine.z.abs(), "e10 = {e10}, z = {}", fine.z);
        // fourth order: halving h divides the error by about 16
        assert!(e20 < e10 / 8.0, "e10 {e10} e20 {e20}");
    }

    /// The plant conserves energy: along a closed-loop trajectory clear of the bearing and
    /// the amplifier's limits, the energy the coil takes from the amplifier, `∫ i (v − R i) dt`,
    /// equals the change of the field's energy `i λ − W'` plus the rotor's kinetic energy
    /// (RK4 at 1 µs, the power integrated by the trapezoid rule over the same steps).
    #[test]
    fn the_plant_conserves_energy() {
        let params = PlantParams::paper();
        let mut p = Plant::new(params.clone(), 0.0);
        p.set_state(PlantState {
            z: 20e-6,
            v: 0.0,
            i: 0.0,
        });
        let energy = |p: &Plant| {
            let s = p.state();
            p.flux().field_energy(s.z, s.i) + 0.5 * params.mass_kg * s.v * s.v
        };
        let start = energy(&p);
        let (mut taken, mut gross) = (0.0, 0.0);
        let h = 1e-6;
        for k in 0..25 {
            let s = p.state();
            let u = -(1.2e4 * s.z + 15.0 * s.v) / 232.0 * 236.0 / 73.46;
            for j in 0..100 {
                let power = |p: &Plant| {
                    let i = p.state().i;
                    let v = p.amplifier_voltage(u, 0.0, i);
                    assert!(v.abs() < params.supply_v, "inside the supply");
                    i * (v - params.resistance_ohm * i)
                };
                let before = power(&p);
                p.advance(f64::from(k * 100 + j) * h, h, 1, u, &no_dist);
                let step = 0.5 * (before + power(&p)) * h;
                taken += step;
                gross += step.abs();
            }
        }
        let change = energy(&p) - start;
        assert!(gross > 1e-5, "energy moves: {gross} J");
        assert!(p.state().z.abs() < 0.29e-3, "clear of the bearing");
        assert!(
            (taken - change).abs() < 1e-5 * gross,
            "taken {taken} J, stored {change} J (of {gross} J moved)"
        );
    }

    /// The saturating case: the rotor rests against the protective bearing at +0.3 mm and a
    /// +2 V open-loop command drives the coil voltage into the +24 V supply and the current into
    /// the 1.5 A limit, pressing it into the bearing; then −2 V drives the voltage to −24 V and
    /// the current down through zero (stopped before the rotor lifts off). The supply clamp, the
    /// current clamp and the contact are kinks in the right-hand side, so RK4 is no longer
    /// fourth order across them; it must still converge: the error against 160 substeps falls
    /// as the step halves, and at 10 substeps it is below 1e-5 of the clearance, of the run's
    /// peak speed and of its peak current.
    #[test]
    fn rk4_converges_where_both_amplifier_limits_saturate() {
        let params = PlantParams::paper();
        let run = |n: u32| {
            let mut p = Plant::new(params.clone(), 0.0);
            p.set_state(PlantState {
                z: params.clearance_m,
                v: 0.0,
                i: 0.0,
            });
            let (mut at_supply, mut at_limit) = ([0u32; 2], 0u32);
            let mut peak = PlantState::default();
            for k in 0..116 {
                let u = if k < 100 { 2.0 } else { -2.0 };
                p.advance(k as f64 * T, T, n, u, &no_dist);
                let s = p.state();
                if p.amplifier_voltage(u, 0.0, s.i).abs() >= params.supply_v {
                    at_supply[usize::from(u < 0.0)] += 1;
                }
                if s.i >= params.current_limit_a {
                    at_limit += 1;
                }
                peak.v = peak.v.max(s.v.abs());
                peak.i = peak.i.max(s.i.abs());
            }
            (
                p.state(),
                at_supply,
                at_limit,
                p.contact(),
                p.in_contact(),
                peak,
            )
        };
        let (fine, at_supply, at_limit, contact, pressed, peak) = run(160);
        assert!(
            at_supply[0] > 20 && at_supply[1] > 12 && at_limit > 20,
            "both limits: periods at the supply (+, −) {at_supply:?}, at the current limit {at_limit}"
        );
        assert!(pressed && contact.touchdowns == 1, "{contact:?}");
        let err = |n: u32| {
            let s = run(n).0;
            // relative to the clearance and to the run's peak speed and current
            [
                (s.z - fine.z).abs() / params.clearance_m,
                (s.v - fine.v).abs() / peak.v,
                (s.i - fine.i).abs() / peak.i,
            ]
        };
        let (e10, e20, e40) = (err(10), err(20), err(40));
        for k in 0..3 {
            // observed: 4e-9, 3.4e-6 (the speed: the contact rings at 2.4 kHz), 2e-7
            assert!(e10[k] < 1e-5, "e10 {e10:?}");
            assert!(
                e20[k] < e10[k] && e40[k] < e20[k],
                "e10 {e10:?} e20 {e20:?} e40 {e40:?}"
            );
        }
    }
}
