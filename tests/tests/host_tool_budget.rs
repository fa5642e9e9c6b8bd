//! The bus budget over real vcan, host-tool against a running `vcan-sim run`:
//! `set telemetry_decimation 1` at the node's 500 kbit/s is refused (exit 3) with the load in
//! the message and nothing changes; the default setting is accepted and `info` reports it
//! within the budget; `telemetry_channels` takes names, and an unknown name lists the valid
//! ones.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::time::Duration;

use common::{Sim, get_number, host_tool, host_tool_ok, scratch};
use vcan_tests::vcan;

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn a_telemetry_setting_over_the_bus_budget_is_refused_with_its_load() {
    let iface = vcan("amb-budget");
    let dir = scratch("budget");
    let sim = Sim::start(iface.name(), &dir, 60.0, &[]);

    let out = host_tool(iface.name(), &["set", "telemetry_decimation", "1"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    // Every channel at 10 kHz: 15,000 frames/s + 10 heartbeats of 160 bits of 500 kbit/s.
    assert!(
        err.contains("480.4 %") && err.contains("budget of 30 %"),
        "the message carries the load: {err}"
    );
    let out = host_tool(
        iface.name(),
        &["--json", "set", "telemetry_decimation", "1"],
    );
    assert_eq!(out.status.code(), Some(3));
    let v = json(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(v["error"], "over_bus_budget", "{v}");
    assert_eq!(get_number(iface.name(), "telemetry_decimation"), 100.0);
    assert_eq!(
        get_number(iface.name(), "refused_writes"),
        0.0,
        "nothing was sent"
    );

    // The default setting: accepted, within the budget.
    let out = host_tool_ok(iface.name(), &["set", "telemetry_decimation", "100"]);
    assert!(out.contains("telemetry_decimation = 100"), "{out}");
    let info = json(&host_tool_ok(iface.name(), &["--json", "info"]));
    assert_eq!(info["bus"]["load_permille"], 52, "{info}");
    assert_eq!(info["bus"]["within_budget"], true, "{info}");
    assert_eq!(info["bus"]["bus_bitrate_kbps"], 500, "{info}");
    assert!(info["auth_refused"].is_u64(), "{info}");
    let text = host_tool_ok(iface.name(), &["info"]);
    assert!(
        text.contains("budget 30 %: 5.2 % worst case, within the budget"),
        "{text}"
    );

    // Channels by name; a faster stream once the node knows its faster bus.
    host_tool_ok(iface.name(), &["set", "telemetry_channels", "z,i,d_hat"]);
    assert_eq!(get_number(iface.name(), "telemetry_channels"), 35.0);
    host_tool_ok(iface.name(), &["set", "telemetry_channels", "0x7f"]);
    assert_eq!(get_number(iface.name(), "telemetry_channels"), 127.0);
    let out = host_tool(iface.name(), &["set", "telemetry_channels", "z,dhat"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`dhat` is no channel") && err.contains("z, i, u, d1, d2, d_hat, status"),
        "{err}"
    );
    host_tool_ok(
        iface.name(),
        &["set", "bus_bitrate=1000", "telemetry_decimation=10"],
    );
    let info = json(&host_tool_ok(iface.name(), &["--json", "info"]));
    assert_eq!(info["bus"]["load_permille"], 242, "{info}");
    let out = host_tool(iface.name(), &["set", "bus_bitrate", "500"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("48.4 %"));
    assert_eq!(get_number(iface.name(), "bus_bitrate"), 1000.0);

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
