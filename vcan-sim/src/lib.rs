//! controller in the loop.
#![deny(missing_docs)]

pub mod cases;
pub mod disturbance;
pub mod fit;
pub mod linear;
pub mod maps;
pub mod params;
pub mod plant;
pub mod plot;
pub mod recorder;
pub mod sensor;
pub mod sim;
