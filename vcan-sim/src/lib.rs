//! controller in the loop.
#![deny(missing_docs)]

pub mod can_pace;
pub mod can_storage;
pub mod cases;
pub mod disturbance;
pub mod fit;
mod glue;
pub mod linear;
pub mod maps;
pub mod params;
pub mod plant;
pub mod plot;
pub mod recorder;
pub mod run;
pub mod scenario;
pub mod sensor;
pub mod sim;
