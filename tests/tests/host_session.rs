//! The host session over real vcan, against `vcan-sim run`: a one-shot `host-tool set` arms no
//! comm timeout (with `comm_fallback` on, the write stays in force), a `monitor` killed with
//! SIGKILL leaves its session to expire (comm timeout and fallback after the documented
//! timeout, and its telemetry stops), and a node powered up with the defaults sends its
//! heartbeat and nothing else (counted in a `candump` capture, can-utils as the peer).
//!
//! Wire facts are written out here, independently of `proto` (docs/protocol.md): state byte
//! bits 0-1 the mode (0 pid, 2 cdob), bit 2 comm timeout, bit 3 fallback, bit 7 session open;
//! fault events `0x14FFA1nn`, telemetry `0x1CFFBcnn`.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::time::{Duration, Instant};

use common::{
    FLAG_COMM_TIMEOUT, HEARTBEAT_ID, NODE, Sim, get_number, host_tool_command, host_tool_ok,
    next_frame, scratch, socket, socket_for,
};
use socketcan::{EmbeddedFrame, Id, Socket};
use vcan_tests::{Background, LogLine, TestClock, candump_log, run, vcan};

const FLAG_FALLBACK: u8 = 1 << 3;
const FLAG_SESSION: u8 = 1 << 7;
const FAULT_EVENT_ID: u32 = 0x14FF_A100 | NODE as u32;
/// J1939 DM1 (active DTCs), once a second, empty while none is (docs/diagnostics.md).
const DM1_ID: u32 = 0x18FE_CA00 | NODE as u32;
const EMPTY_DM1: [u8; 8] = [0x00, 0xFF, 0x00, 0x00, 0x00, 0x00, 0xFF, 0xFF];
/// The documented keep-alive period at the default 1 s timeout.
const KEEPALIVE_S: f64 = 0.25;

fn is_telemetry(id: u32) -> bool {
    id & 0x1FFF_F0FF == 0x1CFF_B000 | NODE as u32
}

/// The next heartbeat's state byte.
fn next_state(sock: &socketcan::CanSocket) -> u8 {
    let hb = next_frame(sock, HEARTBEAT_ID, Duration::from_secs(5)).expect("heartbeats continue");
    assert_eq!(hb.len(), 8, "heartbeat is 8 bytes");
    hb[1]
}

#[test]
fn a_one_shot_set_stays_set_with_fallback_on_and_raises_no_comm_timeout() {
    let iface = vcan("amb-sess-set");
    let dir = scratch("sess-set");
    let sim = Sim::start(iface.name(), &dir, 60.0, &[]);
    host_tool_ok(iface.name(), &["set", "comm_fallback", "true"]);
    host_tool_ok(iface.name(), &["set", "kp", "2100"]);
    let hb = socket_for(iface.name(), HEARTBEAT_ID);
    let events = socket_for(iface.name(), FAULT_EVENT_ID);
    // 5 s of heartbeats after the last request (five times the default 1 s timeout).
    let start = Instant::now();
    let mut seen = 0;
    while start.elapsed() < Duration::from_secs(5) {
        let state = next_state(&hb);
        assert_eq!(
            state & (FLAG_COMM_TIMEOUT | FLAG_FALLBACK | FLAG_SESSION),
            0,
            "heartbeat state 0x{state:02X} {:.1} s after a one-shot set",
            start.elapsed().as_secs_f64()
        );
        assert_eq!(state & 0b11, 2, "still cdob, no fallback to pid");
        seen += 1;
    }
    assert!(seen >= 30, "only {seen} heartbeats in 5 s");
    assert!(
        events.read_frame().is_err(),
        "a fault event was sent after a one-shot set"
    );
    assert!(
        (get_number(iface.name(), "kp") - 2100.0).abs() < 1e-3,
        "kp stays set"
    );
    assert_eq!(get_number(iface.name(), "comm_timeouts"), 0.0);
    let summary = sim.stop(Duration::from_secs(60));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}

#[test]
fn a_killed_monitor_session_raises_comm_timeout_and_the_fallback() {
    let iface = vcan("amb-sess-kill");
    let dir = scratch("sess-kill");
    let sim = Sim::start(iface.name(), &dir, 60.0, &[]);
    host_tool_ok(iface.name(), &["set", "comm_fallback", "true"]);
    host_tool_ok(iface.name(), &["set", "kp", "2100"]);
    let timeout_s = get_number(iface.name(), "comm_timeout_ms") / 1000.0;
    assert_eq!(timeout_s, 1.0, "the documented default");
    let default_kp = 2050.0; // docs/protocol.md, the catalogue's default

    let watch = socket(iface.name());
    let mut monitor = Background::spawn(&mut host_tool_command(
        iface.name(),
        &["--json", "monitor", "--duration", "600"],
    ));
    // The session is open and its telemetry streams.
    let start = Instant::now();
    let (mut open, mut telemetry) = (false, 0);
    while !(open && telemetry > 10) {
        assert!(
            start.elapsed() < Duration::from_secs(60) && monitor.try_status().is_none(),
            "monitor opened no streaming session: {}",
            monitor.stderr_so_far()
        );
        if let Ok(f) = watch.read_frame()
            && let Id::Extended(id) = f.id()
        {
            let id = id.as_raw();
            open |= id == HEARTBEAT_ID && f.data()[1] & FLAG_SESSION != 0;
            telemetry += usize::from(is_telemetry(id));
        }
    }
    // A second host is refused while the monitor holds the session (exit 3, with the reason).
    let second = run(
        &mut host_tool_command(iface.name(), &["monitor", "--duration", "1"]),
        Duration::from_secs(120),
    );
    assert_eq!(second.status.code(), Some(3), "a second session is refused");
    let why = String::from_utf8_lossy(&second.stderr);
    assert!(why.contains("another host holds"), "{why}");

    let out = monitor.kill();
    assert!(!out.status.success(), "the monitor was killed");
    let killed = Instant::now();
    let hb = socket_for(iface.name(), HEARTBEAT_ID);
    let state = loop {
        let state = next_state(&hb);
        if state & FLAG_COMM_TIMEOUT != 0 {
            break state;
        }
        assert!(
            killed.elapsed() < Duration::from_secs_f64(timeout_s + 15.0),
            "no comm timeout {timeout_s} s after the monitor was killed"
        );
    };
    let after = killed.elapsed().as_secs_f64();
    // Its last keep-alive left at most one period before the kill: the timeout cannot fire
    // before `timeout - period`; with the loop's schedule trusted, it fires within a heartbeat
    // period (and slack) after `timeout`.
    assert!(
        after >= timeout_s - 2.0 * KEEPALIVE_S,
        "comm timeout {after:.2} s after the kill, before the {timeout_s} s timeout"
    );
    let clock = TestClock::detect();
    if clock.schedule_is_isolated() || clock == TestClock::Native {
        assert!(
            after <= timeout_s + 0.5,
            "comm timeout only {after:.2} s after the kill ({clock:?} clock)"
        );
    }
    assert_ne!(state & FLAG_FALLBACK, 0, "fallback on: state 0x{state:02X}");
    assert_eq!(state & 0b11, 0, "the safe baseline is pid");
    assert_eq!(state & FLAG_SESSION, 0, "the session ended");
    // The session's telemetry ended with it: a quiet bus but for heartbeats and events.
    let quiet = socket(iface.name());
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(1) {
        if let Ok(f) = quiet.read_frame()
            && let Id::Extended(id) = f.id()
        {
            assert!(
                !is_telemetry(id.as_raw()),
                "telemetry after the session ended"
            );
        }
    }
    assert_eq!(get_number(iface.name(), "kp"), default_kp, "baseline gains");
    assert_eq!(get_number(iface.name(), "comm_timeouts"), 1.0);
    let _ = writeln!(
        std::io::stdout().lock(),
        "session: comm timeout {after:.2} s after SIGKILL (timeout {timeout_s} s, {clock:?} clock)"
    );
    let summary = sim.stop(Duration::from_secs(60));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}

#[test]
fn power_up_with_defaults_sends_only_the_heartbeat() {
    let iface = vcan("amb-sess-quiet");
    let dir = scratch("sess-quiet");
    let sim = Sim::start(iface.name(), &dir, 60.0, &[]);
    let dump = candump_log(iface.name(), None, &[]);
    let capture = Duration::from_secs(3);
    std::thread::sleep(capture);
    let out = dump.terminate(Duration::from_secs(20));
    let text = String::from_utf8_lossy(&out.stdout);
    let frames = LogLine::parse_all(&text).expect("candump -L lines");
    let heartbeats = frames
        .iter()
        .filter(|l| l.frame.extended && l.frame.id == HEARTBEAT_ID)
        .count();
    let dm1: Vec<_> = frames
        .iter()
        .filter(|l| l.frame.extended && l.frame.id == DM1_ID)
        .collect();
    assert!(dm1.iter().all(|l| l.frame.data == EMPTY_DM1), "{text}");
    assert!(
        (heartbeats / 10).abs_diff(dm1.len()) <= 1,
        "one DM1 per 10 heartbeats: {text}"
    );
    assert_eq!(
        heartbeats + dm1.len(),
        frames.len(),
        "frames other than the heartbeat and the empty DM1 at power-up: {text}"
    );
    // 10 per second at the default 100 ms (give or take the capture's edges).
    assert!(
        (25..=32).contains(&heartbeats),
        "{heartbeats} heartbeats in 3 s"
    );
    // The bus load that is: 8-byte extended frames, 160 bits each with worst-case stuffing.
    let load = heartbeats as f64 * 160.0 / capture.as_secs_f64() / 500e3;
    let _ = writeln!(
        std::io::stdout().lock(),
        "power-up: {} frames in {} s, heartbeats: {:.2} % of 500 kbit/s worst case",
        frames.len(),
        capture.as_secs(),
        load * 100.0
    );
    let summary = sim.stop(Duration::from_secs(60));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
