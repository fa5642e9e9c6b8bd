//! Off-loop analysis (f64, no_std): frequency responses, the sensitivity of eq. 17, the
//! conditions of eq. 13-14, PID margins with the one-sample delay, closed-loop poles and
//! disturbance-estimate tracking. Used by the tests here, by `vcan-sim paper` and by host-tool.
//!
//! Continuous responses: [`crate::tf::Tf::freq`] on the models of [`crate::nominal`].
//! Discrete responses: the implemented filters' `response`/`tf_z`, and [`DiscretePlant`], the
//! exact zero-order-hold sampling of the plant.
//!
//! ```
//! use controller::analysis::{DiscretePlant, Law, is_stable, pid_margins, sensitivity_peak};
//! use controller::filter::SAMPLE_PERIOD;
//! use controller::nominal::{NominalModel, PhysicalParams};
//! use controller::Params;
//!
//! let law = Law::new(&Params::default(), &NominalModel::centre()).unwrap();
//! for (name, plant) in PhysicalParams::SIX {
//!     let sampled = DiscretePlant::new(&plant, true, SAMPLE_PERIOD); // with back-EMF
//!     assert!(is_stable(&law, &sampled), "CDOB on {name}");
//! }
//! let centre = DiscretePlant::new(&PhysicalParams::CENTRE, false, SAMPLE_PERIOD);
//! let m = pid_margins(&law.pid, &centre);
//! assert!(m.phase_margin_deg >= 25.0);
//! assert!((sensitivity_peak(0.0, 3e-4, 3e-4).value - 1.61).abs() < 0.02);
//! ```

mod keep_loop;
mod loops;
mod plant;
mod robust;
pub mod roots;

pub use keep_loop::{PidGains, inverse_model_terms, keep_loop, loop_mismatch};
pub use loops::{
    Law, Margins, characteristic, closed_loop_radius, disturbance_to_displacement,
    estimate_tracking, is_stable, margins, pid_loop_gain, pid_loop_tf, pid_margins, tracking,
};
/// Magnitude in dB and phase in degrees of a response value.
pub fn bode(h: num_complex::Complex64) -> (f64, f64) {
    (20.0 * libm::log10(h.norm()), h.arg().to_degrees())
}

pub use plant::{DiscretePlant, Injection, Output};
pub use robust::{
    Peak, RobustCheck, delta_n, delta_w, eq13_14, eq13_14_for, peak, sensitivity_eq17,
    sensitivity_peak,
};

#[cfg(test)]
mod tests;
