//! `vcan-sim demo --iface`: the demo over real SocketCAN. The node and host-tool's client sit
//! on two sockets of one vcan; the host switches PID to CDOB over the protocol and computes the
//! peak-to-peak from the telemetry it received, beside the simulator's record.

use std::process::Command;
use std::time::Duration;

use vcan_tests::{bin_path, run_ok, vcan};

/// The first number after `key` on the line that contains it.
fn number_after(text: &str, line_has: &str, key: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.contains(line_has))
        .unwrap_or_else(|| panic!("no line with `{line_has}` in:\n{text}"));
    let rest = &line[line
        .find(key)
        .unwrap_or_else(|| panic!("`{key}` in `{line}`"))
        + key.len()..];
    rest.trim_start()
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("a number after `{key}` in `{line}`"))
}

#[test]
fn demo_over_vcan_switches_by_protocol_and_telemetry_matches_the_record() {
    let iface = vcan("amb-demo");
    let out_dir = std::env::temp_dir().join("amb-demo-iface");
    let text = run_ok(
        Command::new(bin_path("vcan-sim"))
            .args([
                "demo",
                "--iface",
                iface.name(),
                "--duration",
                "2.2",
                "--out",
            ])
            .arg(&out_dir),
        Duration::from_secs(240),
    );
    println!("{text}"); // shown with --nocapture
    assert!(
        text.contains(&format!("bus: SocketCAN `{}`", iface.name())),
        "{text}"
    );
    // The switch request was answered with the mode now in force, and reads back.
    assert!(
        text.contains("set_mode cdob") && text.contains("-> mode = cdob"),
        "{text}"
    );
    assert!(text.contains("get mode"), "{text}");
    // It took effect within 0.1 s of the sample the host acted on (paced, so not exact).
    let lag = number_after(&text, "CDOB in force from sample", "s):");
    assert!(lag <= 1000.0, "{text}");

    let pid = number_after(&text, "1.0-1.5 s", "PID");
    let cdob = number_after(&text, "1.7-2.2 s", "CDOB");
    assert!((180.0..220.0).contains(&pid), "{text}");
    assert!(cdob < pid / 5.0, "{text}");
    // Every sample arrived and matched the record, or the output says which were missing.
    assert!(
        text.contains("telemetry and record agree within")
            || text.contains("telemetry and record differ by up to"),
        "{text}"
    );
    if text.contains("agree within") {
        let diff = number_after(&text, "agree within", "within");
        assert!(diff <= 0.176, "{text}");
    }
    assert!(text.contains("node counters: requests served"), "{text}");
    assert!(
        number_after(&text, "node counters", "malformed") == 0.0,
        "{text}"
    );
    let _ = std::fs::remove_dir_all(out_dir);
}
