//! Two pumps on one bus: `vcan-sim run` as node 128 and node 129 on the same vcan interface.
//! `host-tool scan` lists both; a write or a mode switch addressed to one changes that one
//! only; a node id nobody has stays silent.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::time::Duration;

use common::{Sim, host_tool_command_for, scratch};
use serde_json::Value;
use vcan_tests::{run, vcan};

const A: u8 = 128;
const B: u8 = 129;

/// `host-tool --json ARGS` against `node`; the exit status and the parsed JSON line.
fn ask(iface: &str, node: u8, args: &[&str]) -> (Option<i32>, Value) {
    let mut all = vec!["--json"];
    all.extend_from_slice(args);
    let out = run(
        &mut host_tool_command_for(iface, node, &all),
        Duration::from_secs(120),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let json = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "host-tool {args:?} to node {node}: {e}: {text} {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.code(), json)
}

fn ok(iface: &str, node: u8, args: &[&str]) -> Value {
    let (code, json) = ask(iface, node, args);
    assert_eq!(code, Some(0), "host-tool {args:?} to node {node}: {json}");
    json
}

fn g_ob(iface: &str, node: u8) -> f64 {
    ok(iface, node, &["get", "g_ob"])["value"].as_f64().unwrap()
}

#[test]
fn two_nodes_share_a_bus_and_answer_only_for_themselves() {
    let iface = vcan("amb-multi");
    let dir = scratch("multi");
    let (dir_a, dir_b) = (dir.join("a"), dir.join("b"));
    std::fs::create_dir_all(&dir_a).unwrap();
    std::fs::create_dir_all(&dir_b).unwrap();
    // Run until stopped below: every command, the 3 s silent wait included, has the time it
    // needs.
    let sim_a = Sim::start_node(iface.name(), A, &dir_a, 600.0, &[]);
    let sim_b = Sim::start_node(iface.name(), B, &dir_b, 600.0, &[]);

    let scan = ok(iface.name(), A, &["scan", "--duration", "1"]);
    let nodes: Vec<u64> = scan["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["node"].as_u64().unwrap())
        .collect();
    assert_eq!(nodes, [u64::from(A), u64::from(B)], "{scan}");
    // Their J1939 address claims (answering scan's Request) and DM1s (docs/diagnostics.md).
    let claimed: Vec<u64> = scan["j1939_claims"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["address"].as_u64().unwrap())
        .collect();
    assert_eq!(claimed, [u64::from(A), u64::from(B)], "{scan}");
    for n in scan["nodes"].as_array().unwrap() {
        assert_eq!(n["compatible"], true, "{n}");
        assert!(n["heartbeats"].as_u64().unwrap() > 0, "{n}");
        // A quiet power-up: the nodes send heartbeats, no telemetry until a host asks.
        assert_eq!(n["telemetry_frames"].as_u64().unwrap(), 0, "{n}");
    }

    let (a0, b0) = (g_ob(iface.name(), A), g_ob(iface.name(), B));
    assert_eq!(a0, b0, "both start from the factory setting");
    let new = if (a0 - 0.4).abs() > 1e-3 { 0.4 } else { 0.6 };
    ok(iface.name(), B, &["set-gob", &new.to_string()]);
    assert!(
        (g_ob(iface.name(), B) - new).abs() < 1e-6,
        "node {B} took the write"
    );
    assert_eq!(g_ob(iface.name(), A), a0, "node {A} did not");

    ok(iface.name(), A, &["mode", "pid"]);
    assert_eq!(ok(iface.name(), A, &["info"])["mode"], "pid");
    assert_eq!(
        ok(iface.name(), B, &["info"])["mode"],
        "cdob",
        "node {B} kept its mode"
    );

    // Nobody is node 130: host-tool says so with its "silent" status (5).
    let (code, json) = ask(iface.name(), 130, &["get", "g_ob"]);
    assert_eq!(code, Some(5), "{json}");
    assert_eq!(json["error"], "silent", "{json}");

    for sim in [sim_a, sim_b] {
        let summary = sim.stop(Duration::from_secs(60));
        assert_eq!(summary["touchdowns"], 0, "{summary}");
    }
}
