//! The node on the background's side of the link: a write is built in the background and in
//! force from the loop's next step, all of it at once; reports the node missed still raise
//! their fault events.

use super::*;
use crate::Tuning;

#[test]
fn a_write_is_in_force_from_the_next_step_with_every_coefficient_at_once() {
    let mut b = Bench::new();
    b.steps(10);
    let original = b.ctl().tuning();
    let saved = Params {
        kp: 2500.0,
        tau_a: 0.0005,
        tau_b: 0.0004,
        g_ob: 0.25,
        z_ref: 30e-6,
        ..Params::default()
    };
    for (key, v) in [
        (id::KP, saved.kp),
        (id::TAU_A, saved.tau_a),
        (id::TAU_B, saved.tau_b),
        (id::G_OB, saved.g_ob),
        (id::Z_REF, saved.z_ref),
    ] {
        assert!(matches!(b.set(key, Value::F32(v)), Reply::Value { .. }));
    }
    assert_eq!(b.reply(Op::Save), Reply::Done);
    assert_eq!(b.reply(Op::Defaults), Reply::Done);
    b.boundary();
    assert_eq!(b.ctl().tuning(), original, "the defaults again");

    // `Load` changes five parameters, and with them the PID and both observers.
    assert_eq!(b.reply(Op::Load), Reply::Done);
    assert_eq!(b.bg.params(), &saved, "the background's copy: at once");
    // The reply went out in the poll after the loop's step: nothing of it is in force yet.
    assert_eq!(
        b.ctl().tuning(),
        original,
        "in the loop: not before its next step"
    );
    let want = Tuning::new(&saved, b.ctl().model()).unwrap();
    assert_eq!(
        b.boundary().tuning(),
        want,
        "then all of it, in one boundary"
    );
    assert_eq!(b.get(id::TAU_B), Value::F32(saved.tau_b));
}

#[test]
fn a_fault_raised_and_cleared_in_reports_the_node_missed_still_raises_its_event() {
    let mut b = Bench::new();
    b.steps(3);
    b.sent();
    // The loop runs on while the background does not poll: its report queue fills.
    for _ in 0..crate::link::REPORT_CAPACITY {
        b.interrupt(Measurement::from_si(0.0, 0.0));
    }
    // In steps whose reports are dropped, a fault latches and is cleared again.
    b.interrupt(Measurement {
        z_code: crate::units::AdcCode::saturating(0),
        i_code: Measurement::from_si(0.0, 0.0).i_code,
    });
    b.bg.clear_faults().unwrap();
    b.interrupt(Measurement::from_si(0.0, 0.0));
    assert!(b.ctl().faults().is_empty());
    assert_eq!(b.rt.reports_dropped(), 2);
    b.poll(); // the reports that made it
    b.interrupt(Measurement::from_si(0.0, 0.0));
    b.poll(); // the first after the gap
    let events: Vec<FaultEvent> = b
        .sent()
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, Broadcast::FaultEvent(e))) => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!(events[0].raised.0, crate::Faults::SENSOR_RANGE.bits());
    assert_eq!(events[0].active.0, 0, "cleared by then");
}
