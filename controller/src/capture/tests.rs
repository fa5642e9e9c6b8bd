use proto::capture::{CHUNK_SAMPLES, CaptureState, CaptureStatus, Signal, Trigger};
use proto::{ErrorCode, Op, U16Le};

use super::{ArmError, CAPTURE_LEN, Capture};
use crate::link::Report;
use crate::{Controller, Faults, Params};

const LEN: u32 = CAPTURE_LEN as u32;

fn base() -> Report {
    Report::of(&Controller::new(&Params::default()).unwrap())
}

/// Step `k`: z encodes `k` (in 10 nm codes, below any trigger used here), d̂ is `d_hat`.
fn report(k: u32, d_hat: f32) -> Report {
    let mut r = base();
    r.sample.counter = k;
    r.sample.z = (k % 1000) as f32 * Signal::Z.lsb();
    r.sample.d_hat = d_hat;
    r
}

fn d_hat_trigger(volts: f32) -> Trigger {
    Trigger::AbsDHat {
        level: U16Le(Signal::DHat.code(volts) as u16),
    }
}

/// The step counter a captured sample came from (its z code).
fn step_of(c: &Capture, index: usize) -> u32 {
    c.sample(index).unwrap()[0] as u32
}

#[test]
fn a_threshold_trigger_keeps_the_pre_trigger_part_and_fills_the_rest() {
    let mut c = Capture::new();
    c.arm(d_hat_trigger(0.05), 20, Faults::empty()).unwrap();
    let pre = CAPTURE_LEN * 20 / 100;
    // 3000 quiet steps, the spike at step 3000, then more than enough steps
    let mut k = 0;
    while c.state() != CaptureState::Done {
        let d = if k == 3000 { 0.06 } else { 0.01 };
        c.record(&report(k, d));
        k += 1;
        assert!(k < 10_000, "never done");
    }
    assert_eq!(
        k,
        3000 + LEN - pre as u32,
        "done after exactly the post part"
    );
    let s = c.status();
    assert_eq!((s.pre.0 as usize, s.gap_at.0), (pre, CaptureStatus::NO_GAP));
    assert_eq!(s.first_counter.0, 3000 - pre as u32);
    for i in 0..CAPTURE_LEN {
        assert_eq!(
            step_of(&c, i),
            (3000 - pre as u32 + i as u32) % 1000,
            "sample {i}"
        );
    }
    assert_eq!(c.sample(pre).unwrap()[5], Signal::DHat.code(0.06));
    assert_eq!(c.sample(pre - 1).unwrap()[5], Signal::DHat.code(0.01));
}

#[test]
fn a_trigger_before_the_pre_part_filled_is_ignored() {
    let mut c = Capture::new();
    c.arm(d_hat_trigger(0.05), 50, Faults::empty()).unwrap();
    c.record(&report(0, 0.1));
    assert_eq!(c.state(), CaptureState::Armed);
    for k in 1..=LEN / 2 {
        c.record(&report(k, 0.1));
    }
    assert_eq!(c.state(), CaptureState::Triggered);
    assert_eq!(c.status().pre.0 as u32, LEN / 2);
}

#[test]
fn a_gap_restarts_the_pre_part_and_is_reported_after_the_trigger() {
    let mut c = Capture::new();
    c.arm(d_hat_trigger(0.05), 10, Faults::empty()).unwrap();
    let pre = (CAPTURE_LEN * 10 / 100) as u32;
    for k in 0..pre - 1 {
        c.record(&report(k, 0.0));
    }
    let mut gap = report(pre + 5, 0.0);
    gap.dropped_before = 5;
    c.record(&gap);
    // the pre part starts again at the gap: a spike one step later is too early
    c.record(&report(pre + 6, 0.2));
    assert_eq!(c.state(), CaptureState::Armed);
    for k in pre + 7..2 * pre + 5 {
        c.record(&report(k, 0.0));
    }
    c.record(&report(2 * pre + 5, 0.2));
    assert_eq!(c.state(), CaptureState::Triggered);
    for k in 2 * pre + 6..2 * pre + 100 {
        c.record(&report(k, 0.0));
    }
    let mut gap = report(2 * pre + 103, 0.0);
    gap.dropped_before = 3;
    c.record(&gap);
    assert_eq!(c.status().gap_at.0 as u32, pre + 95);
    let mut k = 2 * pre + 104;
    while c.state() != CaptureState::Done {
        c.record(&report(k, 0.0));
        k += 1;
    }
    let s = c.status();
    assert_eq!(
        s.first_counter.0,
        pre + 5,
        "the pre part is contiguous up to the trigger"
    );
    assert_eq!(s.gap_at.0 as u32, pre + 95);
    assert_eq!((s.lost.0, s.gaps), (3, 1));
    assert_eq!(step_of(&c, 0), pre + 5);
    assert_eq!(step_of(&c, pre as usize + 94), 2 * pre + 99);
    assert_eq!(step_of(&c, pre as usize + 95), 2 * pre + 103);
}

#[test]
fn a_fault_trigger_fires_on_a_new_fault_only() {
    let mut c = Capture::new();
    let latched = Faults::SATURATION;
    c.arm(Trigger::Fault, 0, latched).unwrap();
    let mut r = report(0, 0.0);
    r.faults_since = latched;
    c.record(&r);
    assert_eq!(c.state(), CaptureState::Armed);
    let mut r = report(1, 0.0);
    r.faults_since = latched.union(Faults::CLEARANCE);
    c.record(&r);
    assert_eq!(c.state(), CaptureState::Triggered);
    assert_eq!(c.status().pre.0, 0);
}

#[test]
fn a_manual_trigger_keeps_what_pre_part_there_is() {
    let mut c = Capture::new();
    assert_eq!(
        c.serve(Op::CaptureTrigger, Faults::empty()),
        Some(Err(ErrorCode::StateConflict))
    );
    c.arm(Trigger::Manual, 50, Faults::empty()).unwrap();
    for k in 0..100 {
        c.record(&report(k, 1.0)); // no level: only the request triggers
    }
    assert_eq!(c.state(), CaptureState::Armed);
    c.trigger_now().unwrap();
    let mut k = 100;
    while c.state() != CaptureState::Done {
        c.record(&report(k, 0.0));
        k += 1;
    }
    assert_eq!(k, LEN);
    let s = c.status();
    assert_eq!((s.pre.0, s.first_counter.0), (100, 0));
}

#[test]
fn bad_arms_change_nothing() {
    let mut c = Capture::new();
    c.arm(Trigger::Manual, 0, Faults::empty()).unwrap();
    c.trigger_now().unwrap();
    for k in 0..LEN {
        c.record(&report(k, 0.0));
    }
    let before = c.status();
    assert_eq!(before.state, CaptureState::Done);
    assert_eq!(
        c.arm(Trigger::Manual, 101, Faults::empty()),
        Err(ArmError::PreOutOfRange)
    );
    for level in [0, 0x8000] {
        let t = Trigger::AbsZ {
            level: U16Le(level),
        };
        assert_eq!(
            c.arm(t, 10, Faults::empty()),
            Err(ArmError::LevelOutOfRange)
        );
    }
    let bad = Op::CaptureArm {
        trigger: Trigger::Manual,
        pre_percent: 200,
    };
    assert_eq!(
        c.serve(bad, Faults::empty()),
        Some(Err(ErrorCode::OutOfRange))
    );
    assert_eq!(c.status(), before);
    assert_eq!(step_of(&c, 7), 7);
}

#[test]
fn chunks_read_the_capture_in_order_and_refuse_out_of_range() {
    let mut c = Capture::new();
    assert_eq!(c.chunk(0), Err(ErrorCode::StateConflict));
    // 300 steps armed, 10 % kept before the trigger: the done capture's oldest step is not
    // at the ring's start (it starts at step 96)
    c.arm(Trigger::Manual, 10, Faults::empty()).unwrap();
    let pre = (CAPTURE_LEN / 10) as u32;
    for k in 0..300 {
        c.record(&report(k, 0.0));
    }
    c.trigger_now().unwrap();
    for k in 300..300 + LEN - pre {
        c.record(&report(k, 0.0));
    }
    assert_eq!(c.state(), CaptureState::Done);
    assert_eq!(step_of(&c, 0), 300 - pre);
    let chunk = c.chunk(32).unwrap();
    assert_eq!((chunk.index.0, chunk.len()), (32, CHUNK_SAMPLES));
    for k in 0..CHUNK_SAMPLES {
        assert_eq!(chunk.codes(k).unwrap()[0] as u32, 300 - pre + 32 + k as u32);
    }
    // read as a host does, from each chunk's end: every step once, in order
    let mut index = 0;
    let mut steps = Vec::new();
    while index < CAPTURE_LEN {
        let chunk = c.chunk(index).unwrap();
        assert!(!chunk.is_empty() && chunk.len() <= CHUNK_SAMPLES);
        steps.extend((0..chunk.len()).map(|k| chunk.codes(k).unwrap()[0] as u32));
        index += chunk.len();
    }
    let want: Vec<u32> = (0..LEN).map(|k| (300 - pre + k) % 1000).collect();
    assert_eq!(steps, want);
    let last = c.chunk(CAPTURE_LEN - 1).unwrap();
    assert_eq!(last.len(), 1, "the capture's end");
    assert_eq!(c.chunk(CAPTURE_LEN), Err(ErrorCode::IndexOutOfRange));
    let read = Op::CaptureRead { index: U16Le(0) };
    assert_eq!(
        c.serve(read, Faults::empty()),
        None,
        "the node encodes chunks itself"
    );
}

#[test]
fn steps_lost_right_after_a_manual_trigger_are_a_gap_at_the_trigger() {
    let mut c = Capture::new();
    c.arm(Trigger::Manual, 50, Faults::empty()).unwrap();
    for k in 0..10 {
        c.record(&report(k, 0.0));
    }
    c.trigger_now().unwrap();
    let mut r = report(14, 0.0);
    r.dropped_before = 4;
    c.record(&r);
    let mut k = 15;
    while c.state() != CaptureState::Done {
        c.record(&report(k, 0.0));
        k += 1;
    }
    let s = c.status();
    assert_eq!((s.pre.0, s.gap_at.0, s.lost.0, s.gaps), (10, 10, 4, 1));
    assert_eq!(s.first_counter.0, 0);
    // with one gap, sample `gap_at` is step first + gap_at + lost
    assert_eq!(step_of(&c, 10), 14);
    assert_eq!(step_of(&c, 9), 9);
}
