//! Library behind `vcan-sim`: the axial AMB plant, disturbances and scenarios, running the real
//! controller in the loop.
#![deny(missing_docs)]

pub mod can_count;
pub mod can_loop;
pub mod can_pace;
pub mod can_storage;
pub mod cases;
pub mod control_doc;
pub mod demo;
pub mod disturbance;
pub mod experiments;
pub mod exponential;
pub mod fit;
pub mod glue;
pub mod inproc_bus;
pub mod integrator;
pub mod maps;
pub mod markdown;
pub mod params;
pub mod plant;
pub mod plot;
pub mod recorder;
pub mod report;
pub mod run;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod sweep;
