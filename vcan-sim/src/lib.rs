//! Library behind `vcan-sim`: the axial AMB plant, disturbances and scenarios, running the real
//! controller in the loop.
//!
//! Where each part lives:
//! - [`plant`]: the physics — bearing maps, parameters, coil and rotor, sensors, the six
//!   plants, and the integrators (RK4 reference, exponential);
//! - [`sim`]: the closed loop — the real controller as control law, disturbances, scenarios
//!   and recorded signals;
//! - [`can`]: the CAN side — the pump's 10 kHz loop with its node, pacing, flash storage,
//!   the in-process bus, and `vcan-sim run` on SocketCAN;
//! - [`demo`]: `vcan-sim demo`, the Fig. 13 session through the real stack;
//! - [`experiments`]: `vcan-sim paper` and `control-tables`, the paper's results recomputed;
//! - [`sweep`]: `vcan-sim sweep`, Monte-Carlo and grid robustness sweeps;
//! - [`measure`] and [`plot`]: signal measures and SVG plots shared by the above.
#![deny(missing_docs)]

pub mod can;
pub mod demo;
pub mod experiments;
pub mod measure;
pub mod plant;
pub mod plot;
pub mod sim;
pub mod sweep;
