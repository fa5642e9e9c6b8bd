//! Request/response client: one request at a time, matched to its answer by sequence number.

use std::time::{Duration, Instant};

use proto::codec::{self, Broadcast, DecodeError};
use proto::ids::{self, NodeId};
use proto::messages::{ErrorCode, FaultsReply, Heartbeat, InfoReply, Op, Reply, Request, Response};
use socketcan::{CanFrame, EmbeddedFrame, Id};

use crate::catalogue::Param;
use crate::error::{Error, Result};
use crate::isotp::{self, IsoTpError};
use crate::transport::Bus;

/// The largest encoded request (it must fit an ISO-TP single frame).
const REQUEST_MAX: usize = isotp::SINGLE_FRAME_MAX;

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
}

/// A client talking to one node.
pub struct Client<B: Bus> {
    bus: B,
    node: NodeId,
    timeout: Duration,
    seq: u8,
    last_heartbeat: Option<Heartbeat>,
}

impl<B: Bus> Client<B> {
    /// A client for `node` on `bus`, waiting up to `timeout` for each answer.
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
        }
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

    /// Sends `op` and waits for its answer. A refusal by the node is `Error::Refused` naming
    /// `what`.
    pub fn request(&mut self, op: Op, what: &str) -> Result<Answer> {
        self.seq = self.seq.wrapping_add(1);
        let seq = self.seq;
        let mut buf = [0u8; REQUEST_MAX];
        let payload = codec::encode_request(&Request { seq, op }, &mut buf).map_err(|e| {
            self.bad(
                what,
                format!("request does not encode in {REQUEST_MAX} bytes: {e}"),
            )
        })?;
        let payload = payload.to_vec();
        let (tx, rx) = (ids::request_id(self.node), ids::response_id(self.node));
        isotp::send_single(&mut self.bus, tx, &payload, self.timeout)
            .map_err(|e| self.isotp_error(e, what))?;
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
            let bytes = bytes.map_err(|e| self.isotp_error(e, what))?;
            let response: Response<'_> = match codec::decode_response(&bytes) {
                Ok(r) => r,
                Err(e) => {
                    return Err(self.undecodable(what, &bytes, e));
                }
            };
            if response.seq != seq {
                continue; // an answer to an earlier, timed-out request
            }
            return self.answer(response.reply, what);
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
            #[allow(unreachable_patterns)]
            _ => return Err(self.bad(what, "an answer kind this host-tool does not know".into())),
        })
    }

    /// The node's answer to `info`, checked for protocol version and schema.
    pub fn info(&mut self) -> Result<InfoReply> {
        match self.request(Op::Info, "info")? {
            Answer::Info(info) => {
                self.check_protocol(info.protocol_version, info.schema_hash.0)?;
                Ok(info)
            }
            other => Err(self.bad("info", format!("unexpected answer {other:?}"))),
        }
    }

    /// Refuses a node whose protocol version or schema hash differs from this build's.
    pub fn check_protocol(&self, version: u8, schema: u32) -> Result<()> {
        if version != proto::PROTOCOL_VERSION || schema != proto::SCHEMA_HASH {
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
        Error::Refused {
            node: self.node.get(),
            what: what.to_owned(),
            reason: code.to_string(),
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
            IsoTpError::Timeout(_) => Error::Silent {
                node: self.node.get(),
                iface: self.bus.iface().to_owned(),
                what: what.to_owned(),
                timeout: self.timeout,
            },
            other => self.bad(what, other.to_string()),
        }
    }
}
