//! Position- and current-dependent bearing characteristics: `Kxz(z)`, `Kiz(z, i)`, `L(z)`,
//! and the forces they integrate to.
//!
//! Each tabulated quantity is piecewise linear in `z` through its three points and extrapolated
//! linearly beyond ±0.1 mm, up to the protective clearance, where it is held (the rotor cannot
//! go much further). The bearing force is the integral of the local stiffnesses:
//! `F(z, i) = ∫₀ᶻ Kxz(ζ) dζ + ∫₀ⁱ Kiz(z, ι) dι`, so that the local slopes of the simulated force
//! are exactly the tabulated stiffnesses (a literal `Kxz(z)·z` would make the local stiffness
//! `Kxz + z·Kxz'`, not the paper's value).

use crate::plant::params::{
    KIZ_TABLE_CURRENT_A, KizModel, PlantParams, TABLE_OFFSET_M, ThreePoint,
};

/// Fraction of the 0.4 A current stiffness below which `Kiz` does not fall at high current.
const KIZ_FLOOR_FRACTION: f64 = 0.5;

impl ThreePoint {
    /// Slope on the side of `z` (per metre).
    fn slope(&self, z: f64) -> f64 {
        if z >= 0.0 {
            (self.plus - self.centre) / TABLE_OFFSET_M
        } else {
            (self.centre - self.minus) / TABLE_OFFSET_M
        }
    }

    /// Piecewise-linear value at `z`, held beyond `limit` (m).
    pub fn at(&self, z: f64, limit: f64) -> f64 {
        let z = z.clamp(-limit, limit);
        self.centre + self.slope(z) * z
    }

    /// `∫₀ᶻ value(ζ) dζ`, consistent with [`ThreePoint::at`] (held beyond `limit`).
    pub fn integral(&self, z: f64, limit: f64) -> f64 {
        let zc = z.clamp(-limit, limit);
        let inner = self.centre * zc + 0.5 * self.slope(zc) * zc * zc;
        inner + self.at(zc, limit) * (z - zc)
    }
}

/// The bearing maps of one plant, evaluated by the integrator.
#[derive(Debug, Clone)]
pub struct BearingMaps {
    p: PlantParams,
}

impl BearingMaps {
    /// Maps for `params`.
    pub fn new(params: &PlantParams) -> Self {
        Self { p: params.clone() }
    }

    /// Local displacement stiffness `∂F/∂z` at zero current, N/m.
    pub fn kxz(&self, z: f64) -> f64 {
        self.p.kxz.at(z, self.p.clearance_m)
    }

    /// Coil inductance at `z`, H.
    pub fn inductance(&self, z: f64) -> f64 {
        self.p.inductance.at(z, self.p.clearance_m)
    }

    /// `(K0, K04, floor)`: small-signal and 0.4 A current stiffness at `z` and the floor, N/A.
    fn kiz_points(&self, z: f64) -> (f64, f64, f64) {
        let k04 = self.p.kiz_04a.at(z, self.p.clearance_m);
        match self.p.kiz_model {
            KizModel::Falling => (
                self.p.kiz_small.at(z, self.p.clearance_m),
                k04,
                KIZ_FLOOR_FRACTION * k04,
            ),
            KizModel::Fixed04 => (k04, k04, k04),
        }
    }

    /// Local current stiffness `∂F/∂i` at `(z, i)`, N/A. Also the back-EMF coefficient, V·s/m.
    pub fn kiz(&self, z: f64, i: f64) -> f64 {
        kiz_from(self.kiz_points(z), i)
    }

    /// Force of the magnetic field at zero current, N: `∫₀ᶻ Kxz`.
    pub fn force_z(&self, z: f64) -> f64 {
        self.p.kxz.integral(z, self.p.clearance_m)
    }

    /// Force of the control current at `z`, N: `∫₀ⁱ Kiz(z, ι) dι` (odd in `i`).
    pub fn force_i(&self, z: f64, i: f64) -> f64 {
        force_i_from(self.kiz_points(z), i)
    }

    /// Total magnetic force `F(z, i)`, N.
    pub fn force(&self, z: f64, i: f64) -> f64 {
        self.force_z(z) + self.force_i(z, i)
    }

    /// `(F(z, i), Kiz(z, i))` with the stiffness tables read once: what the plant's derivative
    /// needs at every RK4 stage.
    pub fn force_and_kiz(&self, z: f64, i: f64) -> (f64, f64) {
        let points = self.kiz_points(z);
        (
            self.force_z(z) + force_i_from(points, i),
            kiz_from(points, i),
        )
    }

    /// Current that holds the rotor at rest at `z` (`F(z, i) = 0`), A, by bisection.
    pub fn equilibrium_current(&self, z: f64) -> f64 {
        let (mut lo, mut hi) = (-self.p.current_limit_a, self.p.current_limit_a);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if self.force(z, mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

/// `Kiz` at current `i` from the stiffness points `(K0, K04, floor)` at some `z`.
fn kiz_from((k0, k04, floor): (f64, f64, f64), i: f64) -> f64 {
    let fall = (k0 - k04) / KIZ_TABLE_CURRENT_A;
    (k0 - fall * i.abs()).max(floor)
}

/// `∫₀ⁱ Kiz dι` from the stiffness points `(K0, K04, floor)` at some `z` (odd in `i`).
fn force_i_from((k0, k04, floor): (f64, f64, f64), i: f64) -> f64 {
    let fall = (k0 - k04) / KIZ_TABLE_CURRENT_A;
    let a = i.abs();
    let g = if fall <= 0.0 {
        k0 * a
    } else {
        let knee = (k0 - floor) / fall;
        if a <= knee {
            k0 * a - 0.5 * fall * a * a
        } else {
            k0 * knee - 0.5 * fall * knee * knee + floor * (a - knee)
        }
    };
    g.copysign(i)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn maps() -> BearingMaps {
        BearingMaps::new(&PlantParams::paper())
    }

    #[test]
    fn tables_are_hit_exactly() {
        let m = maps();
        assert!((m.kxz(-0.1e-3) - 75.48e3).abs() < 1e-6);
        assert!((m.kxz(0.0) - 65.58e3).abs() < 1e-6);
        assert!((m.kxz(0.1e-3) - 68.56e3).abs() < 1e-6);
        assert!((m.inductance(-0.1e-3) - 49.13e-3).abs() < 1e-12);
        assert!((m.inductance(0.1e-3) - 45.76e-3).abs() < 1e-12);
        assert!((m.kiz(0.0, 0.0) - 73.46).abs() < 1e-9);
        assert!((m.kiz(0.0, 0.4) - 59.00).abs() < 1e-9);
        assert!((m.kiz(-0.1e-3, -0.4) - 44.82).abs() < 1e-9);
        assert!((m.kiz(0.1e-3, 0.4) - 43.39).abs() < 1e-9);
    }

    #[test]
    fn held_beyond_clearance_and_floored_at_high_current() {
        let m = maps();
        assert_eq!(m.kxz(1e-3), m.kxz(0.3e-3));
        assert!(m.kiz(-0.1e-3, 5.0) >= 0.5 * 44.82 - 1e-12);
        assert!(m.kiz(0.0, 0.2) < 73.46 && m.kiz(0.0, 0.2) > 59.0);
    }

    #[test]
    fn forces_are_the_integrals_of_the_stiffnesses() {
        let m = maps();
        let h = 1e-9;
        for &z in &[-0.35e-3, -0.2e-3, -0.05e-3, 0.03e-3, 0.15e-3, 0.31e-3] {
            let fd = (m.force_z(z + h) - m.force_z(z - h)) / (2.0 * h);
            assert!((fd - m.kxz(z)).abs() / m.kxz(z) < 1e-5, "z={z}");
            for &i in &[-1.2, -0.3, 0.1, 0.45, 0.9] {
                let di = 1e-7;
                let fi = (m.force_i(z, i + di) - m.force_i(z, i - di)) / (2.0 * di);
                assert!(
                    (fi - m.kiz(z, i)).abs() < 1e-4,
                    "z={z} i={i}: {fi} vs {}",
                    m.kiz(z, i)
                );
            }
        }
    }

    #[test]
    fn equilibrium_current_balances_the_offset() {
        let m = maps();
        assert!(m.equilibrium_current(0.0).abs() < 1e-12);
        let i = m.equilibrium_current(0.1e-3);
        assert!(i < -0.08 && i > -0.1, "{i}");
        assert!(m.force(0.1e-3, i).abs() < 1e-9);
    }
}
