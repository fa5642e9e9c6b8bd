//! Exact bytes of every message, and every variant against its frame size.

use embedded_can::{Frame, Id};
use proto::catalogue::{self, id};
use proto::codec::{self, MAX_REQUEST_LEN, MAX_RESPONSE_LEN};
use proto::ids::{self, Kind};
use proto::*;

fn node() -> NodeId {
    NodeId::new(0x80).unwrap()
}

fn req(seq: u8, op: Op) -> Vec<u8> {
    let mut buf = [0u8; 16];
    codec::encode_request(&Request { seq, op }, &mut buf)
        .unwrap()
        .to_vec()
}

fn resp(seq: u8, reply: Reply<'_>) -> Vec<u8> {
    let mut buf = [0u8; MAX_RESPONSE_LEN];
    codec::encode_response(&Response { seq, reply }, &mut buf)
        .unwrap()
        .to_vec()
}

fn raw_f32(v: f32) -> Raw {
    Value::F32(v).to_raw()
}

#[test]
fn request_bytes() {
    assert_eq!(req(1, Op::Info), [0x01, 0x00]);
    assert_eq!(req(1, Op::Get { id: id::G_OB }), [0x01, 0x01, 0x02]);
    // 0.7f32 = 0x3F333333, little-endian.
    assert_eq!(
        req(
            2,
            Op::Set {
                id: id::G_OB,
                raw: raw_f32(0.7)
            }
        ),
        [0x02, 0x02, 0x02, 0x33, 0x33, 0x33, 0x3F]
    );
    assert_eq!(req(3, Op::Describe { index: 4 }), [0x03, 0x03, 0x04]);
    assert_eq!(req(4, Op::Save), [0x04, 0x04]);
    assert_eq!(req(5, Op::Load), [0x05, 0x05]);
    assert_eq!(req(6, Op::Defaults), [0x06, 0x06]);
    assert_eq!(req(7, Op::SetMode(Mode::Pid)), [0x07, 0x07, 0x00]);
    assert_eq!(req(7, Op::SetMode(Mode::Cdob)), [0x07, 0x07, 0x02]);
    assert_eq!(req(8, Op::ReadFaults), [0x08, 0x08]);
    assert_eq!(req(0xFF, Op::ClearFaults), [0xFF, 0x09]);
    // Session ops: the token is a fixed-width little-endian u32.
    let token = U32Le(0x1234_5678);
    assert_eq!(
        req(9, Op::OpenSession { token }),
        [0x09, 0x0A, 0x78, 0x56, 0x34, 0x12]
    );
    assert_eq!(
        req(10, Op::KeepAlive { token }),
        [0x0A, 0x0B, 0x78, 0x56, 0x34, 0x12]
    );
    assert_eq!(
        req(11, Op::CloseSession { token }),
        [0x0B, 0x0C, 0x78, 0x56, 0x34, 0x12]
    );
    assert_eq!(req(9, Op::Enable), [0x09, 0x0D]);
    assert_eq!(req(10, Op::Land), [0x0A, 0x0E]);
}

#[test]
fn response_bytes() {
    assert_eq!(
        resp(2, Reply::Error(ErrorCode::OutOfRange)),
        [0x02, 0x00, 0x04]
    );
    assert_eq!(
        resp(2, Reply::Error(ErrorCode::NotFinite)),
        [0x02, 0x00, 0x05]
    );
    assert_eq!(
        resp(2, Reply::Error(ErrorCode::IndexOutOfRange)),
        [0x02, 0x00, 0x0C]
    );
    assert_eq!(
        resp(
            1,
            Reply::Value {
                id: id::G_OB,
                raw: raw_f32(0.5)
            }
        ),
        [0x01, 0x02, 0x02, 0x00, 0x00, 0x00, 0x3F]
    );
    assert_eq!(resp(4, Reply::Done), [0x04, 0x04]);
    assert_eq!(
        resp(
            5,
            Reply::Session(SessionReply {
                timeout_ms: U32Le(1000)
            })
        ),
        [0x05, 0x06, 0xE8, 0x03, 0x00, 0x00]
    );
    assert_eq!(
        resp(6, Reply::Error(ErrorCode::SessionBusy)),
        [0x06, 0x00, 0x0D]
    );
    assert_eq!(
        resp(6, Reply::Error(ErrorCode::NoSession)),
        [0x06, 0x00, 0x0E]
    );
    let faults = FaultsReply {
        faults: U16Le(0x0103),
        state: NodeState::new(Mode::Dob, NodeState::FLAG_COMM_TIMEOUT),
    };
    assert_eq!(
        resp(8, Reply::Faults(faults)),
        [0x08, 0x05, 0x03, 0x01, 0x05]
    );
    let info = InfoReply {
        protocol_version: 1,
        schema_hash: U32Le(0xA1B2_C3D4),
        firmware: [0, 1, 2],
        node_id: 0x80,
        param_count: 29,
        uptime_s: U32Le(3600),
        state: NodeState::new(Mode::Cdob, 0),
        auth_refused: U32Le(0x0102_0304),
    };
    assert_eq!(
        resp(9, Reply::Info(info)),
        [
            0x09, 0x01, 0x01, 0xD4, 0xC3, 0xB2, 0xA1, 0x00, 0x01, 0x02, 0x80, 29, 0x10, 0x0E, 0x00,
            0x00, 0x02, 0x04, 0x03, 0x02, 0x01
        ]
    );
    let d = Descriptor {
        index: 1,
        id: ParamId(2),
        name: "g",
        ty: ParamType::F32,
        unit: "m",
        access: Access::ReadWrite,
        persisted: true,
        min: raw_f32(0.0),
        max: raw_f32(1.0),
        default: raw_f32(0.5),
        value: raw_f32(0.7),
        choices: "",
        doc: "d",
    };
    assert_eq!(
        resp(3, Reply::Descriptor(d)),
        [
            0x03, 0x03, // seq, Reply::Descriptor
            0x01, 0x02, // index, id
            0x01, b'g', // name
            0x00, // F32
            0x01, b'm', // unit
            0x01, 0x01, // ReadWrite, persisted
            0x00, 0x00, 0x00, 0x00, // min 0.0
            0x00, 0x00, 0x80, 0x3F, // max 1.0
            0x00, 0x00, 0x00, 0x3F, // default 0.5
            0x33, 0x33, 0x33, 0x3F, // value 0.7
            0x00, // choices ""
            0x01, b'd', // doc
        ]
    );
    // Refused over the bus budget: 1604 per-mille (0x0644) against 30 % of 500 kbit/s.
    let over = proto::telemetry::BudgetRefusal {
        load_permille: U16Le(1604),
        budget_pct: 30,
        bitrate_kbps: U16Le(500),
    };
    assert_eq!(
        resp(4, Reply::BudgetExceeded(over)),
        [0x04, 0x0E, 0x44, 0x06, 30, 0xF4, 0x01]
    );
}

fn bcast(msg: Broadcast) -> (u32, Vec<u8>) {
    let f: RawFrame = codec::broadcast_frame(node(), &msg).unwrap();
    let Id::Extended(id) = f.id() else {
        panic!("standard id")
    };
    (id.as_raw(), f.data().to_vec())
}

#[test]
fn broadcast_bytes() {
    let st = NodeState::new(Mode::Cdob, NodeState::FLAG_COMM_TIMEOUT);
    assert_eq!(st.0, 0x06);
    assert_eq!(
        bcast(Broadcast::Heartbeat(Heartbeat {
            protocol_version: 1,
            state: st,
            faults: 0x02,
            auth_refused: 0x01,
            uptime_s: U32Le(0x1234_5678)
        })),
        (
            0x18FF_A080,
            vec![0x01, 0x06, 0x02, 0x01, 0x78, 0x56, 0x34, 0x12]
        )
    );
    // Layouts shorter than 8 bytes go out padded with 0xCC.
    assert_eq!(
        bcast(Broadcast::FaultEvent(FaultEvent {
            raised: U16Le(0x0004),
            active: U16Le(0x0005),
            state: st
        })),
        (
            0x14FF_A180,
            vec![0x04, 0x00, 0x05, 0x00, 0x06, 0xCC, 0xCC, 0xCC]
        )
    );
    // Pair 0x2A: z of the first sample = ADC code 2148 (+100 codes = 17.58 um), i = code
    // 1948 (-100); the second sample's z not available, i = +5 codes; faults clearance |
    // saturation, then not available. Bits (LSB first): counter 0-3 = 0xA, z_0 4-15 = 0x064,
    // i_0 16-27 = 0xF9C, z_1 28-39 = 0x800, i_1 40-51 = 0x005, faults_0 52-57 = 0x0A,
    // faults_1 58-63 = 0x3F.
    assert_eq!(
        bcast(Broadcast::Measured(Measured {
            counter: 0x0A,
            z: [100, proto::telemetry::NOT_AVAILABLE],
            i: [-100, 5],
            faults: [0x0A, proto::telemetry::FAULTS_NOT_AVAILABLE],
        })),
        (
            0x1CFF_B080,
            vec![0x4A, 0x06, 0x9C, 0x0F, 0x80, 0x05, 0xA0, 0xFC]
        )
    );
    // The second sample of pair 0x2A: u = 1.2346 V (1235 mV = 0x4D3), d1 = -1 V (0xC18),
    // d2 not available (0x800), d_hat = 0.5 V (0x1F4), state byte 0x06 in bits 56-63.
    assert_eq!(
        bcast(Broadcast::Estimates(Estimates {
            slot: Slot::Second,
            counter: 0x2A,
            u: Channel::Command.encode(1.2346),
            d1: Channel::D1.encode(-1.0),
            d2: Channel::D2.encode(f32::NAN),
            d_hat: Channel::DHat.encode(0.5),
            state: st,
        })),
        (
            0x1CFF_B280,
            vec![0x2A, 0xD3, 0x84, 0xC1, 0x00, 0x48, 0x1F, 0x06]
        )
    );
}

#[test]
fn get_g_ob_frames() {
    // The spec's cansend example: `cansend vcan0 18EF80F9#03010102`.
    let f: RawFrame = codec::request_frame(
        node(),
        &Request {
            seq: 1,
            op: Op::Get { id: id::G_OB },
        },
    )
    .unwrap();
    assert_eq!(f.id(), Id::Extended(ids::request_id(node())));
    assert_eq!(f.data(), [0x03, 0x01, 0x01, 0x02]);
    assert_eq!(
        codec::decode_request_frame(&f, node()),
        Ok(Request {
            seq: 1,
            op: Op::Get { id: id::G_OB }
        })
    );
}

fn all_ops() -> Vec<Op> {
    let big = Raw::from_bits(u32::MAX);
    let mut v = vec![
        Op::Info,
        Op::Get { id: ParamId(0xFF) },
        Op::Set {
            id: ParamId(0xFF),
            raw: big,
        },
        Op::Describe { index: 0xFF },
        Op::Save,
        Op::Load,
        Op::Defaults,
        Op::ReadFaults,
        Op::ClearFaults,
        Op::OpenSession {
            token: U32Le(u32::MAX),
        },
        Op::KeepAlive {
            token: U32Le(u32::MAX),
        },
        Op::CloseSession {
            token: U32Le(u32::MAX),
        },
        Op::Enable,
        Op::Land,
    ];
    v.extend(Mode::ALL.map(Op::SetMode));
    v
}

#[test]
fn every_request_fits_a_single_frame() {
    for op in all_ops() {
        let bytes = req(0xFF, op);
        assert!(
            bytes.len() <= MAX_REQUEST_LEN,
            "{op:?}: {} bytes",
            bytes.len()
        );
        let _: RawFrame = codec::request_frame(node(), &Request { seq: 0xFF, op }).unwrap();
    }
}

#[test]
fn every_response_fits_its_transport() {
    let big = Raw::from_bits(u32::MAX);
    // Single-frame replies.
    let mut single = vec![
        Reply::BudgetExceeded(proto::telemetry::BudgetRefusal {
            load_permille: U16Le(u16::MAX),
            budget_pct: 0xFF,
            bitrate_kbps: U16Le(u16::MAX),
        }),
        Reply::Value {
            id: ParamId(0xFF),
            raw: big,
        },
        Reply::Done,
        Reply::Faults(FaultsReply {
            faults: U16Le(0xFFFF),
            state: NodeState(0xFF),
        }),
        Reply::Session(SessionReply {
            timeout_ms: U32Le(u32::MAX),
        }),
    ];
    for code in ErrorCode::ALL {
        single.push(Reply::Error(code));
    }
    for r in single {
        assert!(resp(0xFF, r).len() <= isotp::SF_MAX, "{r:?}");
    }
    // Multi-frame replies fit the response buffer: Info and every catalogue descriptor.
    let info = InfoReply {
        protocol_version: 0xFF,
        schema_hash: U32Le(u32::MAX),
        firmware: [0xFF; 3],
        node_id: 0xFF,
        param_count: 0xFF,
        uptime_s: U32Le(u32::MAX),
        state: NodeState(0xFF),
        auth_refused: U32Le(u32::MAX),
    };
    assert!(resp(0xFF, Reply::Info(info)).len() <= MAX_RESPONSE_LEN);
    for (i, p) in CATALOGUE.iter().enumerate() {
        let n = resp(0xFF, Reply::Descriptor(p.descriptor(i as u8, big))).len();
        assert!(n <= MAX_RESPONSE_LEN, "{}: {n} bytes", p.name);
    }
}

#[test]
fn every_broadcast_has_its_fixed_layout_and_is_sent_as_8_bytes() {
    let st = NodeState(0xFF);
    let hb = Heartbeat {
        protocol_version: 0xFF,
        state: st,
        faults: 0xFF,
        auth_refused: 0xFF,
        uptime_s: U32Le(u32::MAX),
    };
    assert_eq!(bcast(Broadcast::Heartbeat(hb)).1.len(), Heartbeat::LEN);
    let fe = FaultEvent {
        raised: U16Le(0xFFFF),
        active: U16Le(0xFFFF),
        state: st,
    };
    let mut out = [0u8; 8];
    assert_eq!(
        Broadcast::FaultEvent(fe).encode(&mut out),
        Ok(FaultEvent::LEN)
    );
    assert_eq!(bcast(Broadcast::FaultEvent(fe)).1.len(), 8, "sent padded");
    let m = Measured {
        counter: 0x0F,
        z: [proto::telemetry::NOT_AVAILABLE, proto::telemetry::CODE_MAX],
        i: [-1, 0],
        faults: [0x3F, 0],
    };
    let e = |slot| Estimates {
        slot,
        counter: 0xFF,
        u: proto::telemetry::NOT_AVAILABLE,
        d1: proto::telemetry::CODE_MAX,
        d2: -1,
        d_hat: 0,
        state: st,
    };
    for (frame, msg) in [
        (TelemetryFrame::Measured, Broadcast::Measured(m)),
        (TelemetryFrame::First, Broadcast::Estimates(e(Slot::First))),
        (
            TelemetryFrame::Second,
            Broadcast::Estimates(e(Slot::Second)),
        ),
    ] {
        let (id, data) = bcast(msg);
        assert_eq!(msg.encode(&mut out), Ok(frame.payload_len()), "{frame:?}");
        assert_eq!(data.len(), 8);
        assert_eq!(id, ids::telemetry_id(node(), frame).as_raw());
        let f = RawFrame::new(Id::Extended(ids::telemetry_id(node(), frame)), &data).unwrap();
        assert_eq!(codec::decode_broadcast(&f), Ok((node(), msg)));
    }
}

/// What the node sends is 8 bytes; what it receives may be any length from the layout's up.
#[test]
fn broadcasts_are_padded_and_padded_frames_decode() {
    let st = NodeState::new(Mode::Dob, 0);
    let fe = Broadcast::FaultEvent(FaultEvent {
        raised: U16Le(1),
        active: U16Le(1),
        state: st,
    });
    let (id, data) = bcast(fe);
    assert_eq!(data.len(), 8);
    assert_eq!(&data[FaultEvent::LEN..], [frame::PADDING; 3]);
    let id = Id::Extended(embedded_can::ExtendedId::new(id).unwrap());
    // Exactly the layout (DLC 5, as version 1 sent it), padded with anything, or 8 bytes.
    for len in FaultEvent::LEN..=8 {
        let mut d = data.clone();
        d[FaultEvent::LEN..].fill(0x00);
        let f = RawFrame::new(id, &d[..len]).unwrap();
        assert_eq!(codec::decode_broadcast(&f), Ok((node(), fe)), "DLC {len}");
    }
    // One byte short of the layout: refused.
    let f = RawFrame::new(id, &data[..FaultEvent::LEN - 1]).unwrap();
    assert_eq!(codec::decode_broadcast(&f), Err(DecodeError::BadLength));
}

#[test]
fn strict_decoding() {
    assert_eq!(codec::decode_request(&[0x01]), Err(DecodeError::Malformed));
    assert_eq!(
        codec::decode_request(&[0x01, 0x01]),
        Err(DecodeError::Malformed)
    );
    // the first op tag past the last request kind
    assert_eq!(
        codec::decode_request(&[0x01, Op::COUNT]),
        Err(DecodeError::Malformed)
    );
    assert_eq!(
        codec::decode_request(&[0x01, 0x00, 0x00]),
        Err(DecodeError::TrailingBytes)
    );
    let hb = RawFrame::new(Id::Extended(ids::heartbeat_id(node())), &[1, 2, 3]).unwrap();
    assert_eq!(codec::decode_broadcast(&hb), Err(DecodeError::BadLength));
    let rtr = RawFrame::new_remote(Id::Extended(ids::heartbeat_id(node())), 8).unwrap();
    assert_eq!(codec::decode_broadcast(&rtr), Err(DecodeError::BadLength));
    let req_f = RawFrame::new(Id::Extended(ids::request_id(node())), &[0x03, 1, 1, 2]).unwrap();
    assert_eq!(codec::decode_broadcast(&req_f), Err(DecodeError::WrongKind));
    let other = NodeId::new(1).unwrap();
    assert_eq!(
        codec::decode_request_frame(&req_f, other),
        Err(DecodeError::WrongKind)
    );
    assert_eq!(
        ids::classify(req_f.id()).map(|a| a.kind),
        Some(Kind::Request)
    );
}

#[test]
fn catalogue_key_plus_value_fits_one_frame() {
    for p in CATALOGUE {
        let set = req(
            0xFF,
            Op::Set {
                id: p.id,
                raw: p.max.to_raw(),
            },
        );
        assert!(set.len() <= MAX_REQUEST_LEN, "{}", p.name);
    }
    assert!(catalogue::by_name("g_ob").is_some());
}
