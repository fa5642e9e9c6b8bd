//! J1939 diagnostic messages of the node over real vcan against `vcan-sim run`, with `cansend`
//! as the other ECU and raw sockets as the listener:
//! - DM1 once a second (counted against the node's 100 ms heartbeat, so the emulator's clock
//!   does not matter), empty while no DTC is active, then the comm timeout's SPN/FMI once a host
//!   session was left without keep-alive;
//! - two active DTCs (a corrupt parameter store at power-up and the comm timeout) arrive
//!   through BAM (TP.CM_BAM, TP.DT) and decode to their SPN/FMI;
//! - DM2 and DM11 on request: DM11 while levitating is NACKed and clears nothing.
//!
//! Ids, bytes and SPN/FMI are written out from `docs/diagnostics.md`; the test decodes the
//! transport and the DTC entries itself, not with the code under test.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{HEARTBEAT_ID, Sim, scratch, socket};
use socketcan::{CanFilter, CanSocket, EmbeddedFrame, Id, Socket, SocketOptions};
use vcan_tests::{DEFAULT_TIMEOUT, TestClock, run_ok, vcan};

const DM1_ID: u32 = 0x18FE_CA80;
const DM2_ID: u32 = 0x18FE_CB80;
const ACK_ID: u32 = 0x18E8_FF80;
const TP_CM_ID: u32 = 0x1CEC_FF80;
const TP_DT_ID: u32 = 0x1CEB_FF80;
const EMPTY_DM1: [u8; 8] = [0x00, 0xFF, 0x00, 0x00, 0x00, 0x00, 0xFF, 0xFF];
/// The comm timeout U1100-87 (SPN 520198, FMI 9, occurrence 1), amber lamp on.
const COMM_TIMEOUT_DM1: [u8; 8] = [0x04, 0xFF, 0x06, 0xF0, 0xE9, 0x01, 0xFF, 0xFF];
const SPN_COMM_TIMEOUT: (u32, u8) = (520_198, 9);
const SPN_STORAGE: (u32, u8) = (520_199, 12);

/// A socket receiving only the extended ids `ids`.
fn socket_for_ids(iface: &str, ids: &[u32]) -> CanSocket {
    let s = socket(iface);
    const EFF_FLAG: u32 = 0x8000_0000;
    const EFF_MASK: u32 = 0x1FFF_FFFF;
    let filters: Vec<CanFilter> = ids
        .iter()
        .map(|id| CanFilter::new(id | EFF_FLAG, EFF_MASK | EFF_FLAG))
        .collect();
    s.set_filters(&filters).expect("receive filters");
    s
}

/// Frames (id, data) read for `d`.
fn read_for(sock: &CanSocket, d: Duration) -> Vec<(u32, Vec<u8>)> {
    let start = Instant::now();
    let mut out = Vec::new();
    while start.elapsed() < d {
        if let Ok(f) = sock.read_frame()
            && let Id::Extended(e) = f.id()
        {
            out.push((e.as_raw(), f.data().to_vec()));
        }
    }
    out
}

/// A host session left without keep-alive, as docs/diagnostics.md's comm-timeout examples
/// make it: host-tool's logger holds one (a signed `OpenSession`) and is killed.
fn leave_a_session(iface: &str) {
    let csv = std::env::temp_dir().join(format!("j1939-dm-session-{}.csv", std::process::id()));
    let logger = vcan_tests::Background::spawn(&mut common::host_tool_command(
        iface,
        &[
            "log",
            "--duration",
            "10",
            "--force",
            "--csv",
            &csv.to_string_lossy(),
        ],
    ));
    std::thread::sleep(Duration::from_millis(1500));
    logger.kill();
}

fn cansend(iface: &str, frame: &str) {
    run_ok(
        Command::new("cansend").args([iface, frame]),
        DEFAULT_TIMEOUT,
    );
}

/// SPN and FMI of a DM1 entry (J1939-73: SPN bits 0-15 little-endian, bits 16-18 in the top
/// of the third byte, FMI below them).
fn spn_fmi(e: &[u8]) -> (u32, u8) {
    let spn = u32::from(e[0]) | u32::from(e[1]) << 8 | u32::from(e[2] >> 5) << 16;
    (spn, e[2] & 0x1F)
}

/// The messages of the BAM transfers among `frames`: (PGN, bytes).
fn bam_messages(frames: &[(u32, Vec<u8>)]) -> Vec<(u32, Vec<u8>)> {
    let mut out = Vec::new();
    let mut cur: Option<(u32, usize, u8, Vec<u8>)> = None;
    for (id, d) in frames {
        match *id {
            TP_CM_ID => {
                assert_eq!(d[0], 0x20, "a BAM: {d:02X?}");
                let size = usize::from(u16::from_le_bytes([d[1], d[2]]));
                assert_eq!(
                    usize::from(d[3]),
                    size.div_ceil(7),
                    "packets of {size} bytes"
                );
                let pgn = u32::from_le_bytes([d[5], d[6], d[7], 0]);
                cur = Some((pgn, size, 1, Vec::new()));
            }
            TP_DT_ID => {
                let Some((pgn, size, seq, mut data)) = cur.take() else {
                    continue; // the capture began inside a transfer
                };
                assert_eq!(d[0], seq, "packets in sequence");
                data.extend_from_slice(&d[1..]);
                if data.len() >= size {
                    data.truncate(size);
                    out.push((pgn, data));
                } else {
                    cur = Some((pgn, size, seq + 1, data));
                }
            }
            _ => {}
        }
    }
    out
}

#[test]
fn dm1_at_one_hertz_empty_then_with_the_comm_timeout() {
    let iface = vcan("amb-dm1");
    let dir = scratch("dm1");
    let sim = Sim::start(iface.name(), &dir, 600.0, &[]);
    let sock = socket_for_ids(iface.name(), &[DM1_ID, HEARTBEAT_ID]);
    let frames = read_for(&sock, Duration::from_secs(4));
    let dm1: Vec<&Vec<u8>> = frames
        .iter()
        .filter(|(id, _)| *id == DM1_ID)
        .map(|(_, d)| d)
        .collect();
    let heartbeats = frames.iter().filter(|(id, _)| *id == HEARTBEAT_ID).count();
    assert!(dm1.len() >= 3, "{} DM1 in 4 s", dm1.len());
    assert!(dm1.iter().all(|d| d[..] == EMPTY_DM1), "{dm1:02X?}");
    // One DM1 per ten 100 ms heartbeats (the node's clock), give or take one at each end.
    assert!(
        (heartbeats / 10).abs_diff(dm1.len()) <= 1,
        "{} DM1 beside {heartbeats} heartbeats",
        dm1.len()
    );

    // A session left without keep-alive: the comm timeout DTC, SPN 520198 FMI 9.
    leave_a_session(iface.name());
    let start = Instant::now();
    let mut seen = None;
    while start.elapsed() < Duration::from_secs(10) && seen.is_none() {
        for (id, d) in read_for(&sock, Duration::from_millis(200)) {
            if id == DM1_ID && d[..] != EMPTY_DM1 {
                seen = Some(d);
            }
        }
    }
    let d = seen.expect("a DM1 with the comm timeout");
    assert_eq!(d[..], COMM_TIMEOUT_DM1);
    assert_eq!(spn_fmi(&d[2..6]), SPN_COMM_TIMEOUT);
    let frames = read_for(&sock, Duration::from_secs(3));
    let dm1: Vec<&Vec<u8>> = frames
        .iter()
        .filter(|(id, _)| *id == DM1_ID)
        .map(|(_, d)| d)
        .collect();
    let heartbeats = frames.iter().filter(|(id, _)| *id == HEARTBEAT_ID).count();
    assert!(dm1.iter().all(|d| d[..] == COMM_TIMEOUT_DM1), "{dm1:02X?}");
    assert!((heartbeats / 10).abs_diff(dm1.len()) <= 1);
    if TestClock::detect().asserts_schedule("dm1: a DM1 at least every 1.5 s of wall time") {
        assert!(dm1.len() >= 2, "{} DM1 in 3 s", dm1.len());
    }
    // DM11 while levitating: NACK (01) to the requester 0xF9 for PGN 65235; nothing cleared.
    let acks = socket_for_ids(iface.name(), &[ACK_ID]);
    cansend(iface.name(), "18EA80F9#D3FE00");
    let ack = read_for(&acks, Duration::from_secs(3));
    assert_eq!(
        ack,
        vec![(ACK_ID, vec![0x01, 0xFF, 0xFF, 0xFF, 0xF9, 0xD3, 0xFE, 0x00])]
    );
    let after = read_for(&sock, Duration::from_millis(1500));
    assert!(
        after
            .iter()
            .any(|(id, d)| *id == DM1_ID && d[..] == COMM_TIMEOUT_DM1),
        "still active after the refused DM11"
    );
    let summary = sim.stop(DEFAULT_TIMEOUT);
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}

#[test]
fn two_active_dtcs_arrive_through_bam_and_dm2_on_request() {
    let iface = vcan("amb-dm1-bam");
    let dir = scratch("dm1-bam");
    // A parameter store whose pages hold garbage: the node starts on defaults and says so
    // (the storage DTC, SPN 520199 FMI 12).
    std::fs::write(dir.join("params.bin"), [0u8; 512]).unwrap();
    let sim = Sim::start(iface.name(), &dir, 600.0, &[]);
    let sock = socket_for_ids(iface.name(), &[DM1_ID, TP_CM_ID, TP_DT_ID]);
    let single = read_for(&sock, Duration::from_millis(2500));
    let one: Vec<_> = single.iter().filter(|(id, _)| *id == DM1_ID).collect();
    assert!(!one.is_empty(), "DM1 with one DTC");
    let dtc = &one.last().unwrap().1;
    assert_eq!(spn_fmi(&dtc[2..6]), SPN_STORAGE, "{dtc:02X?}");

    leave_a_session(iface.name());
    let mut msgs = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(15) && msgs.len() < 2 {
        let frames = read_for(&sock, Duration::from_secs(1));
        msgs.extend(bam_messages(&frames));
    }
    assert!(!msgs.is_empty(), "no BAM transfer");
    let (pgn, data) = msgs.last().unwrap();
    assert_eq!(*pgn, 65_226, "DM1 through the transport");
    assert_eq!(data.len(), 10, "lamps, flash, two entries: {data:02X?}");
    assert_eq!(data[..2], [0x04, 0xFF], "amber lamp on");
    let got: Vec<(u32, u8)> = data[2..].chunks(4).map(spn_fmi).collect();
    assert_eq!(got, vec![SPN_COMM_TIMEOUT, SPN_STORAGE]);

    // DM2: nothing previously active (both still active).
    let dm2 = socket_for_ids(iface.name(), &[DM2_ID]);
    cansend(iface.name(), "18EA80F9#CBFE00");
    let got = read_for(&dm2, Duration::from_secs(3));
    assert_eq!(
        got,
        vec![(DM2_ID, vec![0x04, 0xFF, 0, 0, 0, 0, 0xFF, 0xFF])]
    );
    let summary = sim.stop(DEFAULT_TIMEOUT);
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
}

#[test]
fn an_injected_sensor_fault_is_in_dm1_and_in_host_tools_dtc_list() {
    let iface = vcan("amb-dm1-fault");
    let dir = scratch("dm1-fault");
    // A displacement-sensor wire break (ADC low rail) for 50 ms at 4 s: the sensor-range
    // fault P1A10-1C, SPN 520192 FMI 2 (docs/faults.md, docs/diagnostics.md).
    let sim = Sim::start(
        iface.name(),
        &dir,
        600.0,
        &["--inject", "sensor-open@4s+50ms"],
    );
    let sock = socket_for_ids(iface.name(), &[DM1_ID, TP_CM_ID, TP_DT_ID]);
    let start = Instant::now();
    let mut found = None;
    while start.elapsed() < Duration::from_secs(20) && found.is_none() {
        let frames = read_for(&sock, Duration::from_millis(500));
        let mut msgs: Vec<Vec<u8>> = bam_messages(&frames)
            .into_iter()
            .filter(|(pgn, _)| *pgn == 65_226)
            .map(|(_, d)| d)
            .collect();
        msgs.extend(
            frames
                .into_iter()
                .filter(|(id, _)| *id == DM1_ID)
                .map(|(_, d)| d),
        );
        for m in msgs {
            let entries: Vec<(u32, u8)> = m[2..].chunks_exact(4).map(spn_fmi).collect();
            if entries.contains(&(520_192, 2)) {
                found = Some(m);
            }
        }
    }
    let m = found.expect("a DM1 with SPN 520192 FMI 2");
    assert_eq!(m[0] & 0x0C, 0x04, "amber lamp on: {m:02X?}");
    // UDS 19 02 through host-tool lists it with its snapshot.
    let text = common::host_tool_ok(iface.name(), &["--json", "dtc"]);
    let d: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    let e = d["dtcs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["dtc"] == "P1A10-1C")
        .unwrap_or_else(|| panic!("P1A10-1C listed: {d}"));
    assert_eq!(
        (e["spn"].as_u64(), e["fmi"].as_u64()),
        (Some(520_192), Some(2))
    );
    assert_eq!(e["snapshots"].as_array().unwrap().len(), 2, "{e}");
    sim.stop(DEFAULT_TIMEOUT);
}
