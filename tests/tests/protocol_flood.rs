//! 10,000 random and malformed frames sent at a levitating `vcan-sim run` node change no
//! parameter, the loop keeps its timing (no step overruns its period) and the rotor stays
//! levitated; the node reads every frame and counts each in the counter its kind calls for.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::time::Duration;

use common::{
    Sim, get_number, host_tool_ok, next_z, scratch, socket, socket_for, stream_without_session,
};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use socketcan::{
    CanDataFrame, CanFrame, CanRemoteFrame, EmbeddedFrame, ExtendedId, Socket, SocketOptions,
    StandardId,
};
use vcan_tests::{TestClock, vcan};

/// Control steps per paced batch of the simulator (100 µs each).
const BATCH_STEPS: u64 = 20;

const NODE: u8 = 0x80;
const HOST: u8 = 0xF9;
const REQUEST: u32 = 0x18EF_80F9; // host -> node 0x80
/// Group extensions of the telemetry frames (docs/protocol.md, "Identifier plan": protocol 3's
/// `measured` 0xB0, `estimates_first` 0xB1 and `estimates_second` 0xB2).
const TELEMETRY_GE: std::ops::RangeInclusive<u8> = 0xB0..=0xB2;

/// The node counter a frame must land in, by docs/protocol.md ("Requests and responses",
/// "Identifier plan"): written out here from the generator's side, not asked of the node's
/// decoder, so a node that decodes one of these as something else is caught.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Counted {
    /// `rx_malformed`: a frame to this node that is not a well-formed request.
    Malformed,
    /// `rx_unknown`: a well-formed single frame whose op index is not defined.
    Unknown,
    /// `rx_foreign`: a frame of this protocol's PGNs not addressed to this node from the host.
    Foreign,
    /// Counted nowhere: not this protocol's (standard ids, other PGNs).
    Ignored,
}

/// What the generator sent, per counter, and how many frames in all and on the request id.
#[derive(Debug, Default)]
struct Sent {
    per_kind: std::collections::BTreeMap<&'static str, u64>,
    malformed: u64,
    unknown: u64,
    foreign: u64,
    ignored: u64,
    on_request_id: u64,
    total: u64,
}

impl Sent {
    fn add(&mut self, kind: &'static str, counted: Counted, on_request_id: bool) {
        *self.per_kind.entry(kind).or_default() += 1;
        match counted {
            Counted::Malformed => self.malformed += 1,
            Counted::Unknown => self.unknown += 1,
            Counted::Foreign => self.foreign += 1,
            Counted::Ignored => self.ignored += 1,
        }
        self.on_request_id += u64::from(on_request_id);
        self.total += 1;
    }
}

/// `n` bytes from the seeded stream.
fn random_bytes(rng: &mut ChaCha8Rng, n: usize) -> Vec<u8> {
    (0..n).map(|_| rng.random()).collect()
}

fn ext(id: u32, data: &[u8]) -> CanFrame {
    CanFrame::Data(CanDataFrame::new(ExtendedId::new(id).unwrap(), data).unwrap())
}

/// A malformed request to the node: every one of these must be refused or ignored, never
/// executed. None is a well-formed request. Returns the frame, its kind and its counter.
fn malformed_request(rng: &mut ChaCha8Rng) -> (CanFrame, &'static str, Counted) {
    use Counted::{Malformed, Unknown};
    match rng.random_range(0..9) {
        // Single frame claiming more bytes than it carries.
        0 => {
            let have = rng.random_range(0..6) as usize;
            let mut d = vec![(have as u8 + 1 + rng.random_range(0..3) as u8).min(7)];
            d.extend(random_bytes(rng, have));
            (
                ext(REQUEST, &d),
                "single frame shorter than its length",
                Malformed,
            )
        }
        // Single frame of length 0, or the CAN FD escape, on classic CAN.
        1 => (
            ext(REQUEST, &[0x00, 1, 2, 3]),
            "single frame of length 0",
            Malformed,
        ),
        // First frame announcing a long message that never continues (every request fits a
        // single frame: refused with flow-control overflow).
        2 => {
            let mut d = vec![
                0x10 | rng.random_range(0..16) as u8,
                0x20 + rng.random_range(0..200) as u8,
            ];
            d.extend(random_bytes(rng, 6));
            (ext(REQUEST, &d), "first frame", Malformed)
        }
        // Consecutive frame out of the blue.
        3 => {
            let mut d = vec![0x20 | rng.random_range(0..16) as u8];
            d.extend(random_bytes(rng, 7));
            (ext(REQUEST, &d), "consecutive frame", Malformed)
        }
        // Flow control when nothing is being sent (every answer in the flood is a single
        // frame), with reserved status values too.
        4 => (
            ext(
                REQUEST,
                &[
                    0x30 | rng.random_range(0..16) as u8,
                    rng.next_u64() as u8,
                    rng.next_u64() as u8,
                ],
            ),
            "flow control with nothing in flight",
            Malformed,
        ),
        // Unknown operation code: 64..=255, far above the protocol's few op indices (and
        // above any it may add), as a complete single frame [seq, op].
        5 => (
            ext(
                REQUEST,
                &[
                    0x02,
                    rng.next_u64() as u8,
                    64 + rng.random_range(0..192) as u8,
                ],
            ),
            "unknown op",
            Unknown,
        ),
        // Reserved PCI types 4..=15.
        6 => {
            let mut d = vec![(4 + rng.random_range(0..12) as u8) << 4];
            let n = rng.random_range(0..8) as usize;
            d.extend(random_bytes(rng, n));
            (ext(REQUEST, &d), "reserved PCI type", Malformed)
        }
        // A Set (op 2) with a truncated value (needs 4 bytes).
        7 => (
            ext(
                REQUEST,
                &[0x05, rng.next_u64() as u8, 0x02, 0x02, 0x00, 0x00],
            ),
            "Set with a truncated value",
            Malformed,
        ),
        // Empty frame on the request id.
        _ => (ext(REQUEST, &[]), "empty frame", Malformed),
    }
}

/// The counter of an extended id other than node 0x80's request id, by the identifier plan of
/// docs/protocol.md (`priority:3 | EDP:1 | DP:1 | PF:8 | PS:8 | SA:8`, priority ignored, node
/// ids 0..=247): Proprietary A (PF 0xEF) from the host to any node, from any node to the host,
/// or to this node from any other source; Proprietary B (PF 0xFF) heartbeat (GE 0xA0), fault
/// event (0xA1) or telemetry ([`TELEMETRY_GE`]) of any node. All else is not this protocol's.
fn counter_of_extended(id: u32) -> Counted {
    const MAX_NODE: u8 = 247;
    let (pf, ps, sa) = ((id >> 16) as u8, (id >> 8) as u8, id as u8);
    let page_0 = id & (0b11 << 24) == 0;
    assert!(
        !(page_0 && pf == 0xEF && ps == NODE && sa == HOST),
        "the seed produced a request to the node ({id:#010X}): pick another"
    );
    let ours = page_0
        && match pf {
            0xEF => (sa == HOST && ps <= MAX_NODE) || (ps == HOST && sa <= MAX_NODE) || ps == NODE,
            0xFF => sa <= MAX_NODE && (matches!(ps, 0xA0 | 0xA1) || TELEMETRY_GE.contains(&ps)),
            _ => false,
        };
    if ours {
        Counted::Foreign
    } else {
        Counted::Ignored
    }
}

/// Anything else a bus might carry: foreign standard and extended ids, other nodes' requests,
/// spoofed responses, heartbeats and telemetry, remote frames.
fn foreign(rng: &mut ChaCha8Rng) -> (CanFrame, &'static str, Counted) {
    let data = {
        let n = rng.random_range(0..9) as usize;
        random_bytes(rng, n)
    };
    let extended = |id: u32, kind| (ext(id, &data), kind, counter_of_extended(id));
    match rng.random_range(0..6) {
        // A standard frame is never this protocol's (it uses 29-bit ids only).
        0 => (
            CanFrame::Data(
                CanDataFrame::new(
                    StandardId::new(rng.random_range(0..0x800) as u16).unwrap(),
                    &data,
                )
                .unwrap(),
            ),
            "standard id",
            Counted::Ignored,
        ),
        1 => extended(rng.random_range(0..1 << 29) as u32, "random extended id"),
        // Requests to nodes 0..=127.
        2 => extended(
            0x18EF_00F9 | (rng.random_range(0..0x80) as u32) << 8,
            "request to another node",
        ),
        3 => extended(0x18EF_F980, "spoofed response from node 0x80"),
        4 => {
            let ge =
                u64::from(*TELEMETRY_GE.start()) + rng.random_range(0..TELEMETRY_GE.len() as u64);
            extended(
                0x1CFF_0000 | (ge as u32) << 8 | rng.random_range(0..0x80) as u32,
                "another node's telemetry",
            )
        }
        // A remote frame on the request id is not a request.
        _ => (
            CanFrame::Remote(
                CanRemoteFrame::new_remote(
                    ExtendedId::new(REQUEST).unwrap(),
                    rng.random_range(0..9) as usize,
                )
                .unwrap(),
            ),
            "remote frame on the request id",
            Counted::Malformed,
        ),
    }
}

/// Counts, in a thread, the frames on the request id of node 0x80 (the flood's and
/// host-tool's requests and flow control): with the flood's own count this gives what
/// host-tool sent, so the node's total of frames read can be checked exactly.
struct RequestTap {
    count: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<()>,
}

impl RequestTap {
    fn start(iface: &str) -> Self {
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        let sock = socket_for(iface, REQUEST);
        // A queue that a burst of the flood cannot overflow while this thread waits for the
        // CPU (root in the VM: SO_RCVBUFFORCE; elsewhere SO_RCVBUF up to the system's limit).
        let (sol_socket, force, plain) = (
            nix::libc::SOL_SOCKET,
            nix::libc::SO_RCVBUFFORCE,
            nix::libc::SO_RCVBUF,
        );
        let size = 4 << 20;
        if sock.set_socket_option_int(sol_socket, force, size).is_err() {
            sock.set_socket_option_int(sol_socket, plain, size)
                .expect("receive buffer size");
        }
        let count = std::sync::Arc::new(AtomicU64::new(0));
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let (c, s) = (count.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::SeqCst) {
                if sock.read_frame().is_ok() {
                    c.fetch_add(1, Ordering::SeqCst);
                }
            }
            // What arrived before the stop and is still queued.
            while sock.read_frame().is_ok() {
                c.fetch_add(1, Ordering::SeqCst);
            }
        });
        Self {
            count,
            stop,
            thread,
        }
    }

    fn finish(self) -> u64 {
        use std::sync::atomic::Ordering;
        self.stop.store(true, Ordering::SeqCst);
        self.thread.join().expect("request tap");
        self.count.load(Ordering::SeqCst)
    }
}

/// Every read-write parameter by name, as host-tool reads them.
fn writable_params(iface: &str) -> Vec<(String, serde_json::Value)> {
    let text = host_tool_ok(iface, &["--json", "params"]);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("params --json");
    v["params"]
        .as_array()
        .expect("params list")
        .iter()
        .filter(|p| p["writable"] == true)
        .map(|p| (p["name"].as_str().unwrap().to_owned(), p["value"].clone()))
        .collect()
}

#[test]
fn ten_thousand_bad_frames_change_nothing_and_the_rotor_stays_up() {
    let iface = vcan("amb-p-flood");
    let dir = scratch("flood");
    // Everything sent on the node's request id over the whole run, from before the node
    // starts to after it stops.
    let tap = RequestTap::start(iface.name());
    // The node is polled every control step, as on the target, not every few steps.
    let batch = BATCH_STEPS.to_string();
    let sim = Sim::start(
        iface.name(),
        &dir,
        25.0,
        &["--poll-every", "1", "--batch", &batch],
    );
    stream_without_session(iface.name()); // the watcher below reads z from the telemetry
    let before = writable_params(iface.name());
    let counters = |i: &str| COUNTERS.map(|n| get_number(i, n) as u64);
    let counted_before = counters(iface.name());

    let tx = iface_socket(iface.name());
    let watch = socket(iface.name());
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_CAFE_F00D_0001);
    let mut sent = Sent::default();
    let mut worst_z = 0.0f32;
    for k in 0..10_000u32 {
        let (f, kind, counted) = if rng.random_range(0..2) == 0 {
            malformed_request(&mut rng)
        } else {
            foreign(&mut rng)
        };
        let on_request_id = matches!(f.id(), socketcan::Id::Extended(e) if e.as_raw() == REQUEST);
        tx.write_frame_insist(&f).expect("send");
        sent.add(kind, counted, on_request_id);
        // ~5,000 frames/s: fast enough to stress the node, slow enough that the kernel queues
        // of its socket do not overflow under emulation.
        if k % 50 == 49 {
            std::thread::sleep(Duration::from_millis(10));
            worst_z = worst_z.max(next_z(&watch).abs());
        }
    }
    // Levitating undisturbed, the rotor stays within a few µm of the setpoint (sensor noise
    // is about 0.24 µm rms); 10 µm leaves room for that and would catch any real upset.
    assert!(
        worst_z < 10e-6,
        "displacement reached {} um during the flood",
        worst_z * 1e6
    );

    let after = writable_params(iface.name());
    assert_eq!(before, after, "a parameter changed during the flood");
    // Every frame reached the node and landed in the counter the protocol gives its kind
    // (host-tool's own valid requests around the flood add to none of these).
    let counted_after = counters(iface.name());
    let counted: Vec<u64> = counted_after
        .iter()
        .zip(counted_before)
        .map(|(a, b)| a - b)
        .collect();
    let expected = [sent.malformed, sent.unknown, sent.foreign, 0];
    assert_eq!(
        counted, expected,
        "the node's {COUNTERS:?} grew by {counted:?} over the flood; the generator sent {sent:?}"
    );

    let summary = sim.finish(Duration::from_secs(300));
    let requests_seen = tap.finish();
    assert_eq!(summary["touchdowns"], 0, "{summary}");
    // The node read every frame of the flood and every frame host-tool sent it (all on the
    // request id: the tap's count less the flood's frames on it).
    let from_host_tool = requests_seen - sent.on_request_id;
    assert_eq!(
        summary["rx_frames"].as_u64(),
        Some(sent.total + from_host_tool),
        "the node read {} frames; the flood sent {} and host-tool {from_host_tool}: {summary}",
        summary["rx_frames"],
        sent.total
    );
    // The loop's timing. Deterministic part: the node's work per poll stays bounded whatever
    // arrives (controller::node::MAX_RX_PER_POLL = 16 frames read per poll).
    let max_rx = summary["max_rx_per_poll"].as_u64().unwrap();
    assert!(
        (1..=16).contains(&max_rx),
        "the node read {max_rx} frames in one poll: {summary}"
    );
    // The steps were timed: a clock that read zero would report no overrun for any load.
    let pace = &summary["pace"];
    for measured in ["max_batch_cpu_us", "max_step_cpu_us"] {
        assert!(
            pace[measured].as_u64().is_some_and(|us| us > 0),
            "{measured} is not positive: {summary}"
        );
    }
    // Measured part (crate vcan_sim::can::pace): an overrun is a step (plant and Realtime::step:
    // the target's sample interrupt) whose thread CPU time exceeded its own 100 µs
    // period; a batch overrun is a batch whose steps and polls together did not fit its
    // periods (the background could not keep up); a long poll, one longer than a period, is
    // reported (on the target the poll is preemptible background work); a late batch ended
    // more than the slack behind the schedule. Overruns are asserted on real hardware and in
    // the VM's instruction-counted clock, lateness only in the VM (where nothing else runs);
    // on an emulated CPU that follows the host's clock, host stalls are charged to the loop,
    // so there both are only reported (and counted as skipped). On one vCPU the kernel's
    // delivery of the flood runs mostly in the sender's context (vcan loops frames back in
    // `sendto`); the loop pays for reading them, as the node on the target pays for draining
    // its CAN FIFO.
    let clock = TestClock::detect();
    let mut out = std::io::stdout().lock(); // past libtest's capture: the figures show on a pass
    let _ = writeln!(
        out,
        "flood ({clock:?} clock): sent {} frames ({} malformed, {} unknown op, {} foreign, {} ignored; by kind {:?}); node read {} frames, at most {max_rx} per poll; max |z| {:.2} um (plant), {:.2} um (telemetry); {} overruns (steps over 100 us), longest step {} us CPU; {} polls over 100 us, longest {} us CPU; {} batch overruns, longest batch {} us CPU of {} us; {} late batches (max lag {} us)",
        sent.total,
        sent.malformed,
        sent.unknown,
        sent.foreign,
        sent.ignored,
        sent.per_kind,
        summary["rx_frames"],
        summary["max_abs_z_m"].as_f64().unwrap_or(f64::NAN) * 1e6,
        worst_z * 1e6,
        pace["overruns"],
        pace["max_step_cpu_us"],
        pace["long_polls"],
        summary["max_poll_cpu_us"],
        pace["batch_overruns"],
        pace["max_batch_cpu_us"],
        BATCH_STEPS * 100,
        pace["late"],
        pace["max_lag_us"],
    );
    drop(out);
    if clock.asserts_work("flood: no step overran its 100 us period") {
        assert_eq!(
            pace["overruns"], 0,
            "a step's work overran its period: {summary}"
        );
    }
    if clock.asserts_work("flood: every batch's steps and polls fit its periods") {
        assert_eq!(
            pace["batch_overruns"], 0,
            "the loop's work with its polls overran a batch's periods: {summary}"
        );
    }
    if clock.asserts_schedule("flood: no batch fell behind the schedule") {
        assert_eq!(
            pace["late"], 0,
            "the loop fell behind its schedule: {summary}"
        );
    }
    assert!(
        summary["max_abs_z_m"].as_f64().unwrap() < 10e-6,
        "{summary}"
    );
}

/// The node's counters of frames it refused or ignored, in the order of [`Counted`].
const COUNTERS: [&str; 4] = ["rx_malformed", "rx_unknown", "rx_foreign", "isotp_aborts"];

fn iface_socket(iface: &str) -> socketcan::CanSocket {
    let s = socketcan::CanSocket::open(iface).expect("open");
    s.set_write_timeout(Duration::from_secs(1))
        .expect("write timeout");
    s
}
