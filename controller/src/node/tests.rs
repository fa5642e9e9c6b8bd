//! Host-side tests of the node with a mock `embedded_can::nb::Can`.

use std::collections::VecDeque;
use std::vec::Vec;

use embedded_can::{ErrorKind, ExtendedId, Frame, Id, StandardId};
use proto::catalogue::{self, CATALOGUE, defaults, id};
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::ids::{self, Kind};
use proto::isotp::{self, RxEvent};
use proto::*;

use super::*;
use crate::{Controller, Measurement, Mode as CtlMode, Params};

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

struct Bench {
    ctl: Controller,
    node: Node<MemStorage>,
    can: MockCan,
    t_us: u64,
    seq: u8,
}

impl Bench {
    fn new() -> Self {
        Self::with_storage(MemStorage::default())
    }

    fn with_storage(storage: MemStorage) -> Self {
        let node = Node::new(NODE, storage);
        let ctl = Controller::new(&node.boot_params()).unwrap();
        Bench {
            ctl,
            node,
            can: MockCan::default(),
            t_us: 0,
            seq: 0,
        }
    }

    /// One 100 µs control step followed by a poll.
    fn step(&mut self) {
        self.ctl.step(Measurement::from_si(0.0, 0.0));
        self.node.after_step(&self.ctl);
        self.node.poll(&mut self.can, &mut self.ctl, self.t_us);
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

    /// Sends `op`, steps until the whole response arrived (answering flow control), returns
    /// the response payload. Other frames sent meanwhile are dropped.
    fn transact(&mut self, op: Op) -> Vec<u8> {
        self.seq = self.seq.wrapping_add(1);
        let f: RawFrame = codec::request_frame(NODE, &Request { seq: self.seq, op }).unwrap();
        self.transact_frame(f).expect("no response")
    }

    fn transact_frame(&mut self, f: RawFrame) -> Option<Vec<u8>> {
        self.sent();
        self.can.rx.push_back(f);
        let mut rx = isotp::Receiver::<MAX_RESPONSE_LEN>::new();
        for _ in 0..100 {
            self.step();
            for f in self.sent() {
                if f.id() != Id::Extended(ids::response_id(NODE)) {
                    continue;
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
}

fn ext(raw: u32) -> Id {
    Id::Extended(ExtendedId::new(raw).unwrap())
}

#[test]
fn catalogue_defaults_match_controller_defaults() {
    let p = Params::default();
    let s = Settings {
        params: p,
        config: NodeConfig::default(),
    };
    for spec in CATALOGUE.iter().filter(|p| p.access == Access::ReadWrite) {
        assert_eq!(s.get(spec.id), Some(spec.default), "{}", spec.name);
    }
    assert_eq!(p.mode, CtlMode::Cdob);
    assert_eq!(defaults::MODE, proto::Mode::Cdob as u8);
    // The catalogue's ranges are the controller's ranges.
    for field in crate::Field::NUMERIC {
        let spec = catalogue::by_name(field.name()).unwrap();
        let (lo, hi) = field.range();
        assert_eq!(
            (spec.min, spec.max),
            (Value::F32(lo), Value::F32(hi)),
            "{}",
            spec.name
        );
        assert_eq!(spec.unit.is_empty(), field.unit() == "1", "{}", spec.name);
    }
}

#[test]
fn get_g_ob_exact_frames() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    // The spec's example: cansend vcan0 18EF80F9#03010102
    b.can
        .rx
        .push_back(RawFrame::new(ext(0x18EF_80F9), &[0x03, 0x01, 0x01, 0x02]).unwrap());
    b.step();
    let resp: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == ext(0x18EF_F980))
        .collect();
    assert_eq!(resp.len(), 1);
    assert_eq!(
        resp[0].data(),
        [0x07, 0x01, 0x02, 0x02, 0x33, 0x33, 0x33, 0x3F]
    );
}

#[test]
fn set_applies_and_refused_writes_change_nothing() {
    let mut b = Bench::new();
    assert_eq!(
        b.set(id::G_OB, Value::F32(0.5)),
        Reply::Value {
            id: id::G_OB,
            raw: Value::F32(0.5).to_raw()
        }
    );
    assert_eq!(b.ctl.params().g_ob, 0.5);
    assert_eq!(b.get(id::G_OB), Value::F32(0.5));
    let before = (*b.ctl.params(), *b.node.config());
    let cases = [
        (id::G_OB, Value::F32(1.5).to_raw(), ErrorCode::OutOfRange),
        (
            id::G_OB,
            Value::F32(f32::NAN).to_raw(),
            ErrorCode::NotFinite,
        ),
        (
            id::KP,
            Value::F32(f32::NEG_INFINITY).to_raw(),
            ErrorCode::NotFinite,
        ),
        (id::TAU_A, Value::F32(0.0).to_raw(), ErrorCode::OutOfRange),
        (id::MODE, Raw::from_bits(3), ErrorCode::OutOfRange),
        (
            id::COMM_FALLBACK,
            Raw::from_bits(7),
            ErrorCode::InvalidValue,
        ),
        (
            id::TELEMETRY_DECIMATION,
            Raw::from_bits(0),
            ErrorCode::OutOfRange,
        ),
        (
            id::TELEMETRY_CHANNELS,
            Raw::from_bits(0x80),
            ErrorCode::OutOfRange,
        ),
        (id::UPTIME_S, Raw::from_bits(0), ErrorCode::ReadOnly),
        (ParamId(0xEE), Raw::from_bits(0), ErrorCode::UnknownParam),
    ];
    for (i, (key, raw, code)) in cases.into_iter().enumerate() {
        assert_eq!(
            b.reply(Op::Set { id: key, raw }),
            Reply::Error(code),
            "{key:?}"
        );
        assert_eq!(
            (*b.ctl.params(), *b.node.config()),
            before,
            "{key:?} changed something"
        );
        assert_eq!(b.node.counters().refused_writes, i as u32 + 1);
    }
    assert_eq!(
        b.reply(Op::Get { id: ParamId(0xEE) }),
        Reply::Error(ErrorCode::UnknownParam)
    );
}

#[test]
fn node_settings_and_read_only_values() {
    let mut b = Bench::new();
    assert!(matches!(
        b.set(id::HEARTBEAT_MS, Value::U32(250)),
        Reply::Value { .. }
    ));
    assert_eq!(b.node.config().heartbeat_ms, 250);
    assert_eq!(
        b.get(id::PROTOCOL_VERSION),
        Value::U32(PROTOCOL_VERSION as u32)
    );
    assert_eq!(b.get(id::SCHEMA_HASH), Value::U32(SCHEMA_HASH));
    let requests = b.node.counters().rx_requests;
    assert_eq!(b.get(id::RX_REQUESTS), Value::U32(requests + 1));
    b.steps(20_000); // 2 s
    assert_eq!(b.get(id::UPTIME_S), Value::U32(2));
}

#[test]
fn mode_switch() {
    let mut b = Bench::new();
    let r = b.reply(Op::SetMode(proto::Mode::Pid));
    assert_eq!(
        r,
        Reply::Value {
            id: id::MODE,
            raw: Value::Enum(0).to_raw()
        }
    );
    assert_eq!(b.ctl.params().mode, CtlMode::Pid);
    assert!(matches!(
        b.set(id::MODE, Value::Enum(1)),
        Reply::Value { .. }
    ));
    assert_eq!(b.ctl.params().mode, CtlMode::Dob);
}

#[test]
fn info_and_describe_every_entry() {
    let mut b = Bench::new();
    let Reply::Info(info) = b.reply(Op::Info) else {
        panic!()
    };
    assert_eq!(info.protocol_version, PROTOCOL_VERSION);
    assert_eq!(info.schema_hash, U32Le(SCHEMA_HASH));
    assert_eq!(info.node_id, 0x80);
    assert_eq!(info.param_count as usize, CATALOGUE.len());
    for (i, spec) in CATALOGUE.iter().enumerate() {
        let Reply::Descriptor(d) = b.reply(Op::Describe { index: i as u8 }) else {
            panic!("{}", spec.name)
        };
        assert_eq!(
            (d.index as usize, d.id, d.name, d.unit, d.doc),
            (i, spec.id, spec.name, spec.unit, spec.doc)
        );
        assert_eq!(
            (d.min, d.max, d.default),
            (spec.min.to_raw(), spec.max.to_raw(), spec.default.to_raw())
        );
        if spec.access == Access::ReadWrite {
            assert_eq!(d.value, spec.default.to_raw(), "{}", spec.name);
        }
    }
    assert_eq!(
        b.reply(Op::Describe {
            index: CATALOGUE.len() as u8
        }),
        Reply::Error(ErrorCode::IndexOutOfRange)
    );
}

#[test]
fn save_load_defaults() {
    let mut b = Bench::new();
    b.set(id::G_OB, Value::F32(0.3));
    b.set(id::TELEMETRY_DECIMATION, Value::U32(20));
    assert_eq!(b.reply(Op::Load), Reply::Error(ErrorCode::StorageEmpty));
    assert_eq!(b.ctl.params().g_ob, 0.3, "a refused load changes nothing");
    assert_eq!(b.reply(Op::Save), Reply::Done);
    b.set(id::G_OB, Value::F32(0.9));
    assert_eq!(b.reply(Op::Load), Reply::Done);
    assert_eq!(b.ctl.params().g_ob, 0.3);
    assert_eq!(b.reply(Op::Defaults), Reply::Done);
    assert_eq!(*b.ctl.params(), Params::default());
    assert_eq!(*b.node.config(), NodeConfig::default());

    // A node started from the saved store runs the saved values.
    let store = b.node.storage().clone();
    let mut b2 = Bench::with_storage(store.clone());
    assert_eq!(b2.node.boot_params().g_ob, 0.3);
    assert_eq!(b2.node.config().telemetry_decimation, 20);
    b2.ctl = Controller::new(&Params::default()).unwrap();
    b2.step();
    assert_eq!(b2.ctl.params().g_ob, 0.3, "applied at the first poll");
    assert_eq!(b2.node.flags() & NodeState::FLAG_STORE_DEFAULTED, 0);

    // A corrupt store: defaults, the flag says so, load is refused and changes nothing.
    let mut bad = store;
    bad.data[8] ^= 0x40;
    let mut b3 = Bench::with_storage(bad);
    assert_eq!(b3.node.boot_params(), Params::default());
    assert_ne!(b3.node.flags() & NodeState::FLAG_STORE_DEFAULTED, 0);
    b3.step();
    let hb = b3
        .sent()
        .into_iter()
        .find(|f| f.id() == Id::Extended(ids::heartbeat_id(NODE)))
        .unwrap();
    let (_, Broadcast::Heartbeat(hb)) = codec::decode_broadcast(&hb).unwrap() else {
        panic!()
    };
    assert!(hb.state.has(NodeState::FLAG_STORE_DEFAULTED));
    b3.set(id::G_OB, Value::F32(0.2));
    assert_eq!(b3.reply(Op::Load), Reply::Error(ErrorCode::StorageCorrupt));
    assert_eq!(b3.ctl.params().g_ob, 0.2);

    // A failing medium.
    let mut b4 = Bench::with_storage(MemStorage {
        fail: true,
        ..Default::default()
    });
    assert_eq!(b4.reply(Op::Save), Reply::Error(ErrorCode::StorageFailed));
    assert_eq!(b4.reply(Op::Load), Reply::Error(ErrorCode::StorageFailed));
}

#[test]
fn faults_read_and_clear() {
    let mut b = Bench::new();
    // Drive the displacement sensor to its rail: the controller latches SENSOR_RANGE.
    for _ in 0..50 {
        b.ctl.step(Measurement {
            z_code: crate::units::AdcCode::saturating(0),
            i_code: Measurement::from_si(0.0, 0.0).i_code,
        });
        b.node.after_step(&b.ctl);
    }
    assert!(!b.ctl.faults().is_empty());
    let events: Vec<_> = b.sent();
    let Reply::Faults(f) = b.reply(Op::ReadFaults) else {
        panic!()
    };
    assert_eq!(f.faults.0, b.ctl.faults().bits());
    assert!(f.state.has(NodeState::FLAG_FAULT));
    let _ = events;
    let Reply::Faults(f) = b.reply(Op::ClearFaults) else {
        panic!()
    };
    assert_eq!(f.faults.0, 0);
    assert!(b.ctl.faults().is_empty());
}

#[test]
fn fault_event_on_rising_fault() {
    let mut b = Bench::new();
    b.steps(3);
    b.sent();
    for _ in 0..50 {
        b.ctl.step(Measurement {
            z_code: crate::units::AdcCode::saturating(0),
            i_code: Measurement::from_si(0.0, 0.0).i_code,
        });
        b.node.after_step(&b.ctl);
    }
    b.node.poll(&mut b.can, &mut b.ctl, b.t_us);
    let events: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == Id::Extended(ids::fault_event_id(NODE)))
        .collect();
    assert_eq!(events.len(), 1, "one event per rising edge");
    let (_, Broadcast::FaultEvent(ev)) = codec::decode_broadcast(&events[0]).unwrap() else {
        panic!()
    };
    assert_eq!(ev.active.0, b.ctl.faults().bits());
    assert_ne!(ev.raised.0, 0);
}

fn telemetry(frames: &[RawFrame]) -> Vec<(Channel, u32)> {
    frames
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, Broadcast::Value { channel, sample })) => Some((channel, sample.counter.0)),
            Ok((_, Broadcast::Status(s))) => Some((Channel::Status, s.counter.0)),
            _ => None,
        })
        .collect()
}

#[test]
fn telemetry_decimation_and_counter_continuity() {
    let mut b = Bench::new();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(10));
    b.set(id::TELEMETRY_CHANNELS, Value::U32(ChannelMask::ALL.0));
    b.sent();
    b.steps(10_000);
    let t = telemetry(&b.sent());
    for c in Channel::ALL {
        let counters: Vec<u32> = t
            .iter()
            .filter(|(ch, _)| *ch == c)
            .map(|(_, n)| *n)
            .collect();
        assert!(
            (999..=1001).contains(&counters.len()),
            "{c:?}: {}",
            counters.len()
        );
        assert!(
            counters.windows(2).all(|w| w[1] == w[0] + 10),
            "{c:?} counters not spaced by 10"
        );
    }
    assert_eq!(b.node.counters().tx_overflow, 0);
    // Channel selection: only z and status.
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0b100_0001));
    b.sent();
    b.steps(1000);
    let t = telemetry(&b.sent());
    assert!(
        t.iter()
            .all(|(c, _)| matches!(c, Channel::Displacement | Channel::Status))
    );
    assert!((198..=202).contains(&t.len()), "{}", t.len());
    // Mask 0: no telemetry at all.
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0));
    b.sent();
    b.steps(1000);
    assert!(telemetry(&b.sent()).is_empty());
}

#[test]
fn telemetry_values_are_the_controller_sample() {
    let mut b = Bench::new();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
    b.sent();
    b.ctl.step(Measurement::from_si(50e-6, 0.1));
    b.node.after_step(&b.ctl);
    b.node.poll(&mut b.can, &mut b.ctl, b.t_us);
    let s = *b.ctl.sample();
    for f in b.sent() {
        match codec::decode_broadcast(&f) {
            Ok((_, Broadcast::Value { channel, sample })) => {
                let want = match channel {
                    Channel::Displacement => s.z,
                    Channel::CoilCurrent => s.i,
                    Channel::Command => s.u,
                    Channel::D1 => s.d1,
                    Channel::D2 => s.d2,
                    Channel::DHat => s.d_hat,
                    Channel::Status => unreachable!(),
                };
                assert_eq!(sample.value.to_bits(), want.to_bits(), "{channel:?}");
                assert_eq!(sample.counter.0, s.counter);
            }
            Ok((_, Broadcast::Status(st))) => assert_eq!(st.state.mode(), Some(proto::Mode::Cdob)),
            _ => {}
        }
    }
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

#[test]
fn heartbeat_timing() {
    let mut b = Bench::new();
    let mut times = Vec::new();
    for _ in 0..10_000 {
        b.step();
        if !heartbeats(&b.sent()).is_empty() {
            times.push(b.t_us - 100);
        }
    }
    assert_eq!(times.len(), 10, "1 s at 100 ms");
    assert!(
        times.windows(2).all(|w| w[1] - w[0] == 100_000),
        "{times:?}"
    );
    b.set(id::HEARTBEAT_MS, Value::U32(500));
    b.sent();
    b.steps(10_000);
    let n = heartbeats(&b.sent()).len();
    assert!((2..=3).contains(&n), "{n}");
}

#[test]
fn comm_timeout_raises_flag_and_keeps_parameters() {
    let mut b = Bench::new();
    b.steps(10);
    // No host yet: no timeout, however long.
    b.steps(20_000);
    assert_eq!(b.node.flags() & NodeState::FLAG_COMM_TIMEOUT, 0);
    b.set(id::G_OB, Value::F32(0.4));
    b.steps(9_000); // 0.9 s < 1 s default timeout
    assert_eq!(b.node.flags() & NodeState::FLAG_COMM_TIMEOUT, 0);
    b.sent();
    b.steps(2_000);
    let hb = heartbeats(&b.sent());
    assert!(hb.last().unwrap().state.has(NodeState::FLAG_COMM_TIMEOUT));
    assert_eq!(b.ctl.params().g_ob, 0.4, "last valid parameters kept");
    assert_eq!(b.ctl.params().mode, CtlMode::Cdob);
    assert_eq!(b.node.counters().comm_timeouts, 1);
    // Flag latched until cleared.
    assert!(matches!(b.reply(Op::ClearFaults), Reply::Faults(_)));
    assert_eq!(b.node.flags() & NodeState::FLAG_COMM_TIMEOUT, 0);
}

#[test]
fn comm_timeout_fallback_to_safe_baseline() {
    let mut b = Bench::new();
    b.set(id::COMM_FALLBACK, Value::Bool(true));
    b.set(id::COMM_TIMEOUT_MS, Value::U32(200));
    b.set(id::KP, Value::F32(3000.0));
    b.set(id::Z_REF, Value::F32(50e-6));
    b.steps(2_100);
    assert_ne!(b.node.flags() & NodeState::FLAG_FALLBACK, 0);
    let p = *b.ctl.params();
    assert_eq!(p.mode, CtlMode::Pid);
    assert_eq!(p.kp, Params::default().kp);
    assert_eq!(p.z_ref, 50e-6, "setpoint kept: no jump");
    assert!(p.current_limit > 0.0, "never current off");
    // The host coming back and writing takes over again.
    b.set(id::MODE, Value::Enum(2));
    assert_eq!(b.node.flags() & NodeState::FLAG_FALLBACK, 0);
}

#[test]
fn unknown_malformed_and_multiframe_requests() {
    let mut b = Bench::new();
    let req = |data: &[u8]| RawFrame::new(Id::Extended(ids::request_id(NODE)), data).unwrap();
    let resp = |b: &mut Bench, f| {
        b.transact_frame(f).map(|v| {
            codec::decode_response(&v)
                .map(|r| (r.seq, format!("{:?}", r.reply)))
                .unwrap()
        })
    };
    assert_eq!(
        resp(&mut b, req(&[0x02, 0x09, 0x3A])),
        Some((
            0x09,
            format!("{:?}", Reply::Error(ErrorCode::UnknownRequest))
        ))
    );
    assert_eq!(b.node.counters().rx_unknown, 1);
    // Truncated set (id without value).
    assert_eq!(
        resp(&mut b, req(&[0x03, 0x05, 0x02, 0x02])),
        Some((0x05, format!("{:?}", Reply::Error(ErrorCode::Malformed))))
    );
    assert_eq!(b.node.counters().rx_malformed, 1);
    // Bad PCI: counted, no answer.
    assert_eq!(b.transact_frame(req(&[0x00])), None);
    assert_eq!(b.transact_frame(req(&[0x45, 1, 2])), None);
    assert_eq!(b.node.counters().rx_malformed, 3);
    // A first frame: refused with flow-control overflow.
    b.sent();
    b.can.rx.push_back(req(&[0x10, 0x20, 1, 2, 3, 4, 5, 6]));
    b.step();
    let fc: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == Id::Extended(ids::response_id(NODE)))
        .collect();
    assert_eq!(fc.len(), 1);
    assert_eq!(fc[0].data(), [0x32, 0x00, 0x00]);
    // Foreign: another node's request, a request from a non-host source.
    let before = b.node.counters().rx_foreign;
    b.can.rx.push_back(
        RawFrame::new(
            Id::Extended(ids::request_id(NodeId::new(1).unwrap())),
            &[0x02, 0x01, 0x00],
        )
        .unwrap(),
    );
    b.can
        .rx
        .push_back(RawFrame::new(ext(0x18EF_80F1), &[0x02, 0x01, 0x00]).unwrap());
    b.step();
    assert_eq!(b.node.counters().rx_foreign, before + 2);
    assert_eq!(b.node.counters().rx_requests, 0);
}

#[test]
fn tx_overflow_counted_never_blocks() {
    let mut b = Bench::new();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
    b.can.blocked = true;
    b.steps(100); // 700 frames into a 64-frame queue
    assert!(b.node.counters().tx_overflow > 500);
    assert!(b.node.tx_pending() <= tx::CONTROL_QUEUE + tx::TELEMETRY_QUEUE);
    b.can.blocked = false;
    b.sent();
    b.steps(5);
    let hb = heartbeats(&b.sent());
    let _ = hb;
    // The node still answers once the bus frees up.
    assert_eq!(b.get(id::G_OB), Value::F32(defaults::G_OB));
}

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
}

/// Whether `f` is a well-formed write request from the host to this node (the random
/// generator may hit one; those are the only frames allowed to change anything).
fn is_valid_write(f: &RawFrame) -> bool {
    match codec::decode_request_frame(f, NODE) {
        Ok(r) => match r.op {
            Op::Set { id, raw } => catalogue::by_id(id)
                .is_some_and(|s| s.access == Access::ReadWrite && s.validate(raw).is_ok()),
            Op::SetMode(_) | Op::Load | Op::Defaults | Op::ClearFaults => true,
            _ => false,
        },
        Err(_) => false,
    }
}

#[test]
fn ten_thousand_random_frames_change_no_parameter() {
    let mut b = Bench::new();
    b.steps(10);
    let before = (*b.ctl.params(), *b.node.config());
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut sent, mut skipped) = (0, 0);
    while sent < 10_000 {
        let len = (rng.next() % 9) as usize;
        let mut data = [0u8; 8];
        for d in data.iter_mut().take(len) {
            *d = rng.byte();
        }
        // Make frames interesting: valid PCI and op tags, our ids, truncations.
        match rng.next() % 4 {
            0 => {}
            1 => data[0] = (len.saturating_sub(1)) as u8,
            2 => {
                data[0] = (len.saturating_sub(1)) as u8;
                data[2] = (rng.next() % 12) as u8;
            }
            _ => data[0] = 0x10 | (rng.byte() & 0x3F),
        }
        let id = match rng.next() % 6 {
            0 => Id::Standard(StandardId::new((rng.next() % 0x800) as u16).unwrap()),
            1 => ext((rng.next() % 0x2000_0000) as u32),
            2 => Id::Extended(ids::request_id(NodeId::new(rng.byte() % 248).unwrap())),
            3 => ext(0x18EF_8000 | rng.byte() as u32),
            _ => Id::Extended(ids::request_id(NODE)),
        };
        let f = if rng.next().is_multiple_of(50) {
            RawFrame::new_remote(id, len).unwrap()
        } else {
            RawFrame::new(id, &data[..len]).unwrap()
        };
        if is_valid_write(&f) {
            skipped += 1;
            continue;
        }
        b.can.rx.push_back(f);
        sent += 1;
        if b.can.rx.len() >= 4 {
            b.step();
        }
    }
    b.steps(100);
    assert_eq!((*b.ctl.params(), *b.node.config()), before);
    let c = b.node.counters();
    assert!(
        c.rx_malformed + c.rx_unknown + c.rx_foreign + c.rx_requests > 5_000,
        "{c:?}"
    );
    assert!(skipped < 100, "generator produced {skipped} valid writes");
    // And the node still serves.
    assert_eq!(b.get(id::G_OB), Value::F32(defaults::G_OB));
}

#[test]
fn flow_control_timeout_aborts_multiframe_response() {
    let mut b = Bench::new();
    b.sent();
    b.can.rx.push_back(
        codec::request_frame(
            NODE,
            &Request {
                seq: 1,
                op: Op::Info,
            },
        )
        .unwrap(),
    );
    b.steps(15_000); // never answer the first frame's flow control
    assert_eq!(b.node.counters().isotp_aborts, 1);
    assert_eq!(
        b.get(id::G_OB),
        Value::F32(defaults::G_OB),
        "node serves again"
    );
}

#[test]
fn response_kinds() {
    // Every response to the node is on its response id and decodes.
    let mut b = Bench::new();
    for op in [
        Op::Info,
        Op::ReadFaults,
        Op::Describe { index: 0 },
        Op::Get { id: id::KP },
    ] {
        let bytes = b.transact(op);
        assert!(codec::decode_response(&bytes).is_ok());
    }
    assert!(
        matches!(ids::classify(Id::Extended(ids::response_id(NODE))), Some(a) if a.kind == Kind::Response)
    );
}
