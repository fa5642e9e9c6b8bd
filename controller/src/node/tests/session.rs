//! The host session: the comm timeout is armed only while one is open, one session at a time,
//! telemetry settings that belong to it, and a quiet power-up.

use std::vec::Vec;

use embedded_can::{Frame, Id};
use proto::catalogue::{defaults, id};
use proto::codec;
use proto::ids;
use proto::*;

use super::*;
use crate::{Mode as CtlMode, Params};

const TOKEN: u32 = 0x1234_5678;
const OTHER: u32 = 0xCAFE_F00D;

fn terms(timeout_ms: u32) -> Reply<'static> {
    Reply::Session(SessionReply {
        timeout_ms: U32Le(timeout_ms),
    })
}

fn comm_timeout(b: &Bench) -> bool {
    b.node.flags() & NodeState::FLAG_COMM_TIMEOUT != 0
}

/// Steps `n` times, sending a keep-alive every 250 ms (the documented period at 1 s) as a
/// host's receive loop does: without waiting for the answers, and keeping every frame sent.
fn steps_kept_alive(b: &mut Bench, token: u32, n: usize) {
    let period = proto::session::keepalive_period_ms(defaults::COMM_TIMEOUT_MS) as usize * 10;
    for done in (0..n).step_by(period) {
        let op = Op::KeepAlive {
            token: U32Le(token),
        };
        let f: RawFrame = codec::request_frame(NODE, &Request { seq: 0, op }).unwrap();
        b.can.rx.push_back(f);
        b.steps(period.min(n - done));
    }
    assert!(b.node.session_open(), "kept alive");
}

#[test]
fn requests_outside_a_session_never_arm_the_comm_timeout() {
    let mut b = Bench::new();
    b.set(id::COMM_FALLBACK, Value::Bool(true));
    b.set(id::KP, Value::F32(3000.0));
    b.sent();
    b.steps(50_000); // 5 s after the last one-shot request
    assert!(!comm_timeout(&b), "a one-shot set armed the comm timeout");
    assert_eq!(b.node.counters().comm_timeouts, 0);
    assert_eq!(b.ctl().params().kp, 3000.0, "the write stays in force");
    assert_eq!(b.ctl().params().mode, CtlMode::Cdob, "no fallback");
    let frames = b.sent();
    assert!(
        !frames
            .iter()
            .any(|f| f.id() == Id::Extended(ids::fault_event_id(NODE))),
        "no fault event"
    );
    assert!(heartbeats(&frames).iter().all(
        |h| !h.state.has(NodeState::FLAG_COMM_TIMEOUT) && !h.state.has(NodeState::FLAG_SESSION)
    ));
}

#[test]
fn a_kept_alive_session_never_times_out_and_a_close_disarms_it() {
    let mut b = Bench::new();
    assert_eq!(b.open_session(TOKEN), terms(defaults::COMM_TIMEOUT_MS));
    assert!(b.node.session_open());
    steps_kept_alive(&mut b, TOKEN, 30_000); // 3 s, three times the timeout
    assert!(!comm_timeout(&b));
    assert!(b.node.session_open());
    let hb = heartbeats(&b.sent());
    assert!(hb.iter().all(|h| h.state.has(NodeState::FLAG_SESSION)));
    assert_eq!(b.close_session(TOKEN), Reply::Done);
    assert!(!b.node.session_open());
    b.steps(30_000);
    assert!(!comm_timeout(&b), "a closed session never times out");
    assert_eq!(b.keep_alive(TOKEN), Reply::Error(ErrorCode::NoSession));
}

#[test]
fn a_silent_session_raises_the_comm_timeout_and_keeps_parameters() {
    let mut b = Bench::new();
    b.open_session(TOKEN);
    b.set(id::G_OB, Value::F32(0.4));
    // Other requests are no keep-alive: the CAN id cannot say which host sent them.
    for _ in 0..9 {
        b.steps(1_000);
        b.get(id::G_OB);
    }
    assert!(
        !comm_timeout(&b),
        "0.9 s after the last keep-alive (default timeout 1 s)"
    );
    b.sent();
    b.steps(2_000);
    assert!(comm_timeout(&b));
    let frames = b.sent();
    let hb = heartbeats(&frames);
    assert!(hb.last().unwrap().state.has(NodeState::FLAG_COMM_TIMEOUT));
    assert!(!hb.last().unwrap().state.has(NodeState::FLAG_SESSION));
    let events: Vec<_> = frames
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, Broadcast::FaultEvent(e))) => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(events.len(), 1, "one fault event for the timeout");
    assert!(events[0].state.has(NodeState::FLAG_COMM_TIMEOUT));
    assert!(!b.node.session_open(), "the session ended");
    assert_eq!(b.ctl().params().g_ob, 0.4, "last valid parameters kept");
    assert_eq!(b.ctl().params().mode, CtlMode::Cdob);
    assert_eq!(b.node.counters().comm_timeouts, 1);
    assert_eq!(b.keep_alive(TOKEN), Reply::Error(ErrorCode::NoSession));
    // Flag latched until cleared; the expired session fires once.
    b.steps(20_000);
    assert_eq!(b.node.counters().comm_timeouts, 1);
    assert!(matches!(b.reply(Op::ClearFaults), Reply::Faults(_)));
    assert!(!comm_timeout(&b));
}

#[test]
fn a_silent_session_with_fallback_switches_to_the_safe_baseline() {
    let mut b = Bench::new();
    b.set(id::COMM_FALLBACK, Value::Bool(true));
    b.set(id::COMM_TIMEOUT_MS, Value::U32(200));
    b.set(id::KP, Value::F32(3000.0));
    b.set(id::Z_REF, Value::F32(50e-6));
    assert_eq!(b.open_session(TOKEN), terms(200));
    b.steps(1_900);
    assert_eq!(
        b.node.flags() & NodeState::FLAG_FALLBACK,
        0,
        "0.19 s: not yet"
    );
    b.steps(200);
    assert_ne!(b.node.flags() & NodeState::FLAG_FALLBACK, 0);
    let p = *b.ctl().params();
    assert_eq!(p.mode, CtlMode::Pid);
    assert_eq!(p.kp, Params::default().kp);
    assert_eq!(p.z_ref, 50e-6, "setpoint kept: no jump");
    assert!(p.current_limit > 0.0, "never current off");
    // The host coming back and writing takes over again.
    b.set(id::MODE, Value::Enum(2));
    assert_eq!(b.node.flags() & NodeState::FLAG_FALLBACK, 0);
}

#[test]
fn one_session_per_node() {
    let mut b = Bench::new();
    b.open_session(TOKEN);
    b.steps(1_000);
    assert_eq!(b.open_session(OTHER), Reply::Error(ErrorCode::SessionBusy));
    assert_eq!(b.keep_alive(OTHER), Reply::Error(ErrorCode::NoSession));
    assert_eq!(b.close_session(OTHER), Reply::Error(ErrorCode::NoSession));
    // The refusals kept nothing alive: the holder's session still times out on time.
    b.steps(9_100);
    assert!(comm_timeout(&b));
    // Once it ended, the other host gets it.
    assert_eq!(b.open_session(OTHER), terms(defaults::COMM_TIMEOUT_MS));
    // The same token again refreshes (a host retrying an open whose answer it lost).
    b.steps(9_000);
    assert_eq!(b.open_session(OTHER), terms(defaults::COMM_TIMEOUT_MS));
    b.steps(9_000);
    assert_eq!(b.node.counters().comm_timeouts, 1);
}

#[test]
fn power_up_with_defaults_sends_only_the_heartbeat() {
    let mut b = Bench::new();
    b.steps(30_000); // 3 s
    let frames = b.sent();
    let hb = heartbeats(&frames);
    assert_eq!(hb.len(), 30, "a 100 ms heartbeat");
    // And the J1939 address claim of power-up (PGN 60928 from the node's address).
    let claims = frames.iter().filter(|f| f.id() == ext(0x18EE_FF80)).count();
    assert_eq!(claims, 1, "one address claim");
    // And J1939 DM1 once a second (at 0.25, 1.25, 2.25 s), empty: no active DTC.
    let dm1 = frames.iter().filter(|f| f.id() == ext(0x18FE_CA80)).count();
    assert_eq!(dm1, 3, "DM1 at 1 Hz");
    assert_eq!(
        frames.len(),
        hb.len() + claims + dm1,
        "nothing but the heartbeat, the address claim and DM1: {frames:?}"
    );
}

/// After a stream ends, nothing but the `measured` frame of a first sample taken before it
/// ended (sent with the second sample "not available", `streams.rs` checks its content).
fn at_most_the_pending_first_sample(t: &[(TelemetryFrame, u8)]) -> bool {
    t.len() <= 1 && t.iter().all(|(f, _)| *f == TelemetryFrame::Measured)
}

#[test]
fn telemetry_set_in_a_session_belongs_to_it() {
    let mut b = Bench::new();
    // 1500 frames/s are 48 % of 500 kbit/s, 24 % of 1 Mbit/s: within the budget there.
    let fast = b.set(id::BUS_BITRATE, Value::U32(1000));
    assert!(matches!(fast, Reply::Value { .. }), "{fast:?}");
    b.open_session(TOKEN);
    // The session starts with what streamed before: nothing.
    assert_eq!(b.get(id::TELEMETRY_CHANNELS), Value::U32(0));
    b.set(id::TELEMETRY_DECIMATION, Value::U32(10));
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0b100_0001));
    assert_eq!(b.get(id::TELEMETRY_DECIMATION), Value::U32(10));
    b.sent();
    steps_kept_alive(&mut b, TOKEN, 10_000);
    let t = telemetry(&b.sent());
    assert!(
        (1494..=1503).contains(&t.len()),
        "z and status at 1 kHz, three frames a pair (status is in all three): {}",
        t.len()
    );
    // Saving in a session stores the stored settings, not the session's.
    assert_eq!(b.reply(Op::Save), Reply::Done);
    assert_eq!(
        b.node.config().telemetry_decimation,
        defaults::TELEMETRY_DECIMATION
    );
    // Closing ends the stream; the stored settings read again.
    assert_eq!(b.close_session(TOKEN), Reply::Done);
    b.sent();
    b.steps(5_000);
    assert!(
        at_most_the_pending_first_sample(&telemetry(&b.sent())),
        "the stream ended with the session"
    );
    assert_eq!(
        b.get(id::TELEMETRY_DECIMATION),
        Value::U32(defaults::TELEMETRY_DECIMATION)
    );
    // A timeout ends it too.
    b.open_session(OTHER);
    b.set(id::TELEMETRY_CHANNELS, Value::U32(1));
    b.steps(11_000);
    assert!(comm_timeout(&b));
    b.sent();
    b.steps(5_000);
    assert!(
        at_most_the_pending_first_sample(&telemetry(&b.sent())),
        "the stream ended with the timeout"
    );
    // A refused write in a session changes nothing, as outside one.
    b.open_session(TOKEN);
    assert_eq!(
        b.set(id::TELEMETRY_DECIMATION, Value::U32(0)),
        Reply::Error(ErrorCode::OutOfRange)
    );
    assert_eq!(
        b.get(id::TELEMETRY_DECIMATION),
        Value::U32(defaults::TELEMETRY_DECIMATION)
    );
    // The store holds the defaults: a node restarted from it is quiet.
    let mut b2 = Bench::with_storage(b.node.storage().clone());
    b2.steps(10_000);
    assert!(telemetry(&b2.sent()).is_empty());
}

#[test]
fn telemetry_at_power_up_streams_the_stored_settings() {
    let mut b = Bench::new();
    b.set(id::TELEMETRY_CHANNELS, Value::U32(1)); // stored: z only
    b.sent();
    b.steps(10_000);
    assert!(telemetry(&b.sent()).is_empty(), "stored, not streamed");
    b.stream_stored();
    assert_eq!(b.reply(Op::Save), Reply::Done);
    let mut b2 = Bench::with_storage(b.node.storage().clone());
    b2.steps(10_000);
    let t = telemetry(&b2.sent());
    assert!(
        (49..=51).contains(&t.len()) && t.iter().all(|(f, _)| *f == TelemetryFrame::Measured),
        "z at 100 Hz from power-up, two samples a frame: {}",
        t.len()
    );
    // A session starts from that stream, changes it for itself, and hands it back.
    b2.open_session(TOKEN);
    assert_eq!(b2.get(id::TELEMETRY_CHANNELS), Value::U32(1));
    b2.set(id::TELEMETRY_CHANNELS, Value::U32(0));
    b2.sent();
    steps_kept_alive(&mut b2, TOKEN, 5_000);
    assert!(at_most_the_pending_first_sample(&telemetry(&b2.sent())));
    b2.close_session(TOKEN);
    b2.sent();
    b2.steps(10_000);
    assert!((49..=51).contains(&telemetry(&b2.sent()).len()));
}

/// The spec's session examples, byte for byte (docs/protocol.md): opening and closing are
/// signed writes (three frames), the keep-alive a single frame.
#[test]
fn session_examples_exact_frames() {
    let mut b = spec_bench();
    b.steps(2);
    let mut exchange = |lines: &[&str]| b.exchange_frames(&spec_frames(lines));
    let open = exchange(&["1013070A78563412", "2180070000002467", "22966F8DA96D7B"]);
    // Answers come padded to 8 bytes with 0xCC.
    assert_eq!(open, [0x06, 0x07, 0x06, 0xE8, 0x03, 0x00, 0x00, 0xCC]);
    let alive = exchange(&["06080B78563412"]);
    assert_eq!(alive, [0x06, 0x08, 0x06, 0xE8, 0x03, 0x00, 0x00, 0xCC]);
    let busy = exchange(&["1013090A0DF0FECA", "2180090000005EF9", "225CF8A531D8AC"]);
    assert_eq!(busy, [0x03, 0x09, 0x00, 0x0D, 0xCC, 0xCC, 0xCC, 0xCC]);
    let close = exchange(&["10130A0C78563412", "21800A000000293F", "22E21D8FA7C7B6"]);
    assert_eq!(close, [0x02, 0x0A, 0x04, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC]);
    // The open request sent unsigned, as a spoofing ECU would: refused, no session.
    let spoofed = exchange(&["06070A78563412"]);
    assert_eq!(spoofed, [0x03, 0x07, 0x00, 0x11, 0xCC, 0xCC, 0xCC, 0xCC]);
}
