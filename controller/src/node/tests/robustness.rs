//! Bad input, a busy bus, bounded work.

use std::vec::Vec;

use embedded_can::{Frame, Id};
use proto::catalogue::{self, defaults, id};
use proto::codec;
use proto::ids::{self, Kind};
use proto::*;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::{Controller, Measurement, Params};
use embedded_can::{ErrorKind, StandardId};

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
    // Sent padded to 8 bytes, as every frame of the node.
    assert_eq!(
        fc[0].data(),
        [0x32, 0x00, 0x00, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC]
    );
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
    b.lift_budget();
    b.stream_stored();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
    b.can.blocked = true;
    b.steps(400); // 600 telemetry frames (three per pair of samples) into a 64-frame queue
    assert!(b.node.counters().tx_overflow > 500);
    assert!(
        b.node.tx_pending() >= tx::TELEMETRY_QUEUE,
        "the telemetry queue filled up while the driver was blocked"
    );
    b.can.blocked = false;
    b.sent();
    // Within a heartbeat period (100 ms) the heartbeat reports the overflow.
    b.steps(1100);
    let hb = heartbeats(&b.sent());
    assert!(
        hb.iter().any(|h| h.state.has(NodeState::FLAG_TX_OVERFLOW)),
        "a heartbeat carries the tx-overflow flag: {hb:?}"
    );
    // The node still answers once the bus frees up.
    assert_eq!(b.get(id::G_OB), Value::F32(defaults::G_OB));
}

/// Whether `f` is, by the spec (docs/protocol.md, "Encoding"), a well-formed write from the
/// host to this node with a value the catalogue allows: the frames a random generator may hit
/// that are allowed to change something. Read from the bytes, not with proto's decoder, so a
/// decoder that took a malformed frame for a write would change a parameter and fail the test.
fn is_valid_write(f: &RawFrame) -> bool {
    const REQUEST_TO_0X80: u32 = 0x18EF_80F9;
    if f.is_remote_frame() || f.id() != ext(REQUEST_TO_0X80) {
        return false;
    }
    let d = f.data();
    // ISO-TP single frame: PCI 0x0L, L = 1..=7 payload bytes (padding after them allowed).
    let Some(&pci) = d.first() else {
        return false;
    };
    let len = usize::from(pci & 0x0F);
    if pci >> 4 != 0 || len == 0 || d.len() < 1 + len {
        return false;
    }
    // Payload: seq, op, arguments, and nothing more.
    match &d[1..=len] {
        [_, 2, key, v @ ..] if v.len() == 4 => {
            set_is_valid(*key, u32::from_le_bytes([v[0], v[1], v[2], v[3]]))
        }
        [_, 7, mode] => *mode <= 2, // SetMode(pid | dob | cdob)
        [_, 5 | 6 | 9] => true,     // Load, Defaults, ClearFaults
        _ => false,
    }
}

/// Whether `Set { key, bits }` names a read-write entry and a value its type and range allow.
fn set_is_valid(key: u8, bits: u32) -> bool {
    let Some(spec) = catalogue::CATALOGUE.iter().find(|s| s.id.0 == key) else {
        return false;
    };
    if spec.access != Access::ReadWrite {
        return false;
    }
    match (spec.ty, spec.min, spec.max) {
        (ParamType::F32, Value::F32(lo), Value::F32(hi)) => {
            let x = f32::from_bits(bits);
            x.is_finite() && lo <= x && x <= hi
        }
        (ParamType::U32, Value::U32(lo), Value::U32(hi)) => lo <= bits && bits <= hi,
        (ParamType::Bool, ..) => bits <= 1,
        (ParamType::Enum, ..) => (bits as usize) < spec.choices.len(),
        _ => false,
    }
}

#[test]
fn ten_thousand_random_frames_change_no_parameter() {
    let mut b = Bench::new();
    // Saved, in-force and default settings all differ, so a spurious `Load`, `Defaults` or
    // `SetMode` would show as a change.
    b.set(id::KP, Value::F32(2500.0));
    assert_eq!(b.reply(Op::Save), Reply::Done);
    b.set(id::KP, Value::F32(2600.0));
    b.set(id::MODE, Value::Enum(1));
    b.set(id::TELEMETRY_DECIMATION, Value::U32(7));
    b.steps(10);
    let before = (*b.ctl().params(), *b.node.config());
    let mut rng = ChaCha8Rng::seed_from_u64(0x9E37_79B9_7F4A_7C15);
    let (mut sent, mut skipped) = (0, 0);
    while sent < 10_000 {
        let len = (rng.next_u64() % 9) as usize;
        let mut data = [0u8; 8];
        for d in data.iter_mut().take(len) {
            *d = rng.random::<u8>();
        }
        // Make frames interesting: valid PCI and op tags, our ids, truncations.
        match rng.next_u64() % 4 {
            0 => {}
            1 => data[0] = (len.saturating_sub(1)) as u8,
            2 => {
                data[0] = (len.saturating_sub(1)) as u8;
                data[2] = (rng.next_u64() % 12) as u8;
            }
            _ => data[0] = 0x10 | (rng.random::<u8>() & 0x3F),
        }
        let id = match rng.next_u64() % 6 {
            0 => Id::Standard(StandardId::new((rng.next_u64() % 0x800) as u16).unwrap()),
            1 => ext((rng.next_u64() % 0x2000_0000) as u32),
            2 => Id::Extended(ids::request_id(
                NodeId::new(rng.random::<u8>() % 248).unwrap(),
            )),
            3 => ext(0x18EF_8000 | rng.random::<u8>() as u32),
            _ => Id::Extended(ids::request_id(NODE)),
        };
        let f = if rng.next_u64().is_multiple_of(50) {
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
    assert_eq!((*b.ctl().params(), *b.node.config()), before);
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

#[test]
fn poll_work_is_bounded() {
    let mut b = Bench::new();
    for i in 0..1000u32 {
        let f = RawFrame::new(ext(0x18FF_A000 | (i % 200)), &[0; 8]).unwrap();
        b.can.rx.push_back(f);
    }
    b.poll();
    assert_eq!(
        b.can.rx.len(),
        1000 - MAX_RX_PER_POLL,
        "one poll reads at most MAX_RX_PER_POLL frames"
    );
    b.can.rx.clear();
    b.lift_budget();
    b.stream_stored();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
    b.sent();
    for _ in 0..tx::MAX_TX_PER_POLL {
        // two telemetry frames each: twice what a poll may write
        b.interrupt(Measurement::from_si(0.0, 0.0));
    }
    b.poll();
    assert_eq!(
        b.sent().len(),
        tx::MAX_TX_PER_POLL,
        "one poll writes at most MAX_TX_PER_POLL frames"
    );
}

/// A driver that hands back a lower-priority frame when a new one takes its mailbox.
#[derive(Default)]
struct DisplacingCan {
    tx: Vec<RawFrame>,
    mailbox: Option<RawFrame>,
}

impl Can for DisplacingCan {
    type Frame = RawFrame;
    type Error = ErrorKind;

    fn transmit(&mut self, f: &RawFrame) -> nb::Result<Option<RawFrame>, ErrorKind> {
        self.tx.push(*f);
        Ok(self.mailbox.replace(*f))
    }

    fn receive(&mut self) -> nb::Result<RawFrame, ErrorKind> {
        Err(nb::Error::WouldBlock)
    }
}

#[test]
fn displaced_frames_are_requeued_not_lost() {
    let mut node = Node::new(NODE, MemStorage::default());
    let (mut rt, mut bg) = split(Controller::new(&Params::default()).unwrap());
    let mut can = DisplacingCan::default();
    rt.step(Measurement::from_si(0.0, 0.0));
    // Power-up (the J1939 address claim and the first heartbeat) on a plain bus.
    node.poll(&mut MockCan::default(), &mut bg, 0);
    node.poll(&mut can, &mut bg, 100_000); // second heartbeat, now in the mailbox
    assert_eq!(can.tx.len(), 1);
    node.poll(&mut can, &mut bg, 200_000); // third heartbeat displaces the second
    // Each transmit displaces the previous frame, which is queued again: the node never
    // loses it, and stops at its per-poll budget instead of spinning.
    assert_eq!(can.tx.len(), 1 + tx::MAX_TX_PER_POLL);
    assert_eq!(node.counters().tx_overflow, 0);
    assert_eq!(node.tx_pending(), 1);
}
