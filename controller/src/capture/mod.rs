//! Full-rate capture: a RAM ring on the node that records z, i, u, d1, d2 and d̂ of every
//! control step (10 kHz), with a trigger (manual, |z| or |d̂| above a level, a fault rising)
//! and a pre/post-trigger split; the host reads it in chunks over ISO-TP while the loop runs
//! (`CaptureArm`, `CaptureTrigger`, `CaptureStatus`, `CaptureRead`, [`proto::capture`]). A
//! chunk's reply borrows its steps from the ring and is encoded where it is built
//! ([`Capture::chunk`]), so no reply carries 200 bytes of samples around.
//!
//! **Which context runs it.** The background: [`Capture::record`] is fed every
//! [`Report`] the node reads from the loop. The step already publishes
//! every signal a capture records (its [`Sample`](crate::Sample)), so recording costs the
//! interrupt nothing: no instruction of [`Realtime::step`](crate::link::Realtime::step)
//! changes. The background pays six float-to-`i16` conversions and one comparison per step.
//!
//! **Size.** [`CAPTURE_LEN`] = 2048 steps (204.8 ms at 10 kHz) of six `i16` codes: 24 KiB of
//! RAM, a fifth of a 128 KiB Cortex-M4F part (the firmware image's budget,
//! `controller/firmware/image/memory.x`). Codes and their steps: [`proto::capture::Signal`].
//!
//! **Gaps.** A report the loop could not queue (the background fell behind) is a step the
//! capture does not have. It is never spliced over silently: while armed, a gap restarts the
//! pre-trigger part (which is so always contiguous up to the trigger); after the trigger, the
//! first sample after a gap is reported as `gap_at`.

mod serve;

use proto::capture::{
    CHUNK_SAMPLES, CaptureChunk, CaptureState, CaptureStatus, Codes, SIGNALS, STEP_BYTES, Signal,
    Trigger, decode_step, encode_step,
};
use proto::{U16Le, U32Le};

use crate::Faults;
use crate::link::Report;

/// Steps a capture holds (204.8 ms at 10 kHz; 24 KiB).
pub const CAPTURE_LEN: usize = 2048;

const _: () = assert!(CAPTURE_LEN < CaptureStatus::NO_GAP as usize);

/// The ring's steps, each as its wire bytes (a chunk is a slice of it).
pub type Ring = [[u8; STEP_BYTES]; CAPTURE_LEN];

/// An empty ring (`const`: a static of it is zero-initialised, in `.bss`).
pub const fn empty_ring() -> Ring {
    [[0; STEP_BYTES]; CAPTURE_LEN]
}

/// Where a capture keeps its 24 KiB ring: in itself ([`Ring`], the default), or elsewhere
/// (`&'static mut Ring`: a firmware image's static, so the node that holds the capture is
/// built without the ring passing through the stack).
pub trait RingStore {
    /// The ring.
    fn steps(&self) -> &Ring;
    /// The ring, to record into.
    fn steps_mut(&mut self) -> &mut Ring;
}

impl RingStore for Ring {
    fn steps(&self) -> &Ring {
        self
    }
    fn steps_mut(&mut self) -> &mut Ring {
        self
    }
}

impl RingStore for &mut Ring {
    fn steps(&self) -> &Ring {
        self
    }
    fn steps_mut(&mut self) -> &mut Ring {
        self
    }
}

/// The ring and its state machine (idle → armed → triggered → done).
pub struct Capture<R: RingStore = Ring> {
    /// Each step's codes as their wire bytes (a chunk is a slice of it).
    ring: R,
    state: CaptureState,
    trigger: Trigger,
    /// Pre-trigger steps asked for.
    pre_target: u16,
    /// Where the next step goes.
    head: u16,
    /// Steps recorded since the arm (or the last gap while armed), at most `CAPTURE_LEN`.
    recorded: u16,
    /// Pre-trigger steps the capture holds (fixed at the trigger).
    pre: u16,
    /// Post-trigger steps still to record.
    post_left: u16,
    /// Step counter of the trigger sample (the first post-trigger one).
    trigger_counter: u32,
    gap_at: u16,
    lost: u16,
    gaps: u8,
    /// Faults latched when armed: a `Fault` trigger fires on one not among them.
    faults_at_arm: Faults,
}

impl Default for Capture {
    fn default() -> Self {
        Self::new()
    }
}

impl Capture {
    /// An idle capture with its ring inside (`const`: it can live in a static).
    pub const fn new() -> Self {
        Self::with_ring(empty_ring())
    }
}

impl<R: RingStore> Capture<R> {
    /// An idle capture recording into `ring`.
    pub const fn with_ring(ring: R) -> Self {
        Self {
            ring,
            state: CaptureState::Idle,
            trigger: Trigger::Manual,
            pre_target: 0,
            head: 0,
            recorded: 0,
            pre: 0,
            post_left: 0,
            trigger_counter: 0,
            gap_at: CaptureStatus::NO_GAP,
            lost: 0,
            gaps: 0,
            faults_at_arm: Faults::empty(),
        }
    }

    /// Arms a capture: the last one's data is dropped; `pre_percent` (at most 100) of the
    /// ring is recorded before `trigger` can fire. `faults` are the faults latched now (a
    /// `Fault` trigger waits for another).
    pub fn arm(
        &mut self,
        trigger: Trigger,
        pre_percent: u8,
        faults: Faults,
    ) -> Result<(), ArmError> {
        if pre_percent > 100 {
            return Err(ArmError::PreOutOfRange);
        }
        if let Trigger::AbsZ { level } | Trigger::AbsDHat { level } = trigger
            && (level.0 == 0 || level.0 > i16::MAX as u16)
        {
            return Err(ArmError::LevelOutOfRange);
        }
        // The last capture's state goes, its steps stay until overwritten (not copied).
        self.state = CaptureState::Idle;
        self.pre_target = 0;
        self.head = 0;
        self.recorded = 0;
        self.pre = 0;
        self.post_left = 0;
        self.trigger_counter = 0;
        self.gap_at = CaptureStatus::NO_GAP;
        self.lost = 0;
        self.gaps = 0;
        self.state = CaptureState::Armed;
        self.trigger = trigger;
        self.pre_target = (CAPTURE_LEN * pre_percent as usize / 100) as u16;
        self.faults_at_arm = faults;
        Ok(())
    }

    /// Triggers the armed capture now, with the pre-trigger steps it has (at most those asked
    /// for). The next step recorded is the first post-trigger one.
    pub fn trigger_now(&mut self) -> Result<(), NotArmed> {
        if self.state != CaptureState::Armed {
            return Err(NotArmed);
        }
        self.state = CaptureState::Triggered;
        self.pre = self.recorded.min(self.pre_target);
        self.post_left = CAPTURE_LEN as u16 - self.pre;
        // the counter is set from the next step recorded
        self.trigger_counter = u32::MAX;
        Ok(())
    }

    /// Records one step's report (call for every report, in order). O(1).
    pub fn record(&mut self, report: &Report) {
        match self.state {
            CaptureState::Idle | CaptureState::Done => return,
            CaptureState::Armed => {
                if report.dropped_before > 0 {
                    self.recorded = 0;
                }
                if self.recorded >= self.pre_target && self.fires(report) {
                    self.state = CaptureState::Triggered;
                    self.pre = self.pre_target;
                    self.post_left = CAPTURE_LEN as u16 - self.pre;
                    self.trigger_counter = u32::MAX;
                }
            }
            CaptureState::Triggered => {
                // steps lost just after a manual trigger with no pre part lose nothing
                let first_post = self.trigger_counter == u32::MAX;
                if report.dropped_before > 0 && !(first_post && self.pre == 0) {
                    self.note_gap(report.dropped_before);
                }
            }
        }
        if self.state == CaptureState::Triggered && self.trigger_counter == u32::MAX {
            self.trigger_counter = report.sample.counter;
            // steps lost between a manual trigger and this one (the gap noted above): the
            // pre part ends at the step before them
            if report.dropped_before > 0 && self.pre > 0 {
                self.trigger_counter = report.sample.counter.wrapping_sub(report.dropped_before);
            }
        }
        self.ring.steps_mut()[self.head as usize] = encode_step(codes(report));
        self.head = (self.head + 1) % CAPTURE_LEN as u16;
        if self.state == CaptureState::Armed {
            self.recorded = (self.recorded + 1).min(CAPTURE_LEN as u16);
        } else {
            self.post_left -= 1;
            if self.post_left == 0 {
                self.state = CaptureState::Done;
            }
        }
    }

    fn note_gap(&mut self, dropped: u32) {
        if self.gap_at == CaptureStatus::NO_GAP {
            self.gap_at = CAPTURE_LEN as u16 - self.post_left;
        }
        self.lost = self
            .lost
            .saturating_add(dropped.min(u16::MAX as u32) as u16);
        self.gaps = self.gaps.saturating_add(1);
    }

    fn fires(&self, report: &Report) -> bool {
        let s = &report.sample;
        match self.trigger {
            Trigger::Manual => false,
            Trigger::AbsZ { level } => Signal::Z.code(s.z).unsigned_abs() > level.0,
            Trigger::AbsDHat { level } => Signal::DHat.code(s.d_hat).unsigned_abs() > level.0,
            Trigger::Fault => report.faults_since.bits() & !self.faults_at_arm.bits() != 0,
        }
    }

    /// Where the capture is.
    pub fn state(&self) -> CaptureState {
        self.state
    }

    /// The status as on the wire.
    pub fn status(&self) -> CaptureStatus {
        let recorded = match self.state {
            CaptureState::Idle => 0,
            CaptureState::Armed => self.recorded,
            _ => CAPTURE_LEN as u16 - self.post_left,
        };
        let done = self.state == CaptureState::Done;
        CaptureStatus {
            state: self.state,
            length: U16Le(CAPTURE_LEN as u16),
            pre: U16Le(
                if matches!(self.state, CaptureState::Idle | CaptureState::Armed) {
                    0
                } else {
                    self.pre
                },
            ),
            recorded: U16Le(recorded),
            first_counter: U32Le(if done {
                self.trigger_counter.wrapping_sub(self.pre as u32)
            } else {
                0
            }),
            gap_at: U16Le(self.gap_at),
            lost: U16Le(self.lost),
            gaps: self.gaps,
        }
    }

    /// Step `index` of the finished capture (0 = oldest), `None` unless done or past the end.
    pub fn sample(&self, index: usize) -> Option<Codes> {
        if self.state != CaptureState::Done || index >= CAPTURE_LEN {
            return None;
        }
        // done: the ring is full and its oldest step is where the next would go
        Some(decode_step(&self.ring.steps()[self.ring_index(index)]))
    }

    fn ring_index(&self, index: usize) -> usize {
        (self.head as usize + index) % CAPTURE_LEN
    }

    /// Up to [`CHUNK_SAMPLES`] steps of the finished capture from step `index`, as one slice
    /// of the ring (fewer where the ring or the capture ends). `StateConflict` unless done,
    /// `IndexOutOfRange` at or past the end.
    pub fn chunk(&self, index: usize) -> Result<CaptureChunk<'_>, proto::ErrorCode> {
        if self.state != CaptureState::Done {
            return Err(proto::ErrorCode::StateConflict);
        }
        if index >= CAPTURE_LEN {
            return Err(proto::ErrorCode::IndexOutOfRange);
        }
        let start = self.ring_index(index);
        let n = CHUNK_SAMPLES
            .min(CAPTURE_LEN - index)
            .min(CAPTURE_LEN - start);
        Ok(CaptureChunk {
            index: U16Le(index as u16),
            samples: self.ring.steps()[start..start + n].as_flattened(),
        })
    }
}

/// The codes of a report's signals, in [`Signal::ALL`]'s order.
pub fn codes(report: &Report) -> Codes {
    let s = &report.sample;
    let values = [s.z, s.i, s.u, s.d1, s.d2, s.d_hat];
    let mut out = [0; SIGNALS];
    for ((o, v), sig) in out.iter_mut().zip(values).zip(Signal::ALL) {
        *o = sig.code(v);
    }
    out
}

/// Why [`Capture::arm`] armed nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArmError {
    /// The pre-trigger share is above 100 %.
    PreOutOfRange,
    /// A trigger level is 0 or above `i16::MAX` codes.
    LevelOutOfRange,
}

/// [`Capture::trigger_now`] with no capture armed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NotArmed;

#[cfg(test)]
mod tests;
