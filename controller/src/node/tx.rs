//! Transmit queues: control traffic (responses, heartbeat, fault events) ahead of telemetry,
//! fixed capacity, overflow counted, never blocking.

use embedded_can::Frame;
use embedded_can::nb::Can;
use heapless::Deque;
use proto::RawFrame;
use proto::ids::{self, Kind};

/// Capacity of the control queue.
pub const CONTROL_QUEUE: usize = 16;
/// Capacity of the telemetry queue (two decimation periods of all 7 channels, and more).
pub const TELEMETRY_QUEUE: usize = 64;
/// Frames handed to the driver per poll at most.
pub const MAX_TX_PER_POLL: usize = 32;

/// The two queues.
#[derive(Debug, Default)]
pub struct TxQueues {
    control: Deque<RawFrame, CONTROL_QUEUE>,
    telemetry: Deque<RawFrame, TELEMETRY_QUEUE>,
    /// Frames dropped because a queue was full (total).
    pub overflow: u32,
    /// Set by an overflow, cleared when the heartbeat reports it.
    pub overflowed_since_heartbeat: bool,
}

impl TxQueues {
    /// Queues a frame behind the others of its queue (telemetry or control, as the caller
    /// knows); counts and drops it if that queue is full.
    pub fn push(&mut self, f: RawFrame, telemetry: bool) {
        self.enqueue(f, telemetry, false);
    }

    fn enqueue(&mut self, f: RawFrame, telemetry: bool, front: bool) {
        let full = match (telemetry, front) {
            (true, false) => self.telemetry.push_back(f).is_err(),
            (true, true) => self.telemetry.push_front(f).is_err(),
            (false, false) => self.control.push_back(f).is_err(),
            (false, true) => self.control.push_front(f).is_err(),
        };
        if full {
            self.note_overflow();
        }
    }

    fn note_overflow(&mut self) {
        self.overflow = self.overflow.wrapping_add(1);
        self.overflowed_since_heartbeat = true;
    }

    /// Free slots in the control queue.
    pub fn control_free(&self) -> usize {
        CONTROL_QUEUE - self.control.len()
    }

    /// Frames waiting.
    pub fn len(&self) -> usize {
        self.control.len() + self.telemetry.len()
    }

    /// Whether nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Hands frames to the driver until it would block or `MAX_TX_PER_POLL` went out.
    pub fn drain<C: Can>(&mut self, can: &mut C) {
        for _ in 0..MAX_TX_PER_POLL {
            let from_control = !self.control.is_empty();
            let Some(f) = (if from_control {
                self.control.pop_front()
            } else {
                self.telemetry.pop_front()
            }) else {
                return;
            };
            let Some(frame) = f.convert::<C::Frame>() else {
                self.note_overflow(); // the driver cannot represent it: count as dropped
                continue;
            };
            match can.transmit(&frame) {
                Ok(None) => {}
                Ok(Some(displaced)) => {
                    // A lower-priority frame left the driver's mailbox: queue it again, first.
                    // Its origin is unknown here, so its id says which queue.
                    if let Some(raw) = RawFrame::from_frame(&displaced) {
                        let telemetry = is_telemetry(&raw);
                        self.enqueue(raw, telemetry, true);
                    }
                }
                Err(_) => {
                    // WouldBlock (normal: mailboxes full) or a bus error: retry next poll, in
                    // the slot it was just taken from.
                    self.enqueue(f, !from_control, true);
                    return;
                }
            }
        }
    }
}

fn is_telemetry(f: &RawFrame) -> bool {
    matches!(ids::classify(f.id()), Some(a) if matches!(a.kind, Kind::Telemetry(_)))
}
