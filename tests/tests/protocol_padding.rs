//! A good citizen's frames, checked with can-utils as the peer:
//!
//! - a peer that pads its requests to 8 bytes (as vehicle gateways and many tools do) gets
//!   answers: `cansend` sends padded ISO-TP single frames, `candump` shows the node's replies,
//!   themselves padded to 8 bytes with `0xCC`;
//! - the packed telemetry, counted in a `candump` capture: every frame of the node is 8 bytes,
//!   a pair of samples of all channels is three frames with one pair counter, all channels at
//!   100 Hz are 160 frames/s with the heartbeat, and the worst-case load of what was captured
//!   is under 6 % of a 500 kbit/s bus and what `proto::telemetry::bus_load` computes.
//!
//! Wire facts are written out from `docs/protocol.md`, not taken from `proto`.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

use common::{HEARTBEAT_ID, Sim, host_tool_ok, scratch};
use proto::telemetry::{ChannelMask, bus_load, frame_bits};
use vcan_tests::{DEFAULT_TIMEOUT, LogLine, can_util, candump_log, run_ok, vcan};

/// Fault events of node 0x80 (a start-up fault may raise one during the capture).
const FAULT_EVENT_ID: u32 = 0x14FF_A180;
/// J1939 DM1 (active DTCs), once a second (docs/diagnostics.md).
const DM1_ID: u32 = 0x18FE_CA80;

/// Requests padded with `0xCC` and what `candump` must show in answer (node 0x80).
const PADDED: [(&str, [u8; 8]); 2] = [
    // Get g_ob (seq 1): Value, key 0x02, 0.7f32.
    (
        "18EF80F9#03010102CCCCCCCC",
        [0x07, 0x01, 0x02, 0x02, 0x33, 0x33, 0x33, 0x3F],
    ),
    // Get key 0xFF (seq 2), padded with 0xAA: Error UnknownParam, the answer padded.
    (
        "18EF80F9#030201FFAAAAAAAA",
        [0x03, 0x02, 0x00, 0x02, 0xCC, 0xCC, 0xCC, 0xCC],
    ),
];

#[test]
fn padded_requests_from_cansend_get_padded_answers_in_candump() {
    let iface = vcan("amb-p-padded");
    let dir = scratch("padded");
    let sim = Sim::start(iface.name(), &dir, 20.0, &[]);
    let watch = common::socket_for(iface.name(), 0x18EF_F980);
    for (request, answer) in PADDED {
        let dump = candump_log(iface.name(), Some(1), &["18EFF980:1FFFFFFF"]);
        // Reads: repeating one changes nothing, so a lost first frame is sent again (twice
        // at most), as in protocol_cansend.rs.
        let mut seen = None;
        for _ in 0..3 {
            run_ok(
                Command::new(can_util("cansend")).args([iface.name(), request]),
                DEFAULT_TIMEOUT,
            );
            seen = common::next_frame(&watch, 0x18EF_F980, Duration::from_secs(5));
            if seen.is_some() {
                break;
            }
        }
        assert_eq!(
            seen.as_deref(),
            Some(&answer[..]),
            "answer to {request}; vcan-sim: {}",
            common::stderr_of(&sim)
        );
        let out = dump.finish(DEFAULT_TIMEOUT);
        let text = String::from_utf8_lossy(&out.stdout);
        let lines = LogLine::parse_all(&text).expect("candump -L output");
        assert_eq!(lines.len(), 1, "{text}");
        assert_eq!(
            lines[0].frame.data, answer,
            "candump of the answer to {request}"
        );
    }
    // Both were served as requests, not counted as malformed.
    assert_eq!(common::get_number(iface.name(), "rx_malformed"), 0.0);
    let _ = sim.stop(Duration::from_secs(60));
}

/// The telemetry ids of node 0x80: `measured` (`0xFFB0`), `estimates_first` (`0xFFB1`),
/// `estimates_second` (`0xFFB2`).
const MEASURED_ID: u32 = 0x1CFF_B080;
const FIRST_ID: u32 = 0x1CFF_B180;
const SECOND_ID: u32 = 0x1CFF_B280;

#[test]
fn packed_telemetry_counted_in_a_capture_is_three_frames_a_pair_under_6_percent() {
    let iface = vcan("amb-p-packed");
    let dir = scratch("packed");
    let sim = Sim::start(iface.name(), &dir, 30.0, &[]);
    // All seven channels at 100 Hz, streamed without a session (set explicitly: the quiet
    // defaults are not this test's subject).
    host_tool_ok(iface.name(), &["set", "telemetry_decimation", "100"]);
    host_tool_ok(iface.name(), &["set", "telemetry_channels", "127"]);
    host_tool_ok(iface.name(), &["set", "telemetry_at_power_up", "true"]);
    let heartbeat_ms = common::get_number(iface.name(), "heartbeat_ms") as u32;
    assert_eq!(heartbeat_ms, 100, "this test counts per 100 ms heartbeat");

    // Every frame node 0x80 sends (source address 0x80), 5 s of them at 160 frames/s.
    let n_frames = 800;
    let dump = candump_log(iface.name(), Some(n_frames), &["00000080:000000FF"]);
    let out = dump.finish(Duration::from_secs(120));
    let text = String::from_utf8_lossy(&out.stdout);
    let lines = LogLine::parse_all(&text).expect("candump -L output");
    assert_eq!(lines.len(), n_frames, "capture incomplete");

    // Between the first and the last heartbeat of the capture: whole 100 ms periods.
    let hb: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].frame.id == HEARTBEAT_ID)
        .collect();
    assert!(
        hb.len() >= 40,
        "{} heartbeats in {n_frames} frames",
        hb.len()
    );
    let window = &lines[hb[0]..hb[hb.len() - 1]];
    let periods = hb.len() - 1;
    let mut by_id: BTreeMap<u32, usize> = BTreeMap::new();
    let mut worst_bits = 0u64;
    for l in window {
        assert!(l.frame.extended, "{:08X}", l.frame.id);
        assert_eq!(l.frame.data.len(), 8, "frame {:08X} not padded", l.frame.id);
        *by_id.entry(l.frame.id).or_default() += 1;
        worst_bits += u64::from(frame_bits(true, l.frame.data.len()).1);
    }
    // Telemetry on the three packed ids only, 10 samples = 5 pairs per heartbeat period, one
    // of each frame per pair.
    let others: Vec<_> = by_id
        .keys()
        .filter(|&&id| {
            ![
                MEASURED_ID,
                FIRST_ID,
                SECOND_ID,
                HEARTBEAT_ID,
                FAULT_EVENT_ID,
                DM1_ID,
            ]
            .contains(&id)
        })
        .collect();
    assert!(others.is_empty(), "unexpected ids {others:08X?}");
    let pairs = 5 * periods;
    for (name, id) in [
        ("measured", MEASURED_ID),
        ("estimates_first", FIRST_ID),
        ("estimates_second", SECOND_ID),
    ] {
        let n = by_id.get(&id).copied().unwrap_or(0);
        assert!(
            n.abs_diff(pairs) <= 1,
            "{n} {name} frames in {periods} heartbeat periods, expected {pairs}"
        );
    }
    // The frames of a pair share its counter (byte 0 of an estimates frame; its low 4 bits
    // are the low nibble of `measured`'s byte 0): each `estimates_first` is followed, before
    // the next one, by the `measured` and `estimates_second` of the same pair, and pairs
    // count up by one.
    let telemetry: Vec<(u32, u8)> = window
        .iter()
        .filter(|l| [MEASURED_ID, FIRST_ID, SECOND_ID].contains(&l.frame.id))
        .map(|l| (l.frame.id, l.frame.data[0]))
        .collect();
    let mut complete = 0;
    let mut last_pair: Option<u8> = None;
    for (k, &(id, counter)) in telemetry.iter().enumerate() {
        if id != FIRST_ID {
            continue;
        }
        let rest: Vec<(u32, u8)> = telemetry[k + 1..]
            .iter()
            .take_while(|(id, _)| *id != FIRST_ID)
            .copied()
            .collect();
        if matches!(rest.as_slice(),
            [(MEASURED_ID, m), (SECOND_ID, c)] if m & 0x0F == counter & 0x0F && *c == counter)
        {
            complete += 1;
        }
        if let Some(last) = last_pair {
            assert_eq!(
                counter,
                last.wrapping_add(1),
                "pair counter not consecutive"
            );
        }
        last_pair = Some(counter);
    }
    assert!(
        complete + 2 >= pairs,
        "{complete} pairs with all three frames of {pairs}"
    );

    // The load of what was captured, worst case: under 6 % of 500 kbit/s, and what proto's
    // calculator says (it counts telemetry and heartbeats; a fault event or two in the window
    // are within the margin).
    let seconds = periods as f64 * f64::from(heartbeat_ms) / 1000.0;
    let frames_per_s = window.len() as f64 / seconds;
    let counted = worst_bits as f64 / seconds;
    let calc = f64::from(bus_load(100, ChannelMask::ALL, heartbeat_ms).bits_per_s_worst);
    let load = counted / 500_000.0;
    {
        use std::io::Write;
        let _ = writeln!(
            std::io::stdout().lock(),
            "packed telemetry: {frames_per_s:.1} frames/s captured, {:.2} % of 500 kbit/s worst case (calculator {:.2} %)",
            100.0 * load,
            100.0 * calc / 500_000.0
        );
    }
    assert!(
        (frames_per_s - 160.0).abs() <= 2.0,
        "{frames_per_s:.1} frames/s: all channels at 100 Hz are 150 telemetry + 10 heartbeat"
    );
    assert!(
        load < 0.06,
        "{:.2} % of 500 kbit/s worst case",
        100.0 * load
    );
    assert!(calc / 500_000.0 < 0.06, "calculator: {calc:.0} bit/s");
    assert!(
        (counted - calc).abs() <= 0.02 * calc,
        "captured {counted:.0} bit/s worst case, calculator {calc:.0}"
    );
    let _ = sim.stop(Duration::from_secs(60));
}
