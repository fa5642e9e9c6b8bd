//! A UDS tester (ISO 14229-1) on host-tool's ISO-TP stack ([`crate::isotp`]) with the 29-bit
//! normal fixed addressing of ISO 15765-4 (tester `0xF1`): what `dtc`, `did` and `security`
//! send. The ids, NRCs and DID encodings are `proto::uds`'s; the session (`10 03`) and
//! SecurityAccess (`27 01`/`27 02` with the node's key, as host-tool already finds it) are
//! entered on demand, each at most once per run.
//!
//! A negative response is [`Error::Refused`] (exit 3) naming the NRC; no answer within
//! `--timeout` after `--retries` more attempts is [`Error::Silent`] (exit 5). Only reads and the
//! session change are sent again after a lost answer; a write or a key is sent once (a second
//! `27 02` would spend an attempt of the node's lockout).

use std::time::{Duration, Instant};

use proto::NodeId;
use proto::auth::{Key, security_access_key};
use proto::uds::{self, Nrc, Response};
use socketcan::{CanFrame, EmbeddedFrame, Id};

use crate::error::{Error, Result};
use crate::isotp::{self, FlowControl, IsoTpError};
use crate::transport::Bus;

/// NRC 0x78: the server needs more time (ISO 14229-1); the answer follows within P2*.
const RESPONSE_PENDING: u8 = 0x78;

/// A UDS tester talking to one node.
pub struct Tester<B: Bus> {
    bus: B,
    node: NodeId,
    timeout: Duration,
    retries: u8,
    flow: FlowControl,
    key: Option<Key>,
    extended: bool,
    unlocked: bool,
    /// Frames heard meanwhile on other ids (J1939 DM1 for `dtc`), with their ids.
    pub heard: Vec<(u32, Vec<u8>)>,
}

impl<B: Bus> Tester<B> {
    /// A tester of `node` on `bus`, waiting `timeout` per attempt, `retries` more attempts for
    /// reads, asking `flow` of the node, unlocking with `key` when a service needs it.
    pub fn new(
        bus: B,
        node: NodeId,
        timeout: Duration,
        retries: u8,
        flow: FlowControl,
        key: Option<Key>,
    ) -> Self {
        Tester {
            bus,
            node,
            timeout,
            retries,
            flow,
            key,
            extended: false,
            unlocked: false,
            heard: Vec::new(),
        }
    }

    /// The bus (tests drive an in-memory node through it).
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// The node.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// Whether a key is at hand for SecurityAccess.
    pub fn has_key(&self) -> bool {
        self.key.is_some()
    }

    /// Sends `request` once and returns the positive response's bytes after the service id
    /// (the node's answer to a lost frame is not asked again).
    pub fn once(&mut self, request: &[u8], what: &str) -> Result<Vec<u8>> {
        self.exchange(request, what, 0)
    }

    /// Sends a request that may be repeated safely (a read), asking again after a loss.
    pub fn read(&mut self, request: &[u8], what: &str) -> Result<Vec<u8>> {
        self.exchange(request, what, self.retries)
    }

    fn exchange(&mut self, request: &[u8], what: &str, retries: u8) -> Result<Vec<u8>> {
        let tx = uds::physical_request_id(self.node);
        let rx = uds::response_id(self.node);
        let mut last = String::new();
        for _ in 0..=retries {
            let heard = &mut self.heard;
            let mut other = |f: &CanFrame| keep(heard, f);
            isotp::send_message(&mut self.bus, tx, rx, request, self.timeout, &mut other)
                .map_err(|e| self.transport(e, what))?;
            let mut deadline = Instant::now() + self.timeout;
            loop {
                let heard = &mut self.heard;
                let mut other = |f: &CanFrame| keep(heard, f);
                match isotp::receive(
                    &mut self.bus,
                    rx,
                    tx,
                    deadline,
                    self.timeout,
                    self.flow,
                    &mut other,
                ) {
                    Ok(bytes) => match uds::parse_response(&bytes) {
                        Ok(Response::Negative { nrc, .. }) if nrc == RESPONSE_PENDING => {
                            deadline = Instant::now()
                                + Duration::from_millis(u64::from(uds::P2_STAR_SERVER_MS));
                        }
                        Ok(Response::Negative { service, nrc }) if service == request[0] => {
                            return Err(Error::Refused {
                                node: self.node.get(),
                                what: what.to_owned(),
                                reason: nrc_text(nrc),
                            });
                        }
                        Ok(Response::Positive { service, data }) if service == request[0] => {
                            return Ok(data.to_vec());
                        }
                        _ => {
                            return Err(Error::BadAnswer {
                                node: self.node.get(),
                                what: what.to_owned(),
                                detail: format!("UDS answer {}", hex(&bytes)),
                            });
                        }
                    },
                    Err(e) if e.is_loss() => {
                        last = e.to_string();
                        break;
                    }
                    Err(e) => return Err(self.transport(e, what)),
                }
            }
        }
        Err(Error::Silent {
            node: self.node.get(),
            iface: self.bus.iface().to_owned(),
            what: what.to_owned(),
            timeout: self.timeout,
            attempts: u32::from(retries) + 1,
            last,
        })
    }

    fn transport(&self, e: IsoTpError, what: &str) -> Error {
        match e {
            IsoTpError::Transport(t) => Error::Transport(t),
            other => Error::BadAnswer {
                node: self.node.get(),
                what: what.to_owned(),
                detail: other.to_string(),
            },
        }
    }

    /// The extended session (`10 03`), once.
    pub fn extended_session(&mut self) -> Result<()> {
        if !self.extended {
            self.read(&[0x10, 0x03], "DiagnosticSessionControl extended (10 03)")?;
            self.extended = true;
        }
        Ok(())
    }

    /// SecurityAccess level 1 in the extended session: `27 01` for a seed, `27 02` with its
    /// AES-128-CMAC under the node's key. Returns whether the node was already unlocked (the
    /// all-zero seed).
    pub fn unlock(&mut self) -> Result<bool> {
        self.extended_session()?;
        if self.unlocked {
            return Ok(true);
        }
        let key = self.key.clone().ok_or_else(|| Error::Refused {
            node: self.node.get(),
            what: "SecurityAccess (27)".into(),
            reason: "no key for this node: pass --key-file (or AMB_KEY_FILE), or create the \
                     development key with `host-tool keygen` and provision it"
                .into(),
        })?;
        let seed = self.read(&[0x27, 0x01], "SecurityAccess requestSeed (27 01)")?;
        let seed = seed.get(1..).unwrap_or_default().to_vec();
        if seed.iter().all(|&b| b == 0) {
            self.unlocked = true;
            return Ok(true);
        }
        let mut req = vec![0x27, 0x02];
        req.extend(security_access_key(&key, self.node, &seed));
        self.once(&req, "SecurityAccess sendKey (27 02)")?;
        self.unlocked = true;
        Ok(false)
    }
}

fn keep(heard: &mut Vec<(u32, Vec<u8>)>, f: &CanFrame) {
    if let Id::Extended(e) = f.id()
        && heard.len() < 1024
    {
        heard.push((e.as_raw(), f.data().to_vec()));
    }
}

/// Bytes as spaced hex.
pub fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// An NRC's code and meaning, with what to do where host-tool knows.
pub fn nrc_text(nrc: u8) -> String {
    let hint = match nrc {
        0x22 => " (e.g. an ECU reset while levitating: land first)",
        0x33 => " (SecurityAccess needed: host-tool unlocks with the node's key)",
        0x35 => " (wrong key: check --key-file; the third in a row locks out for 10 s)",
        0x36 => " (three wrong keys: SecurityAccess locked for 10 s)",
        0x37 => " (SecurityAccess delay after wrong keys or power-up: try again in 10 s)",
        0x31 => " (out of range, not finite, or not writable)",
        0x7F => " (not in this session)",
        _ => "",
    };
    let name = Nrc::try_from(nrc)
        .map(|n| format!("{n:?}"))
        .unwrap_or_else(|_| "unknown".into());
    format!("NRC 0x{nrc:02X} {name}{hint}")
}
