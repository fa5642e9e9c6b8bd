//! The plant's small-signal model at an operating point: what an identification should find
//! there (the truth the sysid tests compare with), taken from the plant's own maps, so it
//! follows them when they change.
//!
//! At rest at `z0` with the current that holds it, the flux map's local coefficients there
//! (`FluxMap::operating_point`: `∂F/∂z`, `∂F/∂i` — also the back-EMF coefficient — and the
//! incremental inductance), and the amplifier's `k_wz`, `ω_pz` (eq. 4) for that inductance.

use controller::nominal::NominalModel;

use crate::plant::flux::FluxMap;
use crate::plant::params::PlantParams;

/// The linearised plant at one operating point, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmallSignal {
    /// Where, m.
    pub z0: f64,
    /// The holding current there, A.
    pub i0: f64,
    /// Rotor mass, kg.
    pub mass: f64,
    /// `∂F/∂z`, N/m (positive: the unstable bearing).
    pub kxz: f64,
    /// `∂F/∂i`, N/A.
    pub kiz: f64,
    /// Coil inductance, H.
    pub inductance: f64,
    /// Amplifier DC gain with the rotor held, A/V.
    pub k_wz: f64,
    /// Amplifier bandwidth with the rotor held, rad/s.
    pub w_pz: f64,
    /// Motion-induced voltage per velocity over the inductance, A/m (`back_emf_scale`
    /// included).
    pub back_emf: f64,
}

impl SmallSignal {
    /// The plant of `params` linearised at rest at `z0`.
    pub fn at(params: &PlantParams, z0: f64) -> Self {
        let (i0, local) = FluxMap::fit(params).operating_point(z0);
        Self {
            z0,
            i0,
            mass: params.mass_kg,
            kxz: local.kxz,
            kiz: local.kiz,
            inductance: local.inductance,
            k_wz: params.k_wz(),
            w_pz: params.w_pz(local.inductance),
            back_emf: params.back_emf_scale * local.kiz / local.inductance,
        }
    }

    /// The nominal model the observers would invert here: what an exact identification
    /// pushes with `set-model` (the back-EMF, which the observers do not model, left out).
    pub fn nominal_model(&self) -> NominalModel {
        NominalModel {
            mass: self.mass,
            kxz: self.kxz,
            kiz: self.kiz,
            k_wz: self.k_wz,
            w_pz: self.w_pz,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At the centre the small-signal values are the tables' (section 3.1).
    #[test]
    fn the_centre_is_the_table() {
        let s = SmallSignal::at(&PlantParams::paper(), 0.0);
        assert!(s.i0.abs() < 1e-9);
        assert!((s.kxz - 65.58e3).abs() < 1.0, "{s:?}");
        assert!((s.kiz - 73.46).abs() < 0.01, "{s:?}");
        assert!((s.w_pz - 236.0 / 47.32e-3).abs() < 1e-6, "{s:?}");
    }
}
