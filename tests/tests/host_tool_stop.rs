//! Stopping the host mid-session: a logger killed with SIGKILL keeps what it wrote (every
//! sample but those of its last ~0.1 s), and the node keeps levitating on the last parameters
//! with the comm-timeout flag in its heartbeat once the logger's session expired.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use common::{
    FLAG_COMM_TIMEOUT, HEARTBEAT_ID, Sim, get_number, host_tool_command, host_tool_ok, next_frame,
    next_z, scratch, socket, stream_without_session,
};
use proto::telemetry::LOOP_RATE_HZ;
use vcan_tests::{Background, TestClock, vcan};

/// How often host-tool's `log` flushes its files at the latest (docs/performance.md).
const FLUSH_PERIOD_S: f64 = 0.1;

/// A row of `host-tool log`'s CSV: its receive time and sample counter.
struct Row {
    host_time_s: f64,
    counter: u64,
}

/// The complete rows of a CSV a logger wrote (a killed writer may leave half a line last).
fn kept_rows(csv: &Path) -> Vec<Row> {
    let text = std::fs::read_to_string(csv).unwrap_or_default();
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut lines = complete.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let header: Vec<&str> = header.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (time, counter) = (col("host_time_s"), col("counter"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Row {
                host_time_s: f[time].parse().expect("host_time_s"),
                counter: f[counter].parse().expect("counter"),
            }
        })
        .collect()
}

#[test]
fn node_keeps_levitating_and_flags_comm_timeout_when_the_host_stops() {
    let iface = vcan("amb-ht-stop");
    let dir = scratch("stop");
    let sim = Sim::start(iface.name(), &dir, 25.0, &[]);
    let sock = socket(iface.name());

    // A write, then a logger (it holds a host session) that is killed mid-run. The node
    // streams without a session too, so the rotor can be watched once the logger is gone.
    stream_without_session(iface.name());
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
    while kept_rows(&csv).len() < 20 {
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
    // Kill at a moment that has nothing to do with the logger's flushes (right after rows
    // appear is right after a flush, when a logger that flushed far too rarely would still
    // look complete).
    std::thread::sleep(Duration::from_millis(550));
    let killed_at = SystemTime::now();
    let out = logger.kill();
    assert!(!out.status.success(), "the logger was killed");
    let kept = kept_rows(&csv);
    assert!(
        kept.len() >= 20,
        "a killed logger keeps its rows ({})",
        kept.len()
    );
    let log_lines = std::fs::read_to_string(dir.join("killed.log"))
        .unwrap()
        .lines()
        .count();
    assert!(
        log_lines >= kept.len(),
        "a killed logger keeps its candump lines ({log_lines})"
    );
    // What docs/performance.md claims: the logger flushes at least every 100 ms, so a killed
    // one keeps every sample but those of its last ~0.1 s. No sample is missing in between...
    let decimation = get_number(iface.name(), "telemetry_decimation") as u64;
    for w in kept.windows(2) {
        assert_eq!(
            w[1].counter - w[0].counter,
            decimation,
            "a killed logger lost samples between counters {} and {}",
            w[0].counter,
            w[1].counter
        );
    }
    // ... and, from the kill time and the rate, only the last 0.1 s are (at most) lost: 100 ms
    // of samples, plus 2 for one in flight and the flush check that follows a sample. The
    // rows' times are the kernel's receive times (bus time), so this holds only where the
    // simulator keeps its schedule (the VM's instruction-counted clock).
    let rate = f64::from(LOOP_RATE_HZ) / decimation as f64;
    let bus_s = |t: SystemTime| t.duration_since(UNIX_EPOCH).unwrap().as_secs_f64();
    let (first, last) = (kept[0].host_time_s, kept[kept.len() - 1].host_time_s);
    let logged_s = bus_s(killed_at) - first;
    let expected = (logged_s * rate).floor() + 1.0;
    let may_lose = FLUSH_PERIOD_S * rate + 2.0;
    let _ = writeln!(
        std::io::stdout().lock(),
        "stop: killed logger kept {} rows of {expected:.0} in {logged_s:.2} s at {rate:.0} samples/s; newest {:.0} ms before the kill",
        kept.len(),
        (bus_s(killed_at) - last) * 1e3
    );
    if TestClock::detect().asserts_schedule("stop: a killed logger keeps all but its last 0.1 s") {
        assert!(
            kept.len() as f64 >= expected - may_lose,
            "a killed logger kept {} of the {expected:.0} samples in the {logged_s:.2} s before the kill at {rate} samples/s: more than the last 0.1 s ({may_lose:.0} samples) lost",
            kept.len()
        );
    }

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
    assert_eq!(
        flagged[0],
        proto::PROTOCOL_VERSION,
        "the protocol version in the heartbeat"
    );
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
