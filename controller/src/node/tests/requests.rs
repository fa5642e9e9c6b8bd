//! Every request path.

use std::vec::Vec;

use embedded_can::{Frame, Id};
use proto::catalogue::{self, CATALOGUE, defaults, id};
use proto::codec;
use proto::ids;
use proto::*;

use super::*;
use crate::{Controller, Mode as CtlMode, Params};

#[test]
fn catalogue_defaults_match_controller_defaults() {
    let p = Params::default();
    let s = Settings {
        params: p,
        model: crate::NominalModel::centre(),
        config: NodeConfig::default(),
    };
    for spec in CATALOGUE.iter().filter(|p| p.access == Access::ReadWrite) {
        assert_eq!(s.get(spec.id), Some(spec.default), "{}", spec.name);
    }
    assert_eq!(p.mode, CtlMode::Cdob);
    assert_eq!(defaults::MODE, proto::Mode::Cdob as u8);
    // `Field` names the catalogue entry whose value the node reads from that very field: with
    // every field set to a value of its own, the node's key map and `Field::id` agree.
    let mut p = Params::default();
    for (k, field) in crate::Field::NUMERIC.into_iter().enumerate() {
        let (lo, hi) = field.range();
        let v = lo + (hi - lo) * (k as f32 + 1.0) / 16.0;
        match field {
            crate::Field::GOb => p.g_ob = v,
            crate::Field::TauA => p.tau_a = v,
            crate::Field::TauB => p.tau_b = v,
            crate::Field::Kp => p.kp = v,
            crate::Field::Ki => p.ki = v,
            crate::Field::Kd => p.kd = v,
            crate::Field::Kf => p.kf = v,
            crate::Field::ZRef => p.z_ref = v,
            crate::Field::CurrentLimit => p.current_limit = v,
            other => panic!("{other:?} is not numeric"),
        }
    }
    p.mode = CtlMode::Dob;
    let s = Settings {
        params: p,
        model: crate::NominalModel::centre(),
        config: NodeConfig::default(),
    };
    for field in crate::Field::NUMERIC {
        assert_eq!(
            s.get(field.id()).map(Value::as_f32),
            Some(p.get(field)),
            "{}",
            field.name()
        );
        assert_eq!(catalogue::by_id(field.id()).unwrap().name, field.name());
    }
    assert_eq!(
        s.get(crate::Field::Mode.id()),
        Some(Value::Enum(CtlMode::Dob as u8))
    );
}

#[test]
fn get_g_ob_exact_frames() {
    let mut b = Bench::new();
    b.steps(2);
    // The spec's example: cansend vcan0 18EF80F9#03010102
    assert_eq!(
        b.single_exchange(&[0x03, 0x01, 0x01, 0x02]),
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
    assert_eq!(b.ctl().params().g_ob, Params::default().g_ob, "queued");
    assert_eq!(
        b.boundary().params().g_ob,
        0.5,
        "in force from the next step"
    );
    assert_eq!(b.get(id::G_OB), Value::F32(0.5));
    let before = (*b.ctl().params(), *b.node.config());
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
            (*b.ctl().params(), *b.node.config()),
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
    assert_eq!(b.boundary().params().mode, CtlMode::Pid);
    assert!(matches!(
        b.set(id::MODE, Value::Enum(1)),
        Reply::Value { .. }
    ));
    assert_eq!(b.boundary().params().mode, CtlMode::Dob);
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
    assert_eq!(
        b.boundary().params().g_ob,
        0.3,
        "a refused load changes nothing"
    );
    assert_eq!(b.reply(Op::Save), Reply::Done);
    b.set(id::G_OB, Value::F32(0.9));
    assert_eq!(b.reply(Op::Load), Reply::Done);
    assert_eq!(b.boundary().params().g_ob, 0.3);
    assert_eq!(b.reply(Op::Defaults), Reply::Done);
    assert_eq!(*b.boundary().params(), Params::default());
    assert_eq!(*b.node.config(), NodeConfig::default());

    // A node started from the saved store runs the saved values.
    let store = b.node.storage().clone();
    let mut b2 = Bench::with_storage(store.clone());
    assert_eq!(b2.node.boot_params().g_ob, 0.3);
    assert_eq!(b2.node.config().telemetry_decimation, 20);
    b2.set_controller(Controller::new(&Params::default()).unwrap());
    b2.step();
    assert_eq!(b2.ctl().params().g_ob, Params::default().g_ob);
    assert_eq!(
        b2.boundary().params().g_ob,
        0.3,
        "queued at the first poll, in force from the next step"
    );
    assert_eq!(b2.node.flags() & NodeState::FLAG_STORE_DEFAULTED, 0);

    // A corrupt store: defaults, the flag says so, load is refused and changes nothing.
    let mut bad = store;
    bad.data[12 + 8] ^= 0x40; // in the payload of the one slot saved (page 0)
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
    assert_eq!(b3.boundary().params().g_ob, 0.2);

    // A medium failing under a running node.
    let mut b4 = Bench::new();
    b4.node.storage_mut().fail = true;
    assert_eq!(b4.reply(Op::Save), Reply::Error(ErrorCode::StorageFailed));
    assert_eq!(b4.reply(Op::Load), Reply::Error(ErrorCode::StorageFailed));
    // Failing from power-up: the security record is unreadable, so the node cannot tell a
    // replay and locks writes for the longest lockout (docs/security.md); reads still work.
    let mut b5 = Bench::with_storage(MemStorage {
        fail: true,
        ..Default::default()
    });
    assert_eq!(b5.reply(Op::Save), Reply::Error(ErrorCode::LockedOut));
    assert_eq!(b5.node.lockout_s(), 512);
    assert!(matches!(b5.reply(Op::Info), Reply::Info(_)));
}

#[test]
fn faults_read_and_clear() {
    let mut b = Bench::new();
    // Drive the displacement sensor to its rail: the controller latches SENSOR_RANGE.
    for _ in 0..50 {
        b.interrupt(Measurement {
            z_code: crate::units::AdcCode::saturating(0),
            i_code: Measurement::from_si(0.0, 0.0).i_code,
        });
    }
    assert!(!b.ctl().faults().is_empty());
    let Reply::Faults(f) = b.reply(Op::ReadFaults) else {
        panic!()
    };
    assert_eq!(f.faults.0, b.ctl().faults().bits());
    assert!(
        !f.state.has(NodeState::FLAG_LEVITATING_STABLE),
        "no drive interlock with a fault latched"
    );
    let Reply::Faults(f) = b.reply(Op::ClearFaults) else {
        panic!()
    };
    assert_eq!(f.faults.0, 0);
    assert!(b.boundary().faults().is_empty());
}

#[test]
fn fault_event_on_rising_fault() {
    let mut b = Bench::new();
    b.steps(3);
    b.sent();
    for _ in 0..50 {
        b.interrupt(Measurement {
            z_code: crate::units::AdcCode::saturating(0),
            i_code: Measurement::from_si(0.0, 0.0).i_code,
        });
    }
    b.poll();
    let events: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == Id::Extended(ids::fault_event_id(NODE)))
        .collect();
    assert_eq!(events.len(), 1, "one event per rising edge");
    let (_, Broadcast::FaultEvent(ev)) = codec::decode_broadcast(&events[0]).unwrap() else {
        panic!()
    };
    assert_eq!(ev.active.0, b.ctl().faults().bits());
    assert_ne!(ev.raised.0, 0);
}
