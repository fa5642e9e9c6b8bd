//! The node's UDS server over real vcan, with can-utils' `isotpsend`/`isotprecv` (the kernel's
//! ISO-TP stack) as the tester, against a running `vcan-sim run`:
//!
//! - every byte example of `docs/diagnostics.md`, read from the document and run as written
//!   (its setup lines first, from the default session), gets the documented answer or, where
//!   the document says so, none; the hard reset restarts the simulated node, which answers
//!   again from the default session;
//! - SecurityAccess unlocks a `2E` of g_ob that `host-tool get` sees, three wrong keys lock out
//!   (a DTC), and after the delay an unlock clears the DTC memory with `14 FF FF FF`;
//! - TesterPresent (functional, suppressed, sent with `cansend`) keeps the extended session
//!   past S3, and without it the node is back in the default session after S3 (5 s).
//!
//! Requests outside the document's examples go through a kernel ISO-TP socket
//! (`socketcan-isotp`, the same kernel stack can-utils uses, without two processes per request
//! under CPU emulation). The wire facts checked here are written out from the document, not
//! taken from `proto` (except the SecurityAccess key, `proto::auth`'s CMAC).

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{Sim, host_tool_ok, scratch};
use socketcan_isotp::{ExtendedId, IsoTpSocket};
use vcan_tests::{
    Background, DEFAULT_TIMEOUT, bin_path, receivers, run_ok, vcan, wait_for_receivers,
};

const DOC: &str = include_str!("../../docs/diagnostics.md");
const PHYS: &str = "18DA80F1";
const RESP: &str = "18DAF180";
/// Live-data DIDs whose value moves with the plant and the clock (z, i, d_hat, uptime):
/// compared by length only, in `62` records and in `59 04` snapshots.
const MOVING: [[u8; 2]; 4] = [[0x41, 0x00], [0x41, 0x01], [0x41, 0x02], [0x41, 0x05]];

/// One example of the document.
#[derive(Debug)]
struct Example {
    title: String,
    setup: Vec<String>,
    send: String,
    /// `None`: the document says no response.
    expect: Option<Vec<u8>>,
}

fn hex_bytes(text: &str) -> Vec<u8> {
    text.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap_or_else(|_| panic!("hex byte `{b}`")))
        .collect()
}

fn examples() -> Vec<Example> {
    let mut out = Vec::new();
    let mut lines = DOC
        .lines()
        .skip_while(|l| !l.contains("BEGIN GENERATED: examples"));
    while let Some(l) = lines.next() {
        let Some(title) = l.strip_prefix("#### ") else {
            continue;
        };
        assert_eq!(lines.next(), Some(""));
        assert_eq!(lines.next(), Some("```sh"));
        let mut ex = Example {
            title: title.to_owned(),
            setup: Vec::new(),
            send: String::new(),
            expect: None,
        };
        for l in lines.by_ref() {
            if let Some(cmd) = l.strip_suffix("   # first") {
                ex.setup.push(cmd.to_owned());
            } else if l.contains("| isotpsend ") {
                ex.send = l.to_owned();
            } else if l == "# no response" {
                ex.expect = None;
            } else if l.starts_with("# isotprecv ") {
                ex.expect = Some(Vec::new());
            } else if l == "```" {
                break;
            } else if ex.expect.is_some() {
                ex.expect = Some(hex_bytes(l));
            }
        }
        assert!(!ex.send.is_empty(), "{title}: no isotpsend line");
        out.push(ex);
    }
    assert!(out.len() >= 10, "the document's examples: {out:?}");
    out
}

/// A tester on `iface`: `isotprecv` started first, then the `isotpsend` pipeline; returns
/// what `isotprecv` printed (`None` when nothing came within `wait`).
struct Tester {
    iface: String,
}

impl Tester {
    /// A document command for this test's interface, `host-tool` the binary under test.
    fn for_iface(&self, cmd: &str) -> String {
        let cmd = cmd.replace(" vcan0", &format!(" {}", self.iface));
        match cmd.strip_prefix("host-tool ") {
            Some(rest) => format!("{} {rest}", bin_path("host-tool").display()),
            None => cmd,
        }
    }

    fn exchange(&self, send_cmd: &str, wait: Duration) -> Option<Vec<u8>> {
        let recv_cmd = format!("exec isotprecv -s {PHYS} -d {RESP} -p CC {}", self.iface);
        let before = receivers(&self.iface);
        let mut recv = Background::spawn(Command::new("sh").args(["-c", &recv_cmd]));
        wait_for_receivers(&self.iface, before + 1, DEFAULT_TIMEOUT);
        run_ok(
            Command::new("sh").args(["-c", &self.for_iface(send_cmd)]),
            DEFAULT_TIMEOUT,
        );
        let start = Instant::now();
        while start.elapsed() < wait {
            if recv.try_status().is_some() {
                break; // isotprecv ends after one message
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let out = recv.kill();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        (!text.trim().is_empty()).then(|| hex_bytes(&text))
    }

    /// A request through a kernel ISO-TP socket (the same kernel stack as can-utils, without
    /// starting two processes per request: the VM emulates the CPU); its final answer.
    fn request(&self, bytes: &str) -> Vec<u8> {
        let id = |hex: &str| ExtendedId::new(u32::from_str_radix(hex, 16).unwrap()).unwrap();
        let mut socket =
            IsoTpSocket::open_with_opts(&self.iface, id(RESP), id(PHYS), None, None, None)
                .unwrap_or_else(|e| panic!("kernel ISO-TP socket on {}: {e}", self.iface));
        socket.set_nonblocking(true).expect("non-blocking");
        socket.write(&hex_bytes(bytes)).expect("ISO-TP write");
        let mut start = Instant::now();
        loop {
            match socket.read() {
                // responsePending (a `2E` under the stability guard's check): as a tester
                // does (ISO 14229-1), wait on for the final answer, within P2* again
                Ok([0x7F, _, 0x78]) => start = Instant::now(),
                Ok(answer) => return answer.to_vec(),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    assert!(start.elapsed() < DEFAULT_TIMEOUT, "no answer to {bytes}");
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(e) => panic!("ISO-TP read after {bytes}: {e}"),
            }
        }
    }

    fn cansend(&self, frame: &str) {
        run_ok(
            Command::new("cansend").args([&self.iface, frame]),
            DEFAULT_TIMEOUT,
        );
    }
}

/// Record lengths by DID, from the document's DID table (`| `DID` | name | encoding | bytes |`).
fn record_lengths() -> Vec<(u16, usize)> {
    DOC.lines()
        .skip_while(|l| !l.contains("BEGIN GENERATED: dids"))
        .take_while(|l| !l.contains("END GENERATED: dids"))
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let did = u16::from_str_radix(cells.get(1)?.trim_matches('`'), 16).ok()?;
            Some((did, cells.get(4)?.parse().ok()?))
        })
        .collect()
}

/// `62` answers and `59 04` snapshots compared record by record, the moving values by length
/// only.
fn same_answer(got: &[u8], want: &[u8]) -> bool {
    let start = match want {
        [0x62, ..] => 1,
        [0x59, 0x04, ..] => 6,
        _ => return got == want,
    };
    if got.len() != want.len() {
        return false;
    }
    let lengths = record_lengths();
    let mut masked = got.to_vec();
    let mut i = start;
    while i + 2 <= want.len() {
        if want[0] == 0x59 && (i - start) % (2 + 5 * 2 + 17) == 0 {
            i += 2; // a snapshot's record number and DID count
        }
        let did = u16::from_be_bytes([want[i], want[i + 1]]);
        let Some(&(_, len)) = lengths.iter().find(|(d, _)| *d == did) else {
            return false;
        };
        if MOVING.contains(&[want[i], want[i + 1]]) && i + 2 + len <= want.len() {
            masked[i + 2..i + 2 + len].copy_from_slice(&want[i + 2..i + 2 + len]);
        }
        i += 2 + len;
    }
    masked == want
}

#[test]
fn document_examples_run_as_written() {
    let iface = vcan("amb-uds-doc");
    let dir = scratch("uds-doc");
    let mut sim = Sim::start(iface.name(), &dir, 600.0, &[]);
    let t = Tester {
        iface: iface.name().to_owned(),
    };
    let mut ran = 0;
    for ex in examples() {
        // Each example starts from the default session (communication and DTC setting on).
        assert_eq!(t.request("10 01")[..2], [0x50, 0x01], "{}", ex.title);
        if ex.title.contains("when landed") {
            host_tool_ok(iface.name(), &["land"]);
            vcan_tests::wait_until("landed (DID 4107 = 0)", DEFAULT_TIMEOUT, || {
                t.request("22 41 07") == [0x62, 0x41, 0x07, 0x00]
            });
        }
        for cmd in &ex.setup {
            if cmd.starts_with("echo ") {
                let answer = t.exchange(cmd, DEFAULT_TIMEOUT);
                assert!(answer.is_some(), "{}: {cmd}", ex.title);
            } else {
                let cmd = t.for_iface(cmd);
                run_ok(Command::new("sh").args(["-c", &cmd]), DEFAULT_TIMEOUT);
            }
        }
        let wait = if ex.expect.is_some() {
            DEFAULT_TIMEOUT
        } else {
            Duration::from_millis(1500)
        };
        let got = t.exchange(&ex.send, wait);
        match (&ex.expect, &got) {
            (Some(want), Some(got)) => assert!(
                same_answer(got, want),
                "{}: got {got:02X?}, the document says {want:02X?}",
                ex.title
            ),
            (None, None) => {}
            _ => panic!("{}: got {got:02X?}, expected {:02X?}", ex.title, ex.expect),
        }
        if ex.title.contains("reset when landed") {
            vcan_tests::wait_until("the reset in the simulator's log", DEFAULT_TIMEOUT, || {
                sim.proc.stderr_so_far().contains("ECU reset")
            });
            // The restarted node answers, from the default session, and lifts off again.
            assert_eq!(t.request("22 F1 86"), [0x62, 0xF1, 0x86, 0x01]);
            vcan_tests::wait_until("levitating after the reset", DEFAULT_TIMEOUT, || {
                t.request("22 41 07") == [0x62, 0x41, 0x07, 0x02]
            });
        }
        ran += 1;
    }
    assert!(ran >= 10);
    assert!(
        sim.proc.try_status().is_none(),
        "{}",
        sim.proc.stderr_so_far()
    );
}

#[test]
fn tester_present_keeps_the_session_past_s3() {
    let iface = vcan("amb-uds-s3");
    let dir = scratch("uds-s3");
    let _sim = Sim::start(iface.name(), &dir, 600.0, &[]);
    let t = Tester {
        iface: iface.name().to_owned(),
    };
    assert_eq!(t.request("10 03")[..2], [0x50, 0x03]);
    // 8 s with a functional, suppressed TesterPresent every 2 s: still extended.
    for _ in 0..4 {
        std::thread::sleep(Duration::from_secs(2));
        t.cansend("18DB33F1#023E80CCCCCCCCCC");
    }
    assert_eq!(t.request("22 F1 86"), [0x62, 0xF1, 0x86, 0x03]);
    // Silence past S3 (5 s): back to the default session.
    std::thread::sleep(Duration::from_millis(6500));
    assert_eq!(t.request("22 F1 86"), [0x62, 0xF1, 0x86, 0x01]);
}

#[test]
fn security_access_unlocks_a_write_locks_out_and_clears_dtcs() {
    use proto::auth::{Key, security_access_key};
    use std::os::unix::fs::OpenOptionsExt;

    let iface = vcan("amb-uds-sec");
    let dir = scratch("uds-sec");
    let secret = *b"vcan-uds-key-001";
    let key_file = dir.join("node.key");
    let hex: String = secret.iter().map(|b| format!("{b:02x}")).collect();
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&key_file)
        .and_then(|mut f| std::io::Write::write_all(&mut f, hex.as_bytes()))
        .expect("key file");
    let key_arg = key_file.to_string_lossy().into_owned();
    let _sim = Sim::start(iface.name(), &dir, 600.0, &["--key-file", &key_arg]);
    let t = Tester {
        iface: iface.name().to_owned(),
    };
    let spaced = |b: &[u8]| {
        b.iter()
            .map(|x| format!("{x:02X}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    // g_ob = 0.55 (f32 0x3F0CCCCD), DID 0x4002.
    let write = "2E 40 02 3F 0C CC CD";
    assert_eq!(t.request("10 03")[..2], [0x50, 0x03]);
    assert_eq!(t.request(write), [0x7F, 0x2E, 0x33], "locked");
    // The power-up delay (10 s) first.
    vcan_tests::wait_until(
        "a seed after the power-up delay",
        Duration::from_secs(40),
        || {
            t.request("10 03");
            t.request("27 01")[0] == 0x67
        },
    );
    let seed = t.request("27 01");
    assert_eq!(seed.len(), 18, "67 01 and 16 bytes: {seed:02X?}");
    let node = proto::NodeId::DEFAULT;
    let answer = security_access_key(&Key::from_bytes(secret), node, &seed[2..]);
    assert_eq!(
        t.request(&format!("27 02 {}", spaced(&answer))),
        [0x67, 0x02]
    );
    assert_eq!(t.request(write), [0x6E, 0x40, 0x02]);
    let g_ob = common::get_number(iface.name(), "g_ob");
    assert!((g_ob - 0.55).abs() < 1e-6, "host-tool get g_ob: {g_ob}");
    // A new session relocks; three wrong keys lock out.
    assert_eq!(t.request("10 03")[..2], [0x50, 0x03]);
    for nrc in [0x35, 0x35, 0x36] {
        assert_eq!(t.request("27 01")[..2], [0x67, 0x01]);
        let wrong = format!("27 02 {}", spaced(&[0u8; 16]));
        assert_eq!(t.request(&wrong), [0x7F, 0x27, nrc]);
    }
    assert_eq!(t.request("27 01"), [0x7F, 0x27, 0x37]);
    // The lockout is a DTC (P1A21-00: 1A 21 00), failed this cycle.
    assert_eq!(
        t.request("19 02 2F"),
        [0x59, 0x02, 0xFF, 0x1A, 0x21, 0x00, 0x27]
    );
    // After the delay: unlock, and clear the DTC memory.
    vcan_tests::wait_until("a seed after the lockout", Duration::from_secs(40), || {
        t.request("10 03");
        t.request("27 01")[0] == 0x67
    });
    let seed = t.request("27 01");
    let answer = security_access_key(&Key::from_bytes(secret), node, &seed[2..]);
    assert_eq!(
        t.request(&format!("27 02 {}", spaced(&answer))),
        [0x67, 0x02]
    );
    assert_eq!(t.request("14 FF FF FF"), [0x54]);
    assert_eq!(t.request("19 02 2F"), [0x59, 0x02, 0xFF]);
}
