//! The image's scripted host: the requests a control engineer's tool would send, encoded with
//! `proto`, sent through the [`Mailbox`], with the node's answers reassembled (ISO-TP, flow
//! control answered) and decoded here, so the node's whole receive, serve and transmit path runs
//! on the target.

use embedded_can::{Frame, Id};
use proto::auth::{self, Key, MAX_AUTH_REQUEST_LEN};
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::ids::{self, NodeId};
use proto::isotp::{self, IsoTpError, RxEvent};
use proto::{ErrorCode, Op, RawFrame, Reply, Request, Response};

use crate::mailbox::Mailbox;

/// Why an exchange with the node failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HostError {
    /// The request did not encode (a bug in the script).
    Encode,
    /// The node's receive queue was full.
    BusFull,
    /// No complete response within the allowed number of polls.
    Timeout,
    /// A response frame broke ISO-TP.
    IsoTp(IsoTpError),
    /// A response did not decode.
    Decode,
    /// A response to another request (`sent`, `got`: sequence numbers).
    WrongSeq {
        /// Sequence number of the request.
        sent: u8,
        /// Sequence number the response carried.
        got: u8,
    },
}

impl core::fmt::Display for HostError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HostError::Encode => f.write_str("request did not encode"),
            HostError::BusFull => f.write_str("node's receive queue full"),
            HostError::Timeout => f.write_str("no response"),
            HostError::IsoTp(e) => write!(f, "bad response frame: {e:?}"),
            HostError::Decode => f.write_str("response did not decode"),
            HostError::WrongSeq { sent, got } => write!(f, "response to seq {got}, sent {sent}"),
        }
    }
}

impl core::error::Error for HostError {}

/// One request of the malformed burst and the answer the node owes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BadFrame {
    /// The frame's data (ISO-TP PCI first).
    pub data: &'static [u8],
    /// The error response it must get (`None`: a broken ISO-TP frame, counted, not answered).
    pub answer: Option<(u8, ErrorCode)>,
}

const fn bad(data: &'static [u8], answer: Option<(u8, ErrorCode)>) -> BadFrame {
    BadFrame { data, answer }
}

/// Sixteen malformed requests to the node, one poll's worth (`node::MAX_RX_PER_POLL`): a `Set`
/// cut after its id (six), a `Get` with a trailing byte (four), an unknown request kind (three),
/// and three frames that are no ISO-TP single frame (length 0, length 8, a reserved PCI).
pub const MALFORMED: [BadFrame; 16] = {
    use ErrorCode::{Malformed as M, UnknownRequest as U};
    [
        bad(&[0x03, 0xA0, 0x02, 0x02], Some((0xA0, M))),
        bad(&[0x03, 0xA1, 0x02, 0x03], Some((0xA1, M))),
        bad(&[0x03, 0xA2, 0x02, 0x05], Some((0xA2, M))),
        bad(&[0x03, 0xA3, 0x02, 0x09], Some((0xA3, M))),
        bad(&[0x04, 0xA4, 0x02, 0x02, 0x00], Some((0xA4, M))),
        bad(&[0x05, 0xA5, 0x02, 0x02, 0x00, 0x00], Some((0xA5, M))),
        bad(&[0x04, 0xA6, 0x01, 0x02, 0x00], Some((0xA6, M))),
        bad(&[0x04, 0xA7, 0x01, 0x01, 0xFF], Some((0xA7, M))),
        bad(&[0x05, 0xA8, 0x01, 0x03, 0x00, 0x00], Some((0xA8, M))),
        bad(&[0x07, 0xA9, 0x01, 0x02, 1, 2, 3, 4], Some((0xA9, M))),
        bad(&[0x02, 0xAA, 0x3A], Some((0xAA, U))),
        bad(&[0x02, 0xAB, 0x7F], Some((0xAB, U))),
        bad(&[0x03, 0xAC, 0x40, 0x00], Some((0xAC, U))),
        bad(&[0x00], None),
        bad(&[0x08, 1, 2, 3, 4, 5, 6, 7], None),
        bad(&[0x45, 0x01, 0x02], None),
    ]
};

/// The host's side of the conversation with one node.
pub struct ScriptedHost {
    node: NodeId,
    seq: u8,
    /// The node's key, which writes are signed with.
    key: Key,
    /// The last freshness value used (a fresh node accepts any above 0).
    freshness: u32,
    rx: isotp::Receiver<MAX_RESPONSE_LEN>,
    response: [u8; MAX_RESPONSE_LEN],
    response_len: Option<usize>,
    broadcasts: u32,
}

impl ScriptedHost {
    /// A host talking to `node`, signing its writes with `key` (the node's).
    pub const fn new(node: NodeId, key: Key) -> Self {
        Self {
            node,
            seq: 0,
            key,
            freshness: 0,
            rx: isotp::Receiver::new(),
            response: [0; MAX_RESPONSE_LEN],
            response_len: None,
            broadcasts: 0,
        }
    }

    /// Frames the node broadcast (heartbeat, telemetry, fault events) read so far.
    pub fn broadcasts(&self) -> u32 {
        self.broadcasts
    }

    /// Sends `op` with the next sequence number, which it returns. A write is signed with the
    /// next freshness value and sent as first and consecutive frames at once (the node's flow
    /// control asks for all of them with no gap).
    pub fn send(&mut self, bus: &mut Mailbox, op: Op) -> Result<u8, HostError> {
        self.seq = self.seq.wrapping_add(1);
        let request = Request { seq: self.seq, op };
        self.response_len = None;
        if !auth::needs_auth(&op) {
            let frame: RawFrame =
                codec::request_frame(self.node, &request).map_err(|_| HostError::Encode)?;
            bus.host_send(frame).map_err(|_| HostError::BusFull)?;
            return Ok(self.seq);
        }
        self.freshness = self.freshness.wrapping_add(1);
        let mut buf = [0u8; MAX_AUTH_REQUEST_LEN];
        let payload = auth::encode_signed(&request, &self.key, self.node, self.freshness, &mut buf)
            .map_err(|_| HostError::Encode)?;
        let mut tx = isotp::Sender::<MAX_AUTH_REQUEST_LEN>::new();
        tx.start(payload).map_err(HostError::IsoTp)?;
        let mut out = [0u8; 8];
        loop {
            match tx.poll(0, &mut out).map_err(HostError::IsoTp)? {
                Some(n) => {
                    let f = RawFrame::new(Id::Extended(ids::request_id(self.node)), &out[..n])
                        .ok_or(HostError::Encode)?;
                    bus.host_send(f).map_err(|_| HostError::BusFull)?;
                }
                None if tx.is_idle() => return Ok(self.seq),
                None => tx
                    .on_flow_control(isotp::FlowControl::CTS_ALL, 0)
                    .map_err(HostError::IsoTp)?,
            }
        }
    }

    /// Sends raw frame data on this node's request id (the malformed burst).
    pub fn send_raw(&mut self, bus: &mut Mailbox, data: &[u8]) -> Result<(), HostError> {
        let frame = RawFrame::new(Id::Extended(ids::request_id(self.node)), data)
            .ok_or(HostError::Encode)?;
        bus.host_send(frame).map_err(|_| HostError::BusFull)
    }

    /// Reads what the node sent; true once a whole response has arrived (then
    /// [`ScriptedHost::response`] decodes it). Answers a first frame with flow control.
    pub fn receive(&mut self, bus: &mut Mailbox, now_us: u64) -> Result<bool, HostError> {
        let response_id = Id::Extended(ids::response_id(self.node));
        while let Some(frame) = bus.host_receive() {
            if frame.id() != response_id {
                self.broadcasts = self.broadcasts.wrapping_add(1);
                continue;
            }
            if frame.data().first().is_some_and(|b| b >> 4 == 3) {
                continue; // the node's flow control for a signed (multi-frame) request
            }
            match self.rx.on_frame(frame.data(), now_us) {
                Ok(RxEvent::Complete(payload)) => {
                    let n = payload.len();
                    self.response[..n].copy_from_slice(payload);
                    self.response_len = Some(n);
                    return Ok(true);
                }
                Ok(RxEvent::SendFlowControl(fc)) => {
                    let mut out = [0u8; 8];
                    let n = fc.encode(&mut out);
                    let fc = RawFrame::new(Id::Extended(ids::request_id(self.node)), &out[..n])
                        .ok_or(HostError::Encode)?;
                    bus.host_send(fc).map_err(|_| HostError::BusFull)?;
                }
                Ok(RxEvent::InProgress) => {}
                Err(e) => return Err(HostError::IsoTp(e)),
            }
        }
        Ok(self.response_len.is_some())
    }

    /// Forgets the last complete response (the next [`ScriptedHost::receive`] waits for a new one).
    pub fn clear_response(&mut self) {
        self.response_len = None;
    }

    /// The last complete response, decoded.
    pub fn response(&self) -> Result<Response<'_>, HostError> {
        let n = self.response_len.ok_or(HostError::Timeout)?;
        codec::decode_response(&self.response[..n]).map_err(|_| HostError::Decode)
    }

    /// Sends `op` and returns the node's reply, calling `pump` (which lets the node run: a
    /// control period and a poll; it returns the time, µs) up to `max_pumps` times.
    pub fn transact(
        &mut self,
        bus: &mut Mailbox,
        op: Op,
        max_pumps: u32,
        mut pump: impl FnMut(&mut Mailbox) -> u64,
    ) -> Result<Reply<'_>, HostError> {
        let sent = self.send(bus, op)?;
        for _ in 0..max_pumps {
            let now = pump(bus);
            if self.receive(bus, now)? {
                let r = self.response()?;
                return if r.seq == sent {
                    Ok(r.reply)
                } else {
                    Err(HostError::WrongSeq { sent, got: r.seq })
                };
            }
        }
        Err(HostError::Timeout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::link::Link;
    use controller::node::{MemStorage, Node};
    use controller::{Controller, Measurement};
    use proto::catalogue::{defaults, id};
    use proto::{Value, catalogue};

    const NODE: NodeId = NodeId::DEFAULT;
    const KEY: Key = Key::from_bytes(*b"scripted host 80");

    /// The node and the loop stepped in lockstep, as the image's idle loop sees them.
    fn with_node(
        f: impl FnOnce(&mut ScriptedHost, &mut Mailbox, &mut dyn FnMut(&mut Mailbox) -> u64),
    ) {
        let mut node = Node::new(NODE, MemStorage::default());
        node.set_security_key(Some(KEY));
        let ctl = Controller::new(&node.boot_params()).unwrap();
        let mut link = Link::new();
        let (mut rt, mut bg) = link.split(ctl);
        let mut node = node;
        let mut t = 0u64;
        let mut pump = |bus: &mut Mailbox| {
            rt.step(Measurement::from_si(0.0, 0.0));
            t += 100;
            node.poll(bus, &mut bg, t);
            t
        };
        let mut host = ScriptedHost::new(NODE, KEY);
        let mut bus = Mailbox::new();
        f(&mut host, &mut bus, &mut pump);
    }

    fn counter(
        host: &mut ScriptedHost,
        bus: &mut Mailbox,
        pump: &mut dyn FnMut(&mut Mailbox) -> u64,
        key: proto::ParamId,
    ) -> u32 {
        match host.transact(bus, Op::Get { id: key }, 10, pump).unwrap() {
            Reply::Value { raw, .. } => {
                match Value::from_raw(catalogue::by_id(key).unwrap().ty, raw) {
                    Some(Value::U32(v)) => v,
                    v => panic!("{v:?}"),
                }
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn a_get_round_trips_and_a_multi_frame_info_is_reassembled() {
        with_node(|host, bus, pump| {
            match host
                .transact(bus, Op::Get { id: id::G_OB }, 10, &mut *pump)
                .unwrap()
            {
                Reply::Value { id: got, raw } => {
                    assert_eq!(got, id::G_OB);
                    assert_eq!(f32::from_bits(raw.bits()), defaults::G_OB);
                }
                r => panic!("{r:?}"),
            }
            match host.transact(bus, Op::Info, 100, &mut *pump).unwrap() {
                Reply::Info(i) => {
                    assert_eq!(i.protocol_version, proto::PROTOCOL_VERSION);
                    assert_eq!(i.node_id, NODE.get());
                }
                r => panic!("{r:?}"),
            }
        });
    }

    #[test]
    fn the_malformed_burst_gets_the_answers_the_table_says_and_is_counted() {
        with_node(|host, bus, pump| {
            let malformed = counter(host, bus, pump, id::RX_MALFORMED);
            let unknown = counter(host, bus, pump, id::RX_UNKNOWN);
            for f in MALFORMED {
                host.send_raw(bus, f.data).unwrap();
            }
            let mut got = std::vec::Vec::new();
            for _ in 0..10 {
                let now = pump(bus);
                while host.receive(bus, now).unwrap() {
                    let r = host.response().unwrap();
                    let error = match r.reply {
                        Reply::Error(e) => Some(e),
                        _ => None,
                    };
                    got.push((r.seq, error));
                    host.clear_response();
                }
            }
            let want: std::vec::Vec<_> = MALFORMED
                .iter()
                .filter_map(|f| f.answer.map(|(seq, e)| (seq, Some(e))))
                .collect();
            assert_eq!(got, want);
            assert_eq!(counter(host, bus, pump, id::RX_MALFORMED) - malformed, 13);
            assert_eq!(counter(host, bus, pump, id::RX_UNKNOWN) - unknown, 3);
        });
    }

    #[test]
    fn a_response_to_another_request_is_an_error() {
        with_node(|host, bus, pump| {
            // an answer to some other request waits on the bus first
            let mut buf = [0u8; 8];
            let payload = codec::encode_response(
                &Response {
                    seq: 77,
                    reply: Reply::Done,
                },
                &mut buf,
            )
            .unwrap();
            let mut data = [0u8; 8];
            let n = isotp::single_frame(payload, &mut data).unwrap();
            let stray = RawFrame::new(Id::Extended(ids::response_id(NODE)), &data[..n]).unwrap();
            embedded_can::nb::Can::transmit(bus, &stray).unwrap();
            let r = host.transact(bus, Op::Get { id: id::G_OB }, 10, pump);
            assert_eq!(r, Err(HostError::WrongSeq { sent: 1, got: 77 }));
        });
    }
}
