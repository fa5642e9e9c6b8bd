//! The six plants the paper's robustness claims are checked on: the rotor held at the centre,
//! −0.1 mm or +0.1 mm, each with the current stiffness falling from its small-signal value
//! (`Kiz` of Fig. 6b at 0 A) or fixed at its 0.4 A value.

use serde::Serialize;

use crate::params::{KizModel, PlantParams};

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
