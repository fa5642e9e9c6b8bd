//! 10,000 random and malformed frames sent at a levitating `vcan-sim run` node change no
//! parameter, the loop keeps its timing (no overrun counted) and the rotor stays levitated;
//! the node counts what it ignored.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::time::Duration;

use common::{Sim, get_number, host_tool_ok, next_z, scratch, socket};
use socketcan::{
    CanDataFrame, CanFrame, CanRemoteFrame, EmbeddedFrame, ExtendedId, Socket, StandardId,
};
use vcan_tests::{TestClock, vcan};

/// xorshift64*: a fixed, seedable stream so a failure can be replayed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// Control steps per paced batch of the simulator (100 µs each).
const BATCH_STEPS: u64 = 20;

const REQUEST: u32 = 0x18EF_80F9; // host -> node 0x80

fn ext(id: u32, data: &[u8]) -> CanFrame {
    CanFrame::Data(CanDataFrame::new(ExtendedId::new(id).unwrap(), data).unwrap())
}

/// A malformed request to the node: every one of these must be refused or ignored, never
/// executed. None is a well-formed request.
fn malformed_request(rng: &mut Rng) -> CanFrame {
    match rng.below(9) {
        // Single frame claiming more bytes than it carries.
        0 => {
            let have = rng.below(6) as usize;
            let mut d = vec![(have as u8 + 1 + rng.below(3) as u8).min(7)];
            d.extend(rng.bytes(have));
            ext(REQUEST, &d)
        }
        // Single frame of length 0, or the CAN FD escape, on classic CAN.
        1 => ext(REQUEST, &[0x00, 1, 2, 3]),
        // First frame announcing a long message that never continues.
        2 => {
            let mut d = vec![0x10 | rng.below(16) as u8, 0x20 + rng.below(200) as u8];
            d.extend(rng.bytes(6));
            ext(REQUEST, &d)
        }
        // Consecutive frame out of the blue.
        3 => {
            let mut d = vec![0x20 | rng.below(16) as u8];
            d.extend(rng.bytes(7));
            ext(REQUEST, &d)
        }
        // Flow control when nothing is being sent, with reserved status values too.
        4 => ext(
            REQUEST,
            &[
                0x30 | rng.below(16) as u8,
                rng.next() as u8,
                rng.next() as u8,
            ],
        ),
        // Unknown operation code (ops are 0..=9).
        5 => ext(
            REQUEST,
            &[0x02, rng.next() as u8, 10 + rng.below(240) as u8],
        ),
        // Reserved PCI types 4..=15.
        6 => {
            let mut d = vec![(4 + rng.below(12) as u8) << 4];
            let n = rng.below(8) as usize;
            d.extend(rng.bytes(n));
            ext(REQUEST, &d)
        }
        // A Set with a truncated value (needs 4 bytes).
        7 => ext(REQUEST, &[0x05, rng.next() as u8, 0x02, 0x02, 0x00, 0x00]),
        // Empty frame on the request id.
        _ => ext(REQUEST, &[]),
    }
}

/// Anything else a bus might carry: foreign standard and extended ids, other nodes' requests,
/// spoofed responses, heartbeats and telemetry, remote frames.
fn foreign(rng: &mut Rng) -> CanFrame {
    let data = {
        let n = rng.below(9) as usize;
        rng.bytes(n)
    };
    match rng.below(6) {
        0 => CanFrame::Data(
            CanDataFrame::new(StandardId::new(rng.below(0x800) as u16).unwrap(), &data).unwrap(),
        ),
        1 => ext(rng.below(1 << 29) as u32, &data),
        2 => ext(0x18EF_00F9 | (rng.below(0x80) as u32) << 8, &data), // requests to nodes 0..=127
        3 => ext(0x18EF_F980, &data),                                 // a spoofed response from us
        4 => ext(
            0x1CFF_B000 | (rng.below(7) as u32) << 8 | rng.below(0x80) as u32,
            &data,
        ), // other nodes' telemetry
        _ => CanFrame::Remote(
            CanRemoteFrame::new_remote(ExtendedId::new(REQUEST).unwrap(), rng.below(9) as usize)
                .unwrap(),
        ),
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
    // The node is polled every control step, as on the target, not every few steps.
    let batch = BATCH_STEPS.to_string();
    let sim = Sim::start(
        iface.name(),
        &dir,
        25.0,
        &["--poll-every", "1", "--batch", &batch],
    );
    let before = writable_params(iface.name());
    let ignored = |i: &str| {
        ["rx_malformed", "rx_unknown", "rx_foreign", "isotp_aborts"]
            .iter()
            .map(|n| get_number(i, n))
            .sum::<f64>()
    };
    let ignored_before = ignored(iface.name());

    let tx = iface_socket(iface.name());
    let watch = socket(iface.name());
    let mut rng = Rng(0x5EED_CAFE_F00D_0001);
    let mut worst_z = 0.0f32;
    for k in 0..10_000u32 {
        let f = if rng.below(2) == 0 {
            malformed_request(&mut rng)
        } else {
            foreign(&mut rng)
        };
        tx.write_frame_insist(&f).expect("send");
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
    // The frames reached the node: it counted them as malformed, unknown, foreign or aborted.
    let counted = ignored(iface.name()) - ignored_before;
    assert!(
        counted > 2000.0,
        "the node counted only {counted} of the bad frames"
    );

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
    // The loop's timing. Deterministic part: the node's work per poll stays bounded whatever
    // arrives (controller::node::MAX_RX_PER_POLL = 16 frames read per poll).
    let max_rx = summary["max_rx_per_poll"].as_u64().unwrap();
    assert!(
        (1..=16).contains(&max_rx),
        "the node read {max_rx} frames in one poll: {summary}"
    );
    // Measured part: an overrun is a batch whose thread CPU time exceeded the time it stands
    // for; a late batch ended more than the slack behind the schedule. Overruns are asserted
    // on real hardware and in the VM's instruction-counted clock, lateness only in the VM
    // (where nothing else runs); on an emulated CPU that follows the host's clock, host stalls
    // are charged to the loop, so there both are only reported. On one vCPU the kernel's
    // delivery of the flood runs mostly in the sender's context (vcan loops frames back in
    // `sendto`); the loop pays for reading them, as the node on the target pays for draining
    // its CAN FIFO.
    let clock = TestClock::detect();
    let mut out = std::io::stdout().lock(); // past libtest's capture: the figures show on a pass
    let _ = writeln!(
        out,
        "flood ({clock:?} clock): node read {} frames, at most {max_rx} per poll; max |z| {:.2} um (plant), {:.2} um (telemetry); {} overruns, {} late batches (max lag {} us), longest batch {} us CPU of {} us, longest poll {} us CPU{}",
        summary["rx_frames"],
        summary["max_abs_z_m"].as_f64().unwrap_or(f64::NAN) * 1e6,
        worst_z * 1e6,
        summary["pace"]["overruns"],
        summary["pace"]["late"],
        summary["pace"]["max_lag_us"],
        summary["pace"]["max_batch_cpu_us"],
        BATCH_STEPS * 100,
        summary["max_poll_cpu_us"],
        if clock.times_work_faithfully() {
            ""
        } else {
            " (host clock: timing reported, not asserted)"
        }
    );
    if clock.times_work_faithfully() {
        assert_eq!(
            summary["pace"]["overruns"], 0,
            "the loop's work overran its period: {summary}"
        );
    }
    if clock.schedule_is_isolated() {
        assert_eq!(
            summary["pace"]["late"], 0,
            "the loop fell behind its schedule: {summary}"
        );
    }
    assert!(
        summary["max_abs_z_m"].as_f64().unwrap() < 10e-6,
        "{summary}"
    );
}

fn iface_socket(iface: &str) -> socketcan::CanSocket {
    let s = socketcan::CanSocket::open(iface).expect("open");
    s.set_write_timeout(Duration::from_secs(1))
        .expect("write timeout");
    s
}
