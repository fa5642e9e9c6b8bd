//! The node's UDS server (ISO 14229-1) on ISO-TP with ISO 15765-4 29-bit normal fixed
//! addressing: physical requests on `0x18DA_nn_F1`, responses on `0x18DA_F1_nn`, functional
//! requests on `0x18DB_33_F1` (wire definitions in [`proto::uds`], services and bytes in
//! `docs/diagnostics.md`).
//!
//! **Contexts.** Everything here runs in the node's [`Node::poll`] (the background), never in
//! the step: frames are reassembled by proto's ISO-TP [`Receiver`](isotp::Receiver) as they
//! are read (part of the poll's `MAX_RX_PER_POLL` frames), complete requests wait in a queue
//! of [`REQUEST_QUEUE`], and the poll serves them in order after the project's own
//! requests. A write of a control parameter (`2E`) rebuilds the coefficients and takes the
//! poll's one rebuild ([`super::inbox`]); when it is spent the request waits for the next poll.
//! Responses leave through proto's ISO-TP [`Sender`](isotp::Sender), paced by the tester's flow
//! control, the consecutive frames pulled by the transmit scheduler like the project
//! protocol's ([`super::tx`]). So a poll reads at most its frame bound, serves at most
//! `REQUEST_QUEUE` UDS requests with at most one rebuild, and the step never waits.
//!
//! **State.** The diagnostic session (default or extended, with the S3 timer), security
//! access, communication control and DTC setting are all volatile and return to their
//! power-up values when the session falls back to default (`10 01` or S3 expiry).

pub mod dtc;
mod read_dtc;
mod security;
mod services;
mod state;

use embedded_can::Frame;
use heapless::{Deque, Vec};
use proto::RawFrame;
use proto::frame::{PADDED_LEN, pad};
use proto::isotp::{self, FlowControl, Pci, RxEvent};
use proto::uds::{self, MAX_REQUEST_LEN, MAX_RESPONSE_LEN, Nrc, Target};

use super::Node;
use super::storage::Storage;
use crate::capture::RingStore;
use crate::link::Background;
pub use security::{DELAY_US, MAX_ATTEMPTS, SEED_LEN};
use state::DiagState;
pub use state::{CommControl, ResetKind};

/// Complete UDS requests that can wait for their turn in one poll.
pub const REQUEST_QUEUE: usize = 4;

/// Diagnostic counters of the UDS server. All wrap.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UdsCounters {
    /// Requests served (answered, or answered by silence as a suppressed response).
    pub requests: u32,
    /// Negative responses sent.
    pub negative: u32,
    /// Diagnostic frames that were no valid ISO-TP for this server (remote frames, bad PCI,
    /// multi-frame functional requests, consecutive frames out of turn).
    pub malformed: u32,
    /// Requests refused with NRC 0x21 because the queue was full.
    pub busy: u32,
    /// Multi-frame responses aborted (flow-control timeout, overflow, superseded).
    pub aborts: u32,
}

/// The bytes of one request.
type Bytes = Vec<u8, MAX_REQUEST_LEN>;

/// One complete request.
#[derive(Debug, Clone)]
pub(super) struct Request {
    target: Target,
    bytes: Bytes,
}

/// The UDS server's state, owned by the [`Node`].
#[derive(Debug)]
pub struct Uds {
    rx: isotp::Receiver<MAX_REQUEST_LEN>,
    tx: isotp::Sender<MAX_RESPONSE_LEN>,
    queue: Deque<Request, REQUEST_QUEUE>,
    state: DiagState,
    counters: UdsCounters,
    serial: [u8; 16],
    /// Clearance (touchdown) faults raised since power-up.
    touchdowns: u32,
    reset: Option<ResetKind>,
    guard: security::Guard,
    dtcs: dtc::DtcMemory,
}

impl Default for Uds {
    fn default() -> Self {
        Uds {
            rx: isotp::Receiver::new(),
            tx: isotp::Sender::new(),
            queue: Deque::new(),
            state: DiagState::new(),
            counters: UdsCounters::default(),
            serial: *b"UNPROVISIONED   ",
            touchdowns: 0,
            reset: None,
            guard: security::Guard::default(),
            dtcs: dtc::DtcMemory::default(),
        }
    }
}

impl Uds {
    /// The server at power-up, its DTC memory read from `storage`.
    pub(super) fn boot<S: Storage>(storage: &mut S) -> Uds {
        Uds {
            dtcs: dtc::DtcMemory::boot(storage),
            ..Uds::default()
        }
    }

    /// Whether the node's broadcasts (heartbeat, fault events, telemetry) and the project
    /// protocol's responses may go out (`28`: communication control).
    pub fn comm(&self) -> CommControl {
        self.state.comm
    }

    /// Whether DTC status updates are on (`85`: control DTC setting).
    pub fn dtc_setting_on(&self) -> bool {
        self.state.dtc_setting_on
    }

    /// The diagnostic session in force.
    pub fn session(&self) -> uds::Session {
        self.state.session
    }

    /// Whether SecurityAccess is unlocked (a tester passed `27`).
    pub fn security_unlocked(&self) -> bool {
        self.state.unlocked
    }

    /// Counters.
    pub fn counters(&self) -> UdsCounters {
        self.counters
    }

    /// Counts a touchdown (a clearance fault raised), for the live-data DID.
    pub(super) fn note_touchdown(&mut self) {
        self.touchdowns = self.touchdowns.wrapping_add(1);
    }

    /// Mixes a step's measurement into the seed entropy pool (its noise bits). O(1).
    pub(super) fn note_measurement(&mut self, z: f32, i: f32) {
        self.guard
            .mix(u64::from(z.to_bits()) << 32 | u64::from(i.to_bits()));
    }

    /// Unlocks security as `27 01`/`27 02` would (tests of the services behind it).
    #[cfg(test)]
    pub(crate) fn unlock_for_test(&mut self) {
        self.state.unlocked = true;
    }

    /// Whether security is unlocked (tests).
    #[cfg(test)]
    pub(crate) fn state_unlocked(&self) -> bool {
        self.state.unlocked
    }

    fn count_malformed(&mut self) {
        self.counters.malformed = self.counters.malformed.wrapping_add(1);
    }
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// The UDS server's state.
    pub fn uds(&self) -> &Uds {
        &self.uds
    }

    /// Sets the ECU serial number read by DID `F18C` (ASCII; cut or space-padded to 16 bytes).
    pub fn set_serial_number(&mut self, serial: &[u8]) {
        let mut s = [b' '; 16];
        let n = serial.len().min(16);
        s[..n].copy_from_slice(&serial[..n]);
        self.uds.serial = s;
    }

    /// An ECU reset (`11 01`, `11 03`) that was accepted and whose positive response has left:
    /// the caller restarts the node and the controller from the stored state. Taken once.
    pub fn take_reset(&mut self) -> Option<ResetKind> {
        if self.tx.is_empty() && self.uds.tx.is_idle() {
            self.uds.reset.take()
        } else {
            None
        }
    }

    /// A frame on a diagnostic id to this node (`classify_request` said which).
    pub(super) fn on_uds_frame(&mut self, frame: &RawFrame, target: Target) {
        if frame.is_remote_frame() {
            self.uds.count_malformed();
            return;
        }
        let data = frame.data();
        if target == Target::Functional {
            // ISO 15765-4: functional requests are single frames only.
            match isotp::parse(data) {
                Ok(Pci::Single(payload)) => self.queue_uds(target, payload),
                _ => self.uds.count_malformed(),
            }
            return;
        }
        if let Ok(Pci::Flow(fc)) = isotp::parse(data) {
            if self.uds.tx.on_flow_control(fc, self.now_us).is_err() {
                self.uds.counters.aborts = self.uds.counters.aborts.wrapping_add(1);
            }
            return;
        }
        let event = match self.uds.rx.on_frame(data, self.now_us) {
            Ok(RxEvent::Complete(payload)) => {
                let mut bytes = Bytes::new();
                // The receiver's buffer is MAX_REQUEST_LEN: it always fits.
                let _ = bytes.extend_from_slice(payload);
                Some(Ok(bytes))
            }
            Ok(RxEvent::SendFlowControl(fc)) => Some(Err(fc)),
            Ok(RxEvent::InProgress) => None,
            Err(isotp::IsoTpError::TooLong) => Some(Err(FlowControl::OVERFLOW)),
            Err(_) => {
                self.uds.count_malformed();
                None
            }
        };
        match event {
            Some(Ok(bytes)) => self.queue_uds(target, &bytes),
            Some(Err(fc)) => {
                let mut out = [0u8; PADDED_LEN];
                let n = fc.encode(&mut out);
                self.push_uds_frame(&mut out, n);
            }
            None => {}
        }
    }

    fn queue_uds(&mut self, target: Target, payload: &[u8]) {
        let mut bytes = Bytes::new();
        if bytes.extend_from_slice(payload).is_err() {
            return; // cannot happen: single frames and the receiver are both within bounds
        }
        if let Err(req) = self.uds.queue.push_back(Request { target, bytes }) {
            self.uds.counters.busy = self.uds.counters.busy.wrapping_add(1);
            let sid = req.bytes.first().copied().unwrap_or(0);
            self.send_uds(
                target,
                &[uds::NEGATIVE_RESPONSE, sid, Nrc::BusyRepeatRequest as u8],
            );
        }
    }

    /// Serves the queued UDS requests in order (see the module docs for the bound).
    pub(super) fn serve_uds(&mut self, bg: &mut Background<'_>) {
        self.uds.state.expire(self.now_us);
        self.arm_security_delay();
        self.update_dtcs(bg);
        self.save_dtcs_if_due();
        while let Some(req) = self.uds.queue.front().cloned() {
            let mut out = [0u8; MAX_RESPONSE_LEN];
            let Some(outcome) = self.serve_uds_request(&req, bg, &mut out) else {
                return; // waits for the next poll's rebuild
            };
            self.uds.queue.pop_front();
            self.uds.counters.requests = self.uds.counters.requests.wrapping_add(1);
            match outcome {
                services::Outcome::Positive(n) => self.send_uds(req.target, &out[..n]),
                services::Outcome::Suppressed => {}
                services::Outcome::Negative(nrc) => {
                    let sid = req.bytes.first().copied().unwrap_or(0);
                    self.send_uds(req.target, &[uds::NEGATIVE_RESPONSE, sid, nrc as u8]);
                }
            }
        }
    }

    /// Starts a response (a new one supersedes a multi-frame response in flight); NRCs that
    /// ISO 14229-1 withholds from functional requests are dropped here.
    fn send_uds(&mut self, target: Target, bytes: &[u8]) {
        if !self.j1939.may_transmit() {
            return; // the address was lost in J1939 address claiming
        }
        if let [uds::NEGATIVE_RESPONSE, _, nrc] = bytes {
            if target == Target::Functional && uds::suppressed_for_functional(*nrc) {
                return;
            }
            self.uds.counters.negative = self.uds.counters.negative.wrapping_add(1);
        }
        if !self.uds.tx.is_idle() {
            self.uds.tx.abort();
            self.uds.counters.aborts = self.uds.counters.aborts.wrapping_add(1);
        }
        if self.uds.tx.start(bytes).is_ok() {
            let mut out = [0u8; PADDED_LEN];
            if let Ok(Some(n)) = self.uds.tx.poll(self.now_us, &mut out) {
                self.push_uds_frame(&mut out, n);
            }
        }
    }

    /// Abandons the UDS response in flight.
    pub(super) fn abort_uds_response(&mut self) {
        self.uds.tx.abort();
    }

    fn push_uds_frame(&mut self, out: &mut [u8; PADDED_LEN], n: usize) {
        // Padded to 8 bytes: ISO 15765-4 requires it on vehicle buses.
        if let Some(f) = RawFrame::new(uds::response_id(self.id), pad(out, n)) {
            self.tx.push(f, super::tx::Lane::Response);
        }
    }
}

/// The next consecutive frame of the UDS response in flight, if one is due now; counts an
/// abort when the tester's flow control did not come in time.
pub(super) fn consecutive_frame(
    uds: &mut Uds,
    node: proto::NodeId,
    now_us: u64,
) -> Option<RawFrame> {
    let mut out = [0u8; PADDED_LEN];
    match uds.tx.poll(now_us, &mut out) {
        Ok(Some(n)) => RawFrame::new(uds::response_id(node), pad(&mut out, n)),
        Ok(None) => None,
        Err(_) => {
            uds.counters.aborts = uds.counters.aborts.wrapping_add(1);
            None
        }
    }
}
