//! The axial magnetic bearing controller of a maglev hydrogen recirculation pump.
//!
//! `no_std`, no heap. Implements the cascade-structured disturbance observer (CDOB) on top of an
//! incomplete-differential PID, stepped at 10 kHz.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

/// Control sampling rate of the loop, Hz.
pub const SAMPLE_RATE_HZ: f32 = 10_000.0;
