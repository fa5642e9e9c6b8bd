//! System identification on the wire (docs/sysid.md): a stepped sine injected at the
//! amplifier input while the rotor levitates, and the node's on-board correlation of the
//! measured signals with it.
//!
//! The host asks for one frequency at a time with `Op::SysidStart` (frequency, amplitude,
//! whole periods to correlate over; the settling time is the `sysid_settle_ms` parameter) and
//! reads [`SysidStatus`] with `Op::SysidStatus` until it is [`SysidPhase::Done`]: the phasors
//! of the coil current `i`, the displacement `z` and the total amplifier input `u` at the
//! excitation's frequency. Their ratios are the plant's `i/u` and `z/u` there (paper, section
//! 3.2), whatever the feedback does. Only these few numbers per frequency cross the bus.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::value::Raw;
use crate::wire::{U16Le, U32Le};

/// The control loop's sampling rate, Hz.
pub const SAMPLE_RATE_HZ: f32 = 10_000.0;

/// The highest excitation frequency a node accepts, as a share of the sampling rate (0.45 fs:
/// below Nyquist with room for the sample-and-hold's images).
pub const MAX_FREQ_SHARE: f32 = 0.45;

/// The highest excitation frequency a node accepts, Hz.
pub const MAX_FREQ_HZ: f32 = MAX_FREQ_SHARE * SAMPLE_RATE_HZ;

/// The lowest excitation frequency, Hz.
pub const MIN_FREQ_HZ: f32 = 1.0;

/// The longest correlation a node runs, steps (10 s): longer ones are refused
/// (`ErrorCode::OutOfRange`); f32 sums stay accurate well within it.
pub const MAX_MEASURE_STEPS: u32 = 100_000;

/// Resolution of `Op::SysidStart`'s frequency, Hz per unit.
pub const FREQ_LSB_HZ: f32 = 0.1;

/// Resolution of `Op::SysidStart`'s amplitude, V per unit (100 µV).
pub const AMPLITUDE_LSB_V: f32 = 1e-4;

/// The frequency field of `Op::SysidStart` for `hz` (rounded; `None` outside `0..=6553.5`).
pub fn freq_code(hz: f64) -> Option<U16Le> {
    code(hz, FREQ_LSB_HZ)
}

/// The amplitude field of `Op::SysidStart` for `volts` (rounded; `None` outside
/// `0..=6.5535`).
pub fn amplitude_code(volts: f64) -> Option<U16Le> {
    code(volts, AMPLITUDE_LSB_V)
}

fn code(v: f64, lsb: f32) -> Option<U16Le> {
    let c = v / f64::from(lsb);
    // within the u16 range after rounding (NaN fails both comparisons)
    if (-0.5..65535.5).contains(&c) {
        Some(U16Le((c + 0.5) as u16))
    } else {
        None
    }
}

/// Where an identification at one frequency is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum SysidPhase {
    /// None started since power-up.
    #[default]
    Idle,
    /// Excitation on, waiting `sysid_settle_ms` for the loop's transient to die out.
    Settling,
    /// Excitation on, correlating over the whole periods asked for.
    Measuring,
    /// Finished: excitation off, the phasors are valid.
    Done,
    /// Ended early: excitation off, [`SysidStatus::abort`] says why; the phasors are not valid.
    Aborted,
}

impl SysidPhase {
    /// Excitation on (settling or measuring).
    pub const fn running(self) -> bool {
        matches!(self, SysidPhase::Settling | SysidPhase::Measuring)
    }
}

/// Why an identification ended early.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum SysidAbort {
    /// It did not (any phase but [`SysidPhase::Aborted`]).
    #[default]
    None,
    /// `Op::SysidStop`, or the host closed its session.
    Stopped,
    /// A controller fault latched.
    Fault,
    /// The bearing left levitation (a landing, a touchdown, a lost displacement reading).
    NotLevitating,
    /// The law in force changed (a mode switch, a fault fallback to PID).
    ModeChanged,
    /// The host's session timed out (the host went silent).
    CommTimeout,
}

/// The state of the identification and, once done, its result: the answer to
/// `Op::SysidStart`, `Op::SysidStatus` and `Op::SysidStop`. The f32 fields travel as [`Raw`]
/// bits.
///
/// A phasor `X` of a signal `x` is `(2/N) Σ (x_k - x_0) (sin θ_k + j cos θ_k)` over the `N`
/// measured steps, `θ_k` the excitation's phase at step `k` (the excitation itself is
/// `amplitude · sin θ_k`), so `x_k ≈ x_0 + |X| sin(θ_k + arg X)`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct SysidStatus {
    /// Where it is.
    pub phase: SysidPhase,
    /// Why it ended early ([`SysidAbort::None`] unless aborted).
    pub abort: SysidAbort,
    /// The frequency excited, Hz (f32): the one asked for, moved so that `periods` whole
    /// periods are a whole number of steps.
    pub freq_hz: Raw,
    /// Excitation amplitude, V (f32).
    pub amplitude_v: Raw,
    /// Whole periods correlated over.
    pub periods: u8,
    /// Steps correlated so far (the whole correlation once done).
    pub measured: U32Le,
    /// Steps of the whole correlation.
    pub steps: U32Le,
    /// Phasor of the coil current, A: real part (f32).
    pub i_re: Raw,
    /// Phasor of the coil current, A: imaginary part (f32).
    pub i_im: Raw,
    /// Phasor of the displacement, m: real part (f32).
    pub z_re: Raw,
    /// Phasor of the displacement, m: imaginary part (f32).
    pub z_im: Raw,
    /// Phasor of the total amplifier input, V: real part (f32).
    pub u_re: Raw,
    /// Phasor of the total amplifier input, V: imaginary part (f32).
    pub u_im: Raw,
}

impl SysidStatus {
    /// An f32 field's value.
    pub fn f(raw: Raw) -> f32 {
        f32::from_bits(raw.bits())
    }

    /// The phasors `(i, z, u)` as `(re, im)` pairs.
    pub fn phasors(&self) -> [(f32, f32); 3] {
        let f = Self::f;
        [
            (f(self.i_re), f(self.i_im)),
            (f(self.z_re), f(self.z_im)),
            (f(self.u_re), f(self.u_im)),
        ]
    }

    /// Excitation on (settling or measuring).
    pub fn running(&self) -> bool {
        self.phase.running()
    }
}

/// Whether a frequency code of `Op::SysidStart` is below the node's limit
/// ([`MAX_FREQ_HZ`]) and at least [`MIN_FREQ_HZ`].
pub fn freq_code_in_range(code: U16Le) -> bool {
    let hz = f32::from(code.0) * FREQ_LSB_HZ;
    (MIN_FREQ_HZ..=MAX_FREQ_HZ).contains(&hz)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_and_refuse_what_does_not_fit() {
        assert_eq!(freq_code(123.46), Some(U16Le(1235)));
        assert_eq!(amplitude_code(0.02), Some(U16Le(200)));
        assert_eq!(freq_code(-1.0), None);
        assert_eq!(freq_code(f64::NAN), None);
        assert_eq!(amplitude_code(7.0), None);
        assert!(freq_code_in_range(U16Le(45_000)));
        assert!(!freq_code_in_range(U16Le(45_001)));
        assert!(!freq_code_in_range(U16Le(9)));
    }
}
