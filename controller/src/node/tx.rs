//! Transmit scheduling: the node's frames go to the driver lowest CAN id first, as arbitration
//! on the bus would send them, with room reserved for the heartbeat and fault events, and the
//! consecutive frames of a multi-frame response pulled only when nothing else waits.
//! Fixed capacity, overflow counted, never blocking.
//!
//! **Lanes.** Each kind of frame waits in its own lane: fault events (`0x14FF_A1nn`, room for
//! [`EVENT_QUEUE`]), responses (`0x18EF_F9nn`: single, first and flow-control frames, and a
//! consecutive frame the driver refused, [`RESPONSE_QUEUE`]), the heartbeat (`0x18FF_A0nn`,
//! one slot: a newer one replaces a stale one) and telemetry (`0x1CFF_Bcnn`, [`TELEMETRY_QUEUE`],
//! in sample order). The next frame offered is the head with the lowest id. A full telemetry
//! lane cannot take a heartbeat's or an event's place: those have their own.
//!
//! **Consecutive frames.** A multi-frame response is not queued: its consecutive frames come
//! from the ISO-TP sender one at a time, and only when no event, heartbeat or other response
//! waits. The node cannot see its driver's mailboxes (`embedded_can` reports no transmit
//! completion), and a response's id outranks the heartbeat's in arbitration, so a stream of
//! consecutive frames fed as fast as mailboxes free would keep a heartbeat in its mailbox for as
//! long as a host keeps asking. So after the heartbeat is handed to the driver, consecutive
//! frames pause for [`CONSECUTIVE_HOLD_OFF_US`]: time for the frames already in the mailboxes
//! and then the heartbeat to leave. Fault events need no pause: their id outranks every other
//! frame of the node's.
//!
//! **Displaced frames.** A driver may hand back a pending lower-priority frame when a new one
//! takes its mailbox (`embedded_can::nb::Can::transmit`); it goes back to the front of its lane.

use embedded_can::Frame;
use embedded_can::nb::Can;
use heapless::Deque;
use proto::RawFrame;
use proto::ids::{self, Kind};

/// Room for fault events (a burst of every fault bit and node flag rising, and more).
pub const EVENT_QUEUE: usize = 8;
/// Room for response frames (single-frame answers to a burst of requests served in one poll).
pub const RESPONSE_QUEUE: usize = 16;
/// Capacity of the telemetry lane (two decimation periods of all 7 channels, and more).
pub const TELEMETRY_QUEUE: usize = 64;
/// Frames handed to the driver per poll at most.
pub const MAX_TX_PER_POLL: usize = 32;
/// Pause of consecutive frames after the heartbeat was handed to the driver, µs: three
/// mailboxes of 8-byte extended frames leave in about 1.6 ms at 250 kbit/s (135 bits each,
/// worst-case stuffing), 0.8 ms at 500 kbit/s. It costs a multi-frame response 2 % of its
/// throughput at a 100 ms heartbeat; ISO-TP allows 1 s between consecutive frames.
pub const CONSECUTIVE_HOLD_OFF_US: u64 = 2_000;

/// Which lane a frame waits in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lane {
    /// Fault events.
    Event,
    /// Single, first and flow-control frames of the node's ISO-TP responses.
    Response,
    /// The heartbeat.
    Heartbeat,
    /// Telemetry samples.
    Telemetry,
}

impl Lane {
    /// The lane of one of the node's own frames, from its id (a frame the driver hands back).
    fn of(f: &RawFrame) -> Lane {
        match ids::classify(f.id()).map(|a| a.kind) {
            Some(Kind::FaultEvent) => Lane::Event,
            Some(Kind::Heartbeat) => Lane::Heartbeat,
            Some(Kind::Telemetry(_)) => Lane::Telemetry,
            _ => Lane::Response,
        }
    }
}

/// The lanes and their counters.
#[derive(Debug, Default)]
pub struct TxQueues {
    events: Deque<RawFrame, EVENT_QUEUE>,
    responses: Deque<RawFrame, RESPONSE_QUEUE>,
    heartbeat: Option<RawFrame>,
    telemetry: Deque<RawFrame, TELEMETRY_QUEUE>,
    /// No consecutive frame before this time (µs), after a heartbeat was handed over.
    consecutive_after_us: u64,
    /// Frames dropped because a lane was full, or a heartbeat replaced before it left (total).
    pub overflow: u32,
    /// Set by an overflow, cleared when the heartbeat reports it.
    pub overflowed_since_heartbeat: bool,
}

impl TxQueues {
    /// Queues a frame behind the others of its lane; counts and drops it if the lane is full.
    /// A heartbeat replaces one still waiting (which counts as dropped).
    pub fn push(&mut self, f: RawFrame, lane: Lane) {
        self.enqueue(f, lane, false);
    }

    fn enqueue(&mut self, f: RawFrame, lane: Lane, front: bool) {
        let full = match (lane, front) {
            (Lane::Heartbeat, false) => self.heartbeat.replace(f).is_some(),
            // A displaced heartbeat goes back unless a newer one is waiting.
            (Lane::Heartbeat, true) if self.heartbeat.is_some() => true,
            (Lane::Heartbeat, true) => self.heartbeat.replace(f).is_some(),
            (Lane::Event, false) => self.events.push_back(f).is_err(),
            (Lane::Event, true) => self.events.push_front(f).is_err(),
            (Lane::Response, false) => self.responses.push_back(f).is_err(),
            (Lane::Response, true) => self.responses.push_front(f).is_err(),
            (Lane::Telemetry, false) => self.telemetry.push_back(f).is_err(),
            (Lane::Telemetry, true) => self.telemetry.push_front(f).is_err(),
        };
        if full {
            self.note_overflow();
        }
    }

    fn note_overflow(&mut self) {
        self.overflow = self.overflow.wrapping_add(1);
        self.overflowed_since_heartbeat = true;
    }

    /// Frames waiting.
    pub fn len(&self) -> usize {
        self.events.len()
            + self.responses.len()
            + usize::from(self.heartbeat.is_some())
            + self.telemetry.len()
    }

    /// Whether nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether an event, a heartbeat or a response frame waits: consecutive frames hold back.
    fn control_waiting(&self) -> bool {
        !self.events.is_empty() || !self.responses.is_empty() || self.heartbeat.is_some()
    }

    /// The lane whose head has the lowest id.
    fn next_lane(&self) -> Option<Lane> {
        let heads = [
            (Lane::Event, self.events.front()),
            (Lane::Response, self.responses.front()),
            (Lane::Heartbeat, self.heartbeat.as_ref()),
            (Lane::Telemetry, self.telemetry.front()),
        ];
        heads
            .into_iter()
            .filter_map(|(lane, f)| f.map(|f| (lane, rank(f))))
            .min_by_key(|&(_, r)| r)
            .map(|(lane, _)| lane)
    }

    fn pop(&mut self, lane: Lane) -> Option<RawFrame> {
        match lane {
            Lane::Event => self.events.pop_front(),
            Lane::Response => self.responses.pop_front(),
            Lane::Heartbeat => self.heartbeat.take(),
            Lane::Telemetry => self.telemetry.pop_front(),
        }
    }

    /// Hands frames to the driver, lowest id first, until it would block or
    /// `MAX_TX_PER_POLL` went out. `consecutive` gives the next consecutive frame of the
    /// response in flight (if one is due); it is asked only when no event, heartbeat or other
    /// response frame waits, and not within [`CONSECUTIVE_HOLD_OFF_US`] of a heartbeat.
    pub fn drain<C: Can>(
        &mut self,
        can: &mut C,
        now_us: u64,
        mut consecutive: impl FnMut() -> Option<RawFrame>,
    ) {
        for _ in 0..MAX_TX_PER_POLL {
            if !self.control_waiting()
                && now_us >= self.consecutive_after_us
                && let Some(f) = consecutive()
            {
                self.enqueue(f, Lane::Response, false);
            }
            let Some(lane) = self.next_lane() else {
                return;
            };
            let Some(f) = self.pop(lane) else {
                return;
            };
            let Some(frame) = f.convert::<C::Frame>() else {
                self.note_overflow(); // the driver cannot represent it: count as dropped
                continue;
            };
            match can.transmit(&frame) {
                Ok(displaced) => {
                    if lane == Lane::Heartbeat {
                        self.consecutive_after_us = now_us + CONSECUTIVE_HOLD_OFF_US;
                    }
                    // A lower-priority frame left the driver's mailbox: back to the front of
                    // its lane (its id says which).
                    if let Some(raw) = displaced.as_ref().and_then(RawFrame::from_frame) {
                        self.enqueue(raw, Lane::of(&raw), true);
                    }
                }
                Err(_) => {
                    // WouldBlock (normal: mailboxes full) or a bus error: retry next poll, in
                    // the slot it was just taken from.
                    self.enqueue(f, lane, true);
                    return;
                }
            }
        }
    }
}

/// Arbitration rank: lower goes first. Standard ids rank by their 11 bits against the top 11
/// of an extended id (the node sends only extended ones).
fn rank(f: &RawFrame) -> u32 {
    match f.id() {
        embedded_can::Id::Standard(s) => u32::from(s.as_raw()) << 18,
        embedded_can::Id::Extended(e) => e.as_raw(),
    }
}
