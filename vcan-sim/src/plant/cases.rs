//! The six plants the paper's robustness claims are checked on: the rotor held at the centre,
//! −0.1 mm or +0.1 mm, each with the current stiffness falling from its small-signal value
//! (`Kiz` of Fig. 6b at 0 A) or fixed at its 0.4 A value.

use serde::Serialize;

use crate::plant::params::{KizModel, PlantParams};

/// One of the six plants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum PlantCase {
    /// Centre, small-signal current stiffness.
    Centre,
    /// −0.1 mm, small-signal current stiffness.
    Minus100um,
    /// +0.1 mm, small-signal current stiffness.
    Plus100um,
    /// Centre, 0.4 A current stiffness.
    Centre04A,
    /// −0.1 mm, 0.4 A current stiffness.
    Minus100um04A,
    /// +0.1 mm, 0.4 A current stiffness.
    Plus100um04A,
}

impl PlantCase {
    /// All six, in report order.
    pub const ALL: [PlantCase; 6] = [
        PlantCase::Centre,
        PlantCase::Minus100um,
        PlantCase::Plus100um,
        PlantCase::Centre04A,
        PlantCase::Minus100um04A,
        PlantCase::Plus100um04A,
    ];

    /// The three small-signal plants (the paper's positions).
    pub const POSITIONS: [PlantCase; 3] = [
        PlantCase::Centre,
        PlantCase::Minus100um,
        PlantCase::Plus100um,
    ];

    /// Name in reports and JSON.
    pub fn name(self) -> &'static str {
        match self {
            PlantCase::Centre => "centre",
            PlantCase::Minus100um => "minus100um",
            PlantCase::Plus100um => "plus100um",
            PlantCase::Centre04A => "centre_0.4A",
            PlantCase::Minus100um04A => "minus100um_0.4A",
            PlantCase::Plus100um04A => "plus100um_0.4A",
        }
    }

    /// Operating position (the controller's setpoint `z_ref`), m.
    pub fn offset_m(self) -> f64 {
        match self {
            PlantCase::Centre | PlantCase::Centre04A => 0.0,
            PlantCase::Minus100um | PlantCase::Minus100um04A => -0.1e-3,
            PlantCase::Plus100um | PlantCase::Plus100um04A => 0.1e-3,
        }
    }

    /// Current-stiffness model of the case.
    pub fn kiz_model(self) -> KizModel {
        match self {
            PlantCase::Centre | PlantCase::Minus100um | PlantCase::Plus100um => KizModel::Falling,
            _ => KizModel::Fixed04,
        }
    }

    /// Plant parameters of the case (the paper's pump with this current-stiffness model).
    pub fn params(self) -> PlantParams {
        PlantParams {
            kiz_model: self.kiz_model(),
            ..PlantParams::paper()
        }
    }

    /// The plant linearised at the case's rest point (its offset, the equilibrium current): the
    /// local slopes of the simulated flux map ([`crate::plant::flux::FluxMap::local`]), in the
    /// form `controller::analysis` takes.
    pub fn operating_point(self) -> controller::nominal::PhysicalParams {
        let p = self.params();
        let (_, local) = crate::plant::flux::FluxMap::fit(&p).operating_point(self.offset_m());
        controller::nominal::PhysicalParams {
            mass: p.mass_kg,
            kxz: local.kxz,
            kiz: local.kiz,
            inductance: local.inductance,
            resistance: p.resistance_ohm,
            k_amp: p.k_amp,
            k_is: p.k_is,
        }
    }

    /// The case with offset `offset_um` µm (0, −100 or +100) and small-signal `Kiz`.
    pub fn at_offset_um(offset_um: i32) -> Option<PlantCase> {
        match offset_um {
            0 => Some(PlantCase::Centre),
            -100 => Some(PlantCase::Minus100um),
            100 => Some(PlantCase::Plus100um),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operating_points_are_the_flux_maps_slopes() {
        // at the centre (no holding current) the printed small-signal figures, exactly
        let p = PlantCase::Centre.operating_point();
        assert!((p.kxz - 65.58e3).abs() < 1e-6, "{}", p.kxz);
        assert!((p.kiz - 73.46).abs() < 1e-9, "{}", p.kiz);
        assert!((p.inductance - 47.32e-3).abs() < 1e-12, "{}", p.inductance);
        // the unstable pole sqrt(Kxz/m) near 139 Hz
        let pole_hz = (p.kxz / p.mass).sqrt() / (2.0 * std::f64::consts::PI);
        assert!((pole_hz - 139.0).abs() < 0.5, "{pole_hz}");
        // everywhere: the slopes of the simulated force and flux linkage at the rest point
        for case in PlantCase::ALL {
            let map = crate::plant::flux::FluxMap::fit(&case.params());
            let (z, i) = (case.offset_m(), map.equilibrium_current(case.offset_m()));
            assert!(map.force(z, i).abs() < 1e-9, "{case:?} at rest");
            let q = case.operating_point();
            let (hz, hi) = (1e-8, 1e-6);
            let kxz = (map.force(z + hz, i) - map.force(z - hz, i)) / (2.0 * hz);
            let kiz = (map.force(z, i + hi) - map.force(z, i - hi)) / (2.0 * hi);
            let l = (map.flux(z, i + hi) - map.flux(z, i - hi)) / (2.0 * hi);
            assert!(
                (kxz - q.kxz).abs() < 1e-4 * kxz,
                "{case:?}: {kxz} vs {}",
                q.kxz
            );
            assert!(
                (kiz - q.kiz).abs() < 1e-6 * kiz,
                "{case:?}: {kiz} vs {}",
                q.kiz
            );
            assert!(
                (l - q.inductance).abs() < 1e-6 * l,
                "{case:?}: {l} vs {}",
                q.inductance
            );
        }
    }
}
