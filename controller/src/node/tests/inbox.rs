//! One coefficient rebuild per poll: valid writes queued, served in order, refused when the
//! queue is full; a rebuild also waits until the loop has installed the one before.

use std::vec::Vec;

use embedded_can::{Frame, Id};
use proto::catalogue::id;
use proto::codec;
use proto::ids;
use proto::isotp::{self, Pci};
use proto::*;

use super::*;

fn request(seq: u8, op: Op) -> RawFrame {
    codec::request_frame(NODE, &Request { seq, op }).unwrap()
}

fn set_z_ref(seq: u8, z: f32) -> RawFrame {
    request(
        seq,
        Op::Set {
            id: id::Z_REF,
            raw: Value::F32(z).to_raw(),
        },
    )
}

/// The single-frame responses the node sent, as (seq, reply).
fn responses(frames: &[RawFrame]) -> Vec<(u8, String)> {
    frames
        .iter()
        .filter(|f| f.id() == Id::Extended(ids::response_id(NODE)))
        .map(|f| match isotp::parse(f.data()) {
            Ok(Pci::Single(p)) => {
                let r = codec::decode_response(p).unwrap();
                (r.seq, format!("{:?}", r.reply))
            }
            other => panic!("not a single frame: {other:?}"),
        })
        .collect()
}

fn value_reply(key: ParamId, v: Value) -> String {
    format!(
        "{:?}",
        Reply::Value {
            id: key,
            raw: v.to_raw()
        }
    )
}

/// One control period: the loop's step (installing what the last poll queued), then a poll.
fn poll(b: &mut Bench) -> Vec<(u8, String)> {
    b.step();
    responses(&b.sent())
}

/// A setpoint write: a control write (one rebuild) the stability guard need not judge.
fn z_ref(k: u8) -> f32 {
    -1e-6 * f32::from(k)
}

#[test]
fn sixteen_writes_in_one_poll_are_applied_one_per_poll_in_order() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    // Sixteen control writes, and a read of the same parameter behind them.
    for k in 1..=16 {
        b.can.rx.push_back(set_z_ref(k, z_ref(k)));
    }
    let first = poll(&mut b);
    assert_eq!(
        first,
        [(1, value_reply(id::Z_REF, Value::F32(z_ref(1))))],
        "one write served in the first poll"
    );
    assert_eq!(b.bg.params().z_ref, z_ref(1), "queued");
    assert_eq!(
        b.ctl().params().z_ref,
        Params::default().z_ref,
        "not before the next step"
    );
    b.can.rx.push_back(request(17, Op::Get { id: id::Z_REF }));
    for k in 2..=16 {
        let mut want = vec![(k, value_reply(id::Z_REF, Value::F32(z_ref(k))))];
        if k == 16 {
            // the read waited behind the writes, and sees the last one
            want.push((17, value_reply(id::Z_REF, Value::F32(z_ref(16)))));
        }
        assert_eq!(poll(&mut b), want, "poll {k}");
        assert_eq!(
            b.ctl().params().z_ref,
            z_ref(k - 1),
            "installed at the step before poll {k}"
        );
    }
    assert!(poll(&mut b).is_empty());
    assert_eq!(b.node.counters().rx_requests, 17);
}

#[test]
fn a_full_queue_refuses_with_busy_and_changes_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    for k in 1..=16 {
        b.can.rx.push_back(set_z_ref(k, z_ref(k)));
    }
    assert_eq!(poll(&mut b).len(), 1); // 1 served, 15 wait
    // Sixteen more: one fits the queue, fifteen are refused at once.
    for k in 17..=32 {
        b.can.rx.push_back(set_z_ref(k, z_ref(k)));
    }
    let second = poll(&mut b);
    let busy = format!("{:?}", Reply::Error(ErrorCode::Busy));
    let refused: Vec<u8> = second
        .iter()
        .filter(|(_, r)| *r == busy)
        .map(|(s, _)| *s)
        .collect();
    assert_eq!(refused, (18..=32).collect::<Vec<u8>>(), "{second:?}");
    assert_eq!(b.node.counters().refused_writes, 15);
    assert_eq!(
        second.last(),
        Some(&(2, value_reply(id::Z_REF, Value::F32(z_ref(2))))),
        "and the next queued write served"
    );
    // The rest are served in order; the refused ones never apply.
    let mut served = Vec::new();
    for _ in 0..20 {
        served.extend(poll(&mut b).into_iter().map(|(s, _)| s));
    }
    assert_eq!(served, (3..=17).collect::<Vec<u8>>());
    assert_eq!(b.ctl().params().z_ref, z_ref(17));
}

#[test]
fn a_rebuild_waits_until_the_loop_has_installed_the_one_before() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    b.can.rx.push_back(set_z_ref(1, z_ref(1)));
    b.can.rx.push_back(set_z_ref(2, z_ref(2)));
    assert_eq!(poll(&mut b).len(), 1, "one rebuild per poll");
    // Polls with no step in between (a fast idle loop): the first tuning has not reached the
    // loop, so the second write waits rather than queue a second tuning behind it.
    for _ in 0..3 {
        b.poll();
        assert!(responses(&b.sent()).is_empty());
    }
    assert!(b.bg.install_pending());
    assert_eq!(b.ctl().params().z_ref, Params::default().z_ref);
    assert_eq!(
        poll(&mut b),
        [(2, value_reply(id::Z_REF, Value::F32(z_ref(2))))],
        "served once the loop has stepped"
    );
    assert_eq!(b.ctl().params().z_ref, z_ref(1));
    assert_eq!(b.boundary().params().z_ref, z_ref(2));
}
