//! `Enable` and `Land`, the power-up lift-off, `bearing_state` and the interlock flag.
//!
//! The bench's measurement is the rotor at the centre, so a lift-off from there goes straight
//! to the ramp (no break-away) and ends levitating after the arm and ramp phases.

use super::*;
use crate::supervisor::{self, BearingState};

/// A landed pump, with `levitate_at_power_up` as given (saved in its store).
fn landed(levitate_at_power_up: bool) -> Bench {
    let mut storage = MemStorage::default();
    let mut buf = [0u8; storage::RECORD_MAX];
    let entries = [(
        catalogue::id::LEVITATE_AT_POWER_UP,
        Value::Bool(levitate_at_power_up).to_raw(),
    )];
    let n = storage::encode_record(entries.into_iter(), &mut buf);
    storage::save_record(&mut storage, storage::RecordKind::Params, &buf[..n]).unwrap();
    let mut b = Bench::with_storage(storage);
    let ctl = Controller::new(&b.node.boot_params()).unwrap().landed();
    b.set_controller(ctl);
    b
}

fn bearing_state(b: &mut Bench) -> BearingState {
    let v = b.get(catalogue::id::BEARING_STATE);
    let Value::Enum(i) = v else { panic!("{v:?}") };
    BearingState::from_index(i as u32).unwrap()
}

fn state_reply(r: Reply<'static>) -> Result<BearingState, ErrorCode> {
    match r {
        Reply::Value { id, raw } => {
            assert_eq!(id, catalogue::id::BEARING_STATE);
            let Some(Value::Enum(i)) = Value::from_raw(ParamType::Enum, raw) else {
                panic!("{raw:?}")
            };
            Ok(BearingState::from_index(i as u32).unwrap())
        }
        Reply::Error(e) => Err(e),
        r => panic!("{r:?}"),
    }
}

/// Steps for a lift-off from the centre: arm, ramp, and one to hand over.
const LIFT_STEPS: usize = (supervisor::ARM_SAMPLES + supervisor::LIFT_RAMP_SAMPLES + 2) as usize;

#[test]
fn power_up_lifts_off_unless_the_saved_setting_says_wait() {
    let mut b = landed(true);
    b.step(); // the first poll queues the lift-off: in force from the next step
    assert_eq!(b.boundary().bearing_state(), BearingState::LiftOff);
    b.steps(LIFT_STEPS);
    assert_eq!(bearing_state(&mut b), BearingState::Levitating);
    assert!(b.ctl().faults().is_empty(), "{:?}", b.ctl().faults());

    let mut b = landed(false);
    b.steps(LIFT_STEPS);
    assert_eq!(bearing_state(&mut b), BearingState::Landed);
    assert_eq!(b.ctl().sample().u, 0.0, "coil off");
    assert_eq!(
        b.get(catalogue::id::LEVITATE_AT_POWER_UP),
        Value::Bool(false)
    );
}

#[test]
fn enable_is_refused_with_a_latched_fault_and_changes_nothing() {
    let mut b = landed(false);
    b.steps(10);
    // a displacement sensor at its rail latches SENSOR_RANGE
    for _ in 0..20 {
        b.interrupt(Measurement {
            z_code: crate::units::AdcCode::saturating(0),
            i_code: Measurement::from_si(0.0, 0.0).i_code,
        });
    }
    let refused = b.node.counters().refused_writes;
    assert_eq!(
        state_reply(b.reply(Op::Enable)),
        Err(ErrorCode::FaultLatched)
    );
    assert_eq!(bearing_state(&mut b), BearingState::Landed);
    assert_eq!(b.ctl().sample().u, 0.0);
    assert_eq!(b.node.counters().refused_writes, refused, "not a write");
    b.reply(Op::ClearFaults);
    assert_eq!(state_reply(b.reply(Op::Enable)), Ok(BearingState::LiftOff));
    // idempotent while lifting
    assert_eq!(state_reply(b.reply(Op::Enable)), Ok(BearingState::LiftOff));
    b.steps(LIFT_STEPS);
    assert_eq!(
        state_reply(b.reply(Op::Enable)),
        Ok(BearingState::Levitating)
    );
}

#[test]
fn land_sets_down_and_enable_is_refused_while_landing() {
    let mut b = landed(true);
    b.steps(LIFT_STEPS);
    assert_eq!(state_reply(b.reply(Op::Land)), Ok(BearingState::Landing));
    assert_eq!(
        state_reply(b.reply(Op::Enable)),
        Err(ErrorCode::StateConflict)
    );
    assert_eq!(b.boundary().bearing_state(), BearingState::Landing);
    // Land while landing: no change
    assert_eq!(state_reply(b.reply(Op::Land)), Ok(BearingState::Landing));
    // the bench's rotor stays at the centre, so it does not follow the landing ramp: once it
    // is 0.1 mm off for 20 ms the landing fails (LIFTOFF) and the coil goes off
    b.steps(supervisor::LAND_RAMP_SAMPLES as usize);
    assert_eq!(state_reply(b.reply(Op::Land)), Ok(BearingState::Landed));
    assert_eq!(b.ctl().sample().u, 0.0);
    assert_eq!(b.ctl().faults(), crate::Faults::LIFTOFF);
    b.reply(Op::ClearFaults);
    // a land request before the rotor has left the bearing switches the coil off at once
    assert_eq!(state_reply(b.reply(Op::Enable)), Ok(BearingState::LiftOff));
    assert_eq!(state_reply(b.reply(Op::Land)), Ok(BearingState::Landed));
}

#[test]
fn the_interlock_parameter_follows_levitating_and_stable() {
    let stable = |b: &mut Bench| b.get(catalogue::id::LEVITATING_STABLE) == Value::Bool(true);
    let mut b = landed(true);
    let stable_after = LIFT_STEPS + supervisor::STABLE_SAMPLES as usize;
    b.steps(LIFT_STEPS);
    assert_eq!(b.ctl().bearing_state(), BearingState::Levitating);
    assert!(!stable(&mut b), "no interlock before the dwell");
    b.steps(stable_after - LIFT_STEPS);
    assert!(stable(&mut b));
    assert!(b.ctl().levitating_stable());
    // a landing request drops it at once
    b.reply(Op::Land);
    assert!(!stable(&mut b));
    // an excursion beyond the band drops it too
    let mut b = landed(true);
    b.steps(stable_after + 1);
    assert!(b.ctl().levitating_stable());
    b.interrupt(Measurement::from_si(supervisor::STABLE_BAND_M * 1.5, 0.0));
    assert!(!b.ctl().levitating_stable());
}

#[test]
fn the_interlock_flag_is_on_the_bus_and_its_fall_is_an_event() {
    let has_interlock = |s: NodeState| s.has(NodeState::FLAG_LEVITATING_STABLE);
    let mut b = landed(true);
    b.steps(LIFT_STEPS);
    b.sent();
    let stable_after = supervisor::STABLE_SAMPLES as usize;
    b.steps(stable_after + 2_000); // the dwell, then two heartbeat periods
    let hb = heartbeats(&b.sent());
    assert!(hb.len() >= 2, "{hb:?}");
    assert!(
        has_interlock(hb.last().unwrap().state),
        "a stable rotor's heartbeat carries the interlock: {hb:?}"
    );

    // An excursion beyond the band: the interlock falls and a fault event says so at once.
    b.interrupt(Measurement::from_si(supervisor::STABLE_BAND_M * 1.5, 0.0));
    b.poll();
    let events: Vec<FaultEvent> = b
        .sent()
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, Broadcast::FaultEvent(e))) => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(events.len(), 1, "one event the step it fell: {events:?}");
    assert!(!has_interlock(events[0].state), "{events:?}");
    assert_eq!(events[0].active.0, b.ctl().faults().bits());
}
