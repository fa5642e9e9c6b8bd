//! J1939 address claiming: the claim at power-up, the answer to a request, contention.

use embedded_can::Frame;
use proto::RawFrame;

use super::*;
use crate::node::j1939::{Claim, Name};

const CLAIM: u32 = 0x18EE_FF80;
const CANNOT_CLAIM: u32 = 0x18EE_FFFE;

fn claims(frames: &[RawFrame], id: u32) -> Vec<u64> {
    frames
        .iter()
        .filter(|f| f.id() == ext(id))
        .map(|f| u64::from_le_bytes(f.data().try_into().unwrap()))
        .collect()
}

#[test]
fn claims_at_power_up_and_answers_a_request() {
    let mut b = Bench::new();
    b.step();
    let ours = Name::pump(0x80).to_u64();
    assert_eq!(ours, 0x0000_8200_0000_0080, "the documented NAME");
    assert_eq!(claims(&b.sent(), CLAIM), vec![ours]);
    // Request for PGN 60928 (00 EE 00), global and to our address; another PGN is ignored.
    for (id, pgn) in [
        (0x18EA_FFF9, [0x00, 0xEE, 0x00]),
        (0x18EA_80F9, [0x00, 0xEE, 0x00]),
    ] {
        b.can.rx.push_back(RawFrame::new(ext(id), &pgn).unwrap());
        b.step();
        assert_eq!(claims(&b.sent(), CLAIM), vec![ours]);
    }
    b.can
        .rx
        .push_back(RawFrame::new(ext(0x18EA_FFF9), &[0xCA, 0xFE, 0x00]).unwrap());
    b.can
        .rx
        .push_back(RawFrame::new(ext(0x18EA_81F9), &[0x00, 0xEE, 0x00]).unwrap());
    b.step();
    assert!(claims(&b.sent(), CLAIM).is_empty());
}

#[test]
fn a_higher_name_is_answered_a_lower_one_wins_and_the_loop_goes_on() {
    let mut b = Bench::new();
    b.stream_stored();
    b.steps(10);
    let ours = Name::pump(0x80).to_u64();
    // A higher NAME claims our address: we claim again and keep it.
    b.sent();
    b.can
        .rx
        .push_back(RawFrame::new(ext(CLAIM), &(ours + 1).to_le_bytes()).unwrap());
    b.step();
    assert_eq!(claims(&b.sent(), CLAIM), vec![ours]);
    assert_eq!(b.node.j1939().claim(), Claim::Held);
    // A lower NAME: Cannot Claim from the null address, then silence from 0x80.
    b.can
        .rx
        .push_back(RawFrame::new(ext(CLAIM), &(ours - 1).to_le_bytes()).unwrap());
    b.step();
    let frames = b.sent();
    assert_eq!(claims(&frames, CANNOT_CLAIM), vec![ours]);
    assert_eq!(frames.len(), 1, "nothing else: {frames:?}");
    assert_eq!(b.node.j1939().claim(), Claim::Lost);
    let counter = b.ctl().sample().counter;
    b.steps(5_000);
    assert!(
        b.sent().is_empty(),
        "no heartbeat, telemetry or answer from a lost address"
    );
    assert_eq!(b.ctl().sample().counter, counter + 5_000, "the loop runs");
    assert_eq!(b.ctl().bearing_state(), BearingState::Levitating);
    // A request for the claim now gets Cannot Claim.
    b.can
        .rx
        .push_back(RawFrame::new(ext(0x18EA_FFF9), &[0x00, 0xEE, 0x00]).unwrap());
    b.step();
    assert_eq!(claims(&b.sent(), CANNOT_CLAIM), vec![ours]);
}
