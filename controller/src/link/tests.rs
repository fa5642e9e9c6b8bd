//! The link on the host: changes at the period boundary, reports and their drops.

use super::*;
use crate::supervisor::{BearingState, Refusal};
use crate::units::AdcCode;
use crate::{Faults, Measurement, Mode, Params};

fn centre() -> Measurement {
    Measurement::from_si(0.0, 0.0)
}

/// Out of the sensor's range: latches SENSOR_RANGE.
fn broken() -> Measurement {
    Measurement {
        z_code: AdcCode::saturating(0),
        ..centre()
    }
}

fn retuned() -> Params {
    let p = Params::default();
    Params {
        mode: Mode::Dob,
        g_ob: 0.2,
        tau_a: p.tau_a * 2.0,
        tau_b: p.tau_b * 1.5,
        kp: p.kp * 1.1,
        kd: p.kd * 0.9,
        z_ref: 20e-6,
        ..p
    }
}

fn drain(bg: &mut Background<'_>) -> Vec<Report> {
    core::iter::from_fn(|| bg.next_report()).collect()
}

#[test]
fn a_tuning_is_in_force_from_the_next_step_all_at_once_and_as_apply_would() {
    let ctl = Controller::new(&Params::default()).unwrap();
    let mut reference = ctl.clone();
    let mut link = Link::new();
    let (mut rt, mut bg) = link.split(ctl);
    for _ in 0..100 {
        assert_eq!(rt.step(centre()), reference.step(centre()));
    }
    let before = rt.controller().tuning();
    let tuning = bg.prepare(&retuned()).unwrap();
    bg.install(tuning).unwrap();
    assert_eq!(
        bg.params(),
        &retuned(),
        "the background's copy follows at once"
    );
    assert_eq!(
        rt.controller().tuning(),
        before,
        "queued: nothing in force yet"
    );
    // The next step installs every coefficient, then steps: exactly `apply` then `step`.
    reference.apply(&retuned()).unwrap();
    assert_eq!(rt.step(centre()), reference.step(centre()));
    assert_eq!(
        rt.controller().tuning(),
        tuning,
        "all of it, in one boundary"
    );
    for k in 0..500u32 {
        let m = Measurement::from_si(1e-6 * (k % 5) as f32, 0.01 * (k % 3) as f32);
        assert_eq!(rt.step(m), reference.step(m), "step {k}");
        assert_eq!(rt.controller().sample(), reference.sample(), "step {k}");
    }
}

#[test]
fn a_second_tuning_waits_until_the_loop_has_installed_the_first() {
    let mut link = Link::new();
    let (mut rt, mut bg) = link.split(Controller::new(&Params::default()).unwrap());
    let first = bg.prepare(&retuned()).unwrap();
    let second = bg.prepare(&Params::default()).unwrap();
    bg.install(first).unwrap();
    assert!(bg.install_pending());
    assert_eq!(bg.install(second), Err(QueueFull));
    assert_eq!(bg.params(), &retuned(), "the refused one changed nothing");
    rt.step(centre());
    assert!(!bg.install_pending(), "the loop has taken it");
    bg.install(second).unwrap();
    rt.step(centre());
    assert_eq!(rt.controller().params(), &Params::default());
}

#[test]
fn changes_apply_in_order_at_the_boundary_and_a_full_queue_refuses() {
    let mut link = Link::new();
    let ctl = Controller::new(&Params::default()).unwrap().landed();
    let (mut rt, mut bg) = link.split(ctl);
    rt.step(centre());
    drain(&mut bg);
    bg.enable().unwrap();
    assert_eq!(bg.bearing_state(), BearingState::LiftOff, "predicted");
    assert_eq!(rt.controller().bearing_state(), BearingState::Landed);
    bg.land().unwrap();
    assert_eq!(
        bg.bearing_state(),
        BearingState::Landed,
        "predicted: still on the bearing"
    );
    bg.enable().unwrap();
    for _ in 3..CHANGE_CAPACITY {
        bg.clear_faults().unwrap();
    }
    assert_eq!(bg.clear_faults(), Err(QueueFull));
    assert_eq!(bg.land(), Err(QueueFull));
    assert_eq!(bg.enable(), Err(EnableError::QueueFull));
    assert_eq!(
        bg.bearing_state(),
        BearingState::LiftOff,
        "a refused change predicts nothing"
    );
    // One boundary applies all of them, in order: enable, land (at once: not yet off the
    // bearing), enable again.
    rt.step(centre());
    assert_eq!(rt.controller().bearing_state(), BearingState::LiftOff);
    let reports = drain(&mut bg);
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0].bearing_state(), BearingState::LiftOff);
    for _ in 0..CHANGE_CAPACITY {
        bg.clear_faults()
            .expect("all applied at one boundary: room for a full queue again");
    }
}

#[test]
fn enable_is_refused_by_the_background_as_the_loop_would() {
    let mut link = Link::new();
    let ctl = Controller::new(&Params::default()).unwrap().landed();
    let (mut rt, mut bg) = link.split(ctl);
    for _ in 0..5 {
        rt.step(broken());
    }
    drain(&mut bg);
    assert!(bg.faults().contains(Faults::SENSOR_RANGE));
    assert_eq!(
        bg.enable(),
        Err(EnableError::Refused(Refusal::FaultLatched))
    );
    assert_eq!(
        rt.controller().clone().enable(),
        Err(Refusal::FaultLatched),
        "the loop agrees"
    );
    bg.clear_faults().unwrap();
    assert!(bg.faults().is_empty(), "predicted");
    bg.enable().unwrap();
    rt.step(centre());
    assert!(rt.controller().faults().is_empty());
    assert_eq!(rt.controller().bearing_state(), BearingState::LiftOff);
}

#[test]
fn a_dropped_report_is_counted_and_loses_no_fault_edge_or_interlock_fall() {
    let mut link = Link::new();
    let (mut rt, mut bg) = link.split(Controller::new(&Params::default()).unwrap());
    for _ in 0..=crate::supervisor::STABLE_SAMPLES {
        rt.step(centre());
        drain(&mut bg);
    }
    assert!(bg.levitating_stable(), "the interlock is up");
    for _ in 0..REPORT_CAPACITY {
        rt.step(centre());
    }
    assert_eq!(rt.reports_dropped(), 0, "the queue holds REPORT_CAPACITY");
    // Steps that find the queue full: a fault latches and is cleared, an excursion beyond the
    // interlock's band drops it, and it is back up before the background reads again.
    rt.step(broken());
    bg.clear_faults().unwrap();
    rt.step(Measurement::from_si(
        crate::supervisor::STABLE_BAND_M * 1.5,
        0.0,
    ));
    let gap = 2 + crate::supervisor::STABLE_SAMPLES;
    for _ in 2..gap {
        rt.step(centre());
    }
    assert!(rt.controller().faults().is_empty());
    assert!(rt.controller().levitating_stable(), "up again");
    assert_eq!(rt.reports_dropped(), gap);
    let waiting = drain(&mut bg);
    assert_eq!(waiting.len(), REPORT_CAPACITY);
    assert!(
        waiting
            .iter()
            .all(|r| r.dropped_before == 0 && r.faults().is_empty() && r.stable_throughout)
    );
    rt.step(centre());
    let next = bg.next_report().unwrap();
    assert_eq!(next.dropped_before, gap);
    assert!(next.faults().is_empty(), "cleared by now");
    assert!(next.levitating_stable(), "up by now");
    assert_eq!(
        next.faults_since,
        Faults::SENSOR_RANGE,
        "but it was raised in the gap"
    );
    assert!(
        !next.stable_throughout,
        "and the interlock was down in the gap"
    );
    rt.step(centre());
    let after = bg.next_report().unwrap();
    assert_eq!(
        (after.dropped_before, after.faults_since),
        (0, Faults::empty()),
        "the gap is reported once"
    );
}

#[test]
fn both_halves_can_move_to_another_context() {
    // what a firmware needs to put `Realtime` in an interrupt's resource
    fn send<T: Send>() {}
    send::<Realtime<'static>>();
    send::<Background<'static>>();
}
