//! The protocol spec's exact-byte example, sent with can-utils' `cansend` to a running
//! `vcan-sim run` node, gets the documented response, read back by `candump`.
//!
//! Example (docs/protocol.md, "Read g_ob"): the host (source address 0xF9) asks node 0x80 for
//! parameter 0x02 (`g_ob`) with sequence number 1. Request: ISO-TP single frame of 3 bytes
//! `01 01 02` (seq 1, op Get, key 0x02) on `18EF80F9`. Response: single frame of 7 bytes
//! `01 02 02 00 00 00 3F` (seq 1, reply Value, key 0x02, f32 0.5 little-endian) on `18EFF980`.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::Duration;

use common::{Sim, scratch};
use vcan_tests::{
    Background, DEFAULT_TIMEOUT, LogLine, PlainFrame, can_util, run_ok, vcan, wait_for_receivers,
};

#[test]
fn cansend_example_gets_the_documented_response_in_candump() {
    let iface = vcan("amb-p-cansend");
    let dir = scratch("cansend");
    let sim = Sim::start(iface.name(), &dir, 20.0, &[]);

    // candump -L of responses only (id/mask filter with the extended flag), stopped after one.
    let mut dump = Background::spawn(Command::new(can_util("candump")).args([
        "-L",
        "-n",
        "1",
        &format!("{},18EFF980:1FFFFFFF", iface.name()),
    ]));
    // The node's socket plus candump's.
    wait_for_receivers(iface.name(), 2, DEFAULT_TIMEOUT);
    run_ok(
        Command::new(can_util("cansend")).args([iface.name(), "18EF80F9#03010102"]),
        DEFAULT_TIMEOUT,
    );
    dump.wait_for_stdout("18EFF980", Duration::from_secs(30));
    let out = dump.finish(DEFAULT_TIMEOUT);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines = LogLine::parse_all(&text).expect("candump -L output");
    assert_eq!(lines.len(), 1, "{text}");
    assert_eq!(
        lines[0].frame,
        PlainFrame::extended(
            0x18EF_F980,
            &[0x07, 0x01, 0x02, 0x02, 0x00, 0x00, 0x00, 0x3F]
        )
    );

    let summary = sim.finish(Duration::from_secs(300));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
}
