//! The guard's sequence over real vcan (docs/tuning.md, "Verified against the simulated pump"):
//! the host-tool binary against `vcan-sim run --scenario minus100um_0.4A`, which starts at the
//! centre and ramps the setpoint to −0.1 mm. `tune --set g_ob=0` is refused by host-tool's
//! check naming `minus100um_0.4A`, the same as a plain `set` by the node's guard, a switch to
//! the conventional DOB by both; `tune --force --watch 2` is applied, the node rolls it back
//! before any touchdown (exit status 8), and `audit` shows the refusals and the rollback.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Output;
use std::time::{Duration, Instant};

use common::{Sim, get_number, host_tool, host_tool_ok, scratch};
use vcan_tests::vcan;

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// `out` exited with `code` and said each of `needles`.
fn assert_says(out: &Output, code: i32, needles: &[&str]) {
    let t = text(out);
    eprintln!("{t}");
    assert_eq!(out.status.code(), Some(code), "{t}");
    for n in needles {
        assert!(t.contains(n), "`{n}` missing: {t}");
    }
}

#[test]
fn a_destabilising_change_is_refused_then_forced_and_rolled_back_over_vcan() {
    let iface = vcan("amb-guard");
    let dir = scratch("guard");
    let sim = Sim::start(iface.name(), &dir, 60.0, &["--scenario", "minus100um_0.4A"]);
    let i = iface.name();
    let log = dir.join("audit.jsonl");
    let log = log.to_str().unwrap();

    // The ramp ends 0.15 s (simulated) after the start; wait for the setpoint and a settled
    // rotor at −0.1 mm, no fault.
    let start = Instant::now();
    while (get_number(i, "z_ref") + 1e-4).abs() > 1e-9 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no ramp to −0.1 mm"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(get_number(i, "faults"), 0.0, "levitating without a fault");
    let out = host_tool_ok(i, &["get", "mode", "bearing_state"]);
    assert!(out.contains("cdob") && out.contains("levitating"), "{out}");

    let tune = |extra: &[&str]| {
        let mut args = vec!["tune", "--set", "g_ob=0", "--audit-log", log];
        args.extend_from_slice(extra);
        host_tool(i, &args)
    };
    assert_says(
        &tune(&["--watch", "2"]),
        3,
        &[
            "host-tool's check refused",
            "plant minus100um_0.4A",
            "margin -",
        ],
    );
    assert_says(
        &host_tool(i, &["set", "g_ob=0"]),
        3,
        &[
            "node 128's guard refused",
            "unstable on plant minus100um_0.4A",
        ],
    );
    assert_says(
        &host_tool(i, &["mode", "dob", "--audit-log", log]),
        3,
        &["host-tool's check refused", "plant minus100um_0.4A"],
    );
    assert!(
        (get_number(i, "g_ob") - 0.7).abs() < 1e-6,
        "nothing changed"
    );

    assert_says(
        &tune(&["--force", "--watch", "2"]),
        8,
        &["rolled back", "vibration"],
    );
    assert!(
        (get_number(i, "g_ob") - 0.7).abs() < 1e-6,
        "the set before is back"
    );

    let audit = host_tool_ok(i, &["--json", "audit"]);
    eprintln!("{audit}");
    let v: serde_json::Value = serde_json::from_str(audit.trim()).expect("audit --json");
    let outcomes: Vec<&str> = v["records"]
        .as_array()
        .expect("records")
        .iter()
        .map(|r| r["outcome"].as_str().unwrap())
        .collect();
    assert_eq!(outcomes, ["rolled_back_vibration", "refused"], "{audit}");
    let rolled = &v["records"][0];
    assert!(rolled["ratio"].as_f64().unwrap() > 2.0, "{audit}");
    assert!(
        rolled["verdict"]
            .as_str()
            .unwrap()
            .contains("minus100um_0.4A"),
        "{audit}"
    );

    let local = std::fs::read_to_string(log).expect("host-tool's local audit log");
    let outcomes: Vec<String> = local
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["outcome"].as_str().unwrap().to_owned()
        })
        .collect();
    assert_eq!(
        outcomes,
        [
            "refused_by_host_check",
            "refused_by_host_check",
            "rolled_back_vibration"
        ]
    );

    let summary = sim.stop(Duration::from_secs(30));
    eprintln!("{summary}");
    assert_eq!(summary["touchdowns"], 0, "no touchdown: {summary}");
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
}
