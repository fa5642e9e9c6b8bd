//! `host-tool log` for 2 s at the default telemetry rate against `vcan-sim run`: every sample
//! is recorded (no counter gaps), the CSV and the candump log agree frame for frame, the
//! (J1939, any-source) DBC
//! from `host-tool dbc` (read with the can-dbc crate, signals decoded by this test's own bit
//! reader) decodes the candump log's telemetry to the CSV's values, can-utils' `log2asc`
//! reads the log, and `host-tool plot` draws every sample of the CSV.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::collections::HashMap;
use std::process::Command;
use std::time::Duration;

use can_dbc::{ByteOrder, Dbc, Signal, ValueType};
use common::{Sim, host_tool, host_tool_ok, scratch};
use vcan_tests::{DEFAULT_TIMEOUT, LogLine, TestClock, can_util, run_ok, vcan};

/// Reads a little-endian signal the way a DBC says, independently of host-tool and proto.
fn decode(sig: &Signal, data: &[u8], float: bool) -> f64 {
    assert_eq!(
        sig.byte_order,
        ByteOrder::LittleEndian,
        "{} is Intel byte order",
        sig.name
    );
    let mut raw: u64 = 0;
    for bit in 0..sig.size {
        let pos = sig.start_bit + bit;
        let byte = data[usize::try_from(pos / 8).unwrap()];
        raw |= u64::from((byte >> (pos % 8)) & 1) << bit;
    }
    let v = if float {
        f64::from(f32::from_bits(raw as u32))
    } else if sig.value_type == ValueType::Signed {
        let shift = 64 - sig.size;
        ((raw << shift) as i64 >> shift) as f64
    } else {
        raw as f64
    };
    v * sig.factor + sig.offset
}

#[test]
fn log_is_complete_and_agrees_with_candump_and_dbc() {
    let iface = vcan("amb-ht-log");
    let dir = scratch("log");
    let sim = Sim::start(iface.name(), &dir, 30.0, &["--sine", "0.3,80"]);

    let (csv, dump, dbc) = (dir.join("t.csv"), dir.join("t.log"), dir.join("amb.dbc"));
    let out = host_tool(
        iface.name(),
        &[
            "--json",
            "log",
            "--duration",
            "2",
            "--csv",
            csv.to_str().unwrap(),
            "--candump",
            dump.to_str().unwrap(),
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "log failed ({}): {stdout} {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).expect("log summary JSON");
    assert_eq!(summary["lost_by_counter"], 0, "{summary}");
    assert_eq!(summary["dropped_by_socket"], 0, "{summary}");
    let decimation = summary["decimation"]
        .as_u64()
        .expect("node reported its decimation");

    // CSV: one row per sample, counters contiguous at the decimation.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 2 s at 10 kHz / decimation. In the VM nothing else runs and the simulator keeps its
    // schedule, so the 2 s hold their nominal count (at least 95 %: the log's start and end
    // fall between samples, and the node's batches run a little ahead or behind); elsewhere
    // the plant may fall behind real time (an emulated CPU on the host's clock), so there
    // contiguity is what is required.
    let nominal = 2.0 * 10_000.0 / decimation as f64;
    let least =
        if TestClock::detect().asserts_schedule("log: 2 s hold at least 95 % of their samples") {
            0.95 * nominal
        } else {
            0.3 * nominal
        };
    assert!(
        rows.len() as f64 >= least && rows.len() as f64 <= 1.05 * nominal + 2.0,
        "{} samples in 2 s, nominal {nominal}",
        rows.len()
    );
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .unwrap_or_else(|| panic!("column {n}"))
    };
    let counters: Vec<u64> = rows
        .iter()
        .map(|r| r[col("counter")].parse().unwrap())
        .collect();
    for w in counters.windows(2) {
        assert_eq!(
            w[1] - w[0],
            decimation,
            "counter gap between samples {} and {}",
            w[0],
            w[1]
        );
    }

    // The DBC, read by can-dbc.
    host_tool_ok(iface.name(), &["dbc", "--output", dbc.to_str().unwrap()]);
    let dbc = Dbc::try_from(std::fs::read_to_string(&dbc).unwrap().as_str())
        .expect("can-dbc reads host-tool's DBC");
    let float_signals: Vec<(u32, String)> = dbc
        .signal_extended_value_type_list
        .iter()
        .map(|e| (e.message_id.raw(), e.signal_name.clone()))
        .collect();

    // Every telemetry frame of the candump log, decoded by the DBC, equals the CSV's value of
    // its sample and channel; every CSV value came from exactly one frame.
    let log = std::fs::read_to_string(&dump).unwrap();
    let frames = LogLine::parse_all(&log).expect("candump -L lines");
    // Samples `2p` and `2p + 1` (p = step / decimation / 2) are pair `p`; a frame names its
    // pair by its `counter` (8 bits in the estimates frames: unique over 2 s at the default
    // rate, 100 pairs; 4 bits in `measured`, which follows its pair's first estimates frame).
    assert!(
        rows.len() <= 2 * 256,
        "{} samples: the pair counter is not unique",
        rows.len()
    );
    let by_sample: HashMap<(u8, u8), (u64, &Vec<&str>)> = counters
        .iter()
        .zip(rows.iter())
        .map(|(&c, r)| {
            let n = c / decimation;
            ((((n / 2) % 256) as u8, (n % 2) as u8), (c, r))
        })
        .collect();
    let mut matched = 0usize;
    let mut last_pair: Option<u8> = None;
    for line in &frames {
        assert_eq!(line.iface, iface.name());
        // J1939: the message with the frame's PGN (and priority), whatever its source address.
        let Some(msg) = dbc
            .messages
            .iter()
            .find(|m| (m.id.raw() & 0x1FFF_FFFF) >> 8 == line.frame.id >> 8)
        else {
            panic!("frame {:08X} of the log is not in the DBC", line.frame.id)
        };
        assert_eq!(
            line.frame.data.len(),
            8,
            "frame {:08X} not padded",
            line.frame.id
        );
        let Some(counter_sig) = msg.signals.iter().find(|s| s.name == "counter") else {
            continue; // heartbeat or fault event
        };
        let low = decode(counter_sig, &line.frame.data, false) as u8;
        let pair = match counter_sig.size {
            8 => low,
            // The pair of the last estimates frame with these low bits (the same pair, or the
            // next when that one's first estimates frame was not in the log).
            bits => {
                let Some(last) = last_pair else {
                    continue; // the log began between a pair's frames
                };
                let m = 1u8 << bits;
                last.wrapping_add(low.wrapping_sub(last) % m)
            }
        };
        if counter_sig.size == 8 {
            last_pair = Some(pair);
        }
        for sig in msg.signals.iter().filter(|s| s.name != "counter") {
            // Signal names end in the sample's slot: `z_0`, `u_1`, `mode_0`, `faults_1`.
            let (base, slot) = sig.name.rsplit_once('_').expect("slot suffix");
            let slot: u8 = slot.parse().expect("slot 0 or 1");
            let Some(&(counter, row)) = by_sample.get(&(pair, slot)) else {
                continue; // a sample the log cut (counted by `matched` below)
            };
            let float = float_signals.contains(&(msg.id.raw(), sig.name.clone()));
            let v = decode(sig, &line.frame.data, float);
            let value_column = format!("{base}_{}", sig.unit);
            if let Some(c) = header.iter().position(|h| *h == value_column) {
                let csv_v: f64 = row[c]
                    .parse()
                    .unwrap_or_else(|_| panic!("CSV {} of {counter}: {:?}", header[c], row[c]));
                assert_eq!(
                    csv_v as f32, v as f32,
                    "{} of sample {counter}: CSV {csv_v}, DBC {v}",
                    sig.name
                );
                matched += 1;
            } else if base == "mode" {
                let names = ["pid", "dob", "cdob"];
                assert_eq!(
                    row[col("mode")],
                    names[v as usize],
                    "mode of sample {counter}"
                );
            } else if base == "faults" {
                assert_eq!(
                    row[col("faults")],
                    format!("0x{:04X}", v as u64),
                    "faults of sample {counter}"
                );
            }
        }
    }
    let value_channels = 6; // z, i in `measured`, u, d1, d2, d_hat in the sample's estimates
    assert!(
        // The first and last pair may be cut by the start and end of the log.
        matched >= (rows.len() - 4) * value_channels,
        "matched {matched} values for {} rows",
        rows.len()
    );

    // can-utils reads the log.
    let asc = run_ok(
        Command::new(can_util("log2asc")).args(["-I", dump.to_str().unwrap(), iface.name()]),
        DEFAULT_TIMEOUT,
    );
    let asc_frames = asc.lines().filter(|l| l.contains(" Rx ")).count();
    assert_eq!(asc_frames, frames.len(), "log2asc converted every frame");

    // host-tool draws the log: every row is a sample of the plot.
    let svg = dir.join("t.svg");
    let plotted: serde_json::Value = serde_json::from_str(
        host_tool_ok(iface.name(), &["--json", "plot", csv.to_str().unwrap()]).trim(),
    )
    .expect("plot --json");
    assert_eq!(
        plotted["samples"].as_u64(),
        Some(rows.len() as u64),
        "{plotted}"
    );
    assert_eq!(plotted["file"].as_str(), svg.to_str(), "{plotted}");
    let drawing = std::fs::read_to_string(&svg).expect("the SVG");
    assert!(
        drawing.starts_with("<svg") && drawing.contains("d_hat"),
        "an SVG with d_hat"
    );

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
