//! Lift-off and landing over vcan: `vcan-sim run` powers up landed and lifts off by itself
//! (`levitate_at_power_up`, the default), `host-tool land` sets the rotor down, `host-tool
//! enable` lifts it again, an enable while landing is refused (exit 3) and changes nothing, the
//! "levitating and stable" interlock (`levitating_stable`) follows, and a saved `levitate_at_power_up false`
//! keeps the next power-up landed until `enable`.

mod host_tool_common;

use std::time::{Duration, Instant};

use host_tool_common::{
    HEARTBEAT_ID, NODE, Sim, host_tool, host_tool_ok, next_frame, scratch, socket_for,
};
use vcan_tests::vcan;

fn bearing_state(iface: &str) -> String {
    let text = host_tool_ok(iface, &["--json", "get", "bearing_state"]);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("get --json is JSON");
    v["value"]
        .as_str()
        .expect("an enum's value is its name")
        .to_owned()
}

fn wait_for_state(iface: &str, want: &str, within: Duration) {
    let start = Instant::now();
    loop {
        let now = bearing_state(iface);
        if now == want {
            return;
        }
        assert!(
            start.elapsed() < within,
            "bearing {now}, not {want}, after {within:?}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Wall-clock bound of each wait (the VM emulates the CPU; the loop is paced to its clock).
const WAIT: Duration = Duration::from_secs(20);

/// The node's interlock, `levitating_stable` (after a heartbeat, so a poll loop paces itself).
fn stable_bit(iface: &str, sock: &socketcan::CanSocket) -> bool {
    next_frame(sock, HEARTBEAT_ID, Duration::from_secs(5)).expect("heartbeat");
    let text = host_tool_ok(iface, &["--json", "get", "levitating_stable"]);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("get --json is JSON");
    v["value"].as_bool().expect("a bool")
}

/// The JSON report of `host-tool --json REQUEST`.
fn bearing_request(iface: &str, request: &str) -> serde_json::Value {
    let text = host_tool_ok(iface, &["--json", request]);
    serde_json::from_str(text.trim()).expect("JSON report")
}

#[test]
fn the_pump_lifts_off_at_power_up_lands_and_lifts_again_on_request() {
    let iface = vcan("amb-liftoff");
    let dir = scratch("liftoff");
    let sim = Sim::start(iface.name(), &dir, 60.0, &["--start", "landed"]);
    let hb = socket_for(iface.name(), HEARTBEAT_ID);
    // it lifts off by itself (levitate_at_power_up, the default)
    wait_for_state(iface.name(), "levitating", WAIT);
    // the interlock: a heartbeat with the stable bit (after the 0.1 s dwell)
    let start = Instant::now();
    while !stable_bit(iface.name(), &hb) {
        assert!(start.elapsed() < WAIT, "no stable bit");
    }

    let r = bearing_request(iface.name(), "land");
    assert_eq!(r["bearing_state"], "landing", "{r}");
    assert_eq!(r["node"], NODE);
    // the bit drops with the landing request: the next heartbeat has it clear
    assert!(!stable_bit(iface.name(), &hb), "stable bit while landing");
    wait_for_state(iface.name(), "landed", WAIT);
    assert!(!stable_bit(iface.name(), &hb), "stable bit while landed");

    let r = bearing_request(iface.name(), "enable");
    assert_eq!(r["bearing_state"], "lift_off", "{r}");
    wait_for_state(iface.name(), "levitating", WAIT);
    let start = Instant::now();
    while !stable_bit(iface.name(), &hb) {
        assert!(start.elapsed() < WAIT, "no stable bit after the lift-off");
    }

    // enable while landing: refused (exit 3), the landing goes on
    bearing_request(iface.name(), "land");
    let out = host_tool(iface.name(), &["enable"]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bearing"), "the refusal says why: {err}");
    wait_for_state(iface.name(), "landed", WAIT);

    // wait for an enable at the next power-up
    host_tool_ok(iface.name(), &["set", "levitate_at_power_up", "false"]);
    host_tool_ok(iface.name(), &["save"]);
    let summary = sim.stop(Duration::from_secs(30));
    assert_eq!(summary["bearing_state"], "landed", "{summary}");
    assert_eq!(
        summary["flags"].as_u64().unwrap() & 0x40,
        0,
        "no fault: {summary}"
    );
    assert!(
        summary["touchdowns"].as_u64().unwrap() >= 2,
        "two landings touched down: {summary}"
    );
    let lifted = summary["levitating_at_s"].as_f64().expect("lifted off");
    assert!(lifted > 0.1 && lifted < 0.25, "lift-off at {lifted} s");

    let sim = Sim::start(iface.name(), &dir, 60.0, &["--start", "landed"]);
    std::thread::sleep(Duration::from_millis(1000));
    assert_eq!(bearing_state(iface.name()), "landed", "waits for an enable");
    assert!(!stable_bit(iface.name(), &hb));
    assert_eq!(
        bearing_request(iface.name(), "enable")["bearing_state"],
        "lift_off"
    );
    wait_for_state(iface.name(), "levitating", WAIT);
    let summary = sim.stop(Duration::from_secs(30));
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
