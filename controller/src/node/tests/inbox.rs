//! One coefficient rebuild per poll: valid writes queued, served in order, refused when the
//! queue is full; a rebuild also waits until the loop has installed the one before.
//!
//! Writes are signed (three frames each) and the node verifies at most
//! [`MAX_VERIFY_PER_POLL`] per poll, so a host can queue writes faster than they are served
//! only by that margin: the tests send two per poll.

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

use crate::security::guard::MAX_VERIFY_PER_POLL;

/// A signed current-limit write, its freshness value its sequence number (a fresh node's first
/// values).
fn set_limit(seq: u8, a: f32) -> Vec<RawFrame> {
    let op = Op::Set {
        id: id::CURRENT_LIMIT,
        raw: Value::F32(a).to_raw(),
    };
    signed_frames(seq, op, &bench_key(), NODE, u32::from(seq))
}

/// Queues writes `seqs` on the bus, at most the node's verifications per poll.
fn send_writes(b: &mut Bench, seqs: impl IntoIterator<Item = u8>) {
    for k in seqs {
        b.can.rx.extend(set_limit(k, limit(k)));
    }
}

/// The single-frame responses the node sent, as (seq, reply).
fn responses(frames: &[RawFrame]) -> Vec<(u8, String)> {
    frames
        .iter()
        .filter(|f| f.id() == Id::Extended(ids::response_id(NODE)))
        // The node's flow control for each multi-frame (signed) request.
        .filter(|f| f.data()[0] >> 4 != 3)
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

/// A current-limit write: a control write (one rebuild) the stability guard does not judge
/// (a setpoint move is judged on the operating region: it waits for the check).
fn limit(k: u8) -> f32 {
    0.5 + 0.01 * f32::from(k)
}

#[test]
fn writes_arriving_faster_than_served_are_applied_one_per_poll_in_order() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    assert_eq!(MAX_VERIFY_PER_POLL, 2, "the test sends two writes per poll");
    // Sixteen control writes, two per poll, then a read of the same parameter behind them.
    send_writes(&mut b, 1..=2);
    let first = poll(&mut b);
    assert_eq!(
        first,
        [(1, value_reply(id::CURRENT_LIMIT, Value::F32(limit(1))))],
        "one write served in the first poll"
    );
    assert_eq!(b.bg.params().current_limit, limit(1), "queued");
    assert_eq!(
        b.ctl().params().current_limit,
        Params::default().current_limit,
        "not before the next step"
    );
    for k in 2..=16u8 {
        let next = 2 * k - 1;
        if next <= 16 {
            send_writes(&mut b, next..=next + 1);
        } else if next == 17 {
            b.can.rx.push_back(request(
                17,
                Op::Get {
                    id: id::CURRENT_LIMIT,
                },
            ));
        }
        let mut want = vec![(k, value_reply(id::CURRENT_LIMIT, Value::F32(limit(k))))];
        if k == 16 {
            // the read waited behind the writes, and sees the last one
            want.push((17, value_reply(id::CURRENT_LIMIT, Value::F32(limit(16)))));
        }
        assert_eq!(poll(&mut b), want, "poll {k}");
        assert_eq!(
            b.ctl().params().current_limit,
            limit(k - 1),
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
    // Two in, one served per poll: the queue grows by one each poll until it is full.
    let mut replies = Vec::new();
    for k in 0..24u8 {
        send_writes(&mut b, 2 * k + 1..=2 * k + 2);
        replies.extend(poll(&mut b));
    }
    let busy = format!("{:?}", Reply::Error(ErrorCode::Busy));
    let refused: Vec<u8> = replies
        .iter()
        .filter(|(_, r)| *r == busy)
        .map(|(s, _)| *s)
        .collect();
    assert!(!refused.is_empty(), "the queue filled up: {replies:?}");
    assert_eq!(
        b.node.counters().refused_writes,
        refused.len() as u32,
        "{refused:?}"
    );
    // The rest are served in order, once each; the refused ones never apply.
    for _ in 0..40 {
        replies.extend(poll(&mut b));
    }
    let served: Vec<u8> = replies
        .iter()
        .filter(|(_, r)| *r != busy)
        .map(|(s, _)| *s)
        .collect();
    let want: Vec<u8> = (1..=48).filter(|s| !refused.contains(s)).collect();
    assert_eq!(served, want);
    let last = *served.last().unwrap();
    assert_eq!(b.ctl().params().current_limit, limit(last));
    assert_eq!(
        served.len() + refused.len(),
        48,
        "every write answered once"
    );
}

#[test]
fn a_rebuild_waits_until_the_loop_has_installed_the_one_before() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    send_writes(&mut b, 1..=2);
    assert_eq!(poll(&mut b).len(), 1, "one rebuild per poll");
    // Polls with no step in between (a fast idle loop): the first tuning has not reached the
    // loop, so the second write waits rather than queue a second tuning behind it.
    for _ in 0..3 {
        b.poll();
        assert!(responses(&b.sent()).is_empty());
    }
    assert!(b.bg.install_pending());
    assert_eq!(
        b.ctl().params().current_limit,
        Params::default().current_limit
    );
    assert_eq!(
        poll(&mut b),
        [(2, value_reply(id::CURRENT_LIMIT, Value::F32(limit(2))))],
        "served once the loop has stepped"
    );
    assert_eq!(b.ctl().params().current_limit, limit(1));
    assert_eq!(b.boundary().params().current_limit, limit(2));
}
