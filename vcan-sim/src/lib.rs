//! Library behind `vcan-sim`: the axial AMB plant, disturbances and scenarios, running the real
//! controller in the loop.
#![deny(missing_docs)]

pub mod disturbance;
pub mod maps;
pub mod params;
pub mod plant;
pub mod sensor;
