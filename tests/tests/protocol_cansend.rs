//! The protocol spec's exact-byte example, sent with can-utils' `cansend` to a running
//! `vcan-sim run` node, gets the documented response, read back by `candump`.
//!
//! The example is read from `docs/protocol.md` itself (its first `cansend` line and the
//! response line under it), so the test follows the spec as written: "Get `g_ob` (seq 1)" —
//! an ISO-TP single frame `03 01 01 02` (seq 1, op Get, key 0x02) on `18EF80F9`, answered on
//! `18EFF980` with seq 1, reply Value, key 0x02 and the f32 value.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{Sim, scratch};
use vcan_tests::{DEFAULT_TIMEOUT, LogLine, PlainFrame, can_util, candump_log, run_ok, vcan};

const SPEC: &str = include_str!("../../docs/protocol.md");

/// The first example of the spec: the `cansend` frame text and the response frame.
fn spec_example() -> (String, PlainFrame) {
    let mut lines = SPEC
        .lines()
        .skip_while(|l| !l.starts_with("cansend vcan0 "));
    let send = lines.next().expect("a cansend example in docs/protocol.md");
    let frame = send
        .split_whitespace()
        .nth(2)
        .expect("cansend IFACE FRAME")
        .to_owned();
    let answer = lines
        .find(|l| l.contains("[") && l.contains("]"))
        .expect("the candump line of the response");
    // `  vcan0  18EFF980   [8]  07 01 02 ...`
    let mut words = answer.split_whitespace().skip(1);
    let id = u32::from_str_radix(words.next().unwrap(), 16).expect("hex id");
    let data: Vec<u8> = words
        .skip(1)
        .map(|b| u8::from_str_radix(b, 16).expect("hex byte"))
        .collect();
    (frame, PlainFrame::extended(id, &data))
}

#[test]
fn cansend_example_gets_the_documented_response_in_candump() {
    let (request, response) = spec_example();
    assert_eq!(
        request, "18EF80F9#03010102",
        "the spec's first example is Get g_ob"
    );
    let iface = vcan("amb-p-cansend");
    let dir = scratch("cansend");
    let sim = Sim::start(iface.name(), &dir, 20.0, &[]);

    // candump -L of responses only (id/mask filter with the extended flag), stopped after one.
    // Counted against the receivers already there (a socket may hold several entries).
    let dump = candump_log(iface.name(), Some(1), &["18EFF980:1FFFFFFF"]);
    // A plain socket watches too, to tell a silent node from a candump problem.
    let watch = common::socket_for(iface.name(), 0x18EF_F980);
    // Up to three attempts (the request is a read, repeating it changes nothing); every answer
    // must be the documented bytes, and candump must print one. Retries are reported.
    let mut attempts = 0;
    let mut notes = Vec::new();
    loop {
        attempts += 1;
        assert!(
            attempts <= 3,
            "no documented answer in 3 attempts: {notes:?}; vcan-sim: {}",
            common::stderr_of(&sim)
        );
        run_ok(
            Command::new(can_util("cansend")).args([iface.name(), request.as_str()]),
            DEFAULT_TIMEOUT,
        );
        // The answer to this request: the same ISO-TP single-frame PCI and sequence number
        // (a late answer to host-tool's read of the counters below is skipped).
        let answer = || loop {
            let f = common::next_frame(&watch, 0x18EF_F980, Duration::from_secs(5))?;
            if f.get(..2) == response.data.get(..2) {
                return Some(f);
            }
        };
        let Some(seen) = answer() else {
            // Seen in 1 of 6 VM runs: the node did not answer a first raw request. Record its
            // counters (did the request arrive? was the answer dropped?) and ask again: the
            // request is a read, repeating it changes nothing.
            let counters: Vec<String> = [
                "rx_requests",
                "rx_malformed",
                "rx_foreign",
                "tx_overflow",
                "isotp_aborts",
            ]
            .iter()
            .map(|n| format!("{n}={}", common::get_number(iface.name(), n)))
            .collect();
            notes.push(format!(
                "attempt {attempts}: no answer within 5 s; node counters {}",
                counters.join(" ")
            ));
            continue;
        };
        assert_eq!(
            seen, response.data,
            "the node's answer differs from the spec's"
        );
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(10) && !dump.stdout_so_far().contains("18EFF980") {
            std::thread::sleep(Duration::from_millis(50));
        }
        if dump.stdout_so_far().contains("18EFF980") {
            break;
        }
        notes.push(format!(
            "attempt {attempts}: the socket saw the answer, candump did not"
        ));
    }
    if !notes.is_empty() {
        // Past libtest's capture, so a pass that needed a retry still says so.
        use std::io::Write;
        let _ = writeln!(std::io::stdout().lock(), "cansend example: {notes:?}");
    }
    let out = dump.finish(DEFAULT_TIMEOUT);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines = LogLine::parse_all(&text).expect("candump -L output");
    assert_eq!(lines.len(), 1, "{text}");
    assert_eq!(
        lines[0].frame, response,
        "the node's answer differs from the spec's"
    );

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
