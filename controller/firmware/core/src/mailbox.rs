//! A CAN controller in RAM: two frame queues between the node and the image's scripted host.
//!
//! The emulated board (MPS2 AN386) has no CAN peripheral. The node sees this mailbox through
//! `embedded_can::nb::Can`, exactly as it sees `socketcan::CanSocket` in the simulator: a full
//! transmit queue is `WouldBlock` (the node keeps the frame for its next poll), an empty
//! receive queue is `WouldBlock` (the poll ends). Both ends run in the background context, so
//! no lock is needed; a hardware driver would sit on interrupt-fed queues the same way.

use embedded_can::ErrorKind;
use embedded_can::nb::Can;
use heapless::Deque;
use proto::RawFrame;

/// Frames each direction holds, like a controller's receive FIFO plus a small software queue.
pub const DEPTH: usize = 32;

/// The bus between the node (the `Can` side) and the scripted host (the `host_*` side).
#[derive(Debug, Default)]
pub struct Mailbox {
    to_node: Deque<RawFrame, DEPTH>,
    to_host: Deque<RawFrame, DEPTH>,
}

impl Mailbox {
    /// An empty bus.
    pub const fn new() -> Self {
        Self {
            to_node: Deque::new(),
            to_host: Deque::new(),
        }
    }

    /// Puts a frame on the bus for the node; `Err` gives it back when the node's queue is full.
    pub fn host_send(&mut self, frame: RawFrame) -> Result<(), RawFrame> {
        self.to_node.push_back(frame)
    }

    /// The next frame the node sent, oldest first.
    pub fn host_receive(&mut self) -> Option<RawFrame> {
        self.to_host.pop_front()
    }

    /// Frames waiting for the node.
    pub fn pending_for_node(&self) -> usize {
        self.to_node.len()
    }
}

impl Can for Mailbox {
    type Frame = RawFrame;
    type Error = ErrorKind;

    fn transmit(&mut self, frame: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        self.to_host
            .push_back(*frame)
            .map(|()| None)
            .map_err(|_| nb::Error::WouldBlock)
    }

    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        self.to_node.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::{ExtendedId, Frame};

    fn frame(b: u8) -> RawFrame {
        RawFrame::new(ExtendedId::new(0x18EF_80F9).unwrap(), &[b]).unwrap()
    }

    #[test]
    fn frames_pass_in_order_and_a_full_queue_would_block() {
        let mut m = Mailbox::new();
        for b in 0..DEPTH as u8 {
            m.host_send(frame(b)).unwrap();
        }
        assert_eq!(m.host_send(frame(99)), Err(frame(99)));
        assert_eq!(m.receive().unwrap(), frame(0));
        assert_eq!(m.pending_for_node(), DEPTH - 1);
        for b in 0..DEPTH as u8 {
            assert_eq!(m.transmit(&frame(b)).unwrap(), None);
        }
        assert!(matches!(m.transmit(&frame(99)), Err(nb::Error::WouldBlock)));
        assert_eq!(m.host_receive(), Some(frame(0)));
        let mut empty = Mailbox::new();
        assert!(matches!(empty.receive(), Err(nb::Error::WouldBlock)));
        assert_eq!(empty.host_receive(), None);
    }
}
