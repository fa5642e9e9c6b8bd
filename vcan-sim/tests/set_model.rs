//! `host-tool set-model` against the simulated pump with the real node, over the in-process
//! bus (virtual time), every write signed: the model of a file applied as one guarded commit,
//! read back with `get`, and the observers inverting it (DOB B's estimate moves by what the
//! new model predicts); a bad file, a non-physical value and a destabilising model refused,
//! naming the field or the plant, with nothing changed.

use std::path::PathBuf;

use controller::NominalModel;
use controller::{Mode, Params};
use host_tool::client::Client;
use host_tool::commands::params::{Reads, get};
use host_tool::commands::set_model::{SetModelOptions, model_writes, set_model};
use host_tool::error::Error;
use host_tool::exit::Exit;
use proto::catalogue::id;
use proto::{Op, Value};
use vcan_sim::demo::lockstep::Lockstep;
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::linear::SmallSignal;
use vcan_sim::sim::scenario::Scenario;

mod common;
use common::run;

/// The rotor levitated at the case's offset beside its node and client.
fn levitated_at(case: PlantCase) -> Client<Lockstep<'static>> {
    let sim = Scenario::new(case, Mode::Cdob, 60.0).build().unwrap();
    common::levitated_at(sim, case.offset_m(), *b"set-model tests!")
}

/// Means of z (m) and of DOB B's estimate d2 (V) over the last `seconds` recorded.
fn means(client: &mut Client<Lockstep<'static>>, seconds: f64) -> (f64, f64) {
    let sim = &client.bus_mut().board.sim;
    let t = sim.time();
    let w = sim.recorder().window(t - seconds, t);
    let n = w.len() as f64;
    (
        w.iter().map(|r| r.z_meas).sum::<f64>() / n,
        w.iter().map(|r| r.d2).sum::<f64>() / n,
    )
}

fn model_file(tag: &str, m: &NominalModel) -> PathBuf {
    let path = std::env::temp_dir().join(format!("set-model-{tag}-{}.json", std::process::id()));
    let text = format!(
        r#"{{ "mass": {}, "kxz": {}, "kiz": {}, "k_wz": {}, "w_pz": {} }}"#,
        m.mass, m.kxz, m.kiz, m.k_wz, m.w_pz
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn opts(file: PathBuf) -> SetModelOptions {
    SetModelOptions {
        file,
        watch_s: 0.5,
        force: false,
        keep_loop: false,
        audit_log: None,
    }
}

fn as_f32(m: &NominalModel) -> NominalModel {
    let r = |x: f64| f64::from(x as f32);
    NominalModel {
        mass: r(m.mass),
        kxz: r(m.kxz),
        kiz: r(m.kiz),
        k_wz: r(m.k_wz),
        w_pz: r(m.w_pz),
    }
}

/// The plant's own small-signal model at −0.1 mm (what an identification finds there to
/// 0.5 %, docs/sysid.md), pushed with `set-model`: committed under a 0.5 s watch and kept,
/// `get` reads it, and DOB B, which inverts `G_n`, now sees the offset through the new model:
/// at rest its estimate is `d2 = -Kxz z / (Kiz k_wz) - u`, so it moves by
/// `-Δ(Kxz / (Kiz k_wz)) · z` with `u` unchanged.
#[test]
fn set_model_applies_get_reads_it_and_the_observers_invert_it() {
    let case = PlantCase::Minus100um;
    let mut client = levitated_at(case);
    let fitted = SmallSignal::at(&case.params(), case.offset_m()).nominal_model();
    run(&mut client, 3000);
    let (z, d2_before) = means(&mut client, 0.1);
    let file = model_file("fitted", &fitted);
    let report = set_model(&mut client, &opts(file.clone())).unwrap().tune;
    eprintln!("{}: {}", report.changes.join(", "), report.node_verdict);
    assert_eq!(report.outcome, "applied", "kept after the watch");
    assert_eq!(report.changes.len(), 5);
    assert!(report.host_check.failure().is_none());
    let board = &client.bus_mut().board;
    let held = *board.controller().model();
    // The mass and k_wz are the centre's (as f32, the wire's): the node keeps its f64 there.
    let want = NominalModel {
        mass: NominalModel::centre().mass,
        k_wz: NominalModel::centre().k_wz,
        ..as_f32(&fitted)
    };
    assert_eq!(held, want, "the loop runs the model of the file");
    assert_eq!(
        *board.controller().params(),
        Params {
            z_ref: case.offset_m() as f32,
            ..Params::default()
        },
        "the law's parameters unchanged"
    );
    assert_eq!(board.sim.contact().touchdowns, 0);

    let names: Vec<String> = [
        "model_mass",
        "model_kxz",
        "model_kiz",
        "model_k_wz",
        "model_w_pz",
    ]
    .map(String::from)
    .into();
    let read = get(&mut client, &Reads::new(&names).unwrap()).unwrap();
    let values: Vec<f64> = read.iter().map(|r| r.value.as_f64().unwrap()).collect();
    let sent = [
        fitted.mass,
        fitted.kxz,
        fitted.kiz,
        fitted.k_wz,
        fitted.w_pz,
    ];
    for ((name, got), sent) in names.iter().zip(&values).zip(sent) {
        assert_eq!(*got as f32, sent as f32, "{name}");
    }

    run(&mut client, 2000);
    let (z_after, d2_after) = means(&mut client, 0.1);
    let gain = |m: &NominalModel| m.kxz / (m.kiz * m.k_wz);
    let predicted = -(gain(&held) - gain(&NominalModel::centre())) * z;
    let moved = d2_after - d2_before;
    eprintln!(
        "z {:.2} um -> {:.2} um; d2 {:.3} mV -> {:.3} mV: moved {:.3} mV, predicted {:.3} mV",
        z * 1e6,
        z_after * 1e6,
        d2_before * 1e3,
        d2_after * 1e3,
        moved * 1e3,
        predicted * 1e3
    );
    assert!(
        (moved - predicted).abs() < 0.1 * predicted.abs(),
        "d2 moved {moved} V, the model predicts {predicted} V"
    );
    let _ = std::fs::remove_file(file);
}

#[test]
fn bad_and_destabilising_models_are_refused_and_change_nothing() {
    let case = PlantCase::Minus100um;
    let mut client = levitated_at(case);
    let centre = NominalModel::centre();
    let before = client.bus_mut().board.controller().clone();
    let unchanged = |client: &mut Client<Lockstep<'static>>| {
        let ctl = client.bus_mut().board.controller();
        assert_eq!(ctl.model(), before.model());
        assert_eq!(ctl.params(), before.params());
    };

    // Not physical: refused from the file, before the bus, naming the parameter.
    for (tag, m, name) in [
        (
            "mass",
            NominalModel {
                mass: -0.086,
                ..centre
            },
            "model_mass",
        ),
        ("kiz", NominalModel { kiz: 0.0, ..centre }, "model_kiz"),
        (
            "kxz",
            NominalModel {
                kxz: -65_580.0,
                ..centre
            },
            "model_kxz",
        ),
        (
            "wpz",
            NominalModel {
                w_pz: 1e6,
                ..centre
            },
            "model_w_pz",
        ),
    ] {
        let file = model_file(tag, &m);
        let e = model_writes(&file).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, Error::BadFile { .. }), "{text}");
        assert_eq!(e.exit(), Exit::Usage);
        assert!(text.contains(name), "{text}");
        let e = set_model(&mut client, &opts(file.clone())).unwrap_err();
        assert!(e.to_string().contains(name));
        let _ = std::fs::remove_file(file);
    }
    unchanged(&mut client);
    // ... and by the node itself when sent around host-tool's checks.
    let e = client
        .request(
            Op::Stage {
                id: id::MODEL_MASS,
                raw: Value::F32(f32::NAN).to_raw(),
            },
            "stage model_mass",
        )
        .unwrap_err();
    assert!(e.to_string().contains("not finite"), "{e}");
    unchanged(&mut client);

    // Destabilising: Kiz at 0.3 of the centre's (DOB B's inverse three times too strong):
    // refused by host-tool's check, and by the node's guard (limit 0.9999) on −0.1 mm.
    let weak = NominalModel {
        kiz: 22.0,
        ..centre
    };
    let file = model_file("weak", &weak);
    let e = set_model(&mut client, &opts(file.clone())).unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(matches!(e, Error::Unstable { .. }), "{text}");
    assert_eq!(e.exit(), Exit::Refused);
    assert!(text.contains("host-tool's check"), "{text}");
    // host-tool's limit is the stricter 0.999: its first plant, the centre, fails already
    assert!(text.contains("unstable on plant centre"), "{text}");
    unchanged(&mut client);
    // The node's guard refuses the same model sent as one write, naming the plant.
    let e = client
        .request(
            Op::Set {
                id: id::MODEL_KIZ,
                raw: Value::F32(22.0).to_raw(),
            },
            "set model_kiz",
        )
        .unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(text.contains("node 128's guard"), "{text}");
    assert!(text.contains("unstable on plant minus100um"), "{text}");
    unchanged(&mut client);
    assert_eq!(client.bus_mut().board.sim.contact().touchdowns, 0);
    let _ = std::fs::remove_file(file);
}

/// Below the setpoint, µm: `z_ref − min z` (true displacement) over `[t0, t1]`.
fn sink_um(client: &mut Client<Lockstep<'static>>, z_ref: f64, t0: f64, t1: f64) -> f64 {
    let w = client.bus_mut().board.sim.recorder().window(t0, t1);
    1e6 * (z_ref - w.iter().map(|r| r.z).fold(f64::MAX, f64::min))
}

/// The set-model work's open item: before the observer-retune fix, one rollback right after a
/// model change let the rotor sink 22 µm below its setpoint (the rollback restarts the
/// observers a second time). Re-checked at −0.1 mm: the watch ratio at its floor (1.1), so
/// that the watch takes the model back on the little a retune still stirs, then 0.3 s of the
/// loop after the rollback; the sink is compared with the same span before the change.
#[test]
fn a_model_rolled_back_by_the_watch_does_not_let_the_rotor_sink() {
    let case = PlantCase::Minus100um;
    let mut client = levitated_at(case);
    let fitted = SmallSignal::at(&case.params(), case.offset_m()).nominal_model();
    run(&mut client, 3000);
    host_tool::commands::params::set(
        &mut client,
        &host_tool::commands::params::Writes::parse(&["watch_ratio=1.1".to_owned()]).unwrap(),
    )
    .unwrap();
    let before = *client.bus_mut().board.controller().model();
    let file = model_file("rolled-back", &fitted);
    let z_ref = case.offset_m();
    let mut attempts = 0;
    let (t0, t1, after_ms) = loop {
        attempts += 1;
        assert!(
            attempts <= 5,
            "the watch never rolled the model back at ratio 1.1"
        );
        let t0 = client.bus_mut().board.sim.time();
        match set_model(&mut client, &opts(file.clone())) {
            Err(Error::RolledBack { after_ms, .. }) => {
                run(&mut client, 3000);
                break (t0, client.bus_mut().board.sim.time(), after_ms);
            }
            Ok(_) => {
                // kept: put the centre model back (it may roll back too) and try again
                let centre = model_file("rolled-back-centre", &NominalModel::centre());
                let _ = set_model(&mut client, &opts(centre.clone()));
                let _ = std::fs::remove_file(centre);
                run(&mut client, 3000);
            }
            Err(e) => panic!("{e}"),
        }
    };
    let span = t1 - t0;
    let quiet = sink_um(&mut client, z_ref, t0 - span, t0);
    let sink = sink_um(&mut client, z_ref, t0, t1);
    eprintln!(
        "attempt {attempts}: rolled back after {after_ms} ms; below the setpoint at most \
         {sink:.2} um from the commit to 0.3 s after the rollback ({span:.2} s), {quiet:.2} um \
         over the same span before"
    );
    let board = &client.bus_mut().board;
    assert_eq!(
        *board.controller().model(),
        before,
        "the model before is back"
    );
    assert_eq!(board.sim.contact().touchdowns, 0);
    assert!(board.controller().faults().is_empty());
    assert!(
        sink < 1.5 * quiet,
        "sank {sink} um after the rollback, {quiet} um before"
    );
    let _ = std::fs::remove_file(file);
}
