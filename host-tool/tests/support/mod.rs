//! Shared by host-tool's in-memory tests: the real `controller::node::Node` and
//! `controller::Controller` behind an in-memory bus that records every frame with the node's
//! clock and can lose chosen frames, and a fake node that serves another catalogue.
#![allow(dead_code)] // each test file uses a different part

use std::collections::VecDeque;
use std::time::{Duration, Instant, SystemTime};

use controller::link::{Background, Link, Realtime};
use controller::node::{MemStorage, Node};
use controller::units::AdcCode;
use controller::{Controller, Measurement, Params};
use embedded_can::ErrorKind;
use host_tool::client::Client;
use host_tool::transport::{Bus, Received, TransportError};
use proto::ids::{Kind, classify};
use proto::{NodeId, Op, Request};
use socketcan::{CanFrame, EmbeddedFrame};

/// Which way a frame went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dir {
    /// Host to node.
    ToNode,
    /// Node to host.
    ToHost,
}

/// A frame on the in-memory bus, stamped with the node's clock.
#[derive(Debug, Clone)]
pub struct Logged {
    /// Node time when it was sent, µs.
    pub at_us: u64,
    /// Direction.
    pub dir: Dir,
    /// The frame.
    pub frame: CanFrame,
    /// Whether the bus lost it.
    pub lost: bool,
}

/// Decides which frames the bus loses.
pub type Loss = Box<dyn FnMut(Dir, &CanFrame) -> bool>;

/// The node's side of the in-memory bus.
struct NodeSide<'a> {
    rx: &'a mut VecDeque<CanFrame>,
    tx: &'a mut VecDeque<CanFrame>,
}

impl embedded_can::nb::Can for NodeSide<'_> {
    type Frame = CanFrame;
    type Error = ErrorKind;
    fn transmit(&mut self, f: &CanFrame) -> nb::Result<Option<CanFrame>, ErrorKind> {
        self.tx.push_back(*f);
        Ok(None)
    }
    fn receive(&mut self) -> nb::Result<CanFrame, ErrorKind> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

/// A node and its controller, stepped whenever the host waits for a frame.
pub struct Loopback {
    /// The controller's interrupt half (the loop).
    pub rt: Realtime<'static>,
    /// The controller's background half, which the node is polled with.
    pub bg: Background<'static>,
    /// The CAN node.
    pub node: Node<MemStorage>,
    to_node: VecDeque<CanFrame>,
    to_host: VecDeque<CanFrame>,
    /// Node clock, µs.
    pub now_us: u64,
    /// Every frame the node sent (and the bus delivered), for inspection.
    pub sent_by_node: Vec<CanFrame>,
    /// Every frame both ways, lost or not.
    pub log: Vec<Logged>,
    /// Frames to lose.
    pub loss: Option<Loss>,
    /// The ADC codes every step reads (the rotor held at the centre by default).
    pub held_at: Measurement,
}

impl Default for Loopback {
    fn default() -> Self {
        Self::new()
    }
}

impl Loopback {
    /// The factory node 0x80 with default parameters, provisioned with [`key`].
    pub fn new() -> Self {
        let ctl = Controller::new(&Params::default()).expect("default params build");
        // leaked: a test's few kilobytes, for halves that live as long as the bench
        let (rt, bg) = Box::leak(Box::new(Link::new())).split(ctl);
        Self {
            rt,
            bg,
            node: {
                let mut node = Node::new(NodeId::DEFAULT, MemStorage::default());
                node.set_security_key(Some(key()));
                node
            },
            to_node: VecDeque::new(),
            to_host: VecDeque::new(),
            now_us: 0,
            sent_by_node: Vec::new(),
            log: Vec::new(),
            loss: None,
            held_at: Measurement {
                z_code: AdcCode::MID,
                i_code: AdcCode::MID,
            },
        }
    }

    /// The loop's controller after one more step without a poll: what the node queued
    /// is in force from the next period boundary.
    pub fn in_force(&mut self) -> &Controller {
        self.rt.step(Measurement {
            z_code: AdcCode::MID,
            i_code: AdcCode::MID,
        });
        self.rt.controller()
    }

    fn lose(&mut self, dir: Dir, frame: &CanFrame) -> bool {
        let lost = self.loss.as_mut().is_some_and(|l| l(dir, frame));
        self.log.push(Logged {
            at_us: self.now_us,
            dir,
            frame: *frame,
            lost,
        });
        lost
    }

    /// One millisecond: ten control steps with the rotor held at [`Loopback::held_at`].
    pub fn advance(&mut self) {
        let m = self.held_at;
        for _ in 0..10 {
            self.rt.step(m);
            self.now_us += 100;
            let mut sent = VecDeque::new();
            self.node.poll(
                &mut NodeSide {
                    rx: &mut self.to_node,
                    tx: &mut sent,
                },
                &mut self.bg,
                self.now_us,
            );
            for f in sent {
                if !self.lose(Dir::ToHost, &f) {
                    self.sent_by_node.push(f);
                    self.to_host.push_back(f);
                }
            }
        }
    }

    /// The logged request/response frames of this node (ISO-TP both ways, flow control
    /// included), delivered or lost.
    pub fn conversation(&self) -> Vec<&Logged> {
        self.log
            .iter()
            .filter(|l| {
                classify(l.frame.id())
                    .is_some_and(|a| matches!(a.kind, Kind::Request | Kind::Response))
            })
            .collect()
    }

    /// Requests the node received (single frames, and signed multi-frame ones reassembled),
    /// decoded.
    pub fn requests(&self) -> Vec<Request> {
        let mut rx = proto::isotp::Receiver::<{ proto::auth::MAX_AUTH_REQUEST_LEN }>::new();
        let mut out = Vec::new();
        for l in self.conversation() {
            if l.dir != Dir::ToNode || l.lost {
                continue;
            }
            if let Some(r) = decode_single_frame_request(&l.frame) {
                out.push(r);
            } else if let Ok(proto::isotp::RxEvent::Complete(p)) = rx.on_frame(l.frame.data(), 0) {
                let (bytes, _) = proto::auth::split_payload(p).expect("a request and its trailer");
                out.push(proto::codec::decode_request(bytes).expect("a request"));
            }
        }
        out
    }
}

/// The request in a single frame, if it is one.
pub fn decode_single_frame_request(f: &CanFrame) -> Option<Request> {
    let data = f.data();
    let len = usize::from(*data.first()?);
    if len == 0 || len > 7 || data.len() < len + 1 {
        return None;
    }
    proto::codec::decode_request(&data[1..=len]).ok()
}

impl Bus for Loopback {
    fn iface(&self) -> &str {
        "loopback"
    }
    fn send(&mut self, frame: &CanFrame, _timeout: Duration) -> Result<(), TransportError> {
        if !self.lose(Dir::ToNode, frame) {
            self.to_node.push_back(*frame);
        }
        Ok(())
    }
    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        loop {
            if let Some(frame) = self.to_host.pop_front() {
                return Ok(Some(Received {
                    frame,
                    time: SystemTime::now(),
                }));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            self.advance();
        }
    }
}

/// The key every [`Loopback`] node is provisioned with.
pub fn key() -> proto::auth::Key {
    proto::auth::Key::from_bytes(*b"loopback node 80")
}

/// A client of a fresh [`Loopback`] node with a 2 s answer timeout, holding its [`key`].
pub fn client() -> Client<Loopback> {
    Client::new(Loopback::new(), NodeId::DEFAULT, Duration::from_secs(2)).with_key(Some(key()))
}

/// How many of `requests` are `Describe`.
pub fn describes(requests: &[Request]) -> usize {
    requests
        .iter()
        .filter(|r| matches!(r.op, Op::Describe { .. }))
        .count()
}

/// A scratch folder for one test.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("host-tool-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A node that speaks this build's messages but serves another catalogue (as a newer firmware
/// would): `g_ob` narrowed to 0..=0.9, `kp` widened to 200000 and an extra `notch_hz` entry.
/// It answers `Info`, `Describe`, `Get` and `Set`, records every request, and can refuse one
/// key's writes with `Rejected` (as a controller refusing a combination would).
pub struct OtherNode {
    /// The catalogue it serves, in index order.
    pub entries: Vec<proto::Descriptor<'static>>,
    /// The schema hash its `Info` reports (by default its catalogue's true hash).
    pub hash: u32,
    /// Current values by key.
    pub values: std::collections::BTreeMap<u8, u32>,
    /// Writes to this key are refused with `Rejected`.
    pub refuse_writes_to: Option<u8>,
    /// Every request received.
    pub received: Vec<Request>,
    pending: VecDeque<CanFrame>,
}

impl Default for OtherNode {
    fn default() -> Self {
        Self::new()
    }
}

impl OtherNode {
    /// The node described above.
    pub fn new() -> Self {
        use proto::catalogue::id;
        use proto::{Access, ParamId, ParamType, Value};
        let mut entries: Vec<proto::Descriptor<'static>> = proto::CATALOGUE
            .iter()
            .enumerate()
            .map(|(i, s)| s.descriptor(i as u8, s.default.to_raw()))
            .collect();
        for d in &mut entries {
            if d.id == id::G_OB {
                d.max = Value::F32(0.9).to_raw();
            }
            if d.id == id::KP {
                d.max = Value::F32(200_000.0).to_raw();
            }
        }
        let notch = Value::F32(50.0).to_raw();
        entries.push(proto::Descriptor {
            index: entries.len() as u8,
            id: ParamId(0x40),
            name: "notch_hz",
            ty: ParamType::F32,
            unit: "Hz",
            access: Access::ReadWrite,
            persisted: true,
            min: Value::F32(0.0).to_raw(),
            max: Value::F32(1000.0).to_raw(),
            default: notch,
            value: notch,
            choices: "",
            doc: "A notch filter that this build does not know.",
        });
        let hash = proto::schema::schema_hash_of(entries.iter().copied());
        let values = entries.iter().map(|d| (d.id.0, d.default.bits())).collect();
        Self {
            entries,
            hash,
            values,
            refuse_writes_to: None,
            received: Vec::new(),
            pending: VecDeque::new(),
        }
    }

    fn reply(&mut self, req: &Request) -> proto::Reply<'static> {
        use proto::{ErrorCode, ParamType, Raw, Reply, U32Le};
        match req.op {
            Op::Info => Reply::Info(proto::InfoReply {
                protocol_version: proto::PROTOCOL_VERSION,
                schema_hash: U32Le(self.hash),
                firmware: [0, 2, 0],
                node_id: NodeId::DEFAULT.get(),
                param_count: self.entries.len() as u8,
                uptime_s: U32Le(1),
                state: proto::NodeState(proto::Mode::Cdob as u8),
                auth_refused: U32Le(0),
            }),
            Op::Describe { index } => match self.entries.get(usize::from(index)) {
                Some(d) => Reply::Descriptor(proto::Descriptor {
                    value: Raw::from_bits(self.values[&d.id.0]),
                    ..*d
                }),
                None => Reply::Error(ErrorCode::IndexOutOfRange),
            },
            Op::Get { id } => match self.values.get(&id.0) {
                Some(&bits) => Reply::Value {
                    id,
                    raw: Raw::from_bits(bits),
                },
                None => Reply::Error(ErrorCode::UnknownParam),
            },
            Op::Set { id, raw } => {
                let Some(d) = self.entries.iter().find(|d| d.id == id) else {
                    return Reply::Error(ErrorCode::UnknownParam);
                };
                if self.refuse_writes_to == Some(id.0) {
                    return Reply::Error(ErrorCode::Rejected);
                }
                if d.ty == ParamType::F32 {
                    let v = f32::from_bits(raw.bits());
                    let (lo, hi) = (f32::from_bits(d.min.bits()), f32::from_bits(d.max.bits()));
                    if !(lo..=hi).contains(&v) {
                        return Reply::Error(ErrorCode::OutOfRange);
                    }
                }
                self.values.insert(id.0, raw.bits());
                Reply::Value { id, raw }
            }
            _ => Reply::Error(ErrorCode::UnknownRequest),
        }
    }
}

/// `bytes` as the default node's ISO-TP response frames, sent without waiting for flow control
/// (host-tool's receiver does not require the sender to wait): a fake node's answer.
pub fn response_frames(bytes: &[u8]) -> Vec<CanFrame> {
    let id = proto::ids::response_id(NodeId::DEFAULT);
    if bytes.len() <= 7 {
        let mut sf = vec![bytes.len() as u8];
        sf.extend(bytes);
        return vec![CanFrame::new(id, &sf).unwrap()];
    }
    let mut first = vec![0x10 | (bytes.len() >> 8) as u8, bytes.len() as u8];
    first.extend(&bytes[..6]);
    let mut frames = vec![CanFrame::new(id, &first).unwrap()];
    for (i, chunk) in bytes[6..].chunks(7).enumerate() {
        let mut cf = vec![0x20 | ((i + 1) & 0xF) as u8];
        cf.extend(chunk);
        frames.push(CanFrame::new(id, &cf).unwrap());
    }
    frames
}

impl Bus for OtherNode {
    fn iface(&self) -> &str {
        "other"
    }
    fn send(&mut self, frame: &CanFrame, _timeout: Duration) -> Result<(), TransportError> {
        if frame.data().first().is_some_and(|pci| pci >> 4 == 3) {
            return Ok(()); // the host's flow control
        }
        let req = decode_single_frame_request(frame).expect("a single-frame request");
        self.received.push(req);
        let reply = self.reply(&req);
        let mut buf = [0u8; proto::codec::MAX_RESPONSE_LEN];
        let bytes = proto::codec::encode_response(
            &proto::Response {
                seq: req.seq,
                reply,
            },
            &mut buf,
        )
        .expect("response encodes")
        .to_vec();
        self.pending.extend(response_frames(&bytes));
        Ok(())
    }
    fn recv_until(&mut self, _deadline: Instant) -> Result<Option<Received>, TransportError> {
        Ok(self.pending.pop_front().map(|frame| Received {
            frame,
            time: SystemTime::now(),
        }))
    }
}
