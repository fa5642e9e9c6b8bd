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

use crate::wire::{U16Le, U32Le};

/// Signals per captured step.
pub const SIGNALS: usize = 6;

/// Steps per `CaptureRead` chunk at most: 16 steps of [`STEP_BYTES`], a 198-byte reply (29
/// ISO-TP frames), within [`crate::codec::MAX_RESPONSE_LEN`].
pub const CHUNK_SAMPLES: usize = 16;

/// Bytes of one captured step on the wire: its [`SIGNALS`] codes, each `i16` little-endian.
pub const STEP_BYTES: usize = SIGNALS * 2;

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

/// Answer to `CaptureRead`: up to [`CHUNK_SAMPLES`] steps from sample `index` on, fewer where
/// the node's ring or the capture ends (the host asks again from `index` + the steps it got).
/// The steps borrow from the node's ring: the reply is encoded where it is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct CaptureChunk<'a> {
    /// Index of the first step in the capture (0 = oldest).
    pub index: U16Le,
    /// The steps, [`STEP_BYTES`] each: the codes of [`Signal::ALL`] in order, `i16` LE.
    pub samples: &'a [u8],
}

impl CaptureChunk<'_> {
    /// Steps in the chunk.
    pub fn len(&self) -> usize {
        self.samples.len() / STEP_BYTES
    }

    /// Whether the chunk holds no step.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Step `k` of the chunk as codes.
    pub fn codes(&self, k: usize) -> Option<Codes> {
        let step = self.samples.get(k * STEP_BYTES..(k + 1) * STEP_BYTES)?;
        Some(decode_step(step.try_into().ok()?))
    }
}

/// A step's codes as their wire bytes.
pub fn encode_step(codes: Codes) -> [u8; STEP_BYTES] {
    let mut out = [0; STEP_BYTES];
    for (b, c) in out.chunks_exact_mut(2).zip(codes) {
        b.copy_from_slice(&c.to_le_bytes());
    }
    out
}

/// The codes of a step's wire bytes.
pub fn decode_step(bytes: &[u8; STEP_BYTES]) -> Codes {
    let mut out = [0; SIGNALS];
    for (c, b) in out.iter_mut().zip(bytes.chunks_exact(2)) {
        *c = i16::from_le_bytes([b[0], b[1]]);
    }
    out
}

const _: () = assert!(
    // seq, reply tag, index, the bytes' varint length (2 bytes), the bytes
    2 + 2 + 2 + CHUNK_SAMPLES * STEP_BYTES <= crate::codec::MAX_RESPONSE_LEN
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
        let codes = [1, -2, i16::MAX, i16::MIN, 0x1234, -300];
        let bytes = encode_step(codes);
        assert_eq!(&bytes[..4], &[0x01, 0x00, 0xFE, 0xFF]);
        assert_eq!(decode_step(&bytes), codes);
    }
}
