//! The controller's CAN node: serves the protocol of [`proto`], streams telemetry, sends the
//! heartbeat and watches the host session.
//!
//! Generic over `embedded_can::nb::Can`; `no_std`, fixed-capacity queues, no heap.
//!
//! **Which context runs what.** The node is the background half of the controller: it runs in
//! the idle loop (or wherever the caller has time), never in the 10 kHz interrupt, and never
//! touches the [`Controller`](crate::Controller), which [`crate::link::Realtime`] owns. The
//! caller calls [`Node::poll`] with the [`Background`] end of the [`link`](crate::link):
//! 1. it reads the reports the loop published since the last poll (at most
//!    [`link::REPORT_CAPACITY`](crate::link::REPORT_CAPACITY)) and for each queues that step's
//!    telemetry and a fault event when a fault or node flag rose or the drive interlock fell;
//! 2. it reads at most [`MAX_RX_PER_POLL`] frames and serves the requests among them, with at
//!    most one coefficient rebuild (validation and f64 filter design, here in the background) per
//!    poll; a change to the controller (a tuning, `Enable`, `Land`, `ClearFaults`) is queued for
//!    the loop's next period boundary and answered at once from the background's copy of the
//!    parameters and its live view, a full change queue answers `Busy`;
//! 3. it sends the heartbeat, expires a silent host's session, and writes at most
//!    [`tx::MAX_TX_PER_POLL`] frames (`WouldBlock` just ends the work for this poll).
//!
//! The largest thing the interrupt ever waits for because of the node: nothing (the link's
//! queues are wait-free). Nothing received can panic the node or change state unless it is a
//! valid request from the host to this node; everything else is counted.

pub mod auth;
mod budget;
mod capture;
mod guarded;
pub mod inbox;
pub mod j1939;
pub mod recovery;
mod serve;
pub mod session;
pub mod settings;
pub mod storage;
mod sysid;
pub mod telemetry;
pub mod tx;
pub mod uds;

#[cfg(test)]
mod tests;

use embedded_can::Frame;
use embedded_can::nb::Can;
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::frame::{PADDED_LEN, pad};
use proto::ids::{self, Kind, NodeId};
use proto::isotp::{self, Pci};
use proto::{Broadcast, FaultEvent, Heartbeat, NodeState, RawFrame, Reply, Response};
use proto::{U16Le, U32Le};

use crate::capture::RingStore;
use crate::link::{Background, Report};
use crate::{NominalModel, Params};
use inbox::Inbox;
pub use session::{Session, Telemetry};
pub use settings::{NodeConfig, Settings};
pub use storage::{MemStorage, PowerCut, Storage, StorageError};
use tx::{Lane, TxQueues};

/// Frames read from the driver per poll at most.
pub const MAX_RX_PER_POLL: usize = 16;

/// Diagnostic counters (also readable as read-only parameters). All wrap.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Valid requests served.
    pub rx_requests: u32,
    /// Frames to this node that did not decode.
    pub rx_malformed: u32,
    /// Requests of an unknown kind.
    pub rx_unknown: u32,
    /// Protocol frames not addressed to this node from the host.
    pub rx_foreign: u32,
    /// Frames dropped from a full transmit queue.
    pub tx_overflow: u32,
    /// Multi-frame responses aborted.
    pub isotp_aborts: u32,
    /// Comm timeouts.
    pub comm_timeouts: u32,
    /// Refused writes (set, mode, load, defaults).
    pub refused_writes: u32,
}

/// Firmware version of this crate, `[major, minor, patch]`.
pub const FIRMWARE_VERSION: [u8; 3] = [
    parse_u8(env!("CARGO_PKG_VERSION_MAJOR")),
    parse_u8(env!("CARGO_PKG_VERSION_MINOR")),
    parse_u8(env!("CARGO_PKG_VERSION_PATCH")),
];

const fn parse_u8(s: &str) -> u8 {
    let b = s.as_bytes();
    let mut v: u8 = 0;
    let mut i = 0;
    while i < b.len() {
        v = v * 10 + (b[i] - b'0');
        i += 1;
    }
    v
}

// The heartbeat carries the fault bits in one byte: every fault must fit.
const _: () = {
    let mut i = 0;
    while i < crate::Faults::ALL.len() {
        assert!(crate::Faults::ALL[i].0.bits() <= u8::MAX as u16);
        i += 1;
    }
};

/// Node flags that raise a fault event when they rise.
const EVENT_FLAGS: u8 =
    NodeState::FLAG_COMM_TIMEOUT | NodeState::FLAG_FALLBACK | NodeState::FLAG_STORE_DEFAULTED;

/// The CAN node of one pump. `R` is where the full-rate capture keeps its 24 KiB ring: in
/// the node by default, or a `&'static mut` [`crate::capture::Ring`] a firmware image keeps in
/// a static ([`Node::with_capture_ring`]).
pub struct Node<S: Storage, R: RingStore = crate::capture::Ring> {
    id: NodeId,
    storage: S,
    config: NodeConfig,
    /// The saved control parameters and nominal model, until the first poll installs them.
    boot: Option<(Params, NominalModel)>,
    tx: TxQueues,
    responder: isotp::Sender<MAX_RESPONSE_LEN>,
    counters: Counters,
    /// `NodeState::FLAG_*` bits owned by the node (comm timeout, fallback, store).
    flags: u8,
    last_faults: u16,
    last_flags: u8,
    /// The drive interlock at the previous step (an event goes out when it falls).
    last_stable: bool,
    next_heartbeat_us: Option<u64>,
    now_us: u64,
    inbox: Inbox,
    session: Session,
    /// The first sample of a telemetry pair, waiting for the second.
    packer: telemetry::Packer,
    /// The first poll (power-up actions) has run.
    powered_up: bool,
    /// Lift-off again after a landing nobody asked for (`recovery`).
    recovery: recovery::Recovery,
    /// The UDS server (vehicle diagnostics).
    uds: uds::Uds,
    /// J1939 address claiming.
    j1939: j1939::J1939,
    /// Authenticated writes: the guard and multi-frame request reassembly.
    auth: auth::Auth,
    /// The full-rate capture, fed every report.
    capture: crate::capture::Capture<R>,
    /// Guarded and transactional tuning: staged set, stability check, watch, audit log.
    tuner: guarded::Tuner,
    /// The last identification started (its frequency, amplitude and length).
    sysid: Option<crate::sysid::Excitation>,
}

impl<S: Storage> Node<S> {
    /// A node with address `node_id` and its capture ring inside; see
    /// [`Node::with_capture_ring`].
    pub fn new(node_id: NodeId, storage: S) -> Self {
        Self::with_capture_ring(node_id, storage, crate::capture::empty_ring())
    }
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// A node with address `node_id` whose capture records into `ring`; reads the saved parameters from `storage` (the newest
    /// valid of its two parameter slots, [`storage::slots`]; applied to the controller at the
    /// first [`Node::poll`], or use [`Node::boot_params`] to build it). An empty store means
    /// factory defaults; a corrupt or unreadable one also means factory defaults, and the
    /// `FLAG_STORE_DEFAULTED` flag says so.
    pub fn with_capture_ring(node_id: NodeId, mut storage: S, ring: R) -> Self {
        let mut flags = 0;
        let mut settings = Settings::factory();
        let mut buf = [0u8; storage::RECORD_MAX];
        let boot = match storage::load_record(&mut storage, storage::RecordKind::Params, &mut buf) {
            Ok(n) => match storage::decode_record(&buf[..n], |k, v| {
                settings.set(k, v);
            }) {
                Ok(()) => Some((settings.params, settings.model)),
                Err(storage::RecordError::Empty) => None,
                Err(storage::RecordError::Corrupt) => {
                    flags |= NodeState::FLAG_STORE_DEFAULTED;
                    Some((Params::default(), NominalModel::centre()))
                }
            },
            Err(_) => {
                flags |= NodeState::FLAG_STORE_DEFAULTED;
                Some((Params::default(), NominalModel::centre()))
            }
        };
        let auth = auth::Auth::load(node_id, &mut storage);
        if auth.record_lost {
            flags |= NodeState::FLAG_STORE_DEFAULTED;
        }
        let config = if flags & NodeState::FLAG_STORE_DEFAULTED != 0 {
            NodeConfig::default()
        } else {
            budget::within_budget_at_boot(settings.config)
        };
        let uds = uds::Uds::boot(&mut storage);
        Node {
            id: node_id,
            storage,
            config,
            boot,
            tx: TxQueues::default(),
            responder: isotp::Sender::new(),
            counters: Counters::default(),
            flags,
            last_faults: 0,
            last_flags: 0,
            last_stable: false,
            next_heartbeat_us: None,
            now_us: 0,
            inbox: Inbox::default(),
            session: Session::default(),
            packer: telemetry::Packer::default(),
            powered_up: false,
            recovery: recovery::Recovery::default(),
            uds,
            j1939: j1939::J1939::new(node_id.get()),
            auth,
            capture: crate::capture::Capture::with_ring(ring),
            tuner: guarded::Tuner::default(),
            sysid: None,
        }
    }

    /// The control parameters the node starts with (saved ones, else factory defaults).
    pub fn boot_params(&self) -> Params {
        self.boot.map(|(p, _)| p).unwrap_or_default()
    }

    /// The nominal model the node starts with (the saved `model_*`, else the centre model);
    /// build the controller with both (`Controller::with_model`), or the first
    /// [`Node::poll`] rebuilds it.
    pub fn boot_model(&self) -> NominalModel {
        self.boot.map(|(_, m)| m).unwrap_or_default()
    }

    /// This node's address.
    pub fn node_id(&self) -> NodeId {
        self.id
    }

    /// The node's own settings in force.
    pub fn config(&self) -> &NodeConfig {
        &self.config
    }

    /// Lift-offs the node started by itself after a landing nobody asked for
    /// ([`recovery`]), since power-up.
    pub fn relifts(&self) -> u32 {
        self.recovery.relifts()
    }

    /// Diagnostic counters.
    pub fn counters(&self) -> Counters {
        Counters {
            tx_overflow: self.tx.overflow,
            ..self.counters
        }
    }

    /// Node flags (`NodeState::FLAG_*`) currently raised by the node itself.
    pub fn flags(&self) -> u8 {
        self.flags
    }

    /// Whether a host session is open.
    pub fn session_open(&self) -> bool {
        self.session.is_open()
    }

    /// What streams now: the session's telemetry settings while one is open, else the
    /// stored ones if `telemetry_at_power_up` is set, else nothing.
    pub fn telemetry(&self) -> Telemetry {
        self.session
            .telemetry()
            .unwrap_or_else(|| self.config.sessionless_telemetry())
    }

    /// Frames waiting to be sent.
    pub fn tx_pending(&self) -> usize {
        self.tx.len()
    }

    /// The full-rate capture (tests compare it with the simulator's record).
    pub fn capture(&self) -> &crate::capture::Capture<R> {
        &self.capture
    }

    /// The storage (the simulator flushes or inspects it).
    pub fn storage(&self) -> &S {
        &self.storage
    }

    /// The node's storage, to break it under a running node (tests).
    #[cfg(test)]
    pub(crate) fn storage_mut(&mut self) -> &mut S {
        &mut self.storage
    }

    /// Mode and flags as on the wire, for the background's live view.
    pub fn state(&self, bg: &Background<'_>) -> NodeState {
        self.state_of(bg.latest())
    }

    /// Mode and flags as on the wire after the step of `report`.
    fn state_of(&self, report: &Report) -> NodeState {
        let mut flags = self.flags;
        if self.tx.overflowed_since_heartbeat {
            flags |= NodeState::FLAG_TX_OVERFLOW;
        }
        if report.levitating_stable() {
            flags |= NodeState::FLAG_LEVITATING_STABLE;
        }
        if self.session.is_open() {
            flags |= NodeState::FLAG_SESSION;
        }
        NodeState::new(report.sample.mode, flags)
    }

    /// One step's report: queues its telemetry (at the decimation and channels of
    /// [`Node::telemetry`]) and a fault event when a fault or node flag rose or the drive
    /// interlock fell since the last report seen (reports dropped in between included: the
    /// report carries their faults and interlock). O(1).
    fn on_report(&mut self, report: &Report) {
        let faults = report.faults().bits();
        let raised = (faults | report.faults_since.bits()) & !self.last_faults;
        let flags_raised = self.flags & !self.last_flags & EVENT_FLAGS;
        // The drive interlock falling is news a drive must not wait a heartbeat for.
        let interlock_fell = self.last_stable && !report.stable_throughout;
        self.last_faults = faults;
        self.last_flags = self.flags;
        self.last_stable = report.levitating_stable();
        if raised & crate::Faults::CLEARANCE.bits() != 0 {
            self.uds.note_touchdown();
        }
        self.uds.note_measurement(report.sample.z, report.sample.i);
        self.capture.record(report);
        self.recovery
            .note(report.bearing_state(), faults != 0, self.now_us);
        if raised != 0 || flags_raised != 0 || interlock_fell {
            let ev = FaultEvent {
                raised: U16Le(raised),
                active: U16Le(faults),
                state: self.state_of(report),
            };
            self.broadcast(&Broadcast::FaultEvent(ev));
        }

        // Samples on the steps whose counter the decimation divides, two to a frame group
        // (`telemetry`): a host that knows the decimation and any one recent counter (the
        // `sample_counter` parameter) knows every sample's step from its pair counter.
        let stream = self.telemetry();
        let state = self.state_of(report);
        for msg in self.packer.step(&report.sample, stream, state) {
            self.broadcast(&msg);
        }
    }

    /// Reads the loop's reports (telemetry, fault events), reads and serves received frames
    /// (changes to the controller go to the loop through `bg`), sends the heartbeat, expires a
    /// silent host's session (the comm timeout), and hands queued frames to the driver. Bounded
    /// work; never blocks. `now_us` is a monotonic clock since start (the uptime).
    pub fn poll<C: Can>(&mut self, can: &mut C, bg: &mut Background<'_>, now_us: u64) {
        self.now_us = now_us;
        let command_limit = bg.params().current_limit / bg.model().k_wz as f32;
        for _ in 0..crate::link::REPORT_CAPACITY {
            match bg.next_report() {
                Some(report) => {
                    self.on_report(&report);
                    self.watch_report(&report, command_limit);
                }
                None => break,
            }
        }
        self.inbox.start_poll(!bg.install_pending());
        self.auth_start_poll();
        self.guard_poll(bg);
        if let Some((p, m)) = self.boot
            && (bg.params() != &p || bg.model() != &m)
        {
            if self.inbox.take_rebuild() {
                self.boot = None;
                let installed = bg.prepare_for(&p, &m).map(|t| bg.install(t));
                if !matches!(installed, Ok(Ok(()))) {
                    self.flags |= NodeState::FLAG_STORE_DEFAULTED;
                }
            }
        } else {
            self.boot = None;
        }
        if !self.powered_up {
            self.powered_up = true;
            // A pump ECU expects the bearing to levitate at key-on; a latched fault keeps it
            // landed (the heartbeat shows why) until a host clears it and enables.
            if self.config.levitate_at_power_up {
                let _ = bg.enable();
            }
        }
        self.recovery
            .poll(bg, self.now_us, self.config.levitate_at_power_up);
        for _ in 0..MAX_RX_PER_POLL {
            match can.receive() {
                Ok(f) => self.on_frame(&f),
                Err(_) => break, // WouldBlock: nothing more now; a bus error: try next poll
            }
        }
        self.check_comm_timeout(bg);
        self.serve_inbox(bg);
        self.serve_uds(bg);
        self.heartbeat(bg);
        self.poll_j1939(bg);
        self.drain(can);
    }

    fn broadcast(&mut self, msg: &Broadcast) {
        if !self.uds.comm().tx || !self.j1939.may_transmit() {
            return; // switched off by UDS CommunicationControl, or the J1939 address lost
        }
        let lane = match msg.kind() {
            Kind::Telemetry(_) => Lane::Telemetry,
            Kind::Heartbeat => Lane::Heartbeat,
            _ => Lane::Event,
        };
        if let Ok(f) = codec::broadcast_frame::<RawFrame>(self.id, msg) {
            self.tx.push(f, lane);
        }
    }

    /// Hands queued frames to the driver; the response in flight gives its consecutive frames
    /// only when the transmit scheduler asks (see [`tx`]).
    fn drain<C: Can>(&mut self, can: &mut C) {
        let (id, now_us) = (self.id, self.now_us);
        let responder = &mut self.responder;
        let aborts = &mut self.counters.isotp_aborts;
        let diag = &mut self.uds;
        self.tx.drain(can, now_us, || {
            response_frame(responder, id, now_us, aborts)
                .or_else(|| uds::consecutive_frame(diag, id, now_us))
        });
    }

    fn heartbeat(&mut self, bg: &Background<'_>) {
        let period = self.config.heartbeat_ms as u64 * 1000;
        let due = match self.next_heartbeat_us {
            None => true,
            Some(t) => self.now_us >= t,
        };
        if !due {
            return;
        }
        let next = match self.next_heartbeat_us {
            Some(t) if self.now_us - t < period => t + period,
            _ => self.now_us + period,
        };
        self.next_heartbeat_us = Some(next);
        let hb = Heartbeat {
            protocol_version: proto::PROTOCOL_VERSION,
            state: self.state(bg),
            // Every fault fits the byte (checked at compile time below).
            faults: bg.faults().bits() as u8,
            // The low byte: a listener counts refusals from its steps.
            auth_refused: self.auth_refused() as u8,
            uptime_s: U32Le(self.uptime_s()),
        };
        self.tx.overflowed_since_heartbeat = false;
        self.broadcast(&Broadcast::Heartbeat(hb));
    }

    /// Writes refused by authentication since start, every kind (wraps).
    pub fn auth_refused(&self) -> u32 {
        let a = self.auth_counters();
        [
            a.unauthenticated,
            a.wrong_node,
            a.locked_out,
            a.stale,
            a.bad_mac,
        ]
        .iter()
        .fold(0u32, |sum, n| sum.wrapping_add(*n))
    }

    fn uptime_s(&self) -> u32 {
        (self.now_us / 1_000_000).min(u32::MAX as u64) as u32
    }

    /// The comm timeout: armed only while a host session is open, it fires when the host
    /// sent no keep-alive for `comm_timeout_ms`. The session ends (its telemetry with it).
    fn check_comm_timeout(&mut self, bg: &mut Background<'_>) {
        let timeout = self.config.comm_timeout_ms as u64 * 1000;
        if !self.session.is_expired(self.now_us, timeout) {
            return;
        }
        if self.config.comm_fallback && !self.inbox.take_rebuild() {
            return; // the fallback rebuilds: next poll
        }
        // the host is gone: no excitation it cannot see (a full change queue: next poll)
        if !self.sysid_stop(proto::sysid::SysidAbort::CommTimeout, bg) {
            return;
        }
        self.session.end();
        self.flags |= NodeState::FLAG_COMM_TIMEOUT;
        self.counters.comm_timeouts = self.counters.comm_timeouts.wrapping_add(1);
        if self.config.comm_fallback {
            let baseline = settings::safe_baseline(bg.params());
            if bg.prepare(&baseline).map(|t| bg.install(t)) == Ok(Ok(())) {
                self.flags |= NodeState::FLAG_FALLBACK;
            }
        }
    }

    fn on_frame<F: Frame>(&mut self, f: &F) {
        let Some(frame) = RawFrame::from_frame(f) else {
            return; // longer than classic CAN: not this protocol
        };
        if self.on_j1939_frame(&frame) {
            return;
        }
        if let Some(target) = proto::uds::classify_request(frame.id(), self.id) {
            self.on_uds_frame(&frame, target);
            return;
        }
        let addr = ids::classify(frame.id());
        let ours = matches!(addr, Some(a) if a.kind == Kind::Request && a.node == self.id);
        if !ours {
            if addr.is_some() || ids::is_proprietary_a_to(frame.id(), self.id) {
                self.counters.rx_foreign = self.counters.rx_foreign.wrapping_add(1);
            }
            return;
        }
        if frame.is_remote_frame() {
            self.count_malformed();
            return;
        }
        if !self.uds.comm().rx {
            return; // the project protocol's reception is off (UDS CommunicationControl)
        }
        match isotp::parse(frame.data()) {
            Ok(Pci::Single(payload)) => self.on_request(payload),
            // An authenticated request spans frames (`auth`).
            Ok(Pci::First { .. } | Pci::Consecutive { .. }) => {
                self.on_request_segment(frame.data())
            }
            Ok(Pci::Flow(fc)) => match self.responder.on_flow_control(fc, self.now_us) {
                Ok(()) => {} // the consecutive frames follow as the scheduler asks for them
                Err(isotp::IsoTpError::Unexpected) => self.count_malformed(),
                Err(_) => self.counters.isotp_aborts = self.counters.isotp_aborts.wrapping_add(1),
            },
            Err(_) => self.count_malformed(),
        }
    }

    fn count_malformed(&mut self) {
        self.counters.rx_malformed = self.counters.rx_malformed.wrapping_add(1);
    }

    fn on_request(&mut self, payload: &[u8]) {
        let seq = payload.first().copied().unwrap_or(0);
        let (body, trailer) = auth::split(payload);
        let reply = match codec::decode_request(body) {
            Ok(req) if let Err(code) = self.authorize(&req.op, body, trailer.as_ref()) => {
                self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
                Reply::Error(code)
            }
            Ok(req) => match self.inbox.push(req) {
                Ok(()) => return, // served in turn (`serve_inbox`)
                Err(req) => {
                    if inbox::is_write(&req.op) {
                        self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
                    }
                    Reply::Error(proto::ErrorCode::Busy)
                }
            },
            Err(_) if payload.len() >= 2 && payload[1] >= proto::Op::COUNT => {
                self.counters.rx_unknown = self.counters.rx_unknown.wrapping_add(1);
                Reply::Error(proto::ErrorCode::UnknownRequest)
            }
            Err(_) => {
                self.count_malformed();
                Reply::Error(proto::ErrorCode::Malformed)
            }
        };
        self.respond(seq, reply);
    }

    /// Serves waiting requests in order, at most one coefficient rebuild per poll ([`inbox`]).
    fn serve_inbox(&mut self, bg: &mut Background<'_>) {
        if !self.serve_parked(bg) {
            return; // the guard still checks a change: the requests behind it wait
        }
        while let Some(req) = self.inbox.next_to_serve() {
            let req = match self.guard_gate(req, bg) {
                guarded::Gate::Serve(req) => req,
                guarded::Gate::Answered => continue,
                guarded::Gate::Parked => break,
            };
            self.counters.rx_requests = self.counters.rx_requests.wrapping_add(1);
            if let proto::Op::CaptureRead { index } = req.op {
                self.respond_capture_read(req.seq, index.0 as usize);
                continue;
            }
            let reply = self.serve(req.op, bg);
            self.respond(req.seq, reply);
        }
    }

    fn respond(&mut self, seq: u8, reply: Reply<'_>) {
        let mut buf = [0u8; MAX_RESPONSE_LEN];
        let Ok(bytes) = codec::encode_response(&Response { seq, reply }, &mut buf) else {
            return; // cannot happen: every response fits (checked by proto's tests)
        };
        self.send_response(bytes);
    }

    /// Starts sending an encoded response (superseding one in flight).
    fn send_response(&mut self, bytes: &[u8]) {
        if !self.uds.comm().tx || !self.j1939.may_transmit() {
            return; // switched off by UDS CommunicationControl, or the J1939 address lost
        }
        if !self.responder.is_idle() {
            // A new request supersedes the response still in flight.
            self.responder.abort();
            self.counters.isotp_aborts = self.counters.isotp_aborts.wrapping_add(1);
        }
        if self.responder.start(bytes).is_ok() {
            // The single or first frame is queued now; consecutive frames follow on demand.
            let aborts = &mut self.counters.isotp_aborts;
            if let Some(f) = response_frame(&mut self.responder, self.id, self.now_us, aborts) {
                self.tx.push(f, Lane::Response);
            }
        }
    }
}

/// The next frame of the response in flight, if one is due now; counts an abort when the
/// host's flow control did not come in time.
fn response_frame<const N: usize>(
    responder: &mut isotp::Sender<N>,
    node: NodeId,
    now_us: u64,
    aborts: &mut u32,
) -> Option<RawFrame> {
    let mut out = [0u8; PADDED_LEN];
    match responder.poll(now_us, &mut out) {
        // ISO-TP frames go out padded to 8 bytes (ISO 15765-2's padding option).
        Ok(Some(n)) => RawFrame::new(ids::response_id(node), pad(&mut out, n)),
        Ok(None) => None,
        Err(_) => {
            *aborts = aborts.wrapping_add(1);
            None
        }
    }
}
