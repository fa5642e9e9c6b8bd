//! How the plant is integrated over one control period: the choice a [`crate::sim::SimConfig`]
//! and a [`crate::sim::scenario::Scenario`] carry.
//!
//! - [`Integrator::Rk4`], the reference: classic fourth-order Runge-Kutta with a fixed number
//!   of substeps per 100 µs period (10 by default, h = 10 µs), the disturbances evaluated at
//!   every stage.
//! - [`Integrator::Exponential`]: the exact discretisation of the plant linearised on a grid of
//!   positions and in contact with the protective bearing (`crate::plant::exponential`), one
//!   derivative evaluation per period. It falls back to the reference for any period near a
//!   kink of the plant (the protective bearing's edge, the amplifier's supply and current
//!   limits).

use serde::{Deserialize, Serialize};

/// Default RK4 substeps per control period (10 µs each).
pub const DEFAULT_SUBSTEPS: u32 = 10;

/// The plant's integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Fixed-step RK4, `substeps` per control period (at least 1): the reference.
    Rk4 {
        /// Substeps per 100 µs control period.
        substeps: u32,
    },
    /// Exponential integrator: per period, the plant linearised at the centre of its 5 µm
    /// position cell is integrated exactly (matrix exponential, zero-order hold on the command,
    /// the disturbances' best affine fit over the period), and the nonlinear remainder is
    /// extrapolated from this period's start and the last one's (second order, one derivative
    /// evaluation); pressed into the protective bearing, on the contact's linearisation.
    /// Periods at the bearing's edge or at an amplifier limit are integrated by RK4 with 5
    /// substeps (h = 20 µs).
    Exponential,
}

impl Integrator {
    /// The reference integrator at its default step.
    pub const REFERENCE: Integrator = Integrator::Rk4 {
        substeps: DEFAULT_SUBSTEPS,
    };

    /// Name in reports.
    pub fn name(self) -> String {
        match self {
            Integrator::Rk4 { substeps } => format!("rk4_{substeps}"),
            Integrator::Exponential => "exponential".to_owned(),
        }
    }
}

impl Default for Integrator {
    /// The reference (RK4, 10 substeps).
    fn default() -> Self {
        Self::REFERENCE
    }
}

/// The integrator as a command-line choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorChoice {
    /// RK4 with 10 substeps per period: the reference.
    Rk4,
    /// The exponential integrator.
    Exponential,
}

impl From<IntegratorChoice> for Integrator {
    fn from(c: IntegratorChoice) -> Self {
        match c {
            IntegratorChoice::Rk4 => Integrator::REFERENCE,
            IntegratorChoice::Exponential => Integrator::Exponential,
        }
    }
}
