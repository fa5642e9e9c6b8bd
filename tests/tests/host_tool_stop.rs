//! Stopping the host mid-session: a logger killed with SIGKILL keeps what it wrote, and the
//! node keeps levitating on the last parameters with the comm-timeout flag in its heartbeat.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use common::{
    FLAG_COMM_TIMEOUT, HEARTBEAT_ID, Sim, get_number, host_tool_command, host_tool_ok, next_frame,
    next_z, scratch, socket,
};
use vcan_tests::{Background, vcan};

#[test]
fn node_keeps_levitating_and_flags_comm_timeout_when_the_host_stops() {
    let iface = vcan("amb-ht-stop");
    let dir = scratch("stop");
    let sim = Sim::start(iface.name(), &dir, 25.0, &[]);
    let sock = socket(iface.name());

    // A session: a write, then a logger that is killed mid-run.
    host_tool_ok(iface.name(), &["set-gob", "0.6"]);
    let timeout_ms = get_number(iface.name(), "comm_timeout_ms");
    assert!(timeout_ms > 0.0, "comm timeout is enabled by default");
    let csv = dir.join("killed.csv");
    let killed_log = dir.join("killed.log");
    let mut logger = Background::spawn(&mut host_tool_command(
        iface.name(),
        &[
            "log",
            "--csv",
            csv.to_str().unwrap(),
            "--candump",
            killed_log.to_str().unwrap(),
        ],
    ));
    let start = Instant::now();
    let rows = || {
        std::fs::read_to_string(&csv)
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    while rows() < 20 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "logger wrote no rows: {}",
            logger.stderr_so_far()
        );
        assert!(
            logger.try_status().is_none(),
            "logger ended: {}",
            logger.stderr_so_far()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = logger.kill();
    assert!(!out.status.success(), "the logger was killed");
    let kept = rows();
    assert!(kept >= 20, "a killed logger keeps its rows ({kept})");
    let log_lines = std::fs::read_to_string(dir.join("killed.log"))
        .unwrap()
        .lines()
        .count();
    assert!(
        log_lines >= kept,
        "a killed logger keeps its candump lines ({log_lines})"
    );

    // No host now. Within the comm timeout (plus emulation slack) the heartbeat shows the flag.
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_ms / 1000.0 + 15.0);
    let flagged = loop {
        let hb =
            next_frame(&sock, HEARTBEAT_ID, Duration::from_secs(5)).expect("heartbeats continue");
        assert_eq!(hb.len(), 8);
        if hb[1] & FLAG_COMM_TIMEOUT != 0 {
            break hb;
        }
        assert!(
            Instant::now() < deadline,
            "no comm-timeout flag {timeout_ms} ms after the host stopped"
        );
    };
    assert_eq!(flagged[0], 1, "protocol version 1 in the heartbeat");
    // Still levitating, in the mode it had (cdob: 2 in the state's low bits).
    assert_eq!(flagged[1] & 0b11, 2, "mode unchanged after the host left");
    for _ in 0..20 {
        let z = next_z(&sock);
        assert!(
            z.abs() < 50e-6,
            "displacement {} um after the host left",
            z * 1e6
        );
    }
    // The last valid parameters stay in force.
    assert!((get_number(iface.name(), "g_ob") - 0.6).abs() < 1e-6);

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
