//! Full-rate capture on the wire: the signals a capture records, their fixed-point codes, the
//! trigger and the status (requests `CaptureArm`, `CaptureTrigger`, `CaptureStatus`,
//! `CaptureRead` in [`crate::messages`]).
//!
//! A capture holds [`SIGNALS`] signals per control step as `i16` codes of fixed steps
//! ([`Signal::lsb`]): z in 10 nm (±327 µm, beyond the sensor's ±300 µm), i in 100 µA (±3.27 A,
//! beyond the sensor's ±1.5 A), the voltages in 100 µV (±3.27 V, beyond the amplifier
//! reference's ±1.53 V at the largest current limit). A value past a code's range saturates
//! at the code's end. The node uploads them in chunks of [`CHUNK_SAMPLES`] steps.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::wire::{I16Le, U16Le, U32Le};

/// Signals per captured step.
pub const SIGNALS: usize = 6;

/// Steps per `CaptureRead` chunk: 16 × 6 codes of 2 bytes, a 196-byte reply (28 ISO-TP
/// frames), within [`crate::codec::MAX_RESPONSE_LEN`].
pub const CHUNK_SAMPLES: usize = 16;

/// One captured step: the codes of [`Signal::ALL`], in that order.
pub type Codes = [i16; SIGNALS];

/// A captured signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Signal {
    /// Measured displacement, m.
    Z,
    /// Measured coil current, A.
    I,
    /// Amplifier reference, V.
    U,
    /// DOB A estimate, V at the amplifier input.
    D1,
    /// DOB B estimate, V at the amplifier input.
    D2,
    /// Fused estimate of the law in force, V at the amplifier input.
    DHat,
}

impl Signal {
    /// Every signal, in the order of a step's codes.
    pub const ALL: [Signal; SIGNALS] = [
        Signal::Z,
        Signal::I,
        Signal::U,
        Signal::D1,
        Signal::D2,
        Signal::DHat,
    ];

    /// Name (as in CSV headers and trigger expressions).
    pub const fn name(self) -> &'static str {
        match self {
            Signal::Z => "z",
            Signal::I => "i",
            Signal::U => "u",
            Signal::D1 => "d1",
            Signal::D2 => "d2",
            Signal::DHat => "d_hat",
        }
    }

    /// SI unit.
    pub const fn unit(self) -> &'static str {
        match self {
            Signal::Z => "m",
            Signal::I => "A",
            _ => "V",
        }
    }

    /// The value of one code step, SI.
    pub const fn lsb(self) -> f32 {
        match self {
            Signal::Z => 10e-9,
            Signal::I => 100e-6,
            _ => 100e-6,
        }
    }

    /// The code of `value` (SI): rounded to the nearest step, saturated at the code's range.
    pub fn code(self, value: f32) -> i16 {
        let steps = value / self.lsb();
        // `as` saturates (and maps NaN to 0); adding ±0.5 before it rounds half away from 0
        let rounded = if steps >= 0.0 {
            steps + 0.5
        } else {
            steps - 0.5
        };
        rounded as i16
    }

    /// The value of `code`, SI.
    pub fn value(self, code: i16) -> f32 {
        code as f32 * self.lsb()
    }
}

/// What ends a capture's pre-trigger part. Levels are codes of the signal they watch
/// ([`Signal::lsb`]): `AbsDHat { level: 500 }` fires at |d̂| > 50 mV.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub enum Trigger {
    /// Only a `CaptureTrigger` request.
    Manual,
    /// |z| above `level` (codes of 10 nm).
    AbsZ {
        /// Threshold, codes of [`Signal::Z`].
        level: U16Le,
    },
    /// |d̂| above `level` (codes of 100 µV).
    AbsDHat {
        /// Threshold, codes of [`Signal::DHat`].
        level: U16Le,
    },
    /// A controller fault rising (one not latched when the capture was armed).
    Fault,
}

/// Where a capture is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub enum CaptureState {
    /// Not armed (power-up, or the last capture's data was dropped by a new arm).
    #[default]
    Idle,
    /// Recording the pre-trigger part, waiting for the trigger.
    Armed,
    /// Triggered: recording the post-trigger part.
    Triggered,
    /// Complete: the samples can be read (`CaptureRead`).
    Done,
}

/// Answer to `CaptureArm`, `CaptureTrigger` and `CaptureStatus`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct CaptureStatus {
    /// Where the capture is.
    pub state: CaptureState,
    /// Steps the capture holds once done (the node's ring size).
    pub length: U16Le,
    /// Steps recorded before the trigger (when triggered or done; the pre-trigger part
    /// asked for, or fewer for a manual trigger before it filled).
    pub pre: U16Le,
    /// Steps recorded so far.
    pub recorded: U16Le,
    /// The controller's step counter of sample 0 (when done).
    pub first_counter: U32Le,
    /// The first sample recorded after reports were lost (the loop's report queue was full),
    /// or `0xFFFF` when the capture has no gap: samples before it and from it on are each
    /// contiguous, with steps missing in between.
    pub gap_at: U16Le,
    /// Steps lost after the trigger (saturating), in `gaps` gaps: with one gap, sample
    /// `gap_at` is step `first_counter + gap_at + lost`; with more, the steps of samples past
    /// `gap_at` are known only to within `lost`.
    pub lost: U16Le,
    /// Gaps after the trigger (saturating).
    pub gaps: u8,
}

impl CaptureStatus {
    /// `gap_at` of a capture without a gap.
    pub const NO_GAP: u16 = 0xFFFF;
}

/// Answer to `CaptureRead`: [`CHUNK_SAMPLES`] steps from sample `index` on (steps past the
/// end of the capture are zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct CaptureChunk {
    /// Index of the first step in the capture (0 = oldest).
    pub index: U16Le,
    /// The steps' codes, in [`Signal::ALL`]'s order.
    pub samples: [[I16Le; SIGNALS]; CHUNK_SAMPLES],
}

impl CaptureChunk {
    /// Step `k` of the chunk as plain codes.
    pub fn codes(&self, k: usize) -> Codes {
        self.samples[k].map(|c| c.0)
    }
}

const _: () = assert!(
    // seq, reply tag, index, the codes
    2 + 2 + CHUNK_SAMPLES * SIGNALS * 2 <= crate::codec::MAX_RESPONSE_LEN
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_to_the_nearest_step_and_saturate() {
        assert_eq!(Signal::Z.code(1e-6), 100);
        assert_eq!(Signal::Z.code(-1.004e-6), -100);
        assert_eq!(Signal::DHat.code(0.05), 500);
        assert_eq!(Signal::I.code(10.0), i16::MAX);
        assert_eq!(Signal::I.code(-10.0), i16::MIN);
        assert_eq!(Signal::U.code(f32::NAN), 0);
        let v = 0.123_45_f32;
        assert!((Signal::U.value(Signal::U.code(v)) - v).abs() <= Signal::U.lsb() / 2.0 + 1e-9);
    }
}
