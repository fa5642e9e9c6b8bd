//! Library behind `vcan-sim`: the axial AMB plant, disturbances and scenarios, running the real
//! controller in the loop.
#![deny(missing_docs)]
