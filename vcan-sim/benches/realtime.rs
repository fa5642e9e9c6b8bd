//! Real-time factor of the simulator (filled in with the Simulation).
fn main() {}
