//! The Linux kernel's ISO-TP stack (`can-isotp`) as an independent peer of the node's own
//! ISO-TP, over real vcan against a running `vcan-sim run`:
//!
//! - the spec's `isotpsend`/`isotprecv` example, read from `docs/protocol.md` and run as
//!   written, gets the documented answer;
//! - through a kernel ISO-TP socket (`socketcan-isotp`) the node's multi-frame answers arrive
//!   whole, with the kernel doing flow control: `Info` matches this build's protocol version
//!   and schema hash, and `Describe` lists the catalogue entry for entry as `proto` defines it.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{Sim, scratch};
use proto::codec::{decode_response, encode_request};
use proto::messages::{Op, Reply, Request};
use proto::value::ParamId;
use proto::{Access, CATALOGUE, PROTOCOL_VERSION, SCHEMA_HASH};
use socketcan_isotp::{ExtendedId, IsoTpSocket};
use vcan_tests::{Background, DEFAULT_TIMEOUT, receivers, run_ok, vcan, wait_for_receivers};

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

    let for_iface = |cmd: &str| cmd.replace(" vcan0", &format!(" {}", iface.name()));
    let before = receivers(iface.name());
    let recv = Background::spawn(Command::new("sh").args(["-c", &for_iface(&recv_cmd)]));
    wait_for_receivers(iface.name(), before + 1, DEFAULT_TIMEOUT);
    run_ok(
        Command::new("sh").args(["-c", &for_iface(&send_cmd)]),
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
    fn open(iface: &str) -> Self {
        let socket = IsoTpSocket::open(
            iface,
            ExtendedId::new(RESPONSE_ID).unwrap(),
            ExtendedId::new(REQUEST_ID).unwrap(),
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
    let mut peer = KernelIsoTp::open(iface.name());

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

    for (index, spec) in (0u8..).zip(CATALOGUE) {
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
