//! Authenticated writes on a node with a key: spoofing, replay, wrong node, brute force and
//! lockout, restart, multi-frame requests; reads stay open.

use super::*;
use crate::security::guard::{LOCKOUT_THRESHOLD, MAX_VERIFY_PER_POLL};
use proto::auth::{AuthTrailer, Key};

fn key() -> Key {
    bench_key()
}

fn keyed(storage: MemStorage) -> Bench {
    Bench::with_storage(storage)
}

impl Bench {
    /// Sends `frames`, steps, and returns the reply of the one single-frame response.
    fn exchange(&mut self, frames: &[RawFrame]) -> Reply<'static> {
        self.sent();
        self.can.rx.extend(frames.iter().copied());
        let mut resp = Vec::new();
        // a mode switch waits for the stability guard's check
        for _ in 0..4 + crate::guard::Check::STAGES {
            self.step();
            resp.extend(self.sent().into_iter().filter(|f| {
                f.id() == Id::Extended(ids::response_id(NODE)) && f.data()[0] >> 4 == 0
            }));
        }
        assert_eq!(resp.len(), 1, "one single-frame response: {resp:?}");
        let Ok(isotp::Pci::Single(p)) = isotp::parse(resp[0].data()) else {
            panic!("{resp:?}")
        };
        let bytes: &'static [u8] = Vec::leak(p.to_vec());
        codec::decode_response(bytes).unwrap().reply
    }

    fn signed(&mut self, op: Op, freshness: u32) -> Reply<'static> {
        self.seq = self.seq.wrapping_add(1);
        let frames = signed_frames(self.seq, op, &key(), NODE, freshness);
        self.exchange(&frames)
    }

    fn mode(&self) -> Mode {
        self.ctl().params().mode
    }
}

fn set_mode(m: Mode) -> Op {
    Op::SetMode(m)
}

#[test]
fn unauthenticated_writes_are_refused_and_counted_reads_stay_open() {
    let mut b = keyed(MemStorage::default());
    let before = b.mode();
    // A spoofed single-frame SetMode, as `cansend` would send it.
    assert_eq!(
        b.reply_unsigned(set_mode(Mode::Pid)),
        Reply::Error(ErrorCode::Unauthenticated)
    );
    assert_eq!(b.mode(), before, "nothing changed");
    for op in [
        Op::Defaults,
        Op::Save,
        Op::Load,
        Op::ClearFaults,
        Op::Enable,
        Op::Land,
        Op::OpenSession { token: U32Le(1) },
    ] {
        assert_eq!(
            b.reply_unsigned(op),
            Reply::Error(ErrorCode::Unauthenticated),
            "{op:?}"
        );
    }
    assert_eq!(
        b.reply_unsigned(Op::Set {
            id: id::G_OB,
            raw: Value::F32(0.9).to_raw(),
        }),
        Reply::Error(ErrorCode::Unauthenticated)
    );
    assert_eq!(b.get(id::AUTH_REFUSED), Value::U32(9));
    assert_eq!(b.get(id::REFUSED_WRITES), Value::U32(9));
    assert!(matches!(b.reply(Op::Info), Reply::Info(_)));
    assert!(matches!(b.reply(Op::ReadFaults), Reply::Faults(_)));
    assert_eq!(b.node.auth_counters().unauthenticated, 9);
}

#[test]
fn signed_write_is_served_once_and_its_replay_refused() {
    let mut b = keyed(MemStorage::default());
    let frames = signed_frames(7, set_mode(Mode::Pid), &key(), NODE, 1);
    assert!(frames.len() > 1, "an authenticated request spans frames");
    assert!(matches!(b.exchange(&frames), Reply::Value { .. }));
    assert_eq!(b.mode(), Mode::Pid);
    assert_eq!(b.get(id::AUTH_FRESHNESS), Value::U32(1));
    b.signed(set_mode(Mode::Cdob), 2);
    assert_eq!(b.mode(), Mode::Cdob);
    // The captured frames played back: stale, nothing changes.
    assert_eq!(b.exchange(&frames), Reply::Error(ErrorCode::StaleFreshness));
    assert_eq!(b.mode(), Mode::Cdob);
    assert_eq!(b.get(id::AUTH_STALE), Value::U32(1));
}

#[test]
fn wrong_node_and_bad_mac_are_typed() {
    let mut b = keyed(MemStorage::default());
    let other = NodeId::new(0x81).unwrap();
    // Signed for node 0x81 (same key even), sent to 0x80.
    let frames = signed_frames(1, set_mode(Mode::Pid), &key(), other, 1);
    assert_eq!(b.exchange(&frames), Reply::Error(ErrorCode::WrongNode));
    let wrong_key = Key::from_bytes([0; 16]);
    let frames = signed_frames(2, set_mode(Mode::Pid), &wrong_key, NODE, 1);
    assert_eq!(b.exchange(&frames), Reply::Error(ErrorCode::BadMac));
    assert_eq!(b.mode(), Mode::Cdob);
    assert_eq!(b.get(id::AUTH_BAD_MAC), Value::U32(1));
    assert!(matches!(
        b.signed(set_mode(Mode::Pid), 1),
        Reply::Value { .. }
    ));
}

#[test]
fn brute_force_engages_the_lockout_and_the_right_key_gets_in_after_it() {
    let mut b = keyed(MemStorage::default());
    let mut rng = 0x2545_F491_4F6C_DD1Du64;
    let mut refused = [0u32; 3]; // bad MAC, locked out, busy
    // Five requests (15 frames) per poll, so the 10,000 take 0.2 s of the bench's clock.
    for i in 0..10_000u32 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let mut buf = [0u8; 32];
        let req = Request {
            seq: i as u8,
            op: set_mode(Mode::Pid),
        };
        let n = codec::encode_request(&req, &mut buf).unwrap().len();
        let t = AuthTrailer {
            node: NODE.get(),
            freshness: i + 1,
            mac: rng.to_le_bytes(), // a random MAC
        };
        let mut payload = buf[..n].to_vec();
        payload.extend_from_slice(&t.to_bytes());
        let frames = segments(&payload);
        b.can.rx.extend(frames);
        if i % 5 != 4 {
            continue;
        }
        b.step();
        for f in b.sent() {
            if f.id() != Id::Extended(ids::response_id(NODE)) || f.data()[0] >> 4 != 0 {
                continue;
            }
            let Ok(isotp::Pci::Single(p)) = isotp::parse(f.data()) else {
                continue;
            };
            match codec::decode_response(p).unwrap().reply {
                Reply::Error(ErrorCode::BadMac) => refused[0] += 1,
                Reply::Error(ErrorCode::LockedOut) => refused[1] += 1,
                Reply::Error(ErrorCode::Busy) => refused[2] += 1,
                r => panic!("request {i}: {r:?}"),
            }
        }
    }
    assert_eq!(
        refused.iter().sum::<u32>(),
        10_000,
        "every request answered"
    );
    assert_eq!(b.mode(), Mode::Cdob, "nothing changed");
    assert_eq!(refused[0], LOCKOUT_THRESHOLD as u32, "{refused:?}");
    assert!(refused[1] > 9_000, "{refused:?}");
    let lock_s = match b.get(id::LOCKOUT_S) {
        Value::U32(s) => s,
        v => panic!("{v:?}"),
    };
    assert_eq!(lock_s, 1);
    // Writes locked, reads open.
    assert_eq!(
        b.signed(set_mode(Mode::Pid), 20_000),
        Reply::Error(ErrorCode::LockedOut)
    );
    assert!(matches!(b.reply(Op::Info), Reply::Info(_)));
    // A second after the lockout began (the bench's clock: 100 µs per step).
    b.steps(10_000);
    assert!(matches!(
        b.signed(set_mode(Mode::Pid), 20_001),
        Reply::Value { .. }
    ));
    assert_eq!(b.mode(), Mode::Pid);
}

#[test]
fn verification_is_bounded_per_poll() {
    let mut b = keyed(MemStorage::default());
    let wrong_key = Key::from_bytes([9; 16]);
    // Three bad requests arrive in one poll: at most MAX_VERIFY_PER_POLL MACs are computed.
    for f in 1..=3 {
        b.can.rx.extend(signed_frames(
            f as u8,
            set_mode(Mode::Pid),
            &wrong_key,
            NODE,
            f,
        ));
    }
    b.step();
    let c = b.node.auth_counters();
    assert_eq!(c.bad_mac, MAX_VERIFY_PER_POLL as u32);
}

#[test]
fn a_restart_keeps_the_lockout_and_the_freshness() {
    let mut b = keyed(MemStorage::default());
    assert!(matches!(
        b.signed(set_mode(Mode::Pid), 5),
        Reply::Value { .. }
    ));
    let wrong_key = Key::from_bytes([1; 16]);
    for f in 0..LOCKOUT_THRESHOLD as u32 {
        let frames = signed_frames(f as u8, set_mode(Mode::Dob), &wrong_key, NODE, 100 + f);
        assert_eq!(b.exchange(&frames), Reply::Error(ErrorCode::BadMac));
    }
    assert_eq!(b.node.lockout_s(), 1);
    // Power-cycle: a new node from the same flash.
    let mut r = keyed(b.node.storage().clone());
    assert_eq!(r.node.lockout_s(), 1, "the lockout survives the restart");
    assert_eq!(
        r.signed(set_mode(Mode::Dob), 6),
        Reply::Error(ErrorCode::LockedOut)
    );
    r.steps(10_000);
    // Freshness 6 was never used, but it is below the stored high-water mark.
    assert_eq!(
        r.signed(set_mode(Mode::Dob), 6),
        Reply::Error(ErrorCode::StaleFreshness)
    );
    let Value::U32(mark) = r.get(id::AUTH_FRESHNESS) else {
        panic!()
    };
    assert!(mark >= 5);
    // That stale attempt after the lockout relocked at the next level (2 s).
    r.steps(20_000);
    assert!(matches!(
        r.signed(set_mode(Mode::Dob), mark + 1),
        Reply::Value { .. }
    ));
    assert_eq!(r.ctl().params().mode, Mode::Dob);
}

#[test]
fn a_node_without_a_key_serves_no_write_and_reads_stay_open() {
    let mut b = Bench::unkeyed(MemStorage::default());
    assert!(!b.node.has_key());
    let before = *b.ctl().params();
    // Neither unsigned nor signed (with any key: the node has none to check it with).
    assert_eq!(
        b.reply_unsigned(set_mode(Mode::Pid)),
        Reply::Error(ErrorCode::NotProvisioned)
    );
    assert_eq!(
        b.reply(set_mode(Mode::Pid)),
        Reply::Error(ErrorCode::NotProvisioned)
    );
    assert_eq!(
        b.set(id::G_OB, Value::F32(0.5)),
        Reply::Error(ErrorCode::NotProvisioned)
    );
    b.step();
    assert_eq!(b.ctl().params(), &before, "nothing changed");
    assert_eq!(b.get(id::AUTH_REFUSED), Value::U32(3));
    assert!(matches!(b.reply(Op::Info), Reply::Info(_)));
    assert_eq!(b.get(id::G_OB), Value::F32(before.g_ob));
}

#[test]
fn an_overlong_request_gets_overflow_flow_control() {
    let mut b = keyed(MemStorage::default());
    b.sent();
    b.can.rx.push_back(
        RawFrame::new(
            Id::Extended(ids::request_id(NODE)),
            &[0x10, 200, 1, 2, 3, 4, 5, 6],
        )
        .unwrap(),
    );
    b.step();
    let fc: Vec<_> = b
        .sent()
        .into_iter()
        .filter(|f| f.id() == Id::Extended(ids::response_id(NODE)))
        .collect();
    assert_eq!(fc.len(), 1);
    assert_eq!(fc[0].data()[0], 0x32, "flow control: overflow");
}
