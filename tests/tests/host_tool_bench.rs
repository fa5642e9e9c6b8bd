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

/// Sends `samples_per_s` samples of all 7 channels (two packed frames each) for `seconds`,
/// paced in 1 ms slots, while host-tool logs; returns what host-tool saw.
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
    // The two frames of a packed sample (`measured`, `estimates`), written out from the spec.
    let ids: Vec<u32> = (0..2u32).map(|f| 0x1CFF_B000 | (f << 8) | node).collect();
    let total = (samples_per_s * seconds) as u64;
    let start = Instant::now();
    let mut sent = 0u64;
    for k in 0..total {
        // seq = (step / decimation) mod 256 = k mod 256; three i16 values; state / faults.
        let seq = k as u8;
        for (f, &id) in ids.iter().enumerate() {
            let mut d = vec![seq];
            for v in 0..3u16 {
                d.extend(((k as u16).wrapping_add(v + 3 * f as u16) & 0x7FF).to_le_bytes());
            }
            d.push(if f == 0 { 2 } else { 0 }); // state: mode cdob, no flags; faults: none
            let f = CanFrame::Data(CanDataFrame::new(ExtendedId::new(id).unwrap(), &d).unwrap());
            tx.write_frame_insist(&f).expect("send");
            sent += 1;
        }
        // Pace to the sample rate: sleep when ahead of the schedule.
        let due = start + Duration::from_secs_f64((k + 1) as f64 / samples_per_s);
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
        asked_fps: samples_per_s * ids.len() as f64,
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
        "bench: fastest telemetry on 1 Mbit/s: decimation {d} -> {rate:.1} samples/s x 2 frames = {:.0} frames/s ({:.1} % worst-case load)",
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
