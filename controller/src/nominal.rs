//! The physical model of the axial bearing (paper, section 2 and 3.1) and the nominal model the
//! observers invert.
//!
//! Everything here is SI and f64; the loop uses f32 coefficients built from it.
//!
//! - rotor: `m z'' = Kxz z + Kiz i` (eq. 1), `Kxz > 0` (the paper prints -65.58 N/mm: a sign
//!   convention; with `Kxz > 0` the bearing is open-loop unstable as it must be),
//! - amplifier: `G_w = k_wz w_pz / (s + w_pz)`, `k_wz = k_amp / (R + k_amp k_is)`,
//!   `w_pz = (R + k_amp k_is) / L` (eq. 3-4),
//! - `G_d = Kiz / (m s² - Kxz)` (eq. 2) and `G_n = G_w G_d` (eq. 9's structure), volts to metres.
//!
//! The paper gives only the sum `R + k_amp k_is`: 236 Ω fits both 821 Hz at 45.76 mH and
//! 764 Hz at 49.13 mH. The split `R = 4 Ω`, `k_is = 1 V/A`, `k_amp = 232` is ours
//! (`docs/architecture.md`); it matters only to the plant's back-EMF and supply limit.

use crate::tf::Tf;

/// Rotor mass, kg (Table 2).
pub const ROTOR_MASS: f64 = 0.086;
/// Coil resistance, Ω (our split of the paper's `R + k_amp k_is = 236 Ω`).
pub const COIL_RESISTANCE: f64 = 4.0;
/// Amplifier forward gain `k_amp`, V/V.
pub const K_AMP: f64 = 232.0;
/// Amplifier current-feedback gain `k_is`, V/A.
pub const K_IS: f64 = 1.0;
/// Amplifier supply, volts (Table 1: 24 V input).
pub const SUPPLY_V: f64 = 24.0;

/// Physical parameters of one operating point, SI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalParams {
    /// Rotor mass `m`, kg.
    pub mass: f64,
    /// Displacement (negative) stiffness `Kxz`, N/m, positive for the unstable bearing.
    pub kxz: f64,
    /// Current stiffness `Kiz`, N/A.
    pub kiz: f64,
    /// Coil inductance `L`, H.
    pub inductance: f64,
    /// Coil resistance `R`, Ω.
    pub resistance: f64,
    /// Amplifier forward gain `k_amp`, V/V.
    pub k_amp: f64,
    /// Current-feedback gain `k_is`, V/A.
    pub k_is: f64,
}

const fn point(kxz_n_per_mm: f64, kiz: f64, l_mh: f64) -> PhysicalParams {
    PhysicalParams {
        mass: ROTOR_MASS,
        kxz: kxz_n_per_mm * 1e3,
        kiz,
        inductance: l_mh * 1e-3,
        resistance: COIL_RESISTANCE,
        k_amp: K_AMP,
        k_is: K_IS,
    }
}

impl PhysicalParams {
    /// Centre, small-signal current stiffness: the nominal model.
    pub const CENTRE: Self = point(65.58, 73.46, 47.32);
    /// -0.1 mm, small signal.
    pub const MINUS_100UM: Self = point(75.48, 80.66, 49.13);
    /// +0.1 mm, small signal.
    pub const PLUS_100UM: Self = point(68.56, 73.46, 45.76);
    /// Centre, current stiffness at 0.4 A.
    pub const CENTRE_04A: Self = point(65.58, 59.00, 47.32);
    /// -0.1 mm, current stiffness at 0.4 A.
    pub const MINUS_100UM_04A: Self = point(75.48, 44.82, 49.13);
    /// +0.1 mm, current stiffness at 0.4 A.
    pub const PLUS_100UM_04A: Self = point(68.56, 43.39, 45.76);

    /// The six plants of section 3.1 with the names `vcan-sim paper --json` uses.
    pub const SIX: [(&'static str, Self); 6] = [
        ("centre", Self::CENTRE),
        ("minus100um", Self::MINUS_100UM),
        ("plus100um", Self::PLUS_100UM),
        ("centre_0.4A", Self::CENTRE_04A),
        ("minus100um_0.4A", Self::MINUS_100UM_04A),
        ("plus100um_0.4A", Self::PLUS_100UM_04A),
    ];

    /// Amplifier DC gain `k_wz = k_amp / (R + k_amp k_is)`, A/V (eq. 4).
    pub fn k_wz(&self) -> f64 {
        self.k_amp / (self.resistance + self.k_amp * self.k_is)
    }

    /// Amplifier bandwidth `w_pz = (R + k_amp k_is) / L`, rad/s (eq. 4).
    pub fn w_pz(&self) -> f64 {
        (self.resistance + self.k_amp * self.k_is) / self.inductance
    }

    /// The unstable rotor pole `sqrt(Kxz / m)`, rad/s.
    pub fn unstable_pole(&self) -> f64 {
        libm::sqrt(self.kxz / self.mass)
    }

    /// The model of eq. 1-4 of this operating point.
    pub fn model(&self) -> NominalModel {
        NominalModel {
            mass: self.mass,
            kxz: self.kxz,
            kiz: self.kiz,
            k_wz: self.k_wz(),
            w_pz: self.w_pz(),
        }
    }
}

/// The nominal model (eq. 1-4) the observers invert: SI units, volts in, metres out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NominalModel {
    /// Rotor mass, kg.
    pub mass: f64,
    /// Displacement stiffness `Kxz > 0`, N/m.
    pub kxz: f64,
    /// Current stiffness, N/A.
    pub kiz: f64,
    /// Amplifier DC gain, A/V.
    pub k_wz: f64,
    /// Amplifier bandwidth, rad/s.
    pub w_pz: f64,
}

impl NominalModel {
    /// The centre-plant model the shipped controller uses.
    pub fn centre() -> Self {
        PhysicalParams::CENTRE.model()
    }

    /// Amplifier `G_w(s) = k_wz w_pz / (s + w_pz)`, A/V (eq. 3).
    pub fn g_w(&self) -> Tf {
        Tf::new(&[self.k_wz * self.w_pz], &[self.w_pz, 1.0])
    }

    /// Rotor `G_d(s) = Kiz / (m s² - Kxz)`, m/A (eq. 2).
    pub fn g_d(&self) -> Tf {
        Tf::new(&[self.kiz], &[-self.kxz, 0.0, self.mass])
    }

    /// Plant `G_n(s) = G_w G_d`, m/V (the structure of eq. 9).
    pub fn g_n(&self) -> Tf {
        self.g_w().series(&self.g_d())
    }

    /// Unstable pole `sqrt(Kxz/m)`, rad/s.
    pub fn unstable_pole(&self) -> f64 {
        libm::sqrt(self.kxz / self.mass)
    }

    /// True if every parameter is finite and positive.
    pub fn is_valid(&self) -> bool {
        [self.mass, self.kxz, self.kiz, self.k_wz, self.w_pz]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0)
    }
}

impl Default for NominalModel {
    fn default() -> Self {
        Self::centre()
    }
}

/// Table 2's identified model and PID, as printed (units unknown: the DSP's internal scaling).
///
/// Kept as a named alternative for analysis only. **Its problem:** with eq. 5's PID built from
/// the printed gains, the loop `PID × G_n` has no stable closed loop for any gain of either sign
/// (see `analysis::tests::table2_has_no_stabilising_gain`, which scans the gain), and
/// `w_pz = 103 rad/s` contradicts the stated 764-821 Hz amplifier bandwidth. `Λ3/Λ2 = 103`
/// equals the printed `w_pz`, which suggests `Λ1 = 110` is a misprint of 103. The controller
/// is therefore built in SI from section 3.1 instead ([`NominalModel::centre`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdentifiedModel {
    /// Λ1 (printed 110).
    pub lambda1: f64,
    /// Λ2.
    pub lambda2: f64,
    /// Λ3.
    pub lambda3: f64,
    /// Λ4.
    pub lambda4: f64,
    /// Amplifier gain `k_wz` as printed.
    pub k_wz: f64,
    /// Amplifier bandwidth `w_pz` as printed.
    pub w_pz: f64,
    /// Printed PID `kp`.
    pub kp: f64,
    /// Printed PID `ki`.
    pub ki: f64,
    /// Printed PID `kd`.
    pub kd: f64,
    /// Printed PID `kf`.
    pub kf: f64,
    /// Printed `g_ob`.
    pub g_ob: f64,
}

impl IdentifiedModel {
    /// Table 2 as printed.
    pub const TABLE2: Self = Self {
        lambda1: 110.0,
        lambda2: 1.756e4,
        lambda3: 1.809e6,
        lambda4: 5.373e3,
        k_wz: 0.0055,
        w_pz: 103.0,
        kp: 0.0005,
        ki: 0.05,
        kd: 0.01,
        kf: 0.0002,
        g_ob: 0.7,
    };

    /// `G_n(s) = Λ4 / (s³ + Λ1 s² - Λ2 s - Λ3)` (eq. 9).
    pub fn g_n(&self) -> Tf {
        Tf::new(
            &[self.lambda4],
            &[-self.lambda3, -self.lambda2, self.lambda1, 1.0],
        )
    }

    /// `G_w(s) = k_wz w_pz / (s + w_pz)` with the printed values.
    pub fn g_w(&self) -> Tf {
        Tf::new(&[self.k_wz * self.w_pz], &[self.w_pz, 1.0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn section_3_1_figures() {
        let c = PhysicalParams::CENTRE;
        let hz = c.unstable_pole() / (2.0 * PI);
        assert!((hz - 139.0).abs() < 0.5, "unstable pole {hz} Hz");
        let bw_plus = PhysicalParams::PLUS_100UM.w_pz() / (2.0 * PI);
        let bw_minus = PhysicalParams::MINUS_100UM.w_pz() / (2.0 * PI);
        assert!((bw_plus - 821.0).abs() < 1.0, "{bw_plus}");
        assert!((bw_minus - 764.0).abs() < 1.0, "{bw_minus}");
        assert!((c.k_wz() - 0.983).abs() < 1e-3);
    }

    #[test]
    fn g_n_is_the_product() {
        let m = NominalModel::centre();
        let w = 700.0;
        let a = m.g_n().freq(w);
        let b = m.g_w().freq(w) * m.g_d().freq(w);
        assert!((a - b).norm() < 1e-12 * b.norm());
        // DC gain of the unstable plant is negative: -Kiz k_wz / Kxz.
        let dc = m.g_n().freq(0.0).re;
        assert!((dc + m.kiz * m.k_wz / m.kxz).abs() < 1e-12);
    }

    #[test]
    fn table2_ratio_suggests_a_misprint() {
        let t = IdentifiedModel::TABLE2;
        assert!((t.lambda3 / t.lambda2 - t.w_pz).abs() < 0.1);
        assert!((t.lambda1 - t.w_pz).abs() > 1.0);
    }
}
