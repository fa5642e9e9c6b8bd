//! Discrete filters: coefficients apart from state (idsp style).
//!
//! A [`Biquad`] is an immutable coefficient set built once, outside the loop, by a validating
//! builder from a continuous section (Tustin at 10 kHz, optionally prewarped). Its state
//! ([`Df1`]) is a separate small struct; `process(&self, &mut state, x) -> y` cannot fail.
//! [`Sos`] cascades sections.

mod biquad;
mod error;
mod sos;

pub use biquad::{Biquad, Df1};
pub use error::FilterError;
pub use sos::{Sos, SosState};

/// Control period, seconds (10 kHz).
pub const SAMPLE_PERIOD: f64 = 1.0 / crate::SAMPLE_RATE_HZ as f64;
