//! Property tests: decoding never panics on any input; encode-then-decode is the identity.

use embedded_can::{ExtendedId, Frame, Id, StandardId};
use proptest::prelude::*;
use proto::codec::{self, MAX_RESPONSE_LEN};
use proto::ids::{self, Kind};
use proto::isotp::{self, Receiver};
use proto::*;

fn any_id() -> impl Strategy<Value = Id> {
    prop_oneof![
        (0u16..=0x7FF).prop_map(|r| Id::Standard(StandardId::new(r).unwrap())),
        (0u32..=0x1FFF_FFFF).prop_map(|r| Id::Extended(ExtendedId::new(r).unwrap())),
        // Bias towards this protocol's own ids.
        (any::<u8>(), any::<u8>(), any::<u8>(), 0u8..8).prop_map(|(pf, ps, sa, p)| {
            let pf = [0xEF, 0xFF, pf][pf as usize % 3];
            Id::Extended(
                ExtendedId::new(
                    ((p as u32) << 26) | ((pf as u32) << 16) | ((ps as u32) << 8) | sa as u32,
                )
                .unwrap(),
            )
        }),
    ]
}

fn any_raw() -> impl Strategy<Value = Raw> {
    any::<u32>().prop_map(Raw::from_bits)
}

fn any_mode() -> impl Strategy<Value = Mode> {
    prop_oneof![Just(Mode::Pid), Just(Mode::Dob), Just(Mode::Cdob)]
}

fn any_op() -> impl Strategy<Value = Op> {
    prop_oneof![
        Just(Op::Info),
        any::<u8>().prop_map(|i| Op::Get { id: ParamId(i) }),
        (any::<u8>(), any_raw()).prop_map(|(i, raw)| Op::Set {
            id: ParamId(i),
            raw
        }),
        any::<u8>().prop_map(|index| Op::Describe { index }),
        Just(Op::Save),
        Just(Op::Load),
        Just(Op::Defaults),
        any_mode().prop_map(Op::SetMode),
        Just(Op::ReadFaults),
        Just(Op::ClearFaults),
        Just(Op::Enable),
        Just(Op::Land),
    ]
}

fn any_error() -> impl Strategy<Value = ErrorCode> {
    (0usize..ErrorCode::ALL.len()).prop_map(|i| ErrorCode::ALL[i])
}

fn any_state() -> impl Strategy<Value = NodeState> {
    any::<u8>().prop_map(NodeState)
}

#[derive(Debug, Clone)]
struct OwnedDescriptor {
    nums: (u8, u8, bool, bool),
    raws: [u32; 4],
    ty: u8,
    strings: [String; 4],
}

fn any_descriptor() -> impl Strategy<Value = OwnedDescriptor> {
    (
        (any::<u8>(), any::<u8>(), any::<bool>(), any::<bool>()),
        any::<[u32; 4]>(),
        0u8..4,
        ["\\PC{0,12}", "\\PC{0,4}", "[a-z|]{0,16}", "\\PC{0,60}"],
    )
        .prop_map(|(nums, raws, ty, strings)| OwnedDescriptor {
            nums,
            raws,
            ty,
            strings,
        })
}

fn any_reply_owned() -> impl Strategy<
    Value = (
        u8,
        Option<OwnedDescriptor>,
        u8,
        ErrorCode,
        InfoReply,
        Raw,
        NodeState,
    ),
> {
    (
        0u8..6,
        prop::option::of(any_descriptor()),
        any::<u8>(),
        any_error(),
        (
            any::<u8>(),
            any::<u32>(),
            any::<[u8; 3]>(),
            any::<u8>(),
            any::<u8>(),
            any::<u32>(),
            any_state(),
            any::<u32>(),
        )
            .prop_map(|(p, h, fw, n, c, up, st, refused)| InfoReply {
                protocol_version: p,
                schema_hash: U32Le(h),
                firmware: fw,
                node_id: n,
                param_count: c,
                uptime_s: U32Le(up),
                state: st,
                auth_refused: U32Le(refused),
            }),
        any_raw(),
        any_state(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decoding_arbitrary_bytes_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..64)) {
        let _ = codec::decode_request(&bytes);
        let _ = codec::decode_response(&bytes);
        let _ = isotp::parse(&bytes);
        for f in TelemetryFrame::ALL {
            let _ = Broadcast::decode(Kind::Telemetry(f), &bytes);
        }
        let _ = Broadcast::decode(Kind::Heartbeat, &bytes);
        let _ = Broadcast::decode(Kind::FaultEvent, &bytes);
        let _ = Broadcast::decode(Kind::Request, &bytes);
        for p in CATALOGUE {
            let _ = p.parse(&String::from_utf8_lossy(&bytes));
        }
    }

    #[test]
    fn decoding_arbitrary_frames_never_panics(id in any_id(), data in prop::collection::vec(any::<u8>(), 0..=8), remote in any::<bool>()) {
        let f = if remote { RawFrame::new_remote(id, data.len()).unwrap() } else { RawFrame::new(id, &data).unwrap() };
        let _ = ids::classify(f.id());
        let _ = codec::decode_broadcast(&f);
        let _ = codec::decode_request_frame(&f, NodeId::DEFAULT);
    }

    #[test]
    fn isotp_receiver_never_panics(frames in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..=8), 0..40)) {
        let mut rx = Receiver::<64>::new();
        for (t, f) in frames.iter().enumerate() {
            let _ = rx.on_frame(f, t as u64 * 1000);
        }
    }

    #[test]
    fn request_roundtrip(seq in any::<u8>(), op in any_op(), n in 0u8..=NodeId::MAX) {
        let req = Request { seq, op };
        let mut buf = [0u8; 16];
        let bytes = codec::encode_request(&req, &mut buf).unwrap();
        prop_assert_eq!(codec::decode_request(bytes), Ok(req));
        let node = NodeId::new(n).unwrap();
        let f: RawFrame = codec::request_frame(node, &req).unwrap();
        prop_assert_eq!(codec::decode_request_frame(&f, node), Ok(req));
    }

    #[test]
    fn response_roundtrip(seq in any::<u8>(), parts in any_reply_owned(), id in any::<u8>()) {
        let (which, desc, _, code, info, raw, st) = parts;
        let desc_storage = desc.unwrap_or(OwnedDescriptor { nums: (0, 0, false, false), raws: [0; 4], ty: 0, strings: Default::default() });
        let d = Descriptor {
            index: desc_storage.nums.0,
            id: ParamId(desc_storage.nums.1),
            name: &desc_storage.strings[0],
            ty: [ParamType::F32, ParamType::U32, ParamType::Bool, ParamType::Enum][desc_storage.ty as usize],
            unit: &desc_storage.strings[1],
            access: if desc_storage.nums.2 { Access::ReadWrite } else { Access::ReadOnly },
            persisted: desc_storage.nums.3,
            min: Raw::from_bits(desc_storage.raws[0]),
            max: Raw::from_bits(desc_storage.raws[1]),
            default: Raw::from_bits(desc_storage.raws[2]),
            value: Raw::from_bits(desc_storage.raws[3]),
            choices: &desc_storage.strings[2],
            doc: &desc_storage.strings[3],
        };
        let reply = match which {
            0 => Reply::Error(code),
            1 => Reply::Info(info),
            2 => Reply::Value { id: ParamId(id), raw },
            3 => Reply::Descriptor(d),
            4 => Reply::Done,
            _ => Reply::Faults(FaultsReply { faults: U16Le(raw.bits() as u16), state: st }),
        };
        let resp = Response { seq, reply };
        let mut buf = [0u8; MAX_RESPONSE_LEN];
        let bytes = codec::encode_response(&resp, &mut buf).unwrap();
        prop_assert_eq!(codec::decode_response(bytes), Ok(resp));
        // And through ISO-TP segmentation and reassembly.
        let mut tx = isotp::Sender::<MAX_RESPONSE_LEN>::new();
        let mut rx = Receiver::<MAX_RESPONSE_LEN>::new();
        tx.start(bytes).unwrap();
        let mut out = [0u8; 8];
        let mut got = None;
        for t in 0..200u64 {
            match tx.poll(t, &mut out).unwrap() {
                Some(n) => match rx.on_frame(&out[..n], t).unwrap() {
                    isotp::RxEvent::Complete(m) => got = Some(m.to_vec()),
                    isotp::RxEvent::SendFlowControl(fc) => tx.on_flow_control(fc, t).unwrap(),
                    isotp::RxEvent::InProgress => {}
                },
                None => break,
            }
        }
        prop_assert_eq!(got.as_deref(), Some(bytes));
    }

    #[test]
    fn broadcast_roundtrip(counter in any::<u32>(), bits in any::<u32>(), st in any_state(), f in any::<u16>(), up in any::<u32>(), pv in any::<u8>(), n in 0u8..=NodeId::MAX) {
        let node = NodeId::new(n).unwrap();
        // Codes within the 12-bit range (the encoder clamps others), counters within their
        // bits, faults within 6 bits: every such frame survives the round trip exactly.
        let code = |x: u32| (x % 4096) as i16 - 2048;
        let [a, b, c] = [code(bits), code(bits >> 12), code(counter ^ 0x5A5A)];
        let slot = if counter & 1 == 0 { Slot::First } else { Slot::Second };
        let msgs = [
            Broadcast::Heartbeat(Heartbeat { protocol_version: pv, state: st, faults: f as u8, auth_refused: (f >> 8) as u8, uptime_s: U32Le(up) }),
            Broadcast::FaultEvent(FaultEvent { raised: U16Le(f), active: U16Le(!f), state: st }),
            Broadcast::Measured(Measured { counter: (counter & 0xF) as u8, z: [a, b], i: [c, a], faults: [(f & 0x3F) as u8, (f >> 10) as u8] }),
            Broadcast::Estimates(Estimates { slot, counter: counter as u8, u: a, d1: b, d2: c, d_hat: code(up), state: st }),
        ];
        for m in msgs {
            let frame: RawFrame = codec::broadcast_frame(node, &m).unwrap();
            let (got_node, got) = codec::decode_broadcast(&frame).unwrap();
            prop_assert_eq!(got_node, node);
            prop_assert_eq!(got, m);
            prop_assert_eq!(frame.data().len(), 8);
            prop_assert_eq!(ids::classify(frame.id()).map(|a| a.kind), Some(m.kind()));
        }
    }
}
