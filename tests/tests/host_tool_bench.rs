//! Bench: host-tool's log path keeps up, with no loss, with telemetry at the highest rate the
//! protocol allows on a 1 Mbit/s bus (all channels, the smallest decimation whose worst-case
//! load fits, from proto's calculator), measured over vcan. A generator stands in for the node
//! so the rate is exact (required: the generator must reach it); host-tool logs listen-only.
//! Prints frames/s and loss; also tries 2x and 4x that rate to show the headroom (reported,
//! not required).

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{NODE, scratch};
use proto::telemetry::{ChannelMask, LOOP_RATE_HZ, bus_load, min_decimation};
use socketcan::{CanDataFrame, CanFrame, EmbeddedFrame, ExtendedId, Socket};
use vcan_tests::{Background, TestClock, bin_path, vcan, wait_for_receivers};

/// Prints past libtest's output capture, so the figures show for a passing test too.
fn report(line: String) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

struct Result {
    sent: u64,
    logged: u64,
    lost: u64,
    dropped: u64,
    fps: f64,
    /// The frame rate the generator was asked for.
    asked_fps: f64,
}

/// Packs `(value, first bit, width)` fields into an 8-byte frame, little-endian bit order as
/// `docs/protocol.md` numbers them.
fn pack(fields: &[(i64, u32, u32)]) -> Vec<u8> {
    let mut w = 0u64;
    for &(v, start, bits) in fields {
        w |= ((v as u64) & ((1 << bits) - 1)) << start;
    }
    w.to_le_bytes().to_vec()
}

/// The three frames of pair `p` of all 7 channels, written out from the spec: the first
/// sample's estimates, `measured` (4-bit counter, z/i of both samples, fault fields), the
/// second sample's estimates (8-bit counter, u/d1/d2/d_hat at 12 bits, state byte).
fn pair_frames(p: u64, node: u32) -> [(u32, Vec<u8>); 3] {
    let v = |k: u64| ((p + k) & 0x3FF) as i64;
    let estimates = |slot: u64| {
        pack(&[
            (p as i64, 0, 8),
            (v(slot), 8, 12),
            (v(slot + 1), 20, 12),
            (-v(slot + 2), 32, 12),
            (v(slot + 3), 44, 12),
            (2, 56, 8), // state: mode cdob, no flags
        ])
    };
    let measured = pack(&[
        (p as i64, 0, 4),
        (v(0), 4, 12),
        (-v(1), 16, 12),
        (v(2), 28, 12),
        (-v(3), 40, 12),
        (0, 52, 6), // no faults
        (0, 58, 6),
    ]);
    let id = |f: u32| 0x1CFF_B000 | (f << 8) | node;
    [
        (id(1), estimates(0)),
        (id(0), measured),
        (id(2), estimates(1)),
    ]
}

/// Sends `samples_per_s` samples of all 7 channels (three packed frames a pair) for
/// `seconds`, paced per pair, while host-tool logs; returns what host-tool saw.
fn run_at(iface: &str, dir: &std::path::Path, samples_per_s: f64, seconds: f64) -> Result {
    let tx = socketcan::CanSocket::open(iface).expect("open");
    tx.set_write_timeout(Duration::from_secs(1))
        .expect("write timeout");
    let csv = dir.join(format!("bench-{samples_per_s:.0}.csv"));
    let logger = Background::spawn(
        Command::new(bin_path("host-tool"))
            .args([
                "--iface",
                iface,
                "--node",
                &NODE.to_string(),
                "--timeout",
                "0.2",
                // The node is absent on purpose: one 0.2 s attempt, then listen-only.
                "--retries",
                "0",
                "--json",
            ])
            .args([
                "log",
                "--duration",
                &(3.0 * seconds + 3.0).to_string(),
                "--csv",
                csv.to_str().unwrap(),
                "--candump",
            ])
            // One candump file per rate: `log` will not overwrite one without --force.
            .arg(dir.join(format!("bench-{samples_per_s:.0}.log"))),
    );
    // host-tool asks the (absent) node first, then listens: wait for its socket and timeout.
    wait_for_receivers(iface, 1, Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(800));

    let node = u32::from(NODE);
    let pairs_per_s = samples_per_s / 2.0;
    let total = (pairs_per_s * seconds) as u64;
    let start = Instant::now();
    let mut sent = 0u64;
    for p in 0..total {
        for (id, d) in pair_frames(p, node) {
            let f = CanFrame::Data(CanDataFrame::new(ExtendedId::new(id).unwrap(), &d).unwrap());
            tx.write_frame_insist(&f).expect("send");
            sent += 1;
        }
        // Pace to the pair rate: sleep when ahead of the schedule.
        let due = start + Duration::from_secs_f64((p + 1) as f64 / pairs_per_s);
        let now = Instant::now();
        if due > now + Duration::from_micros(500) {
            std::thread::sleep(due - now);
        }
    }
    let gen_s = start.elapsed().as_secs_f64();
    let out = logger.finish(Duration::from_secs(60));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "log summary ({e}): {stdout} {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    Result {
        sent,
        logged: v["telemetry_frames"].as_u64().unwrap(),
        lost: v["lost_by_counter"].as_u64().unwrap(),
        dropped: v["dropped_by_socket"].as_u64().unwrap(),
        fps: sent as f64 / gen_s,
        asked_fps: pairs_per_s * 3.0,
    }
}

#[test]
fn log_keeps_up_with_the_fastest_telemetry_on_1_mbit() {
    let iface = vcan("amb-ht-bench");
    let dir = scratch("bench");
    let all = ChannelMask::ALL;
    let d = min_decimation(all, 100, 1_000_000, 1.0).expect("some decimation fits 1 Mbit/s");
    let load = bus_load(d, all, 100);
    let rate = f64::from(LOOP_RATE_HZ) / f64::from(d);
    report(format!(
        "bench: fastest telemetry on 1 Mbit/s: decimation {d} -> {rate:.1} samples/s x 1.5 frames = {:.0} frames/s with the heartbeat ({:.1} % worst-case load)",
        load.frames_per_s,
        100.0 * load.load(1_000_000).1
    ));
    let r = run_at(iface.name(), &dir, rate, 3.0);
    report(format!(
        "bench: 1x: sent {} frames at {:.0} frames/s; host-tool logged {}, lost {} by counter, {} dropped by the socket",
        r.sent, r.fps, r.logged, r.lost, r.dropped
    ));
    assert_eq!(
        (r.logged, r.lost, r.dropped),
        (r.sent, 0, 0),
        "host-tool lost frames at the 1 Mbit/s maximum"
    );
    // The bench is only what it is named for if the generator kept the rate: within 1 % (its
    // pacing sleeps only when 0.5 ms ahead, so on time it overshoots the 3 s by far less).
    let asked_fps = r.asked_fps;
    if TestClock::detect().asserts_work("bench: the generator keeps the 1 Mbit/s maximum rate") {
        assert!(
            r.fps >= 0.99 * asked_fps,
            "the generator reached only {:.0} frames/s of the {asked_fps:.0} frames/s (1 Mbit/s maximum) this bench is named for",
            r.fps
        );
    }
    for factor in [2.0, 4.0] {
        let r = run_at(iface.name(), &dir, rate * factor, 2.0);
        report(format!(
            "bench: {factor}x: sent {} frames at {:.0} frames/s; logged {}, lost {}, dropped {}",
            r.sent, r.fps, r.logged, r.lost, r.dropped
        ));
    }
}
