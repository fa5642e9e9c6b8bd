//! The capture's state-changing and status requests, answered from the background
//! (`CaptureRead`'s reply borrows the ring: the node encodes it from [`Capture::chunk`]).

use proto::{ErrorCode, Op, Reply};

use super::{ArmError, Capture};
use crate::Faults;

impl<R: super::RingStore> Capture<R> {
    /// Serves `CaptureArm`, `CaptureTrigger` and `CaptureStatus`; `None` for any other
    /// request. `faults` are the faults latched now. A refused request changes nothing.
    pub fn serve(&mut self, op: Op, faults: Faults) -> Option<Result<Reply<'static>, ErrorCode>> {
        let status = |c: &Self| Reply::Capture(c.status());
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
            _ => return None,
        })
    }
}
