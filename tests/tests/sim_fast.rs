//! `vcan-sim run --fast`: unpaced, the loop runs as fast as the CPU allows, still levitating,
//! with its CAN node serving the host at the sped-up rate; SIGTERM ends it with its summary.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::time::Duration;

use common::{Sim, get_number, host_tool_ok, next_z, scratch, socket, stream_without_session};
use vcan_tests::{TestClock, vcan};

/// A limit on simulated time that the test never reaches: it stops the run itself.
const SIM_SECONDS_LIMIT: f64 = 1e6;

#[test]
fn fast_run_is_unpaced_levitates_and_serves_the_host() {
    let iface = vcan("amb-sim-fast");
    let dir = scratch("fast");
    let sim = Sim::start(iface.name(), &dir, SIM_SECONDS_LIMIT, &["--fast"]);
    stream_without_session(iface.name());

    // The node answers and takes a write while the loop runs unpaced, and the rotor stays up
    // after it (the watcher opens after the write, so it reads fresh telemetry).
    let g0 = get_number(iface.name(), "g_ob");
    let g1 = if (g0 - 0.5).abs() > 1e-3 { 0.5 } else { 0.6 };
    host_tool_ok(iface.name(), &["set-gob", &g1.to_string()]);
    assert!((get_number(iface.name(), "g_ob") - g1).abs() < 1e-6);
    let watch = socket(iface.name());
    assert!(next_z(&watch).abs() < 10e-6, "levitating while unpaced");

    let summary = sim.stop(Duration::from_secs(60));
    let (sim_s, wall_s) = (
        summary["sim_s"].as_f64().unwrap(),
        summary["wall_s"].as_f64().unwrap(),
    );
    assert!(
        sim_s < SIM_SECONDS_LIMIT,
        "stopped by the signal: {summary}"
    );
    assert_eq!(
        summary["steps"].as_u64().unwrap(),
        (sim_s / 1e-4).round() as u64,
        "one 100 us step per simulated period: {summary}"
    );
    assert_eq!(summary["touchdowns"], 0, "{summary}");
    assert!(
        summary["max_abs_z_m"].as_f64().unwrap() < 10e-6,
        "{summary}"
    );
    // Unpaced: the loop never waits for a deadline (lateness is not measured unpaced, so
    // `late` and `reanchors` are zero by construction and say nothing)...
    assert_eq!(summary["pace"]["sleeps"], 0, "{summary}");
    assert_eq!(summary["mode"], "cdob", "{summary}");

    // ... and so it runs ahead of real time where the CPU allows: by how much depends on the
    // machine (reported), that it does is required where the clock times work faithfully (a
    // loop that slept to the wall clock would simulate at most its wall time).
    let clock = TestClock::detect();
    let _ = writeln!(
        std::io::stdout().lock(),
        "fast ({clock:?} clock): {sim_s:.1} s simulated in {wall_s:.2} s, {:.1} x real time",
        sim_s / wall_s
    );
    if clock.asserts_work("fast: an unpaced run is faster than real time") {
        assert!(
            sim_s > wall_s,
            "unpaced, {sim_s:.2} s simulated took {wall_s:.2} s: {summary}"
        );
    }
}
