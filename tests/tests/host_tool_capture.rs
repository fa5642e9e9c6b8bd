//! `host-tool capture` against a running `vcan-sim run` with droplet impacts: a capture
//! triggered on |d_hat| comes over real SocketCAN (ISO-TP, about 129 multi-frame reads while the loop
//! runs) with its pre-trigger part, contiguous steps and the trigger where it belongs, and
//! `host-tool plot` draws it; bad triggers and pre-trigger shares are refused before the bus.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::time::Duration;

use common::{Sim, host_tool, host_tool_ok, scratch};
use vcan_tests::vcan;

const LEVEL_V: f64 = 0.025;

#[test]
fn a_capture_on_d_hat_has_its_pre_trigger_part_and_plots() {
    let iface = vcan("amb-ht-cap");
    let dir = scratch("capture");
    // droplets: 4 a second, median peak 8 N on the rotor
    let sim = Sim::start(iface.name(), &dir, 60.0, &["--impacts", "4,8"]);
    std::thread::sleep(Duration::from_millis(500));
    let csv = dir.join("cap.csv");
    let out = host_tool_ok(
        iface.name(),
        &[
            "capture",
            "--trigger",
            &format!("d_hat>{LEVEL_V}"),
            "--pre",
            "20%",
            "-o",
            csv.to_str().unwrap(),
            "--wait",
            "30",
        ],
    );
    assert!(
        out.contains("2048 steps") && out.contains("409 before the trigger"),
        "{out}"
    );

    let text = std::fs::read_to_string(&csv).expect("CSV written");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2048);
    let steps: Vec<u64> = rows
        .iter()
        .map(|r| r[col("step")].parse().unwrap())
        .collect();
    assert!(
        steps.windows(2).all(|w| w[1] == w[0] + 1),
        "every step, none lost"
    );
    let d_hat: Vec<f64> = rows
        .iter()
        .map(|r| r[col("d_hat_V")].parse().unwrap())
        .collect();
    let pre = rows.iter().filter(|r| r[col("part")] == "pre").count();
    assert_eq!(pre, 409);
    assert!(
        d_hat[pre].abs() > LEVEL_V,
        "the trigger step: {}",
        d_hat[pre]
    );
    assert!(d_hat[..pre].iter().all(|d| d.abs() <= LEVEL_V));
    let t0: f64 = rows[pre][col("trigger_time_s")].parse().unwrap();
    assert_eq!(t0, 0.0);

    let svg = dir.join("cap.svg");
    let out = host_tool_ok(
        iface.name(),
        &["plot", csv.to_str().unwrap(), "-o", svg.to_str().unwrap()],
    );
    assert!(out.contains("2048 samples"), "{out}");
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<polyline"));

    for (flag, bad) in [
        ("--trigger", "d_hat>5"),
        ("--trigger", "i>1"),
        ("--pre", "120%"),
    ] {
        let out = host_tool(iface.name(), &["capture", flag, bad, "-o", "unused.csv"]);
        assert_eq!(out.status.code(), Some(2), "{flag} {bad}");
        assert!(!std::path::Path::new("unused.csv").exists());
    }

    let summary = sim.stop(Duration::from_secs(60));
    assert_eq!(summary["touchdowns"], 0, "rotor touched down: {summary}");
}
