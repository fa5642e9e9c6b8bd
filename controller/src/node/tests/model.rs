//! The nominal model as catalogue parameters (`model_*`, `host-tool set-model`): staged and
//! committed together, guarded, the observers rebuilt from it, saved and booted with.

use proto::tune::{GuardCheck, Outcome, PLANT_NAMES};

use super::*;
use crate::NominalModel;

/// The model identified at -0.1 mm on the flux-map plant (docs/sysid.md's table), as f32.
const FITTED: [(ParamId, f32); 5] = [
    (id::MODEL_MASS, 0.086),
    (id::MODEL_KXZ, 69_557.0),
    (id::MODEL_KIZ, 74.244),
    (id::MODEL_K_WZ, 0.9830),
    (id::MODEL_W_PZ, 4345.7),
];

fn stage_all(b: &mut Bench, model: &[(ParamId, f32)]) {
    for (k, (key, v)) in model.iter().enumerate() {
        let r = b.reply(Op::Stage {
            id: *key,
            raw: Value::F32(*v).to_raw(),
        });
        assert_eq!(r, Reply::Staged(k as u8 + 1), "{key:?}");
    }
}

fn commit(b: &mut Bench, watch_ms: u16) -> Reply<'static> {
    b.reply(Op::Commit {
        watch_ms: U16Le(watch_ms),
        force: false,
    })
}

/// [`FITTED`] as the node holds it: the mass, the centre model's as f32, keeps its f64.
fn fitted() -> NominalModel {
    let v = |k: usize| f64::from(FITTED[k].1);
    NominalModel {
        mass: NominalModel::centre().mass,
        kxz: v(1),
        kiz: v(2),
        k_wz: v(3),
        w_pz: v(4),
    }
}

#[test]
fn a_staged_model_commits_together_and_get_reads_it() {
    let mut b = Bench::new();
    b.steps(2);
    for (key, _) in FITTED {
        let spec = catalogue::by_id(key).unwrap();
        assert_eq!(b.get(key), spec.default, "{}", spec.name);
    }
    stage_all(&mut b, &FITTED);
    assert_eq!(*b.boundary().model(), NominalModel::centre(), "staged only");
    let r = commit(&mut b, 0);
    let Reply::Committed(c) = r else {
        panic!("{r:?}")
    };
    assert_eq!(c.outcome, Outcome::Applied);
    assert!(c.verdict.passed());
    assert_eq!(
        *b.boundary().model(),
        fitted(),
        "the whole model at one boundary"
    );
    assert_eq!(
        *b.ctl().params(),
        Params::default(),
        "the law's parameters unchanged"
    );
    assert_eq!(
        b.ctl().tuning(),
        crate::Tuning::new(&Params::default(), &fitted()).unwrap(),
        "the observers' coefficients built from it"
    );
    for (key, v) in FITTED {
        assert_eq!(b.get(key), Value::F32(v));
    }
    assert_eq!(audit_changes(&mut b), 5);
}

fn audit_changes(b: &mut Bench) -> usize {
    match b.reply(Op::ReadAudit { back: 0 }) {
        Reply::Audit(r) => r.changes().len(),
        r => panic!("audit: {r:?}"),
    }
}

#[test]
fn a_non_physical_model_is_refused_at_stage_and_changes_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    for (key, v, want) in [
        (id::MODEL_MASS, -0.086, ErrorCode::OutOfRange),
        (id::MODEL_MASS, f32::NAN, ErrorCode::NotFinite),
        (id::MODEL_KIZ, 0.0, ErrorCode::OutOfRange),
        // the paper prints Kxz negative: the controller's convention is positive
        (id::MODEL_KXZ, -65_580.0, ErrorCode::OutOfRange),
        (id::MODEL_W_PZ, 5.0e4, ErrorCode::OutOfRange),
        (id::MODEL_K_WZ, f32::INFINITY, ErrorCode::NotFinite),
    ] {
        let r = b.reply(Op::Stage {
            id: key,
            raw: Value::F32(v).to_raw(),
        });
        assert_eq!(r, Reply::Error(want), "{key:?} = {v}");
        assert_eq!(
            b.set(key, Value::F32(v)),
            Reply::Error(want),
            "{key:?} = {v}"
        );
    }
    assert_eq!(commit(&mut b, 0), Reply::Error(ErrorCode::NothingStaged));
    assert_eq!(*b.boundary().model(), NominalModel::centre());
}

/// A model whose observers destabilise the loop (`Kiz` at 0.3 of the centre's: DOB B's
/// inverse three times too strong) is refused by the node's guard naming the plant, and
/// nothing changes.
#[test]
fn a_destabilising_model_is_refused_by_the_guard_naming_the_plant() {
    let mut b = Bench::new();
    b.steps(2);
    let mut model = FITTED;
    model[2].1 = 22.0;
    stage_all(&mut b, &model);
    let r = commit(&mut b, 0);
    let Reply::GuardRefused(v) = r else {
        panic!("{r:?}")
    };
    assert_eq!(PLANT_NAMES[v.plant as usize], "minus100um");
    assert_eq!(v.check, GuardCheck::PoleRadius);
    assert!(v.value() > 1.0, "{v:?}");
    assert_eq!(*b.boundary().model(), NominalModel::centre());
    assert_eq!(
        b.get(id::MODEL_KIZ),
        Value::F32(catalogue::defaults::MODEL_KIZ)
    );
    // A plain Set of the same value is judged the same way.
    let r = b.set(id::MODEL_KIZ, Value::F32(22.0));
    assert!(matches!(r, Reply::GuardRefused(_)), "{r:?}");
    assert_eq!(*b.boundary().model(), NominalModel::centre());
}

#[test]
fn the_model_is_saved_and_booted_with() {
    let mut b = Bench::new();
    b.steps(2);
    stage_all(&mut b, &FITTED);
    assert!(matches!(commit(&mut b, 0), Reply::Committed(_)));
    assert_eq!(b.reply(Op::Save), Reply::Done);
    assert_eq!(b.reply(Op::Defaults), Reply::Done);
    assert_eq!(*b.boundary().model(), NominalModel::centre());
    assert_eq!(b.reply(Op::Load), Reply::Done);
    assert_eq!(*b.boundary().model(), fitted());

    let mut b2 = Bench::with_storage(b.node.storage().clone());
    assert_eq!(b2.node.boot_model(), fitted());
    b2.set_controller(Controller::new(&Params::default()).unwrap());
    b2.step();
    assert_eq!(
        *b2.boundary().model(),
        fitted(),
        "queued at the first poll, in force from the next step"
    );
}

/// Reading the model and writing back what was read changes nothing: the f32 on the wire of
/// the centre model keeps the f64 model the controller was built with.
#[test]
fn writing_back_the_model_read_changes_nothing() {
    let mut b = Bench::new();
    b.steps(2);
    let read: std::vec::Vec<(ParamId, f32)> = FITTED
        .iter()
        .map(|(key, _)| (*key, b.get(*key).as_f32()))
        .collect();
    stage_all(&mut b, &read);
    assert!(matches!(commit(&mut b, 0), Reply::Committed(_)));
    assert_eq!(*b.boundary().model(), NominalModel::centre());
}
