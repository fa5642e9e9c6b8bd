//! host-tool's UDS commands (`did`, `dtc`, `security`) against the real node through the
//! in-memory bus: reads of several DIDs, a write of `g_ob` that unlocks on its own and reads
//! back, a value out of range refused before anything is sent, a wrong key refused with NRC
//! 0x35, and a touchdown listed with its status bits, snapshots and counters, then cleared.

use std::time::Duration;

use controller::Measurement;
use host_tool::commands::uds::Tester;
use host_tool::commands::{did, dtc, security};
use host_tool::error::Error;
use host_tool::isotp::FlowControl;
use proto::NodeId;
use proto::auth::Key;
use serde_json::Value as Json;

mod support;

use support::{Dir, Loopback};

fn key() -> Key {
    Key::from_bytes(*b"host-tool uds k1")
}

/// A keyed node past SecurityAccess's power-up delay, and a tester with `tester_key`.
fn tester(tester_key: Option<Key>) -> Tester<Loopback> {
    let mut bus = Loopback::new();
    bus.node.set_security_key(Some(key()));
    for _ in 0..10_100 {
        bus.advance(); // 10.1 s: the delay after power-up
    }
    Tester::new(
        bus,
        NodeId::DEFAULT,
        Duration::from_secs(1),
        0,
        FlowControl::default(),
        tester_key,
    )
}

fn frames_to_node(t: &mut Tester<Loopback>) -> usize {
    t.bus_mut()
        .log
        .iter()
        .filter(|l| l.dir == Dir::ToNode)
        .count()
}

#[test]
fn reads_several_dids_and_writes_g_ob_after_unlocking_on_its_own() {
    let mut t = tester(Some(key()));
    let ids = ["F195", "g_ob", "0x4107"].map(|s| did::parse_did(s).unwrap());
    let got = did::read(&mut t, &ids).unwrap();
    assert_eq!(got.len(), 3);
    assert_eq!(got[0].value, Json::from(env!("CARGO_PKG_VERSION")));
    assert!(
        (got[1].value.as_f64().unwrap() - 0.7).abs() < 1e-6,
        "{:?}",
        got[1]
    );
    assert_eq!(got[2].value, Json::from("levitating"));
    let back = did::write(&mut t, 0x4002, "0.5").unwrap();
    assert!(
        (back.value.as_f64().unwrap() - 0.5).abs() < 1e-6,
        "{back:?}"
    );
    assert!(
        (t.bus_mut().in_force().params().g_ob - 0.5).abs() < 1e-6,
        "in force"
    );
    // Out of range: refused here, nothing sent.
    let before = frames_to_node(&mut t);
    let e = did::write(&mut t, 0x4002, "1.5").unwrap_err();
    assert!(matches!(e, Error::OutOfRange(_)), "{e}");
    assert_eq!(frames_to_node(&mut t), before);
    let e = did::write(&mut t, 0xF195, "x").unwrap_err();
    assert!(matches!(e, Error::ReadOnly { .. }), "{e}");
}

#[test]
fn a_wrong_key_is_nrc_35_and_no_key_says_what_to_do() {
    let mut t = tester(Some(Key::from_bytes([0; 16])));
    let e = security::unlock(&mut t).unwrap_err();
    assert!(matches!(e, Error::Refused { .. }), "{e}");
    assert!(e.to_string().contains("NRC 0x35"), "{e}");
    let e = did::write(&mut t, 0x4002, "0.5").unwrap_err();
    assert!(e.to_string().contains("NRC 0x35"), "{e}");
    assert!((t.bus_mut().in_force().params().g_ob - 0.7).abs() < 1e-6);
    let mut t = tester(None);
    let e = security::unlock(&mut t).unwrap_err();
    assert!(e.to_string().contains("--key-file"), "{e}");
    let mut t = tester(Some(key()));
    let u = security::unlock(&mut t).unwrap();
    assert!(!u.already);
}

#[test]
fn a_touchdown_is_listed_with_snapshots_and_counters_then_cleared() {
    let mut t = tester(Some(key()));
    let none = dtc::dtc(&mut t, false, false).unwrap();
    assert!(none.dtcs.is_empty(), "{none:?}");
    t.bus_mut().held_at = Measurement::from_si(0.29e-3, 0.0);
    for _ in 0..10 {
        t.bus_mut().advance();
    }
    t.bus_mut().held_at = Measurement::from_si(0.0, 0.0);
    let r = dtc::dtc(&mut t, false, false).unwrap();
    assert_eq!(r.dtcs.len(), 1, "{r:?}");
    let e = &r.dtcs[0];
    assert_eq!(
        (e.dtc.as_str(), e.spn, e.fmi),
        ("P1A11-00", Some(520_193), Some(0))
    );
    assert_eq!(e.status, 0x27);
    assert_eq!(
        e.status_bits,
        [
            "testFailed",
            "testFailedThisOperationCycle",
            "pendingDTC",
            "testFailedSinceLastClear"
        ]
    );
    assert_eq!((e.occurrence, e.aging), (Some(1), Some(0)));
    assert_eq!(e.snapshots.len(), 2, "first and latest");
    let z = e.snapshots[0].values[0].value.as_f64().unwrap();
    assert!(z > 0.27e-3, "z at the touchdown: {z}");
    let all = dtc::dtc(&mut t, true, true).unwrap();
    assert_eq!(all.dtcs.len(), proto::uds::dtc::DTCS.len());
    assert!(all.cleared);
    for _ in 0..5 {
        t.bus_mut().advance();
    }
    let after = dtc::dtc(&mut t, false, false).unwrap();
    assert!(after.dtcs.is_empty(), "{after:?}");
}
