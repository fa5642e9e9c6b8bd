//! can-utils as the attacker against a levitating `vcan-sim run` over real vcan
//! (docs/security.md):
//! - a spoofed, unauthenticated `SetMode` from `cansend`, and a `canplayer` replay of a
//!   captured session whose writes the node once accepted, are refused, counted and change
//!   nothing;
//! - 10,000 requests with random MACs (played by `canplayer`) engage the lockout, change
//!   nothing and keep the loop's timing; the rightful host-tool, with the right key, gets in at
//!   once when the lockout ends;
//! - a restart neither clears the lockout nor makes a freshness value used before it
//!   acceptable again.
//!
//! The rotor stays within 10 µm throughout (the simulator's own maximum of |z|).

#[path = "host_tool_common/mod.rs"]
mod common;

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::{Sim, get_number, host_tool, host_tool_ok, next_frame, scratch, socket_for};
use vcan_tests::{Background, TestClock, can_util, run_ok, vcan};

/// The node's request and response ids (node 0x80, host 0xF9).
const REQUEST_ID: u32 = 0x18EF_80F9;
const RESPONSE_ID: u32 = 0x18EF_F980;

/// `host-tool --json get NAME`'s value as text (an enum's name, a number).
fn get_text(iface: &str, name: &str) -> String {
    let text = host_tool_ok(iface, &["--json", "get", name]);
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("get --json prints JSON");
    match &v["value"] {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The authentication counters the node reports.
fn auth_counts(iface: &str) -> [f64; 3] {
    ["auth_refused", "auth_stale", "auth_bad_mac"].map(|n| get_number(iface, n))
}

/// Records every frame on `iface` with `candump -L` while `f` runs; returns the log.
fn captured(iface: &str, dir: &Path, f: impl FnOnce()) -> std::path::PathBuf {
    let log = dir.join("session.log");
    let cmd = format!(
        "exec {} -L {iface} > {}",
        can_util("candump").display(),
        log.display()
    );
    let dump = Background::spawn(Command::new("sh").args(["-c", &cmd]));
    std::thread::sleep(Duration::from_millis(300)); // candump's socket is bound
    f();
    std::thread::sleep(Duration::from_millis(300));
    dump.kill();
    log
}

/// Plays a candump log back on its interface (`canplayer -I`, at the recorded pace).
fn replay(log: &Path) {
    run_ok(
        Command::new(can_util("canplayer")).args(["-I".as_ref(), log.as_os_str()]),
        Duration::from_secs(120),
    );
}

/// The rotor stayed levitated and within 10 µm, and (on a faithful clock) no step overran.
fn assert_undisturbed(summary: &serde_json::Value, what: &str) {
    assert_eq!(summary["touchdowns"], 0, "{what}: {summary}");
    assert_eq!(summary["bearing_state"], "levitating", "{what}: {summary}");
    let z = summary["max_abs_z_m"].as_f64().unwrap();
    assert!(z < 10e-6, "{what}: the rotor within 10 um: {z}");
    let max_rx = summary["max_rx_per_poll"].as_u64().unwrap();
    assert!(
        (1..=16).contains(&max_rx),
        "{what}: {max_rx} frames in a poll"
    );
    if TestClock::detect().asserts_work(&format!("{what}: no step overran its 100 us period")) {
        assert_eq!(summary["pace"]["overruns"], 0, "{what}: {summary}");
    }
}

#[test]
fn a_spoofed_write_and_a_replayed_session_are_refused_counted_and_change_nothing() {
    let iface = vcan("amb-spoof");
    let dir = scratch("attack-spoof");
    let sim = Sim::start(iface.name(), &dir, 60.0, &[]);
    let n = iface.name();
    assert_eq!(get_text(n, "mode"), "cdob");
    let [refused0, stale0, _] = auth_counts(n);

    // A spoofed SetMode(pid), seq 5, in one frame as a foreign ECU would send it.
    let answers = socket_for(n, RESPONSE_ID);
    run_ok(
        Command::new(can_util("cansend")).args([n, &format!("{REQUEST_ID:08X}#03050700")]),
        Duration::from_secs(10),
    );
    let answer = next_frame(&answers, RESPONSE_ID, Duration::from_secs(5)).expect("an answer");
    // Error reply (tag 0) with ErrorCode::Unauthenticated (0x11), seq 5.
    assert_eq!(answer[..4], [0x03, 0x05, 0x00, 0x11], "{answer:02X?}");
    assert_eq!(get_text(n, "mode"), "cdob", "nothing changed");
    assert_eq!(auth_counts(n)[0], refused0 + 1.0, "counted");

    // The rightful host retunes and switches, recorded by candump, then undoes it.
    let g_ob = get_number(n, "g_ob");
    let log = captured(n, &dir, || {
        host_tool_ok(n, &["set-gob", "0.5"]);
        host_tool_ok(n, &["mode", "pid"]);
    });
    assert_eq!(get_number(n, "g_ob"), 0.5);
    assert_eq!(get_text(n, "mode"), "pid");
    host_tool_ok(n, &["set", &format!("g_ob={g_ob}"), "mode=cdob"]);
    let frames = std::fs::read_to_string(&log).unwrap();
    let signed = frames
        .lines()
        .filter(|l| l.contains(&format!("{REQUEST_ID:08X}#10")))
        .count();
    assert_eq!(signed, 2, "two signed writes captured: {frames}");

    // The whole capture played back: both writes stale, nothing changes.
    replay(&log);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(get_number(n, "g_ob"), g_ob, "the replay did not retune");
    assert_eq!(get_text(n, "mode"), "cdob", "the replay did not switch");
    let [refused, stale, _] = auth_counts(n);
    assert_eq!(stale, stale0 + 2.0, "both replayed writes refused as stale");
    assert!(
        refused >= refused0 + 3.0,
        "counted with the spoof: {refused}"
    );

    assert_undisturbed(&sim.stop(Duration::from_secs(60)), "spoof and replay");
}

/// `count` SetMode(pid) requests with random MACs and fresh freshness values from
/// `freshness`, one every `gap_us`, as a candump log for canplayer.
fn random_mac_log(iface: &str, count: u32, freshness: u32, gap_us: u64) -> String {
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut out = String::new();
    for k in 0..count {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        // Request bytes: seq, SetMode (7), Pid (0); trailer: node, freshness (LE), 8-byte MAC.
        let mut payload = vec![k as u8, 0x07, 0x00, 0x80];
        payload.extend_from_slice(&(freshness + k).to_le_bytes());
        payload.extend_from_slice(&rng.to_le_bytes());
        let len = payload.len() as u8;
        let mut frames = vec![[&[0x10, len][..], &payload[..6]].concat()];
        for (i, chunk) in payload[6..].chunks(7).enumerate() {
            frames.push([&[0x21 + i as u8][..], chunk].concat());
        }
        let t = u64::from(k) * gap_us;
        for f in frames {
            let hex: String = f.iter().map(|b| format!("{b:02X}")).collect();
            writeln!(
                out,
                "({}.{:06}) {iface} {REQUEST_ID:08X}#{hex}",
                t / 1_000_000,
                t % 1_000_000
            )
            .unwrap();
        }
    }
    out
}

#[test]
fn random_macs_engage_the_lockout_which_a_restart_keeps_and_the_right_key_ends() {
    let iface = vcan("amb-macs");
    let dir = scratch("attack-macs");
    let n = iface.name();
    let flags = ["--poll-every", "1", "--batch", "20"];
    let sim = Sim::start(n, &dir, 300.0, &flags);
    let g_ob = get_number(n, "g_ob");
    // A write the node accepts now, captured for a replay after the restart.
    let accepted = captured(n, &dir, || {
        host_tool_ok(n, &["set-gob", &g_ob.to_string()]);
    });

    // 10,000 guesses, 3 frames each, one every 500 µs (6,000 frames/s).
    let fresh = get_number(n, "auth_freshness") as u32 + 1;
    let guesses = dir.join("guesses.log");
    std::fs::write(&guesses, random_mac_log(n, 10_000, fresh, 500)).unwrap();
    replay(&guesses);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(get_text(n, "mode"), "cdob", "no guess was taken");
    let bad_macs = get_number(n, "auth_bad_mac");
    assert!(
        bad_macs >= 8.0,
        "the MACs were checked until the lockout: {bad_macs}"
    );
    assert!(
        bad_macs < 100.0,
        "and the lockout stopped the checking: {bad_macs}"
    );
    let locked_s = get_number(n, "lockout_s");
    assert!(locked_s > 0.0, "writes locked");
    // Reads stay open; the rightful host is refused while it lasts.
    let out = host_tool(n, &["set-gob", "0.6"]);
    assert!(!out.status.success(), "refused while locked");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("locked"), "{err}");
    assert_undisturbed(&sim.stop(Duration::from_secs(120)), "10,000 random MACs");

    // Power cycle: the same flash. The lockout starts again in full.
    let sim = Sim::start(n, &dir, 300.0, &flags);
    let locked_s = get_number(n, "lockout_s");
    assert!(locked_s > 0.0, "the restart kept the lockout");
    assert!(!host_tool(n, &["set-gob", "0.6"]).status.success());
    std::thread::sleep(Duration::from_secs_f64(locked_s + 0.5));
    assert_eq!(get_number(n, "lockout_s"), 0.0);
    // The right key gets in at once, as soon as the lockout has ended.
    host_tool_ok(n, &["set-gob", "0.6"]);
    assert_eq!(get_number(n, "g_ob"), 0.6);

    // The write accepted before the restart, played again: stale, nothing changes.
    let stale = get_number(n, "auth_stale");
    replay(&accepted);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        get_number(n, "g_ob"),
        0.6,
        "the old write was not taken again"
    );
    assert_eq!(get_number(n, "auth_stale"), stale + 1.0);
    assert_undisturbed(&sim.stop(Duration::from_secs(120)), "after the restart");
}
