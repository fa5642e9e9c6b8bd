//! Request/response client: one request at a time, matched to its answer by sequence number.
//!
//! # Retries
//! A request whose answer does not arrive whole within the timeout — the request, the answer,
//! the host's flow control or one consecutive frame lost — is sent again, up to
//! [`Client::with_retries`] more times ([`DEFAULT_RETRIES`]), with the same sequence number, so
//! an answer to any attempt completes it. The node keeps no record of sequence numbers: it
//! serves every request it receives, a repeated one again, and echoes its number. That is safe
//! because every request of this protocol is idempotent: reads change nothing, and every write
//! (`Set`, `SetMode`, `Save`, `Load`, `Defaults`, `ClearFaults`) sets an absolute state, so
//! serving it twice leaves the node as serving it once. Answers with another number belong to
//! an earlier request and are skipped.
//!
//! # Authentication
//! With a key ([`Client::with_key`], see [`crate::keys`]) every state-changing request
//! ([`proto::auth::needs_auth`]) carries an authentication trailer (docs/security.md): the
//! client reads the node's `auth_freshness` once, signs with the next value and counts up.
//! A retry is signed again with a new value (so it is never a replay; serving the write twice
//! is harmless, see above), and a `StaleFreshness` refusal (another host signed meanwhile)
//! re-reads `auth_freshness` and sends once more.

use std::sync::Arc;
use std::time::{Duration, Instant};

use proto::U32Le;
use proto::auth::{AuthTrailer, Key};
use proto::catalogue::id as param_id;
use proto::codec::{self, Broadcast, DecodeError};
use proto::ids::{self, NodeId};
use proto::messages::{ErrorCode, FaultsReply, Heartbeat, InfoReply, Op, Reply, Request, Response};
use socketcan::{CanFrame, EmbeddedFrame, Id};

use crate::catalogue::{Catalogue, Param};
use crate::catalogue_cache::CatalogueCache;
use crate::error::{Error, Result};
use crate::isotp::{self, FlowControl, IsoTpError};
use crate::node_catalogue::{self, NodeCatalogue};
use crate::transport::Bus;

/// The largest encoded request (before its authentication trailer).
const REQUEST_MAX: usize = isotp::SINGLE_FRAME_MAX;

/// Retries of a request whose answer was lost, unless [`Client::with_retries`] says otherwise.
pub const DEFAULT_RETRIES: u8 = 2;

/// An owned answer (the wire form borrows strings from the receive buffer).
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// Versions and identity.
    Info(InfoReply),
    /// A parameter's value.
    Value {
        /// Parameter key.
        id: u8,
        /// Raw bits.
        raw: u32,
    },
    /// A catalogue entry.
    Descriptor(Box<Param>),
    /// Done.
    Done,
    /// Faults and state.
    Faults(FaultsReply),
    /// The open session's terms.
    Session {
        /// The session ends this long after the last keep-alive, ms.
        timeout_ms: u32,
    },
    /// A full-rate capture's state.
    Capture(proto::capture::CaptureStatus),
    /// Steps of a finished capture.
    CaptureChunk {
        /// Index of the first step.
        index: u16,
        /// The steps' codes.
        codes: Vec<proto::capture::Codes>,
    },
    /// Parameters staged now.
    Staged(u8),
    /// A commit in force.
    Committed(proto::tune::CommitReply),
    /// An audit record.
    Audit(proto::tune::AuditRecord),
    /// An identification's state and phasors.
    Sysid(proto::sysid::SysidStatus),
}

/// A client talking to one node.
pub struct Client<B: Bus> {
    bus: B,
    node: NodeId,
    timeout: Duration,
    seq: u8,
    last_heartbeat: Option<Heartbeat>,
    last_info: Option<InfoReply>,
    retries: u8,
    resent: u32,
    flow: FlowControl,
    catalogue_cache: CatalogueCache,
    catalogue: Option<NodeCatalogue>,
    key: Option<Key>,
    /// The freshness value to sign the next write with (read from the node when `None`).
    next_freshness: Option<u32>,
    /// The host session this client keeps alive between its requests' attempts.
    keepalive: Option<SessionKeepAlive>,
}

/// A host session's keep-alive the client sends by itself while its own requests wait.
#[derive(Debug, Clone, Copy)]
struct SessionKeepAlive {
    token: u32,
    period: Duration,
    next: Instant,
}

impl<B: Bus> Client<B> {
    /// A client for `node` on `bus`, waiting up to `timeout` for each answer, retrying
    /// [`DEFAULT_RETRIES`] times, asking for whole messages without gaps (flow control 0, 0),
    /// and caching no catalogue.
    pub fn new(bus: B, node: NodeId, timeout: Duration) -> Self {
        // Start from a varying sequence number so a stale answer of an earlier run is not taken
        // for this run's first answer.
        let seq = (std::process::id() & 0xFF) as u8;
        Self {
            bus,
            node,
            timeout,
            seq,
            last_heartbeat: None,
            last_info: None,
            retries: DEFAULT_RETRIES,
            resent: 0,
            flow: FlowControl::default(),
            catalogue_cache: CatalogueCache::disabled(),
            catalogue: None,
            key: None,
            next_freshness: None,
            keepalive: None,
        }
    }

    /// Signs state-changing requests with `key` (see the module docs); `None`: sends them
    /// unsigned (a node refuses them).
    pub fn with_key(mut self, key: Option<Key>) -> Self {
        self.key = key;
        self
    }

    /// Whether the client signs writes.
    pub fn has_key(&self) -> bool {
        self.key.is_some()
    }

    /// Sends a request whose answer was lost up to `retries` more times (see the module docs).
    pub fn with_retries(mut self, retries: u8) -> Self {
        self.retries = retries;
        self
    }

    /// Sends `flow` after a first frame of an answer (block size and STmin for gateways).
    pub fn with_flow_control(mut self, flow: FlowControl) -> Self {
        self.flow = flow;
        self
    }

    /// Caches the catalogues of nodes with another schema in `cache`.
    pub fn with_catalogue_cache(mut self, cache: CatalogueCache) -> Self {
        self.catalogue_cache = cache;
        self
    }

    /// Requests sent again because their answer was lost, since the client was made.
    pub fn resent(&self) -> u32 {
        self.resent
    }

    /// The node addressed.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// The bus.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// The last heartbeat of the node seen while waiting for answers.
    pub fn last_heartbeat(&self) -> Option<Heartbeat> {
        self.last_heartbeat
    }

    /// The node's last answer to [`Client::info`].
    pub fn last_info(&self) -> Option<InfoReply> {
        self.last_info
    }

    /// Sends `op` once, without waiting for its answer or retrying; returns its sequence
    /// number. The answer (a single frame for every request but `Info` and `Describe`) is
    /// among the frames the caller receives next: [`Client::single_frame_response`] picks it
    /// out. For requests a receive loop repeats anyway (the session's keep-alive, which needs
    /// no authentication and so is one frame: a signed request spans frames, and frames that
    /// arrive while this waits for the node's flow control are not kept).
    pub fn send(&mut self, op: Op, what: &str) -> Result<u8> {
        let seq = self.next_seq();
        let payload = self.payload(seq, op, what)?;
        let (tx, rx) = (ids::request_id(self.node), ids::response_id(self.node));
        isotp::send_message(&mut self.bus, tx, rx, &payload, self.timeout, &mut |_| {}).map_err(
            |e| match self.attempt_error(e, what) {
                Attempt::Lost(e) => self.silent(e, what, 1),
                Attempt::Failed(e) => e,
                Attempt::Stale => self.refused(ErrorCode::StaleFreshness, what),
            },
        )?;
        Ok(seq)
    }

    /// If `frame` is a single-frame response of this node, the response (its `seq` tells
    /// which request it answers).
    pub fn single_frame_response<'f>(&self, frame: &'f CanFrame) -> Option<Response<'f>> {
        if frame.id() != Id::Extended(ids::response_id(self.node)) {
            return None;
        }
        let payload = isotp::single_frame_payload(frame.data())?;
        codec::decode_response(payload).ok()
    }

    /// Keeps the host session `token` alive every `period` from this client's own requests
    /// (before each attempt) as well as from the caller's receive loop: a session's setup
    /// requests retried after lost frames would otherwise outlast the node's comm timeout and
    /// end the session they set up. `None` stops it (the session closed).
    pub fn keep_session_alive(&mut self, session: Option<(u32, Duration)>) {
        self.keepalive = session.map(|(token, period)| SessionKeepAlive {
            token,
            period,
            next: Instant::now() + period,
        });
    }

    /// Sends the session's keep-alive if it is due (fire and forget: its answer is skipped by
    /// whichever receive loop meets it, as an answer to another sequence number).
    fn keepalive_if_due(&mut self) {
        let Some(k) = self.keepalive else {
            return;
        };
        let now = Instant::now();
        if now < k.next {
            return;
        }
        self.keepalive = Some(SessionKeepAlive {
            next: now + k.period,
            ..k
        });
        let op = Op::KeepAlive {
            token: U32Le(k.token),
        };
        // A lost keep-alive is what the period's margin is for; the request goes on.
        let _ = self.send(op, "keep-alive");
    }

    /// Sends `op` and waits for its answer, retrying a lost one (see the module docs). A
    /// refusal by the node is `Error::Refused` naming `what`; no answer after every attempt is
    /// `Error::Silent`.
    pub fn request(&mut self, op: Op, what: &str) -> Result<Answer> {
        let seq = self.next_seq();
        let mut attempts = 1u32;
        let mut refreshed = false;
        loop {
            self.keepalive_if_due();
            // Signed again on every attempt: a new freshness value each time.
            let payload = self.payload(seq, op, what)?;
            match self.attempt(seq, &payload, what) {
                Err(Attempt::Lost(_)) if attempts <= u32::from(self.retries) => {
                    attempts += 1;
                    self.resent += 1;
                }
                Err(Attempt::Stale) if !refreshed => {
                    refreshed = true;
                    self.next_freshness = None;
                }
                Err(Attempt::Stale) => {
                    return Err(self.refused(ErrorCode::StaleFreshness, what));
                }
                Err(Attempt::Lost(e)) => return Err(self.silent(e, what, attempts)),
                Err(Attempt::Failed(e)) => return Err(e),
                Ok(answer) => return Ok(answer),
            }
        }
    }

    fn next_seq(&mut self) -> u8 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    /// `op` encoded with `seq`, and signed with the next freshness value when it changes
    /// state and the client has a key.
    fn payload(&mut self, seq: u8, op: Op, what: &str) -> Result<Vec<u8>> {
        let mut buf = [0u8; REQUEST_MAX];
        let mut payload = codec::encode_request(&Request { seq, op }, &mut buf)
            .map_err(|e| {
                self.bad(
                    what,
                    format!("request does not encode in {REQUEST_MAX} bytes: {e}"),
                )
            })?
            .to_vec();
        if self.key.is_some() && proto::auth::needs_auth(&op) {
            let freshness = self.take_freshness()?;
            if let Some(key) = &self.key {
                let trailer = AuthTrailer::sign(key, self.node, &payload, freshness);
                payload.extend_from_slice(&trailer.to_bytes());
            }
        }
        Ok(payload)
    }

    /// The freshness value for the next signed request: the node's `auth_freshness` + 1 the
    /// first time, then counting up.
    fn take_freshness(&mut self) -> Result<u32> {
        let f = match self.next_freshness {
            Some(f) => f,
            None => match self.request(
                Op::Get {
                    id: param_id::AUTH_FRESHNESS,
                },
                "auth_freshness",
            )? {
                Answer::Value { raw, .. } => raw.checked_add(1).ok_or_else(|| {
                    self.bad(
                        "auth_freshness",
                        "the node's freshness counter is exhausted".into(),
                    )
                })?,
                other => {
                    return Err(self.bad("auth_freshness", format!("unexpected answer {other:?}")));
                }
            },
        };
        self.next_freshness = Some(f.wrapping_add(1));
        Ok(f)
    }

    fn attempt(&mut self, seq: u8, payload: &[u8], what: &str) -> Result<Answer, Attempt> {
        let (tx, rx) = (ids::request_id(self.node), ids::response_id(self.node));
        isotp::send_message(&mut self.bus, tx, rx, payload, self.timeout, &mut |_| {})
            .map_err(|e| self.attempt_error(e, what))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let hb_id = Id::Extended(ids::heartbeat_id(self.node));
            let mut heartbeat = None;
            let bytes = isotp::receive(
                &mut self.bus,
                rx,
                tx,
                deadline,
                self.timeout,
                self.flow,
                &mut |f: &CanFrame| {
                    if f.id() == hb_id {
                        heartbeat = match codec::decode_broadcast(f) {
                            Ok((_, Broadcast::Heartbeat(hb))) => Some(hb),
                            _ => None,
                        };
                    }
                },
            );
            if heartbeat.is_some() {
                self.last_heartbeat = heartbeat;
            }
            let bytes = bytes.map_err(|e| self.attempt_error(e, what))?;
            let response: Response<'_> = match codec::decode_response(&bytes) {
                Ok(r) => r,
                Err(e) => {
                    return Err(Attempt::Failed(self.undecodable(what, &bytes, e)));
                }
            };
            if response.seq != seq {
                continue; // an answer to an earlier, timed-out request
            }
            if response.reply == Reply::Error(ErrorCode::StaleFreshness) && self.key.is_some() {
                return Err(Attempt::Stale);
            }
            return self.answer(response.reply, what).map_err(Attempt::Failed);
        }
    }

    fn attempt_error(&self, e: IsoTpError, what: &str) -> Attempt {
        if e.is_loss() {
            Attempt::Lost(e)
        } else {
            Attempt::Failed(self.isotp_error(e, what))
        }
    }

    fn silent(&self, last: IsoTpError, what: &str, attempts: u32) -> Error {
        Error::Silent {
            node: self.node.get(),
            iface: self.bus.iface().to_owned(),
            what: what.to_owned(),
            timeout: self.timeout,
            attempts,
            last: last.to_string(),
        }
    }

    fn answer(&self, reply: Reply<'_>, what: &str) -> Result<Answer> {
        Ok(match reply {
            Reply::Error(code) => return Err(self.refused(code, what)),
            Reply::Info(info) => Answer::Info(info),
            Reply::Value { id, raw } => Answer::Value {
                id: id.0,
                raw: raw.bits(),
            },
            Reply::Descriptor(d) => Answer::Descriptor(Box::new(Param::from_descriptor(&d))),
            Reply::Done => Answer::Done,
            Reply::Faults(f) => Answer::Faults(f),
            Reply::Session(s) => Answer::Session {
                timeout_ms: s.timeout_ms.0,
            },
            Reply::Capture(s) => Answer::Capture(s),
            Reply::CaptureChunk(c) => Answer::CaptureChunk {
                index: c.index.0,
                codes: (0..c.len()).filter_map(|k| c.codes(k)).collect(),
            },
            Reply::Staged(n) => Answer::Staged(n),
            Reply::Committed(c) => Answer::Committed(c),
            Reply::Audit(r) => Answer::Audit(r),
            Reply::Sysid(s) => Answer::Sysid(s),
            Reply::BudgetExceeded(refusal) => {
                return Err(Error::OverBudget {
                    by: format!("node {}", self.node.get()),
                    what: what.to_owned(),
                    refusal,
                });
            }
            Reply::GuardRefused(v) => {
                return Err(Error::Unstable {
                    by: format!("node {}'s guard", self.node.get()),
                    what: what.to_owned(),
                    finding: crate::commands::tune::describe_verdict(&v),
                });
            }
            #[allow(unreachable_patterns)]
            _ => return Err(self.bad(what, "an answer kind this host-tool does not know".into())),
        })
    }

    /// The node's answer to `info`, checked for protocol version, with the node's catalogue
    /// resolved for its schema hash ([`crate::node_catalogue`]: this build's, cached, or read
    /// and checked against the hash; a node whose catalogue does not explain its hash is a
    /// protocol mismatch).
    pub fn info(&mut self) -> Result<InfoReply> {
        let info = match self.request(Op::Info, "info")? {
            Answer::Info(info) => info,
            other => return Err(self.bad("info", format!("unexpected answer {other:?}"))),
        };
        self.check_protocol(info.protocol_version, info.schema_hash.0)?;
        self.last_info = Some(info);
        if self.catalogue.as_ref().map(|c| c.schema_hash) != Some(info.schema_hash.0) {
            let cache = self.catalogue_cache.clone();
            self.catalogue = Some(node_catalogue::resolve(self, &info, &cache)?);
        }
        Ok(info)
    }

    /// The catalogue of the node (after [`Client::info`], which this calls the first time).
    pub fn catalogue(&mut self) -> Result<Arc<Catalogue>> {
        Ok(self.node_catalogue()?.catalogue.clone())
    }

    /// The node's catalogue with where it came from (calls [`Client::info`] the first time).
    pub fn node_catalogue(&mut self) -> Result<&NodeCatalogue> {
        if self.catalogue.is_none() {
            self.info()?;
        }
        Ok(self
            .catalogue
            .as_ref()
            .expect("info resolved the catalogue"))
    }

    /// Refuses a node whose protocol version differs from this build's. (A schema hash that
    /// differs is resolved by [`Client::info`].)
    pub fn check_protocol(&self, version: u8, schema: u32) -> Result<()> {
        if version != proto::PROTOCOL_VERSION {
            return Err(Error::ProtocolMismatch {
                node: self.node.get(),
                host_version: proto::PROTOCOL_VERSION,
                node_version: version,
                host_schema: proto::SCHEMA_HASH,
                node_schema: schema,
            });
        }
        Ok(())
    }

    fn refused(&self, code: ErrorCode, what: &str) -> Error {
        let node = self.node.get();
        let reason = match code {
            ErrorCode::Unauthenticated if self.key.is_none() => format!(
                "{code}: host-tool has no key for node 0x{node:02x}: give --key-file FILE or \
                 {}, or put the node's key in {} (docs/security.md)",
                crate::keys::KEY_FILE_ENV,
                crate::keys::dev_key_dir()
                    .map(|d| crate::keys::dev_key_path(&d, self.node)
                        .display()
                        .to_string())
                    .unwrap_or_else(|_| "the development key folder".into())
            ),
            ErrorCode::BadMac => format!("{code}: the key is not this node's"),
            ErrorCode::NotProvisioned => format!(
                "{code}: node 0x{node:02x} has no key yet; a target gets one at its provisioning                  step, the simulator at start (docs/security.md)"
            ),
            ErrorCode::LockedOut => {
                format!("{code}: retry after the lockout (`host-tool get lockout_s` says how long)")
            }
            _ => code.to_string(),
        };
        Error::Refused {
            node,
            what: what.to_owned(),
            reason,
        }
    }

    fn bad(&self, what: &str, detail: String) -> Error {
        Error::BadAnswer {
            node: self.node.get(),
            what: what.to_owned(),
            detail,
        }
    }

    /// An answer that does not decode: if it looks like an `Info` answer of another protocol
    /// version, say so; otherwise it is a bad answer.
    fn undecodable(&self, what: &str, bytes: &[u8], e: DecodeError) -> Error {
        if let Some(hb) = self.last_heartbeat
            && hb.protocol_version != proto::PROTOCOL_VERSION
        {
            return Error::ProtocolMismatch {
                node: self.node.get(),
                host_version: proto::PROTOCOL_VERSION,
                node_version: hb.protocol_version,
                host_schema: proto::SCHEMA_HASH,
                node_schema: 0,
            };
        }
        self.bad(what, format!("{e} in {} bytes {bytes:02X?}", bytes.len()))
    }

    fn isotp_error(&self, e: IsoTpError, what: &str) -> Error {
        match e {
            IsoTpError::Transport(t) => Error::Transport(t),
            other => self.bad(what, other.to_string()),
        }
    }
}

/// How one attempt at a request ended, when it did not end with the answer.
enum Attempt {
    /// The answer did not arrive whole: worth another attempt.
    Lost(IsoTpError),
    /// Anything else: final.
    Failed(Error),
    /// Refused as stale (another host signed meanwhile): worth one more try with the node's
    /// current freshness.
    Stale,
}
