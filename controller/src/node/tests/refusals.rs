//! Writes refused by authentication are counted where a listener sees them without asking:
//! the heartbeat's byte 3 (mod 256) and `Info`.

use super::*;

#[test]
fn refused_writes_are_counted_in_the_heartbeat_and_info() {
    let mut b = Bench::new();
    b.steps(2);
    let hb = heartbeats(&b.sent());
    assert_eq!(hb.last().map(|h| h.auth_refused), Some(0), "{hb:?}");
    // Three spoofed, unauthenticated writes.
    for _ in 0..3 {
        assert_eq!(
            b.reply_unsigned(Op::SetMode(Mode::Pid)),
            Reply::Error(ErrorCode::Unauthenticated)
        );
    }
    let Reply::Info(info) = b.reply(Op::Info) else {
        panic!("info")
    };
    assert_eq!(info.auth_refused, U32Le(3));
    b.sent();
    b.steps(1001); // past the next 100 ms heartbeat
    let hb = heartbeats(&b.sent());
    assert!(!hb.is_empty());
    assert!(hb.iter().all(|h| h.auth_refused == 3), "{hb:?}");
    assert_eq!(b.get(id::AUTH_REFUSED), Value::U32(3));
}

#[test]
fn the_heartbeat_count_is_the_low_byte_and_wraps() {
    let mut b = Bench::new();
    for _ in 0..258 {
        let f: RawFrame = codec::request_frame(
            NODE,
            &Request {
                seq: 1,
                op: Op::Save,
            },
        )
        .unwrap();
        b.can.rx.push_back(f);
        b.step();
    }
    assert_eq!(b.node.auth_refused(), 258);
    b.sent();
    b.steps(1001);
    let hb = heartbeats(&b.sent());
    assert!(!hb.is_empty());
    assert!(hb.iter().all(|h| h.auth_refused == 2), "{hb:?}");
    assert!(hb.iter().all(|h| h.faults == 0));
}
