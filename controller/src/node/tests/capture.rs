//! The full-rate capture through the node: armed, triggered and read over the protocol while
//! the loop steps; bad requests refused, changing nothing; writes need the key, reads do not.

use proto::capture::{CHUNK_SAMPLES, CaptureState, CaptureStatus, Signal, Trigger};

use super::*;
use crate::capture::CAPTURE_LEN;

fn status(b: &mut Bench, op: Op) -> CaptureStatus {
    match b.reply(op) {
        Reply::Capture(s) => s,
        other => panic!("{op:?}: {other:?}"),
    }
}

/// The rotor's position at step `counter` of the ramp: every step its own code.
fn z_of(counter: u32) -> f32 {
    (counter % 500) as f32 * 0.5e-6 - 100e-6
}

/// The displacement the controller measures for `z` (through the ADC's code).
fn measured(z: f32) -> f32 {
    crate::units::displacement_from_code(crate::units::code_from_displacement(z))
}

/// One step with the rotor on the ramp, then a poll; returns the step's counter.
fn ramp_step(b: &mut Bench) -> u32 {
    let counter = b.ctl().sample().counter.wrapping_add(1);
    b.interrupt(Measurement::from_si(z_of(counter), 0.0));
    b.poll();
    b.t_us += 100;
    counter
}

#[test]
fn arm_exact_frames() {
    let mut b = spec_bench();
    b.steps(2);
    // The spec's example (|d_hat| > 50 mV, 20 % before), signed: its request bytes are
    // 0B 0F 02 F4 01 14 (seq 11, CaptureArm, AbsDHat 500, 20 %).
    let frames = spec_frames(&["10130B0F02F40114", "21800B0000005E33", "22FADBBC31EF2B"]);
    assert_eq!(b.node.capture().state(), CaptureState::Idle);
    let bytes = b.transact_frames(&frames).unwrap();
    let resp = codec::decode_response(&bytes).unwrap();
    assert_eq!(resp.seq, 11);
    let Reply::Capture(s) = resp.reply else {
        panic!("{resp:?}")
    };
    assert_eq!(s.state, CaptureState::Armed);
    assert_eq!(s.length.0 as usize, CAPTURE_LEN);
}

#[test]
fn a_capture_is_read_over_the_bus_while_the_loop_runs() {
    let mut b = Bench::new();
    b.steps(2);
    let arm = Op::CaptureArm {
        trigger: Trigger::Manual,
        pre_percent: 10,
    };
    assert_eq!(status(&mut b, arm).state, CaptureState::Armed);
    // the ramp's steps; the requests' own steps (the bench's) hold the rotor at 0
    let mut on_ramp = std::collections::BTreeSet::new();
    for _ in 0..300 {
        on_ramp.insert(ramp_step(&mut b));
    }
    let s = status(&mut b, Op::CaptureTrigger);
    assert_eq!(s.state, CaptureState::Triggered);
    for _ in 0..CAPTURE_LEN {
        on_ramp.insert(ramp_step(&mut b));
    }
    let s = status(&mut b, Op::CaptureStatus);
    assert_eq!(s.state, CaptureState::Done);
    assert_eq!(s.pre.0 as usize, CAPTURE_LEN / 10);
    assert_eq!(s.gap_at.0, CaptureStatus::NO_GAP);
    let counter_before = b.bg.sample().counter;
    let mut read = Vec::new();
    while read.len() < CAPTURE_LEN {
        let index = read.len();
        let op = Op::CaptureRead {
            index: U16Le(index as u16),
        };
        let Reply::CaptureChunk(c) = b.reply(op) else {
            panic!("chunk {index}")
        };
        assert_eq!(c.index.0 as usize, index);
        assert!((1..=CHUNK_SAMPLES).contains(&c.len()));
        read.extend((0..c.len()).map(|k| c.codes(k).unwrap()));
    }
    assert!(
        b.bg.sample().counter > counter_before + 128,
        "the loop stepped through the upload"
    );
    // What was read is the capture, and its z is the measured z of the steps it names.
    for (k, codes) in read.iter().enumerate() {
        assert_eq!(Some(*codes), b.node.capture().sample(k), "sample {k}");
    }
    let first = s.first_counter.0;
    let mut ramp_samples = 0;
    for (k, codes) in read.iter().enumerate() {
        let counter = first + k as u32;
        let z = if on_ramp.contains(&counter) {
            ramp_samples += 1;
            measured(z_of(counter))
        } else {
            measured(0.0)
        };
        assert_eq!(codes[0], Signal::Z.code(z), "sample {k}, step {counter}");
    }
    assert!(
        ramp_samples > CAPTURE_LEN - 50,
        "{ramp_samples} samples on the ramp"
    );
}

#[test]
fn bad_capture_requests_are_refused_and_change_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    let read0 = Op::CaptureRead { index: U16Le(0) };
    assert_eq!(b.reply(read0), Reply::Error(ErrorCode::StateConflict));
    assert_eq!(
        b.reply(Op::CaptureTrigger),
        Reply::Error(ErrorCode::StateConflict)
    );
    let arm = Op::CaptureArm {
        trigger: Trigger::Manual,
        pre_percent: 0,
    };
    status(&mut b, arm);
    status(&mut b, Op::CaptureTrigger);
    b.steps(CAPTURE_LEN);
    let done = status(&mut b, Op::CaptureStatus);
    assert_eq!(done.state, CaptureState::Done);
    let bad = [
        Op::CaptureArm {
            trigger: Trigger::Manual,
            pre_percent: 101,
        },
        Op::CaptureArm {
            trigger: Trigger::AbsZ { level: U16Le(0) },
            pre_percent: 20,
        },
        Op::CaptureArm {
            trigger: Trigger::AbsDHat {
                level: U16Le(40_000),
            },
            pre_percent: 20,
        },
    ];
    for op in bad {
        assert_eq!(b.reply(op), Reply::Error(ErrorCode::OutOfRange), "{op:?}");
    }
    let past = Op::CaptureRead {
        index: U16Le(CAPTURE_LEN as u16),
    };
    assert_eq!(b.reply(past), Reply::Error(ErrorCode::IndexOutOfRange));
    assert_eq!(
        status(&mut b, Op::CaptureStatus),
        done,
        "still the same capture"
    );
    assert!(matches!(b.reply(read0), Reply::CaptureChunk(_)));
}

#[test]
fn a_keyed_node_arms_only_with_the_key_and_serves_reads_without() {
    let mut b = Bench::new();
    b.steps(2);
    let arm = Op::CaptureArm {
        trigger: Trigger::Manual,
        pre_percent: 20,
    };
    assert_eq!(
        b.reply_unsigned(arm),
        Reply::Error(ErrorCode::Unauthenticated)
    );
    assert_eq!(
        b.reply_unsigned(Op::CaptureTrigger),
        Reply::Error(ErrorCode::Unauthenticated)
    );
    assert_eq!(status(&mut b, Op::CaptureStatus).state, CaptureState::Idle);
    let read0 = Op::CaptureRead { index: U16Le(0) };
    assert_eq!(b.reply(read0), Reply::Error(ErrorCode::StateConflict));
}
