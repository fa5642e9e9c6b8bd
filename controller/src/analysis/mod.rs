//! Off-loop analysis (f64, no_std): frequency responses, the sensitivity of eq. 17, the
//! conditions of eq. 13-14, PID margins with the one-sample delay, closed-loop poles and
//! disturbance-estimate tracking. Used by the tests here, by `vcan-sim paper` and by host-tool.
//!
//! Continuous responses: [`crate::tf::Tf::freq`] on the models of [`crate::nominal`].
//! Discrete responses: the implemented filters' `response`/`tf_z`, and [`DiscretePlant`], the
//! exact zero-order-hold sampling of the plant.

mod loops;
mod plant;
mod robust;
pub mod roots;

pub use loops::{
    Law, Margins, characteristic, closed_loop_radius, disturbance_to_displacement, is_stable,
    margins, pid_loop_gain, pid_loop_tf, pid_margins, tracking,
};
pub use plant::{DiscretePlant, Injection, Output};
pub use robust::{
    Peak, RobustCheck, delta_n, delta_w, eq13_14, eq13_14_for, peak, sensitivity_eq17,
    sensitivity_peak,
};

#[cfg(test)]
mod tests;
