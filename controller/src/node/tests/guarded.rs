//! The stability guard in the node: a destabilising write refused naming the plant, a staged
//! set committed at one period boundary, the watch's rollback, the audit log.

use proto::tune::{Change, GuardCheck, Outcome, PLANT_NAMES};

use super::*;
use crate::guard::Check;

fn stage(b: &mut Bench, key: ParamId, v: f32) -> Reply<'static> {
    b.reply(Op::Stage {
        id: key,
        raw: Value::F32(v).to_raw(),
    })
}

fn commit(b: &mut Bench, watch_ms: u16, force: bool) -> Reply<'static> {
    b.reply(Op::Commit {
        watch_ms: U16Le(watch_ms),
        force,
    })
}

fn audit(b: &mut Bench, back: u8) -> tune::AuditRecord {
    match b.reply(Op::ReadAudit { back }) {
        Reply::Audit(r) => r,
        r => panic!("audit: {r:?}"),
    }
}

#[test]
fn a_destabilising_write_is_refused_naming_the_plant_and_changes_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    let r = b.set(id::G_OB, Value::F32(0.0));
    let Reply::GuardRefused(v) = r else {
        panic!("{r:?}")
    };
    assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um_0.4A");
    assert_eq!(v.check, GuardCheck::PoleRadius);
    assert!(v.value() > 1.0, "{v:?}");
    assert_eq!(b.boundary().params().g_ob, Params::default().g_ob);
    assert_eq!(b.node.counters().refused_writes, 1);
    let rec = audit(&mut b, 0);
    assert_eq!(rec.outcome, Outcome::Refused);
    assert_eq!(rec.changes()[0].id, id::G_OB);
    // A stable one goes through, after the check's stages, and is logged as applied.
    assert!(matches!(
        b.set(id::G_OB, Value::F32(0.5)),
        Reply::Value { .. }
    ));
    assert_eq!(b.boundary().params().g_ob, 0.5);
    assert_eq!(audit(&mut b, 0).outcome, Outcome::Applied);
    assert_eq!(audit(&mut b, 1).outcome, Outcome::Refused);
}

#[test]
fn the_check_takes_one_stage_per_poll() {
    let mut b = Bench::new();
    b.steps(2);
    b.sent();
    b.can.rx.extend(signed_frames(
        9,
        Op::Set {
            id: id::TAU_A,
            raw: Value::F32(2e-4).to_raw(),
        },
        &bench_key(),
        NODE,
        1,
    ));
    let resp = |b: &mut Bench| {
        b.sent()
            .iter()
            .any(|f| f.id() == Id::Extended(ids::response_id(NODE)) && f.data()[0] >> 4 != 3)
    };
    // The poll that receives it parks it; each poll after runs one stage.
    for _ in 0..Check::STAGES {
        b.step();
        assert!(!resp(&mut b), "answered before the check ended");
    }
    b.step();
    assert!(resp(&mut b));
    assert_eq!(b.boundary().params().tau_a, 2e-4);
}

#[test]
fn a_staged_set_commits_together_and_bad_commits_change_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    assert_eq!(
        commit(&mut b, 0, false),
        Reply::Error(ErrorCode::NothingStaged)
    );
    let r = b.reply(Op::Stage {
        id: id::HEARTBEAT_MS,
        raw: Value::U32(50).to_raw(),
    });
    assert_eq!(r, Reply::Error(ErrorCode::StageRefused));
    assert_eq!(stage(&mut b, id::G_OB, 0.5), Reply::Staged(1));
    assert_eq!(stage(&mut b, id::TAU_A, 4e-4), Reply::Staged(2));
    assert_eq!(stage(&mut b, id::G_OB, 0.55), Reply::Staged(2), "replaced");
    assert_eq!(
        stage(&mut b, id::TAU_B, 1.0),
        Reply::Error(ErrorCode::OutOfRange)
    );
    assert_eq!(
        commit(&mut b, 0, true),
        Reply::Error(ErrorCode::WatchRequired)
    );
    assert_eq!(b.boundary().params().g_ob, Params::default().g_ob);
    let r = commit(&mut b, 0, false);
    let Reply::Committed(c) = r else {
        panic!("{r:?}")
    };
    assert_eq!(c.outcome, Outcome::Applied);
    let p = *b.boundary().params();
    assert_eq!((p.g_ob, p.tau_a), (0.55, 4e-4));
    assert_eq!(audit(&mut b, 0).changes().len(), 2);
    assert_eq!(
        commit(&mut b, 0, false),
        Reply::Error(ErrorCode::NothingStaged)
    );
}

/// A forced change under a watch: when the rotor starts to shake the node restores the set
/// before by itself (a quiet window keeping it is tested on the simulated plant, vcan-sim's
/// `guarded_tuning`: this mock has no plant, its command drifts to the limit).
#[test]
fn the_watch_rolls_back_when_the_vibration_grows() {
    let mut b = Bench::new();
    // A quiet rotor: a few codes of noise.
    let noisy = |k: usize, amp: f32| Measurement::from_si(amp * ((k % 7) as f32 - 3.0) / 3.0, 0.0);
    for k in 0..2000 {
        b.interrupt(noisy(k, 1e-6));
        b.poll();
        b.t_us += 100;
    }
    assert_eq!(stage(&mut b, id::G_OB, 0.0), Reply::Staged(1));
    let r = commit(&mut b, 0, false);
    assert!(matches!(r, Reply::GuardRefused(_)), "{r:?}");
    let r = commit(&mut b, 500, true);
    let Reply::Committed(c) = r else {
        panic!("{r:?}")
    };
    assert_eq!(c.outcome, Outcome::ForcedWatching);
    assert!(!c.verdict.passed());
    assert_eq!(b.boundary().params().g_ob, 0.0);
    // A control write waits for the watch's outcome.
    assert_eq!(
        b.set(id::KP, Value::F32(2000.0)),
        Reply::Error(ErrorCode::WatchActive)
    );
    // The vibration grows: 5x the level before.
    let mut k = 0;
    while b.ctl().params().g_ob == 0.0 && k < 3000 {
        b.interrupt(noisy(k, 5e-6));
        b.poll();
        b.t_us += 100;
        k += 1;
    }
    assert!(k <= 300, "rolled back within 30 ms ({k} steps)");
    assert_eq!(
        *b.ctl().params(),
        Params::default(),
        "the set before is back"
    );
    let rec = audit(&mut b, 0);
    assert_eq!(rec.outcome, Outcome::RolledBackVibration);
    assert!(rec.ratio() > 2.0, "{}", rec.ratio());
    assert_eq!(audit(&mut b, 1).outcome, Outcome::Refused);
}

fn set_mode(b: &mut Bench, m: Mode) -> Reply<'static> {
    b.reply(Op::SetMode(m))
}

/// A mode switch is judged on the plants of the operating region: the conventional DOB at the
/// centre (where it is stable) goes through and is logged; at −0.1 mm it is refused naming
/// `minus100um_0.4A`, by `SetMode` and by a `Set` of `mode` alike, and nothing changes; the
/// switch to PID (the fallback law) passes there.
#[test]
fn a_mode_switch_is_judged_where_the_rotor_is() {
    let mut b = Bench::new();
    b.steps(2);
    let r = set_mode(&mut b, Mode::Dob);
    assert_eq!(
        r,
        Reply::Value {
            id: id::MODE,
            raw: Value::Enum(Mode::Dob as u8).to_raw()
        }
    );
    assert_eq!(b.boundary().params().mode, Mode::Dob);
    let rec = audit(&mut b, 0);
    assert_eq!(rec.outcome, Outcome::Applied);
    assert_eq!(rec.changes()[0].id, id::MODE);
    assert!(rec.verdict.passed(), "{:?}", rec.verdict);
    assert!(matches!(set_mode(&mut b, Mode::Cdob), Reply::Value { .. }));

    // the setpoint at −0.1 mm (CDOB passes on every plant)
    assert!(matches!(
        b.set(id::Z_REF, Value::F32(-1e-4)),
        Reply::Value { .. }
    ));
    let refused = b.node.counters().refused_writes;
    for r in [
        set_mode(&mut b, Mode::Dob),
        b.set(id::MODE, Value::Enum(Mode::Dob as u8)),
    ] {
        let Reply::GuardRefused(v) = r else {
            panic!("{r:?}")
        };
        assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um_0.4A");
        assert!(v.value() > 1.0, "{v:?}");
        let rec = audit(&mut b, 0);
        assert_eq!(rec.outcome, Outcome::Refused);
        assert_eq!(
            rec.changes(),
            [Change {
                id: id::MODE,
                raw: Value::Enum(Mode::Dob as u8).to_raw()
            }]
        );
    }
    assert_eq!(b.boundary().params().mode, Mode::Cdob, "nothing changed");
    assert_eq!(b.node.counters().refused_writes, refused + 2);
    assert!(matches!(set_mode(&mut b, Mode::Pid), Reply::Value { .. }));
    assert_eq!(b.boundary().params().mode, Mode::Pid);
}

/// Under the conventional DOB (allowed at the centre) a setpoint move to −0.1 mm is judged
/// with the law in force and refused; one that stays near the centre goes through.
#[test]
fn a_setpoint_move_under_dob_is_judged_on_its_region() {
    let mut b = Bench::new();
    b.steps(2);
    assert!(matches!(set_mode(&mut b, Mode::Dob), Reply::Value { .. }));
    let r = b.set(id::Z_REF, Value::F32(-1e-4));
    let Reply::GuardRefused(v) = r else {
        panic!("{r:?}")
    };
    assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um_0.4A");
    assert_eq!(b.boundary().params().z_ref, Params::default().z_ref);
    assert!(matches!(
        b.set(id::Z_REF, Value::F32(-2e-5)),
        Reply::Value { .. }
    ));
    assert_eq!(b.boundary().params().z_ref, -2e-5);
}

/// A refused switch can be forced only under a watch, as a staged commit: applied with the
/// failing finding, watched, and logged as `forced_watching`.
#[test]
fn a_refused_switch_is_forced_only_under_a_watch() {
    let mut b = Bench::new();
    b.steps(2);
    assert!(matches!(
        b.set(id::Z_REF, Value::F32(-1e-4)),
        Reply::Value { .. }
    ));
    let r = b.reply(Op::Stage {
        id: id::MODE,
        raw: Value::Enum(Mode::Dob as u8).to_raw(),
    });
    assert_eq!(r, Reply::Staged(1));
    assert!(matches!(commit(&mut b, 0, false), Reply::GuardRefused(_)));
    assert_eq!(
        commit(&mut b, 0, true),
        Reply::Error(ErrorCode::WatchRequired)
    );
    let r = commit(&mut b, 200, true);
    let Reply::Committed(c) = r else {
        panic!("{r:?}")
    };
    assert_eq!(c.outcome, Outcome::ForcedWatching);
    assert_eq!(PLANT_NAMES[c.verdict.plant as usize], "minus100um_0.4A");
    assert_eq!(b.boundary().params().mode, Mode::Dob);
    let rec = audit(&mut b, 0);
    assert_eq!(rec.outcome, Outcome::ForcedWatching);
    assert_eq!(rec.changes()[0].id, id::MODE);
}

/// `Load` and `Defaults` put a whole set in force and are judged like a commit of it: a set
/// saved under the conventional DOB at the centre, loaded while the rotor is held at −0.1 mm
/// in CDOB, is refused naming `minus100um_0.4A` (the setpoint's region reaches the offset)
/// and changes nothing; the factory set (CDOB) goes through. Both are in the audit log with
/// the control parameters they change.
#[test]
fn load_and_defaults_are_judged_like_a_commit_of_the_whole_set() {
    let mut b = Bench::new();
    b.steps(2);
    assert!(matches!(set_mode(&mut b, Mode::Dob), Reply::Value { .. }));
    assert_eq!(b.reply(Op::Save), Reply::Done);
    assert!(matches!(set_mode(&mut b, Mode::Cdob), Reply::Value { .. }));
    assert!(matches!(
        b.set(id::Z_REF, Value::F32(-1e-4)),
        Reply::Value { .. }
    ));
    let refused = b.node.counters().refused_writes;

    let r = b.reply(Op::Load);
    let Reply::GuardRefused(v) = r else {
        panic!("{r:?}")
    };
    assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um_0.4A");
    assert!(v.value() > 1.0, "{v:?}");
    assert_eq!(b.boundary().params().mode, Mode::Cdob, "nothing changed");
    assert_eq!(b.boundary().params().z_ref, -1e-4, "nothing changed");
    assert_eq!(b.node.counters().refused_writes, refused + 1);
    let rec = audit(&mut b, 0);
    assert_eq!(rec.outcome, Outcome::Refused);
    let ids: std::vec::Vec<_> = rec.changes().iter().map(|c| c.id).collect();
    assert_eq!(ids, [id::MODE, id::Z_REF], "{rec:?}");

    assert_eq!(b.reply(Op::Defaults), Reply::Done);
    assert_eq!(b.boundary().params(), &Params::default());
    let rec = audit(&mut b, 0);
    assert_eq!(rec.outcome, Outcome::Applied);
    assert!(rec.verdict.passed(), "{:?}", rec.verdict);
    assert_eq!(
        rec.changes(),
        [Change {
            id: id::Z_REF,
            raw: Value::F32(Params::default().z_ref).to_raw()
        }]
    );
}
