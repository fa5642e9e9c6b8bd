//! Host-side tests of the node with a mock `embedded_can::nb::Can`.

mod auth;
mod bearing;
mod boundary;
mod budget;
mod capture;
mod guarded;
mod inbox;
mod j1939;
mod j1939_dm;
mod model;
mod power_cut;
mod priority;
mod refusals;
mod requests;
mod robustness;
mod session;
mod streams;
mod sysid;
mod uds;

use std::collections::VecDeque;
use std::vec::Vec;

use embedded_can::{ErrorKind, ExtendedId, Frame, Id};
use proto::catalogue::{self, id};
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::ids;
use proto::isotp::{self, RxEvent};
use proto::*;

use super::*;
use crate::link::{Background, Link, Realtime};
use crate::{Controller, Measurement};

/// A bus with a receive queue for the node and a record of what it sent.
#[derive(Default)]
struct MockCan {
    rx: VecDeque<RawFrame>,
    tx: Vec<RawFrame>,
    /// When set, transmit would block.
    blocked: bool,
}

impl Can for MockCan {
    type Frame = RawFrame;
    type Error = ErrorKind;

    fn transmit(&mut self, f: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        if self.blocked {
            return Err(nb::Error::WouldBlock);
        }
        self.tx.push(*f);
        Ok(None)
    }

    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

const NODE: NodeId = match NodeId::new(0x80) {
    Some(n) => n,
    None => unreachable!(),
};

/// The key every bench node is provisioned with (as a target at end of line), and the bench's
/// host signs its writes with.
fn bench_key() -> proto::auth::Key {
    proto::auth::Key::from_bytes(*b"bench key 0x80!!")
}

/// The key docs/protocol.md's examples are signed with (`proto/tests/spec.rs`).
const SPEC_KEY: [u8; 16] = *b"example key 0x80";

/// A bench node provisioned with the spec's example key.
fn spec_bench() -> Bench {
    let mut b = Bench::new();
    b.node
        .set_security_key(Some(proto::auth::Key::from_bytes(SPEC_KEY)));
    b
}

/// Frames on the request id from the hex data of the spec's `cansend` lines.
fn spec_frames(lines: &[&str]) -> Vec<RawFrame> {
    lines
        .iter()
        .map(|h| {
            let d: Vec<u8> = (0..h.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&h[i..i + 2], 16).unwrap())
                .collect();
            RawFrame::new(ext(0x18EF_80F9), &d).unwrap()
        })
        .collect()
}

/// The frames of an ISO-TP payload on the request id (the node's flow control asks for all
/// consecutive frames at once, with no gap).
fn segments(payload: &[u8]) -> Vec<RawFrame> {
    let id = Id::Extended(ids::request_id(NODE));
    if payload.len() <= 7 {
        let mut d = vec![payload.len() as u8];
        d.extend_from_slice(payload);
        return vec![RawFrame::new(id, &d).unwrap()];
    }
    let mut d = vec![0x10, payload.len() as u8];
    d.extend_from_slice(&payload[..6]);
    let mut out = vec![RawFrame::new(id, &d).unwrap()];
    for (i, chunk) in payload[6..].chunks(7).enumerate() {
        let mut d = vec![0x20 | ((i as u8 + 1) & 0x0F)];
        d.extend_from_slice(chunk);
        out.push(RawFrame::new(id, &d).unwrap());
    }
    out
}

/// The frames of `op` signed with `key` for `node` with `freshness`.
fn signed_frames(
    seq: u8,
    op: Op,
    key: &proto::auth::Key,
    node: NodeId,
    freshness: u32,
) -> Vec<RawFrame> {
    let mut buf = [0u8; 32];
    let n = codec::encode_request(&Request { seq, op }, &mut buf)
        .unwrap()
        .len();
    let t = proto::auth::AuthTrailer::sign(key, node, &buf[..n], freshness);
    let mut payload = buf[..n].to_vec();
    payload.extend_from_slice(&t.to_bytes());
    segments(&payload)
}

/// The two halves of `ctl` on a link of their own (leaked: a test's few kilobytes).
fn split(ctl: Controller) -> (Realtime<'static>, Background<'static>) {
    std::boxed::Box::leak(std::boxed::Box::new(Link::new())).split(ctl)
}

/// The node beside a controller, as on the target: `rt` is the interrupt's half, `bg` the
/// background's, which the node is polled with.
struct Bench {
    rt: Realtime<'static>,
    bg: Background<'static>,
    node: Node<MemStorage>,
    can: MockCan,
    t_us: u64,
    seq: u8,
}

impl Bench {
    fn new() -> Self {
        Self::with_storage(MemStorage::default())
    }

    /// A node on `storage`, provisioned with [`bench_key`].
    fn with_storage(storage: MemStorage) -> Self {
        let mut b = Self::unkeyed(storage);
        b.node.set_security_key(Some(bench_key()));
        b
    }

    /// A node on `storage` that holds no key (it serves no write).
    fn unkeyed(storage: MemStorage) -> Self {
        let node = Node::new(NODE, storage);
        let (rt, bg) = split(Controller::new(&node.boot_params()).unwrap());
        Bench {
            rt,
            bg,
            node,
            can: MockCan::default(),
            t_us: 0,
            seq: 0,
        }
    }

    /// Replaces the controller (a fresh split: nothing queued, nothing reported).
    fn set_controller(&mut self, ctl: Controller) {
        (self.rt, self.bg) = split(ctl);
    }

    /// The loop's controller (what is in force).
    fn ctl(&self) -> &Controller {
        self.rt.controller()
    }

    /// One control step of the interrupt with measurement `m`, no poll.
    fn interrupt(&mut self, m: Measurement) {
        self.rt.step(m);
    }

    /// The next period boundary without a poll (the loop steps between polls): what was queued
    /// is in force after it. Returns the loop's controller.
    fn boundary(&mut self) -> &Controller {
        self.interrupt(Measurement::from_si(0.0, 0.0));
        self.rt.controller()
    }

    /// A poll at the bench's clock.
    fn poll(&mut self) {
        self.node.poll(&mut self.can, &mut self.bg, self.t_us);
    }

    /// One 100 µs control step followed by a poll.
    fn step(&mut self) {
        self.interrupt(Measurement::from_si(0.0, 0.0));
        self.poll();
        self.t_us += 100;
    }

    fn steps(&mut self, n: usize) {
        for _ in 0..n {
            self.step();
        }
    }

    fn sent(&mut self) -> Vec<RawFrame> {
        std::mem::take(&mut self.can.tx)
    }

    /// Sends `data` on the request id (node 0x80 from the host), steps once and returns the
    /// data of the one response frame (asserted to be one).
    fn single_exchange(&mut self, data: &[u8]) -> Vec<u8> {
        self.exchange_frames(&[RawFrame::new(ext(0x18EF_80F9), data).unwrap()])
    }

    /// Sends `frames` (a request, single or multi-frame), steps and returns the data of the
    /// one response frame (asserted to be one; the node's flow control aside).
    fn exchange_frames(&mut self, frames: &[RawFrame]) -> Vec<u8> {
        self.sent();
        self.can.rx.extend(frames.iter().copied());
        self.step();
        let resp: Vec<_> = self
            .sent()
            .into_iter()
            .filter(|f| f.id() == ext(0x18EF_F980) && f.data()[0] >> 4 != 3)
            .collect();
        assert_eq!(resp.len(), 1, "one response frame: {resp:?}");
        resp[0].data().to_vec()
    }

    /// Sends `op` (a write signed with [`bench_key`] and the freshness after the node's last,
    /// as host-tool does), steps until the whole response arrived (answering flow control),
    /// returns the response payload. Other frames sent meanwhile are dropped.
    fn transact(&mut self, op: Op) -> Vec<u8> {
        self.seq = self.seq.wrapping_add(1);
        let frames = if proto::auth::needs_auth(&op) {
            let freshness = self.node.auth_freshness() + 1;
            signed_frames(self.seq, op, &bench_key(), NODE, freshness)
        } else {
            vec![codec::request_frame(NODE, &Request { seq: self.seq, op }).unwrap()]
        };
        self.transact_frames(&frames).expect("no response")
    }

    /// [`Bench::transact`] without a signature (as a spoofing sender would send it).
    fn transact_unsigned(&mut self, op: Op) -> Vec<u8> {
        self.seq = self.seq.wrapping_add(1);
        let f: RawFrame = codec::request_frame(NODE, &Request { seq: self.seq, op }).unwrap();
        self.transact_frame(f).expect("no response")
    }

    fn transact_frame(&mut self, f: RawFrame) -> Option<Vec<u8>> {
        self.transact_frames(&[f])
    }

    fn transact_frames(&mut self, frames: &[RawFrame]) -> Option<Vec<u8>> {
        self.sent();
        self.can.rx.extend(frames.iter().copied());
        let mut rx = isotp::Receiver::<MAX_RESPONSE_LEN>::new();
        for _ in 0..100 {
            self.step();
            for f in self.sent() {
                if f.id() != Id::Extended(ids::response_id(NODE)) {
                    continue;
                }
                if f.data()[0] >> 4 == 3 {
                    continue; // the node's flow control for a multi-frame request
                }
                match rx.on_frame(f.data(), self.t_us) {
                    Ok(RxEvent::Complete(m)) => return Some(m.to_vec()),
                    Ok(RxEvent::SendFlowControl(fc)) => {
                        let mut out = [0u8; 8];
                        let n = fc.encode(&mut out);
                        self.can.rx.push_back(
                            RawFrame::new(Id::Extended(ids::request_id(NODE)), &out[..n]).unwrap(),
                        );
                    }
                    Ok(RxEvent::InProgress) => {}
                    Err(e) => panic!("bad response frame {f:?}: {e}"),
                }
            }
        }
        None
    }

    fn reply(&mut self, op: Op) -> Reply<'static> {
        let bytes = self.transact(op);
        self.decode_reply(bytes)
    }

    /// The reply to `op` sent unsigned.
    fn reply_unsigned(&mut self, op: Op) -> Reply<'static> {
        let bytes = self.transact_unsigned(op);
        self.decode_reply(bytes)
    }

    fn decode_reply(&self, bytes: Vec<u8>) -> Reply<'static> {
        let resp = codec::decode_response(&bytes).unwrap();
        assert_eq!(resp.seq, self.seq, "response echoes the sequence number");
        // Leak to 'static: fine in a test.
        let bytes: &'static [u8] = Vec::leak(bytes);
        codec::decode_response(bytes).unwrap().reply
    }

    fn get(&mut self, key: ParamId) -> Value {
        match self.reply(Op::Get { id: key }) {
            Reply::Value { id, raw } => {
                assert_eq!(id, key);
                Value::from_raw(catalogue::by_id(key).unwrap().ty, raw).unwrap()
            }
            r => panic!("get: {r:?}"),
        }
    }

    fn set(&mut self, key: ParamId, v: Value) -> Reply<'static> {
        self.reply(Op::Set {
            id: key,
            raw: v.to_raw(),
        })
    }

    /// Lifts the bus budget past what any bus carries, behind the catalogue's back (which
    /// allows at most 100 %): for tests of the packing and the transmit queues at rates that
    /// no bus takes and the node refuses otherwise (`budget`).
    fn lift_budget(&mut self) {
        self.node.config.bus_budget_pct = 100_000;
    }

    /// Streams the stored telemetry settings without a session (as the factory defaults
    /// no longer do: a quiet power-up).
    fn stream_stored(&mut self) {
        let r = self.set(id::TELEMETRY_AT_POWER_UP, Value::Bool(true));
        assert!(matches!(r, Reply::Value { .. }), "{r:?}");
    }

    fn open_session(&mut self, token: u32) -> Reply<'static> {
        self.reply(Op::OpenSession {
            token: U32Le(token),
        })
    }

    fn keep_alive(&mut self, token: u32) -> Reply<'static> {
        self.reply(Op::KeepAlive {
            token: U32Le(token),
        })
    }

    fn close_session(&mut self, token: u32) -> Reply<'static> {
        self.reply(Op::CloseSession {
            token: U32Le(token),
        })
    }
}

fn ext(raw: u32) -> Id {
    Id::Extended(ExtendedId::new(raw).unwrap())
}

/// The telemetry frames among `frames`: which frame of a pair, and its pair counter.
fn telemetry(frames: &[RawFrame]) -> Vec<(TelemetryFrame, u8)> {
    frames
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, b)) => match (b.kind(), b.pair_counter()) {
                (ids::Kind::Telemetry(frame), Some((counter, _))) => Some((frame, counter)),
                _ => None,
            },
            _ => None,
        })
        .collect()
}

fn heartbeats(frames: &[RawFrame]) -> Vec<Heartbeat> {
    frames
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, Broadcast::Heartbeat(h))) => Some(h),
            _ => None,
        })
        .collect()
}
