//! Injected faults over real vcan (docs/faults.md): `vcan-sim run --inject` with host-tool
//! watching. A reboot while levitating: host-tool's `monitor` sees the heartbeat stop and the
//! uptime start again, the node comes back with its stored set and levitates again without
//! touching the other side. Frame loss: host-tool's retries get every answer and `monitor`
//! counts the telemetry it lost.

mod host_tool_common;

use std::process::Command;
use std::time::{Duration, Instant};

use host_tool_common::{Sim, get_number, host_tool, host_tool_command, host_tool_ok, scratch};
use vcan_tests::{Background, bin_path, vcan};

/// Re-levitation after the power is back, simulated s (docs/faults.md: 0.157 s measured).
const RELEVITATE_WITHIN_S: f64 = 0.25;

fn json_lines(out: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(out)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("monitor --json lines are JSON"))
        .collect()
}

fn wait_levitating(iface: &str) {
    let start = Instant::now();
    loop {
        let text = host_tool_ok(iface, &["--json", "get", "bearing_state"]);
        let v: serde_json::Value = serde_json::from_str(text.trim()).expect("JSON");
        if v["value"] == "levitating" {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "not levitating: {v}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_reboot_while_levitating_is_seen_by_host_tool_and_the_node_comes_back_with_its_set() {
    let iface = vcan("amb-reboot");
    let dir = scratch("reboot");
    // Power-up on the -0.3 mm side; the power cut comes at 10 s simulated (paced: about 10 s
    // of wall time, more when the emulated CPU falls behind).
    let sim = Sim::start(
        iface.name(),
        &dir,
        40.0,
        &["--start", "landed", "--inject", "reboot@10s+0.5s"],
    );
    wait_levitating(iface.name());
    host_tool_ok(iface.name(), &["set", "g_ob", "0.4"]);
    host_tool_ok(iface.name(), &["save"]);
    host_tool_ok(iface.name(), &["set", "tau_a", "0.0004"]); // not saved: lost in the reboot
    let info: serde_json::Value =
        serde_json::from_str(host_tool_ok(iface.name(), &["--json", "info"]).trim()).unwrap();
    let uptime = info["uptime_s"].as_u64().expect("uptime");
    assert!(
        uptime < 9,
        "the watch must start before the cut: uptime {uptime} s"
    );
    let monitor = Background::spawn(&mut host_tool_command(
        iface.name(),
        // Long enough for a loop that runs behind the wall clock under emulation.
        &["--json", "monitor", "--duration", "18"],
    ));
    let out = monitor.finish(Duration::from_secs(60));
    let lines = json_lines(&out.stdout);
    assert!(
        out.status.success(),
        "monitor rides through the reboot: {out:?}"
    );
    // The node went silent and came back with its uptime restarted. Heartbeats are 0.1 s
    // apart (the largest age monitor saw in a run without a cut: 0.098 s); the cut leaves a
    // gap of at least 0.5 s, and monitor samples the age every 0.2 s, so one sample falls in
    // the gap's last 0.2 s, where the age is at least 0.3 s.
    let silent = lines
        .iter()
        .filter_map(|l| l["heartbeat_age_s"].as_f64())
        .fold(0.0, f64::max);
    assert!(
        silent >= 0.25,
        "monitor saw no gap in the heartbeat: {silent} s"
    );
    let uptimes: Vec<u64> = lines
        .iter()
        .filter_map(|l| l["uptime_s"].as_u64())
        .collect();
    assert!(
        uptimes.windows(2).any(|w| w[1] + 3 < w[0]),
        "monitor saw no uptime restart: {uptimes:?}"
    );
    wait_levitating(iface.name());
    let (g_ob, tau_a) = (
        get_number(iface.name(), "g_ob"),
        get_number(iface.name(), "tau_a"),
    );
    assert!((g_ob - 0.4).abs() < 1e-6, "stored set back: g_ob {g_ob}");
    assert!(
        (tau_a - 0.0003).abs() < 1e-9,
        "unsaved change gone: tau_a {tau_a}"
    );
    let summary = sim.stop(Duration::from_secs(30));
    assert_eq!(summary["power"]["cuts"], 1, "{summary}");
    let back = summary["power"]["relevitated_after_s"]
        .as_f64()
        .expect("levitating again");
    assert!(
        back <= RELEVITATE_WITHIN_S,
        "re-levitation took {back} s: {summary}"
    );
    // It falls while dark onto the side it drifts to, and lifts off from there without
    // touching the other one.
    let counts = |c: &serde_json::Value| -> Vec<u64> {
        (0..2).map(|k| c[k].as_u64().expect("a count")).collect()
    };
    let cut = counts(&summary["power"]["contact_at_cut"]);
    let back = counts(&summary["power"]["contact_at_back"]);
    let end = counts(&summary["contact_steps"]);
    let fell = usize::from(back[1] - cut[1] > back[0] - cut[0]);
    assert!(
        back[fell] > cut[fell] + 100,
        "on the bearing while dark: {summary}"
    );
    assert_eq!(
        end[1 - fell],
        back[1 - fell],
        "touched the other side: {summary}"
    );
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
    assert!(
        summary["max_abs_z_m"].as_f64().unwrap() < 50e-6,
        "{summary}"
    );
}

#[test]
fn with_frame_loss_host_tool_retries_get_every_answer_and_monitor_counts_the_losses() {
    let iface = vcan("amb-loss");
    let dir = scratch("loss");
    let sim = Sim::start(
        iface.name(),
        &dir,
        600.0,
        &["--inject", "frame-loss@0:10%", "--inject-seed", "3"],
    );
    let mut resent = 0;
    for _ in 0..10 {
        let out = host_tool(iface.name(), &["--retries", "4", "--json", "get", "g_ob"]);
        assert!(out.status.success(), "{out:?}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        assert_eq!(v["name"], "g_ob", "{v}");
        // The resent count: in the JSON and, when any, on stderr.
        let n = v["resent"].as_u64().expect("a resent count");
        let note = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            note.contains(&format!("{n} request")),
            n > 0,
            "{n} resent, stderr: {note}"
        );
        resent += n;
    }
    assert!(resent > 0, "10 % frame loss and no request resent");
    // At host-tool's default answer timeout (0.5 s), not the tests' 3 s: a request waits that
    // long before its retry, and the node's comm timeout is 1 s (docs/host-tool.md). The
    // session's own setup (its telemetry settings, signed, five frames each) retried after
    // lost frames used to outlast it with no keep-alive sent, so the node ended the session
    // while it was being set up, and monitor spent its time reopening it (3 of 4 VM runs
    // showed nothing); the client now keeps the session alive between its attempts.
    let mut monitor = Command::new(bin_path("host-tool"));
    monitor.args([
        "--iface",
        iface.name(),
        "--timeout",
        "0.5",
        "--retries",
        "4",
    ]);
    monitor.args(["--json", "monitor", "--duration", "3"]);
    let out = Background::spawn(&mut monitor).finish(Duration::from_secs(60));
    assert!(out.status.success(), "{out:?}");
    let lines = json_lines(&out.stdout);
    let lost = lines
        .last()
        .and_then(|l| l["lost"].as_u64())
        .expect("a view");
    assert!(
        lost > 0,
        "monitor counted no telemetry loss: {lines:?}; stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = sim.stop(Duration::from_secs(30));
    let fb = &summary["fault_bus"];
    assert!(
        fb["rx_lost"].as_u64().unwrap() > 0 && fb["tx_lost"].as_u64().unwrap() > 0,
        "{summary}"
    );
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
}
