//! Physical parameters of the axial bearing in SI units (paper section 3.1 and Table 2).
//!
//! The tables are given at three axial positions (−0.1 mm, centre, +0.1 mm); [`crate::plant::flux`]
//! interpolates between them. Stiffnesses are *local slopes* (`∂F/∂z`, `∂F/∂i`), which is what
//! the paper's finite-element figures 5b and 6b show.

use serde::Serialize;

/// A quantity tabulated at −0.1 mm, centre and +0.1 mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ThreePoint {
    /// Value at z = −0.1 mm.
    pub minus: f64,
    /// Value at z = 0.
    pub centre: f64,
    /// Value at z = +0.1 mm.
    pub plus: f64,
}

/// The axial offset of the table's outer points, m.
pub const TABLE_OFFSET_M: f64 = 0.1e-3;
/// Current at which the paper gives the reduced current stiffness, A.
pub const KIZ_TABLE_CURRENT_A: f64 = 0.4;

/// How the current stiffness depends on the coil current.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum KizModel {
    /// Small-signal value at 0 A, falling linearly with |i| to the 0.4 A value (paper Fig. 6b),
    /// continuing beyond 0.4 A down to a floor of half the 0.4 A value.
    Falling,
    /// The 0.4 A value at every current: the worst-case plants `*_0.4A`.
    Fixed04,
}

/// Everything the plant needs, SI units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlantParams {
    /// Rotor mass, kg (Table 2).
    pub mass_kg: f64,
    /// Displacement stiffness `Kxz`, N/m, positive (the paper prints it with a minus sign).
    pub kxz: ThreePoint,
    /// Small-signal current stiffness `Kiz` at 0 A, N/A.
    pub kiz_small: ThreePoint,
    /// Current stiffness at 0.4 A, N/A.
    pub kiz_04a: ThreePoint,
    /// Coil inductance, H (paper Fig. 8a).
    pub inductance: ThreePoint,
    /// Current-stiffness model.
    pub kiz_model: KizModel,
    /// Coil resistance `R`, Ω.
    pub resistance_ohm: f64,
    /// Forward gain of the current-controlled amplifier `k_amp`, V/V.
    pub k_amp: f64,
    /// Current feedback gain `k_is`, V/A.
    pub k_is: f64,
    /// Supply voltage: the amplifier output saturates at ± this, V.
    pub supply_v: f64,
    /// Hard current limit of the amplifier (chopper current limit), A.
    pub current_limit_a: f64,
    /// Scale of the motion-induced voltage `Kiz ż` in the coil (1: physical; 0: the paper's
    /// eq. 1-4, which leave it out; for ablation studies).
    pub back_emf_scale: f64,
    /// Radial clearance of the protective (touchdown) bearing, m.
    pub clearance_m: f64,
    /// Contact stiffness of the protective bearing, N/m.
    pub contact_stiffness: f64,
    /// Contact damping of the protective bearing, N·s/m.
    pub contact_damping: f64,
}

impl PlantParams {
    /// The pump of the paper: section 3.1 for stiffnesses and inductance, Table 2 for the mass,
    /// and the amplifier split of `docs/architecture.md` (`R + k_amp k_is = 236 Ω`).
    pub fn paper() -> Self {
        Self {
            mass_kg: 0.086,
            kxz: ThreePoint {
                minus: 75.48e3,
                centre: 65.58e3,
                plus: 68.56e3,
            },
            kiz_small: ThreePoint {
                minus: 80.66,
                centre: 73.46,
                plus: 73.46,
            },
            kiz_04a: ThreePoint {
                minus: 44.82,
                centre: 59.00,
                plus: 43.39,
            },
            inductance: ThreePoint {
                minus: 49.13e-3,
                centre: 47.32e-3,
                plus: 45.76e-3,
            },
            kiz_model: KizModel::Falling,
            resistance_ohm: 4.0,
            k_amp: 232.0,
            k_is: 1.0,
            supply_v: 24.0,
            current_limit_a: 1.5,
            back_emf_scale: 1.0,
            clearance_m: 0.3e-3,
            contact_stiffness: 2.0e7,
            // damping ratio 0.2 of the rotor on the contact spring: restitution about 0.5
            contact_damping: 2.0 * 0.2 * (2.0e7_f64 * 0.086).sqrt(),
        }
    }

    /// Effective resistance of the current loop `R + k_amp k_is`, Ω.
    pub fn r_eff(&self) -> f64 {
        self.resistance_ohm + self.k_amp * self.k_is
    }

    /// DC gain of the closed current loop `k_wz = k_amp / (R + k_amp k_is)`, A/V (eq. 4).
    pub fn k_wz(&self) -> f64 {
        self.k_amp / self.r_eff()
    }

    /// Small-signal amplifier bandwidth `w_pz = (R + k_amp k_is) / L`, rad/s (eq. 4).
    pub fn w_pz(&self, inductance_h: f64) -> f64 {
        self.r_eff() / inductance_h
    }
}

impl Default for PlantParams {
    fn default() -> Self {
        Self::paper()
    }
}
