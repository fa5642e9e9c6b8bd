//! The Linux kernel's ISO-TP stack (`can-isotp`) as an independent peer of the node's own
//! ISO-TP, over real vcan against a running `vcan-sim run`:
//!
//! - the spec's `isotpsend`/`isotprecv` example, read from `docs/protocol.md` and run as
//!   written, gets the documented answer;
//! - through a kernel ISO-TP socket (`socketcan-isotp`) the node's multi-frame answers arrive
//!   whole, with the kernel doing flow control: `Info` matches this build's protocol version
//!   and schema hash, and `Describe` lists the catalogue entry for entry as `proto` defines it;
//! - when the kernel asks for a block size and a separation time, the node keeps to both
//!   (seen in `candump`'s kernel timestamps).

#[path = "host_tool_common/mod.rs"]
mod common;

use std::io::Write;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{Sim, scratch};
use proto::codec::{decode_response, encode_request};
use proto::messages::{Op, Reply, Request};
use proto::value::ParamId;
use proto::{Access, CATALOGUE, PROTOCOL_VERSION, SCHEMA_HASH};
use socketcan_isotp::{ExtendedId, FlowControlOptions, IsoTpSocket};
use vcan_tests::{
    Background, DEFAULT_TIMEOUT, LogLine, TestClock, candump_log, receivers, run_ok, vcan,
    wait_for_receivers,
};

const SPEC: &str = include_str!("../../docs/protocol.md");
/// Host (0xF9) to node 0x80, and back: the identifier pair of the spec's id plan.
const REQUEST_ID: u32 = 0x18EF_80F9;
const RESPONSE_ID: u32 = 0x18EF_F980;

/// The spec's ISO-TP example: the `isotprecv` command and the `isotpsend` pipeline, for vcan0.
fn spec_isotp_example() -> (String, String) {
    let mut lines = SPEC.lines().skip_while(|l| !l.starts_with("isotprecv "));
    let recv = lines
        .next()
        .expect("an isotprecv example in docs/protocol.md");
    let send = lines
        .next()
        .filter(|l| l.contains("| isotpsend "))
        .expect("the isotpsend line after the isotprecv line");
    (
        recv.trim_end_matches('&').trim().to_owned(),
        send.trim().to_owned(),
    )
}

/// Hex bytes as `isotprecv` prints them.
fn hex_bytes(text: &str) -> Vec<u8> {
    text.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap_or_else(|_| panic!("hex byte `{b}`")))
        .collect()
}

#[test]
fn spec_example_with_isotpsend_and_isotprecv_gets_g_ob() {
    let (recv_cmd, send_cmd) = spec_isotp_example();
    assert!(
        send_cmd.starts_with("echo \"01 01 02\""),
        "the example is Get g_ob, seq 1: {send_cmd}"
    );
    let iface = vcan("amb-p-isotp");
    let dir = scratch("isotp-spec");
    let sim = Sim::start(iface.name(), &dir, 20.0, &[]);

    // `exec`: the tool replaces the shell, so a timeout's kill reaches it.
    let for_iface = |cmd: &str| {
        format!(
            "exec {}",
            cmd.replace(" vcan0", &format!(" {}", iface.name()))
        )
    };
    let before = receivers(iface.name());
    let recv = Background::spawn(Command::new("sh").args(["-c", &for_iface(&recv_cmd)]));
    wait_for_receivers(iface.name(), before + 1, DEFAULT_TIMEOUT);
    // A pipeline: `exec` would apply to its first command only, so this one keeps its shell.
    let send_for_iface = send_cmd.replace(" vcan0", &format!(" {}", iface.name()));
    run_ok(
        Command::new("sh").args(["-c", &send_for_iface]),
        DEFAULT_TIMEOUT,
    );
    let out = recv.finish(DEFAULT_TIMEOUT); // isotprecv ends after one message
    let payload = hex_bytes(&String::from_utf8_lossy(&out.stdout));
    let response = decode_response(&payload)
        .unwrap_or_else(|e| panic!("isotprecv printed {payload:02X?}: {e:?}"));
    assert_eq!(response.seq, 1, "{response:?}");
    match response.reply {
        Reply::Value { id, raw } => {
            assert_eq!(id, ParamId(0x02), "g_ob's key");
            assert_eq!(f32::from_bits(raw.bits()), 0.7, "the factory g_ob");
        }
        other => panic!("expected g_ob's value, got {other:?}"),
    }
    drop(sim);
}

/// A kernel ISO-TP socket on the host's side of the identifier pair.
struct KernelIsoTp {
    socket: IsoTpSocket,
    seq: u8,
}

impl KernelIsoTp {
    /// A socket whose flow control asks for `flow` (the kernel's default: all frames at once,
    /// no separation time).
    fn open(iface: &str, flow: Option<FlowControlOptions>) -> Self {
        let socket = IsoTpSocket::open_with_opts(
            iface,
            ExtendedId::new(RESPONSE_ID).unwrap(),
            ExtendedId::new(REQUEST_ID).unwrap(),
            None,
            flow,
            None,
        )
        .unwrap_or_else(|e| panic!("kernel ISO-TP socket on {iface}: {e}"));
        socket.set_nonblocking(true).expect("non-blocking");
        Self { socket, seq: 0 }
    }

    /// Sends `op` and returns the raw answer with this request's sequence number.
    fn ask(&mut self, op: Op) -> Vec<u8> {
        self.seq = self.seq.wrapping_add(1);
        let mut buf = [0u8; 16];
        let bytes = encode_request(&Request { seq: self.seq, op }, &mut buf).expect("encode");
        self.socket.write(bytes).expect("ISO-TP write");
        let start = Instant::now();
        loop {
            match self.socket.read() {
                Ok(answer) => {
                    let answer = answer.to_vec();
                    if answer.first() == Some(&self.seq) {
                        return answer;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    assert!(
                        start.elapsed() < DEFAULT_TIMEOUT,
                        "no answer to {op:?} within {DEFAULT_TIMEOUT:?}"
                    );
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(e) => panic!("ISO-TP read after {op:?}: {e}"),
            }
        }
    }
}

#[test]
fn kernel_isotp_reads_info_and_the_whole_catalogue() {
    let iface = vcan("amb-p-isotp-cat");
    let dir = scratch("isotp-catalogue");
    let sim = Sim::start(iface.name(), &dir, 30.0, &[]);
    let mut peer = KernelIsoTp::open(iface.name(), None);

    let bytes = peer.ask(Op::Info);
    assert!(
        bytes.len() > 7,
        "Info takes more than one frame ({} bytes)",
        bytes.len()
    );
    let info = match decode_response(&bytes).expect("Info decodes").reply {
        Reply::Info(info) => info,
        other => panic!("expected Info, got {other:?}"),
    };
    assert_eq!(info.protocol_version, PROTOCOL_VERSION);
    assert_eq!(info.schema_hash.0, SCHEMA_HASH);
    assert_eq!(info.node_id, 0x80);
    assert_eq!(usize::from(info.param_count), CATALOGUE.len());

    for (i, spec) in CATALOGUE.iter().enumerate() {
        let index = u8::try_from(i).expect("catalogue indices are u8 on the wire");
        let bytes = peer.ask(Op::Describe { index });
        let response = decode_response(&bytes)
            .unwrap_or_else(|e| panic!("Describe {index}: {e:?} in {bytes:02X?}"));
        let Reply::Descriptor(got) = response.reply else {
            panic!("expected the descriptor of entry {index}, got {response:?}");
        };
        // Everything but the current value is the catalogue's; writable parameters of a
        // fresh node hold their factory defaults.
        assert_eq!(got, spec.descriptor(index, got.value), "entry {index}");
        if spec.access == Access::ReadWrite {
            assert_eq!(got.value, got.default, "{} on a fresh node", spec.name);
        }
    }
    // Past the end: a typed refusal, not silence.
    let past = peer.ask(Op::Describe {
        index: info.param_count,
    });
    assert!(
        matches!(
            decode_response(&past).expect("decodes").reply,
            Reply::Error(_)
        ),
        "{past:02X?}"
    );
    drop(sim);
}

/// Block size and separation time the kernel's flow control asks the node for.
const BLOCK_SIZE: u8 = 2;
const ST_MIN_MS: u8 = 5;

#[test]
fn node_keeps_the_block_size_and_separation_time_the_kernel_asks_for() {
    let iface = vcan("amb-p-isotp-fc");
    let dir = scratch("isotp-flow");
    let sim = Sim::start(iface.name(), &dir, 30.0, &[]);
    // The entry with the longest description: the most consecutive frames.
    let (index, spec) = CATALOGUE
        .iter()
        .enumerate()
        .max_by_key(|(_, s)| s.doc.len())
        .expect("a catalogue");
    let index = u8::try_from(index).unwrap();

    // candump -L (kernel timestamps) of both directions of the pair.
    let filters = [
        format!("{RESPONSE_ID:08X}:1FFFFFFF"),
        format!("{REQUEST_ID:08X}:1FFFFFFF"),
    ];
    let dump = candump_log(iface.name(), None, &[&filters[0], &filters[1]]);
    let flow = FlowControlOptions::new(BLOCK_SIZE, ST_MIN_MS, 0);
    let mut peer = KernelIsoTp::open(iface.name(), Some(flow));
    let bytes = peer.ask(Op::Describe { index });
    let Reply::Descriptor(got) = decode_response(&bytes).expect("decodes").reply else {
        panic!("expected a descriptor: {bytes:02X?}");
    };
    assert_eq!(got, spec.descriptor(index, got.value));
    std::thread::sleep(Duration::from_millis(300)); // candump prints the last frames
    let log = dump.kill();
    let lines = LogLine::parse_all(&String::from_utf8_lossy(&log.stdout)).expect("candump -L");

    // The node's frames of this answer, in bus order, with the kernel's flow control between.
    let first = lines
        .iter()
        .position(|l| {
            l.frame.id == RESPONSE_ID && l.frame.data.first().is_some_and(|b| b >> 4 == 1)
        })
        .expect("the answer's first frame in candump");
    let (mut in_block, mut blocks, mut cfs, mut cf_times) = (None::<u8>, 0, 0, Vec::new());
    let mut min_gap_ms = f64::INFINITY;
    for l in &lines[first + 1..] {
        let pci = l.frame.data.first().copied().unwrap_or(0xFF) >> 4;
        match (l.frame.id, pci) {
            (REQUEST_ID, 3) => {
                assert_eq!(
                    l.frame.data[..3],
                    [0x30, BLOCK_SIZE, ST_MIN_MS],
                    "the kernel's flow control"
                );
                in_block = Some(0);
                blocks += 1;
                cf_times.clear();
            }
            (RESPONSE_ID, 2) => {
                let sent = in_block.expect("a consecutive frame before any flow control");
                assert!(
                    sent < BLOCK_SIZE,
                    "more than {BLOCK_SIZE} consecutive frames without flow control"
                );
                in_block = Some(sent + 1);
                cfs += 1;
                if let Some(&prev) = cf_times.last() {
                    min_gap_ms = min_gap_ms.min((l.timestamp - prev) * 1e3);
                }
                cf_times.push(l.timestamp);
            }
            _ => break, // the answer is complete: what follows is another exchange
        }
    }
    let frames_needed = (bytes.len() - 6).div_ceil(7);
    assert_eq!(
        cfs,
        frames_needed,
        "consecutive frames of {} bytes",
        bytes.len()
    );
    assert_eq!(
        blocks,
        frames_needed.div_ceil(usize::from(BLOCK_SIZE)),
        "one flow control per block of {BLOCK_SIZE}"
    );
    // The node sends a frame only once its clock has passed the separation time; allow 1 ms
    // between reading its clock and the frame reaching the kernel.
    let clock = TestClock::detect();
    let _ = writeln!(
        std::io::stdout().lock(),
        "isotp flow control ({clock:?} clock): {frames_needed} consecutive frames in {blocks} blocks of {BLOCK_SIZE}, shortest separation {min_gap_ms:.2} ms (asked {ST_MIN_MS} ms)"
    );
    if clock.asserts_work("isotp: consecutive frames at least STmin apart") {
        assert!(
            min_gap_ms >= f64::from(ST_MIN_MS) - 1.0,
            "consecutive frames {min_gap_ms:.2} ms apart, asked for {ST_MIN_MS} ms"
        );
    }
    drop(sim);
}
