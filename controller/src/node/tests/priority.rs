//! Transmit priority under a host looping multi-frame requests, on a model of a CAN
//! controller: three transmit mailboxes that arbitrate by id (lower id first, as the bus
//! does; equal ids in the order they were written), one frame leaving per 100 µs, and the
//! `embedded_can` contract that a frame offered to full mailboxes displaces a pending frame of
//! lower priority (which is handed back) or is refused with `WouldBlock`.

use std::vec::Vec;

use embedded_can::{ErrorKind, Frame, Id};
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::ids;
use proto::isotp::{self, RxEvent};
use proto::*;

use super::*;
use crate::{Controller, Measurement};

/// Transmit mailboxes of the model.
const MAILBOXES: usize = 3;

/// Arbitration key: the raw id (a standard id ranks as its 11 bits shifted to the top, which is
/// where it sits in the arbitration field against extended ids).
fn rank(f: &RawFrame) -> u32 {
    match f.id() {
        Id::Standard(s) => u32::from(s.as_raw()) << 18,
        Id::Extended(e) => e.as_raw(),
    }
}

/// Three mailboxes; `tick` sends the one that wins arbitration.
#[derive(Default)]
struct MailboxCan {
    /// Pending frames with the order they were written in.
    mailboxes: Vec<(RawFrame, u64)>,
    written: u64,
    /// Frames for the node to receive.
    rx: VecDeque<RawFrame>,
}

impl MailboxCan {
    /// One frame time: the pending frame with the lowest id (oldest among equal ids) leaves.
    fn tick(&mut self) -> Option<RawFrame> {
        let k = (0..self.mailboxes.len()).min_by_key(|&k| {
            let (f, order) = &self.mailboxes[k];
            (rank(f), *order)
        })?;
        Some(self.mailboxes.remove(k).0)
    }
}

impl Can for MailboxCan {
    type Frame = RawFrame;
    type Error = ErrorKind;

    fn transmit(&mut self, f: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        self.written += 1;
        if self.mailboxes.len() < MAILBOXES {
            self.mailboxes.push((*f, self.written));
            return Ok(None);
        }
        // Full: the pending frame that would leave last, if it ranks below the new one.
        let last = (0..MAILBOXES)
            .max_by_key(|&k| {
                let (f, order) = &self.mailboxes[k];
                (rank(f), *order)
            })
            .expect("full");
        if rank(&self.mailboxes[last].0) <= rank(f) {
            return Err(nb::Error::WouldBlock);
        }
        let (displaced, _) = core::mem::replace(&mut self.mailboxes[last], (*f, self.written));
        Ok(Some(displaced))
    }

    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

/// A host that asks for the catalogue entries in a loop, each answer a multi-frame response,
/// sending the next request as soon as the previous answer is complete.
struct LoopingHost {
    rx: isotp::Receiver<MAX_RESPONSE_LEN>,
    seq: u8,
    index: u8,
    sent_at_us: u64,
    completed: u32,
    multi_frame: u32,
}

impl LoopingHost {
    fn new() -> Self {
        LoopingHost {
            rx: isotp::Receiver::new(),
            seq: 0,
            index: 0,
            sent_at_us: 0,
            completed: 0,
            multi_frame: 0,
        }
    }

    fn request(&mut self, can: &mut MailboxCan, now_us: u64) {
        self.seq = self.seq.wrapping_add(1);
        self.index = (self.index + 1) % catalogue::CATALOGUE.len() as u8;
        let op = Op::Describe { index: self.index };
        let f = codec::request_frame(NODE, &Request { seq: self.seq, op }).unwrap();
        can.rx.push_back(f);
        self.sent_at_us = now_us;
    }

    /// A frame of the node's that reached the bus.
    fn on_frame(&mut self, f: &RawFrame, can: &mut MailboxCan, now_us: u64) {
        if f.id() != Id::Extended(ids::response_id(NODE)) {
            return;
        }
        match self.rx.on_frame(f.data(), now_us) {
            Ok(RxEvent::SendFlowControl(fc)) => {
                self.multi_frame += 1;
                let mut out = [0u8; 8];
                let n = fc.encode(&mut out);
                can.rx.push_back(
                    RawFrame::new(Id::Extended(ids::request_id(NODE)), &out[..n]).unwrap(),
                );
            }
            Ok(RxEvent::Complete(bytes)) => {
                let resp = codec::decode_response(bytes).expect("response decodes");
                assert_eq!(resp.seq, self.seq, "the answer to the last request");
                assert!(matches!(resp.reply, Reply::Descriptor(_)), "{resp:?}");
                self.completed += 1;
                self.request(can, now_us);
            }
            Ok(RxEvent::InProgress) => {}
            Err(e) => panic!("bad response frame {f:?}: {e}"),
        }
    }

    /// Asks again when an answer is overdue (an aborted transfer).
    fn retry_if_silent(&mut self, can: &mut MailboxCan, now_us: u64) {
        if now_us - self.sent_at_us > 50_000 {
            self.rx = isotp::Receiver::new();
            self.request(can, now_us);
        }
    }
}

#[test]
fn multi_frame_responses_cost_no_heartbeat_and_no_fault_event() {
    const HEARTBEATS: u64 = 2_000;
    const PERIOD_US: u64 = proto::catalogue::defaults::HEARTBEAT_MS as u64 * 1000;
    /// A fault is raised every this many steps (and cleared the step before).
    const FAULT_EVERY: u64 = 500;
    /// A fault event must be on the bus this soon after the step that raised it.
    const FAULT_EVENT_DEADLINE_US: u64 = 1_000;
    let mut node = Node::new(NODE, MemStorage::default());
    let (mut rt, mut bg) = split(Controller::new(&node.boot_params()).unwrap());
    let mut can = MailboxCan::default();
    let mut host = LoopingHost::new();
    host.request(&mut can, 0);
    let centre = Measurement::from_si(0.0, 0.0);
    // Out of the sensor's range: trips SENSOR_RANGE, one fault event.
    let broken = Measurement {
        z_code: crate::units::AdcCode::saturating(0),
        ..centre
    };
    let mut heartbeat_at = Vec::new();
    let mut raised_at = Vec::new();
    let mut event_at = Vec::new();
    let steps = HEARTBEATS * PERIOD_US / 100;
    for k in 0..steps {
        let t_us = k * 100;
        if k % FAULT_EVERY == FAULT_EVERY - 1 {
            bg.clear_faults().unwrap(); // applied at the next step, before it runs
        }
        let m = if k % FAULT_EVERY == 0 && k > 0 {
            raised_at.push(t_us);
            broken
        } else {
            centre
        };
        rt.step(m);
        node.poll(&mut can, &mut bg, t_us);
        // the frame that wins arbitration is on the bus by the end of this period
        if let Some(f) = can.tick() {
            match codec::decode_broadcast(&f) {
                Ok((_, Broadcast::Heartbeat(_))) => heartbeat_at.push(t_us),
                Ok((_, Broadcast::FaultEvent(ev))) => {
                    assert_ne!(ev.raised.0 & crate::Faults::SENSOR_RANGE.bits(), 0);
                    event_at.push(t_us);
                }
                _ => host.on_frame(&f, &mut can, t_us),
            }
        }
        host.retry_if_silent(&mut can, t_us);
    }

    // The host kept the node busy with multi-frame answers all along.
    assert!(
        host.completed > 10_000 && host.multi_frame >= host.completed,
        "{} answers, {} multi-frame",
        host.completed,
        host.multi_frame
    );
    // Exactly one heartbeat in every period, each within its period of falling due.
    let per_period: Vec<usize> = (0..HEARTBEATS)
        .map(|p| heartbeat_at.iter().filter(|&&t| t / PERIOD_US == p).count())
        .collect();
    let missed = per_period.iter().filter(|&&n| n == 0).count();
    assert_eq!(
        (heartbeat_at.len(), missed),
        (HEARTBEATS as usize, 0),
        "heartbeats on the bus, periods without one"
    );
    // Every fault event, each soon after the step that raised it.
    assert_eq!(event_at.len(), raised_at.len(), "fault events on the bus");
    let late: Vec<(u64, u64)> = raised_at
        .iter()
        .zip(&event_at)
        .filter(|(r, e)| **e < **r || **e - **r > FAULT_EVENT_DEADLINE_US)
        .map(|(r, e)| (*r, *e))
        .collect();
    assert!(
        late.is_empty(),
        "late fault events (raised, sent): {late:?}"
    );
    // (Telemetry, the lowest priority, is what a saturated bus drops: not checked here.)
}
