//! can-utils as an independent peer: frames sent by `cansend` and replayed by `canplayer` are
//! read by a Rust socket, frames written by Rust appear in `candump -L` output, ISO-TP works
//! between `isotpsend` and `isotprecv`, and `log2asc` converts a log. Everything is compared
//! byte for byte against literal expectations.

use std::process::Command;

use socketcan::Socket;
use vcan_tests::{
    Background, DEFAULT_TIMEOUT, LogLine, PlainFrame, can_util, candump_log, run_ok, vcan, vcan_fd,
    wait_for_receivers,
};

#[test]
fn cansend_frames_reach_a_rust_socket() {
    let iface = vcan_fd("amb-cansend");
    let rx = iface.fd_socket();
    let cases = [
        (
            "123#DEADBEEF",
            PlainFrame::standard(0x123, &[0xDE, 0xAD, 0xBE, 0xEF]),
        ),
        ("7FF#", PlainFrame::standard(0x7FF, &[])),
        (
            "1F334455#1122334455667788",
            PlainFrame::extended(
                0x1F33_4455,
                &[0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88],
            ),
        ),
        ("00000042#R5", PlainFrame::remote(0x42, true, 5)),
        (
            "18F##1000102030405060708090A0B",
            PlainFrame::fd(
                0x18F,
                false,
                &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11],
                true,
                false,
            ),
        ),
    ];
    for (text, expected) in cases {
        run_ok(
            Command::new(can_util("cansend")).args([iface.name(), text]),
            DEFAULT_TIMEOUT,
        );
        let got = rx
            .read_frame()
            .expect("cansend's frame within the read timeout");
        assert_eq!(
            PlainFrame::from_socketcan(&got),
            Some(expected),
            "from cansend {text}"
        );
    }
}

#[test]
fn rust_frames_appear_in_candump() {
    let iface = vcan_fd("amb-candump");
    let sent = [
        PlainFrame::standard(0x0AB, &[0x01, 0x02, 0x03]),
        PlainFrame::extended(0x0ABC_DEF1, &[0xFF; 8]),
        PlainFrame::remote(0x555, false, 2),
        PlainFrame::fd(0x10, false, &(0..64).collect::<Vec<u8>>(), true, false),
    ];
    let expected_text = [
        "0AB#010203".to_owned(),
        "0ABCDEF1#FFFFFFFFFFFFFFFF".to_owned(),
        "555#R2".to_owned(),
        format!(
            "010##1{}",
            (0..64u8).map(|b| format!("{b:02X}")).collect::<String>()
        ),
    ];
    let candump = candump_log(iface.name(), Some(sent.len()), &[]);
    let tx = iface.fd_socket();
    for frame in &sent {
        tx.write_frame(&frame.to_socketcan()).expect("write frame");
    }
    let out = candump.finish(DEFAULT_TIMEOUT);
    assert!(
        out.status.success(),
        "candump failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("candump prints text");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), sent.len(), "candump printed: {text}");
    for ((line, frame), want) in lines.iter().zip(&sent).zip(&expected_text) {
        let parsed = LogLine::parse(line).expect("a candump -L line");
        assert_eq!(parsed.iface, iface.name());
        assert_eq!(&parsed.frame, frame, "candump line {line}");
        let token = line.split_whitespace().nth(2).unwrap_or_default();
        // Newer can-utils print the FDF bit (4) in the FD flags nibble: compare the rest exactly.
        let normalised = token.replacen("##5", "##1", 1);
        assert_eq!(&normalised, want, "candump's text for {frame:?}");
    }
}

#[test]
fn canplayer_replays_a_log_onto_a_rust_socket() {
    let iface = vcan("amb-player");
    let rx = iface.socket();
    let frames = [
        PlainFrame::standard(0x100, &[0xCA, 0xFE]),
        PlainFrame::extended(0x1000_0200, &[]),
        PlainFrame::standard(0x101, &[1, 2, 3, 4, 5, 6, 7, 8]),
    ];
    let log: String = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            format!(
                "(1700000000.{:06}) {} {}\n",
                i * 1000,
                iface.name(),
                f.to_text()
            )
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("amb-player-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("replay.log");
    std::fs::write(&file, log).expect("write log");
    run_ok(
        Command::new(can_util("canplayer"))
            .args(["-t", "-I"])
            .arg(&file),
        DEFAULT_TIMEOUT,
    );
    for frame in frames {
        let got = rx
            .read_frame()
            .expect("replayed frame within the read timeout");
        assert_eq!(PlainFrame::from_socketcan(&got.into()), Some(frame));
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn isotp_message_goes_from_isotpsend_to_isotprecv() {
    let iface = vcan("amb-isotp");
    // 20 bytes: more than one frame, so segmentation and flow control are exercised.
    let message: Vec<u8> = (0x30..0x44).collect();
    let recv = Background::spawn(Command::new(can_util("isotprecv")).args([
        "-s",
        "7E8",
        "-d",
        "7E0",
        iface.name(),
    ]));
    wait_for_receivers(iface.name(), 1, DEFAULT_TIMEOUT);
    let hex: Vec<String> = message.iter().map(|b| format!("{b:02x}")).collect();
    let script = format!(
        "echo '{}' | {} -s 7E0 -d 7E8 {}",
        hex.join(" "),
        can_util("isotpsend").display(),
        iface.name()
    );
    run_ok(Command::new("sh").args(["-c", &script]), DEFAULT_TIMEOUT);
    let mut recv = recv;
    recv.wait_for_stdout("\n", DEFAULT_TIMEOUT);
    let out = recv.kill();
    let got: Vec<u8> = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).expect("isotprecv prints hex bytes"))
        .collect();
    assert_eq!(got, message);
}

#[test]
fn log2asc_converts_a_candump_log() {
    let dir = std::env::temp_dir().join(format!("amb-log2asc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let log = dir.join("in.log");
    let asc = dir.join("out.asc");
    std::fs::write(&log, "(1700000000.500000) amb0 123#DEADBEEF\n").expect("write log");
    run_ok(
        Command::new(can_util("log2asc"))
            .arg("-I")
            .arg(&log)
            .arg("-O")
            .arg(&asc)
            .arg("amb0"),
        DEFAULT_TIMEOUT,
    );
    let text = std::fs::read_to_string(&asc).expect("log2asc wrote its output");
    let line = text
        .lines()
        .find(|l| l.contains(" 123 "))
        .unwrap_or_else(|| panic!("no frame line in log2asc output:\n{text}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    // "<time> <channel> <id> Rx d <dlc> <bytes>"
    assert_eq!(
        &words[1..],
        ["1", "123", "Rx", "d", "4", "DE", "AD", "BE", "EF"],
        "{line}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
