//! Why a filter could not be built.

use core::fmt;

/// Why a filter builder refused its input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum FilterError {
    /// A parameter or coefficient is NaN or infinite.
    NonFinite,
    /// A parameter lies outside its allowed range (e.g. a non-positive time constant or a
    /// prewarp frequency at or above Nyquist).
    OutOfRange,
    /// The section is improper (more zeros than poles) or its denominator vanishes.
    Unrealisable,
    /// The continuous denominator has a right-half-plane root (the discrete filter would diverge).
    Unstable,
}

impl fmt::Display for FilterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::NonFinite => "filter parameter is not finite",
            Self::OutOfRange => "filter parameter out of range",
            Self::Unrealisable => "filter section is improper or its denominator vanishes",
            Self::Unstable => "filter denominator has a right-half-plane root",
        })
    }
}

impl core::error::Error for FilterError {}
