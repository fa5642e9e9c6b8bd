//! host-tool's UDS commands over real vcan against `vcan-sim run` provisioned with a key:
//! `did read` of several DIDs, `did write g_ob` (SecurityAccess done by host-tool) visible
//! through the project protocol's `host-tool get g_ob`, a value out of range refused with exit
//! 3 and nothing changed, `dtc` listing a sensor fault injected into the simulator and recovered
//! from (its status bits, snapshots and counters), `dtc --clear` (then nothing listed), and `scan` showing the
//! node's J1939 address claim and its DM1.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::os::unix::fs::OpenOptionsExt;
use std::time::Duration;

use common::{Sim, get_number, host_tool, host_tool_ok, scratch};
use serde_json::Value;
use vcan_tests::{DEFAULT_TIMEOUT, vcan};

fn json(text: &str) -> Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn did_dtc_and_scan_with_the_nodes_key() {
    let iface = vcan("amb-uds-host");
    let dir = scratch("uds-host");
    let key_file = dir.join("node.key");
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&key_file)
        .and_then(|mut f| std::io::Write::write_all(&mut f, b"000102030405060708090a0b0c0d0e0f"))
        .expect("key file");
    let key = key_file.to_string_lossy().into_owned();
    // A displacement-sensor wire break for 50 ms at 1 s: the sensor-range fault P1A10-1C.
    let sim = Sim::start(
        iface.name(),
        &dir,
        600.0,
        &["--key-file", &key, "--inject", "sensor-open@1s+50ms"],
    );
    let k = ["--key-file", key.as_str()];

    let r = json(&host_tool_ok(
        iface.name(),
        &["--json", "did", "read", "F195", "g_ob", "4107"],
    ));
    let dids = r["dids"].as_array().expect("dids");
    assert_eq!(dids.len(), 3, "{r}");
    assert_eq!(dids[0]["did"], 0xF195);
    assert!(
        (dids[1]["value"].as_f64().unwrap() - 0.7).abs() < 1e-6,
        "{r}"
    );
    assert!(dids[2]["value"].is_string(), "{r}");

    // SecurityAccess's delay after power-up (10 s) first.
    std::thread::sleep(Duration::from_secs(11));
    let w = json(&host_tool_ok(
        iface.name(),
        &[k[0], k[1], "--json", "did", "write", "g_ob", "0.5"],
    ));
    assert!((w["value"].as_f64().unwrap() - 0.5).abs() < 1e-6, "{w}");
    assert!(
        (get_number(iface.name(), "g_ob") - 0.5).abs() < 1e-6,
        "seen by get"
    );
    let refused = host_tool(iface.name(), &[k[0], k[1], "did", "write", "g_ob", "1.5"]);
    assert_eq!(refused.status.code(), Some(3), "{refused:?}");
    assert!(
        (get_number(iface.name(), "g_ob") - 0.5).abs() < 1e-6,
        "unchanged"
    );

    let d = json(&host_tool_ok(iface.name(), &["--json", "dtc"]));
    let list = d["dtcs"].as_array().expect("dtcs");
    let e = list
        .iter()
        .find(|e| e["dtc"] == "P1A10-1C")
        .unwrap_or_else(|| panic!("the sensor fault listed: {d}"));
    assert_eq!(
        (e["spn"].as_u64(), e["fmi"].as_u64()),
        (Some(520_192), Some(2))
    );
    // The break lasted 50 ms: the node landed, cleared the fault and lifted off again
    // (docs/faults.md), so the test passes now (testFailed clear) while this cycle's and the
    // since-clear bits keep the failure.
    let bits = e["status_bits"].as_array().unwrap();
    for bit in [
        "testFailedThisOperationCycle",
        "pendingDTC",
        "testFailedSinceLastClear",
    ] {
        assert!(bits.contains(&Value::from(bit)), "{bit}: {e}");
    }
    assert!(!bits.contains(&Value::from("testFailed")), "recovered: {e}");
    assert_eq!(e["occurrence"], 1, "{e}");
    assert_eq!(e["snapshots"].as_array().unwrap().len(), 2, "{e}");
    let c = json(&host_tool_ok(
        iface.name(),
        &[k[0], k[1], "--json", "dtc", "--clear"],
    ));
    assert_eq!(c["cleared"], true, "{c}");
    std::thread::sleep(Duration::from_millis(500));
    let after = json(&host_tool_ok(iface.name(), &["--json", "dtc"]));
    assert_eq!(after["dtcs"].as_array().unwrap().len(), 0, "{after}");

    let s = json(&host_tool_ok(
        iface.name(),
        &["--json", "scan", "--duration", "2"],
    ));
    let claims = s["j1939_claims"].as_array().expect("claims");
    assert!(
        claims
            .iter()
            .any(|c| c["address"] == 0x80 && c["name"] == "0000820000000080"),
        "{s}"
    );
    let dm1 = s["dm1"].as_array().expect("dm1");
    assert_eq!(dm1.len(), 1, "{s}");
    assert_eq!(dm1[0]["address"], 0x80);
    sim.stop(DEFAULT_TIMEOUT);
}
