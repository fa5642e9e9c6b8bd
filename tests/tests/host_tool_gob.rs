//! `host-tool set-gob` against a running `vcan-sim run`: the write succeeds and reads back,
//! the fused estimate in the telemetry follows the new gain (d_hat = g_ob d1 + (1 - g_ob) d2,
//! eq. 8), and out-of-range or non-finite values are refused with the range and change nothing.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{Sim, get_number, host_tool, host_tool_ok, scratch};
use vcan_tests::vcan;

/// `host-tool log` for 1 s into `dir/NAME.csv` (and `NAME.log`); the CSV's path.
fn log_one_second(iface: &str, dir: &Path, name: &str) -> PathBuf {
    let csv = dir.join(format!("{name}.csv"));
    let dump = dir.join(format!("{name}.log"));
    host_tool_ok(
        iface,
        &[
            "log",
            "--duration",
            "1",
            "--csv",
            csv.to_str().unwrap(),
            "--candump",
            dump.to_str().unwrap(),
        ],
    );
    csv
}

/// Rows of a host-tool CSV as (header, rows of fields).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("CSV written");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("CSV header")
        .split(',')
        .map(str::to_owned)
        .collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect(),
    )
}

/// Largest |d_hat - (g d1 + (1 - g) d2)| over the rows, and the largest |d1 - d2|.
fn fusion_error(path: &Path, g: f64) -> (f64, f64, usize) {
    let (header, rows) = read_csv(path);
    let col = |n: &str| {
        header
            .iter()
            .position(|h| h == n)
            .unwrap_or_else(|| panic!("column {n} in {header:?}"))
    };
    let (c1, c2, ch) = (col("d1_V"), col("d2_V"), col("d_hat_V"));
    let (mut worst, mut spread, mut n) = (0.0f64, 0.0f64, 0);
    for r in rows {
        let (Ok(d1), Ok(d2), Ok(dh)) = (
            r[c1].parse::<f64>(),
            r[c2].parse::<f64>(),
            r[ch].parse::<f64>(),
        ) else {
            continue;
        };
        worst = worst.max((dh - (g * d1 + (1.0 - g) * d2)).abs());
        spread = spread.max((d1 - d2).abs());
        n += 1;
    }
    (worst, spread, n)
}

#[test]
fn set_gob_reads_back_shows_in_telemetry_and_refuses_bad_values() {
    let iface = vcan("amb-ht-gob");
    let dir = scratch("gob");
    // A 50 Hz disturbance at the amplifier (0.1 V) makes both observers' estimates move.
    let sim = Sim::start(iface.name(), &dir, 30.0, &["--sine", "0.1,50"]);

    // Start from another gain than the factory 0.7, so the change to 0.7 is observable.
    host_tool_ok(iface.name(), &["set-gob", "0.2"]);
    let before = log_one_second(iface.name(), &dir, "before");

    let out = host_tool_ok(iface.name(), &["set-gob", "0.7"]);
    assert!(out.contains("g_ob = 0.7"), "set-gob output: {out}");
    assert!((get_number(iface.name(), "g_ob") - 0.7).abs() < 1e-6);

    let after = log_one_second(iface.name(), &dir, "after");

    // The telemetry shows the new gain: d_hat is the 0.7/0.3 blend after, the 0.2/0.8 before.
    // Each of d1, d2, d_hat is sent to within half a code (0.5 mV): the blend holds to 1 mV.
    let tol = 1.0e-3 * 1.000_1;
    let (err_before, spread, n) = fusion_error(&before, 0.2);
    assert!(n > 20, "only {n} samples logged before");
    assert!(
        spread > 10.0 * tol,
        "d1 and d2 too close ({spread}) to tell gains apart"
    );
    assert!(
        err_before < tol,
        "before: d_hat is not 0.2 d1 + 0.8 d2 (error {err_before})"
    );
    let (err_after, _, n) = fusion_error(&after, 0.7);
    assert!(n > 20, "only {n} samples logged after");
    assert!(
        err_after < tol,
        "after: d_hat is not 0.7 d1 + 0.3 d2 (error {err_after})"
    );
    let (err_old_gain, _, _) = fusion_error(&after, 0.2);
    assert!(
        err_old_gain > 3.0 * tol,
        "after the write d_hat still fits g_ob = 0.2"
    );

    for bad in ["1.5", "nan", "-0.1", "inf"] {
        let out = host_tool(iface.name(), &["set-gob", bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(3),
            "set-gob {bad}: exit {} ({err})",
            out.status
        );
        assert!(
            err.contains("0 ..= 1"),
            "set-gob {bad}: the message names the range: {err}"
        );
    }
    let json = host_tool(iface.name(), &["--json", "set-gob", "1.5"]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("JSON error report");
    assert_eq!(v["error"], "out_of_range");
    assert!(
        (get_number(iface.name(), "g_ob") - 0.7).abs() < 1e-6,
        "a refused write changed g_ob"
    );

    // A value the node itself must refuse: bypass host-tool's check via the raw set command
    // with a parameter that is read-only.
    let out = host_tool(iface.name(), &["set", "uptime_s", "5"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "rotor touched down: {summary}");
}
