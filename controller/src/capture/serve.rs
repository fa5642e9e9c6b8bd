//! The capture's requests, answered from the background (bounded work: a chunk is
//! [`CHUNK_SAMPLES`] copies).

use proto::capture::{CHUNK_SAMPLES, CaptureChunk, SIGNALS};
use proto::{ErrorCode, I16Le, Op, Reply, U16Le};

use super::{ArmError, CAPTURE_LEN, Capture};
use crate::Faults;

impl Capture {
    /// Serves `CaptureArm`, `CaptureTrigger`, `CaptureStatus` and `CaptureRead`; `None` for
    /// any other request. `faults` are the faults latched now. A refused request changes
    /// nothing.
    pub fn serve(&mut self, op: Op, faults: Faults) -> Option<Result<Reply<'static>, ErrorCode>> {
        let status = |c: &Capture| Reply::Capture(c.status());
        Some(match op {
            Op::CaptureArm {
                trigger,
                pre_percent,
            } => self
                .arm(trigger, pre_percent, faults)
                .map(|()| status(self))
                .map_err(|e| match e {
                    ArmError::PreOutOfRange | ArmError::LevelOutOfRange => ErrorCode::OutOfRange,
                }),
            Op::CaptureTrigger => self
                .trigger_now()
                .map(|()| status(self))
                .map_err(|_| ErrorCode::StateConflict),
            Op::CaptureStatus => Ok(status(self)),
            Op::CaptureRead { index } => self.chunk(index.0 as usize).map(Reply::CaptureChunk),
            _ => return None,
        })
    }

    fn chunk(&self, index: usize) -> Result<CaptureChunk, ErrorCode> {
        if self.sample(0).is_none() {
            return Err(ErrorCode::StateConflict);
        }
        if index >= CAPTURE_LEN {
            return Err(ErrorCode::IndexOutOfRange);
        }
        let mut samples = [[I16Le(0); SIGNALS]; CHUNK_SAMPLES];
        for (k, s) in samples.iter_mut().enumerate() {
            *s = self.sample(index + k).unwrap_or_default().map(I16Le);
        }
        Ok(CaptureChunk {
            index: U16Le(index as u16),
            samples,
        })
    }
}
