//! System identification against the simulated pump with the real node and host-tool's
//! `sysid`, over the in-process bus (virtual time): the fitted model is compared with the
//! simulator plant's own small-signal model at the operating point (`SmallSignal::at`, from
//! its maps, not from a table), at the centre and at ±0.1 mm.

use std::path::{Path, PathBuf};
use std::time::Duration;

use controller::analysis::{self, DiscretePlant, Law};
use controller::filter::SAMPLE_PERIOD;
use controller::nominal::PhysicalParams;
use controller::{Mode, NominalModel, Params};
use host_tool::commands::set_model::{SetModelOptions, set_model};
use host_tool::commands::sysid::{SysidOptions, SysidReport, sysid};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::linear::SmallSignal;
use vcan_sim::sim::disturbance::{Disturbances, Injection, Signal};
use vcan_sim::sim::scenario::Scenario;

mod common;

/// The rotor levitated at the centre, moved to the case's offset in closed loop and settled,
/// then identified through the node. The outputs stay in the returned folder (removed by the
/// caller, [`tidy`], unless `SYSID_OUT` names where to keep them).
fn identify(case: PlantCase, tag: &str) -> (SysidReport, SmallSignal, PathBuf) {
    let mut scenario = Scenario::new(case, Mode::Cdob, 60.0);
    scenario.record_every = 0;
    let sim = scenario.build().unwrap();
    // every write is signed: the node holds a key, the client the same
    let mut client = common::levitated_at(sim, case.offset_m(), *b"sysid test key!!");
    // SYSID_OUT=DIR keeps the outputs (docs/sysid/ holds one run's plots)
    let keep = std::env::var_os("SYSID_OUT").map(std::path::PathBuf::from);
    let output = match &keep {
        Some(dir) => dir.join(tag),
        None => std::env::temp_dir().join(format!("sysid-{tag}-{}", std::process::id())),
    };
    let opts = SysidOptions {
        from_hz: 10.0,
        to_hz: 2000.0,
        points: 40,
        amplitude_v: 0.02,
        periods: 10,
        min_time_s: 0.2,
        mass_kg: controller::nominal::ROTOR_MASS,
        output: output.clone(),
        status_period: Duration::ZERO,
        progress: false,
    };
    let report = sysid(&mut client, &opts).unwrap();
    let board = &client.bus_mut().board;
    assert_eq!(board.sim.contact().touchdowns, 0, "no touchdown");
    assert!(board.controller().faults().is_empty());
    assert!(
        !board.controller().sysid().phase.running(),
        "the excitation is off at the end"
    );
    for f in &report.files {
        assert!(std::fs::metadata(f).unwrap().len() > 100, "{f}");
    }
    (
        report,
        SmallSignal::at(&case.params(), case.offset_m()),
        output,
    )
}

/// Removes an identification's outputs unless `SYSID_OUT` keeps them.
fn tidy(output: &Path) {
    if std::env::var_os("SYSID_OUT").is_none() {
        let _ = std::fs::remove_dir_all(output);
    }
}

fn check(case: PlantCase) -> (NominalModel, SmallSignal, PathBuf) {
    let (report, truth, output) = identify(case, case.name());
    let m = &report.model;
    let rel = |a: f64, b: f64| (a - b) / b;
    let e_w = rel(m.w_pz, truth.w_pz);
    let e_kiz = rel(m.kiz, truth.kiz);
    let e_kxz = rel(m.kxz, truth.kxz);
    let e_kwz = rel(m.k_wz, truth.k_wz);
    eprintln!(
        "{}: w_pz {:.1} vs {:.1} rad/s ({:+.2} %), Kiz {:.3} vs {:.3} N/A ({:+.2} %), \
         Kxz {:.0} vs {:.0} N/m ({:+.2} %), k_wz {:.4} vs {:.4} ({:+.2} %), back-EMF/L {:.0} vs {:.0}; \
         rms residuals i/u {:.2} %, z/u {:.2} %",
        case.name(),
        m.w_pz,
        truth.w_pz,
        100.0 * e_w,
        m.kiz,
        truth.kiz,
        100.0 * e_kiz,
        m.kxz,
        truth.kxz,
        100.0 * e_kxz,
        m.k_wz,
        truth.k_wz,
        100.0 * e_kwz,
        m.back_emf,
        truth.back_emf,
        100.0 * report.quality.rms_i_u,
        100.0 * report.quality.rms_z_u,
    );
    assert!(e_w.abs() < 0.03, "w_pz off by {:.2} %", 100.0 * e_w);
    assert!(e_kiz.abs() < 0.03, "Kiz off by {:.2} %", 100.0 * e_kiz);
    assert!(e_kxz.abs() < 0.05, "Kxz off by {:.2} %", 100.0 * e_kxz);
    let fitted = NominalModel {
        mass: m.mass,
        kxz: m.kxz,
        kiz: m.kiz,
        k_wz: m.k_wz,
        w_pz: m.w_pz,
    };
    (fitted, truth, output)
}

/// When the 50 Hz disturbance starts, s (set-model is done well before), and the windows
/// measured after it: five of 0.2 s, 10 periods each.
const DISTURBANCE_AT_S: f64 = 1.5;
const WINDOWS: [(f64, f64); 5] = [(2.0, 2.2), (2.2, 2.4), (2.4, 2.6), (2.6, 2.8), (2.8, 3.0)];
/// Sensor-noise seeds of the comparison.
const SEEDS: [u64; 3] = [0, 1, 2];

/// z (true displacement) rms about its mean over `records`, µm.
fn rms_um(records: &[vcan_sim::sim::recorder::Record]) -> f64 {
    let n = records.len() as f64;
    let mean = records.iter().map(|r| r.z).sum::<f64>() / n;
    1e6 * (records.iter().map(|r| (r.z - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// CDOB at the case's offset under a 50 Hz disturbance at `injection` (amplitude in its
/// unit), the observers inverting the model of `file`, pushed with `host-tool set-model`
/// over the in-process bus (0.2 s watch) before the disturbance starts: z rms and p-p in each
/// of [`WINDOWS`], µm, and the model the loop ran.
fn cdob_through_the_node(
    case: PlantCase,
    file: &Path,
    injection: Injection,
    amplitude: f64,
    seed: u64,
) -> (Vec<f64>, Vec<f64>, NominalModel) {
    let scenario = Scenario {
        disturbances: Disturbances::single(
            injection,
            Signal::sine(amplitude, 50.0, DISTURBANCE_AT_S),
        ),
        seed,
        ..Scenario::new(case, Mode::Cdob, 3.1)
    };
    let sim = scenario.build().unwrap();
    let mut client = common::levitated_at(sim, case.offset_m(), *b"sysid test key!!");
    common::run(&mut client, 3000);
    let opts = SetModelOptions {
        file: file.to_owned(),
        watch_s: 0.2,
        force: false,
        audit_log: None,
    };
    let report = set_model(&mut client, &opts).unwrap();
    assert_eq!(report.outcome, "applied", "{case:?} {file:?}");
    let t = client.bus_mut().board.sim.time();
    assert!(t < DISTURBANCE_AT_S - 0.1, "set-model done at {t} s");
    common::run(&mut client, ((3.0 - t) / 1e-4).round() as u32);
    let board = &client.bus_mut().board;
    assert_eq!(board.sim.contact().touchdowns, 0, "{case:?} {injection:?}");
    assert!(board.controller().faults().is_empty());
    let rec = board.sim.recorder();
    let rms = WINDOWS
        .iter()
        .map(|&(a, b)| rms_um(rec.window(a, b)))
        .collect();
    let pp = WINDOWS.iter().map(|&(a, b)| rec.z_pp(a, b) * 1e6).collect();
    (rms, pp, *board.controller().model())
}

/// The implemented discrete loop's `|z/d|` at 50 Hz with observers for `fitted` over that
/// for the centre model, on the linearised plant at the offset (`controller::analysis`).
fn predicted_ratio(truth: &SmallSignal, fitted: &NominalModel, injection: Injection) -> f64 {
    let plant = PhysicalParams {
        mass: truth.mass,
        kxz: truth.kxz,
        kiz: truth.kiz,
        inductance: truth.inductance,
        ..PhysicalParams::CENTRE
    };
    let plant = DiscretePlant::new(&plant, true, SAMPLE_PERIOD);
    let inj = match injection {
        Injection::Amplifier => analysis::Injection::Amplifier,
        Injection::RotorForce => analysis::Injection::RotorForce,
    };
    let h = |m: &NominalModel| {
        let law = Law::new(&Params::default(), m).unwrap();
        analysis::disturbance_to_displacement(&law, &plant, inj, 50.0).norm()
    };
    h(fitted) / h(&NominalModel::centre())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// With the model identified at the offset pushed to the node (`set-model`), CDOB there
/// against the centre model the shipped controller inverts (pushed the same way, so both
/// runs see the same requests), at both injection points, over 3 noise seeds x 5 windows.
///
/// Issue 11 expects "at least as well". It does not hold, and not by noise: the fitted model
/// is 1.5-2.5 % worse in rms, in every window of every seed, by what the implemented linear
/// loop predicts. Why (docs/sysid.md): within the observers' band the loop follows the
/// nominal model, not the plant (`z/d ≈ (1 − Q)/(C + 1/G_n)`); the centre model has the
/// smallest `Kxz/Kiz` of the three operating points, so inverting it at an offset adds
/// stiffness the fixed PID gains from, and the identified model takes it away. So this
/// asserts what is established: the measured ratio agrees with the prediction, and the
/// claim's verdict is printed.
fn fitted_model_against_the_centre_model(case: PlantCase) {
    let (fitted, truth, output) = check(case);
    let fitted_file = output.join("model.json");
    let centre_file = output.join("centre_model.json");
    let c = NominalModel::centre();
    let centre_model = host_tool::commands::sysid::ModelFile {
        mass: c.mass,
        kxz: c.kxz,
        kiz: c.kiz,
        k_wz: c.k_wz,
        w_pz: c.w_pz,
        back_emf: None,
    };
    std::fs::write(&centre_file, serde_json::to_string(&centre_model).unwrap()).unwrap();
    for (injection, amplitude) in [(Injection::Amplifier, 0.2), (Injection::RotorForce, 2.0)] {
        let (mut rms, mut pp, mut paired) = ([vec![], vec![]], [vec![], vec![]], vec![]);
        for seed in SEEDS {
            let (rc, pc, held_c) =
                cdob_through_the_node(case, &centre_file, injection, amplitude, seed);
            let (rf, pf, held_f) =
                cdob_through_the_node(case, &fitted_file, injection, amplitude, seed);
            assert_eq!(held_c.kxz, f64::from(c.kxz as f32), "the centre model ran");
            assert_eq!(
                held_f.kxz,
                f64::from(fitted.kxz as f32),
                "the fitted model ran"
            );
            paired.extend(rf.iter().zip(&rc).map(|(f, c)| f / c));
            rms[0].extend(rc);
            rms[1].extend(rf);
            pp[0].extend(pc);
            pp[1].extend(pf);
        }
        let measured = mean(&rms[1]) / mean(&rms[0]);
        let (lo, hi) = range(&paired);
        let predicted = predicted_ratio(&truth, &fitted, injection);
        let (pp_c, pp_f) = (range(&pp[0]), range(&pp[1]));
        eprintln!(
            "{} CDOB, 50 Hz at {injection:?} ({amplitude}), set-model over the bus, {} seeds x \
             {} windows: z rms {:.3} um with the centre model, {:.3} um with the fitted one \
             ({:+.2} %, window by window {:+.2} .. {:+.2} %; the linear loop predicts {:+.2} %); \
             p-p {:.2}-{:.2} um vs {:.2}-{:.2} um; issue 11's claim (fitted <= centre): {}",
            case.name(),
            SEEDS.len(),
            WINDOWS.len(),
            mean(&rms[0]),
            mean(&rms[1]),
            100.0 * (measured - 1.0),
            100.0 * (lo - 1.0),
            100.0 * (hi - 1.0),
            100.0 * (predicted - 1.0),
            pp_c.0,
            pp_c.1,
            pp_f.0,
            pp_f.1,
            if measured <= 1.0 {
                "holds"
            } else {
                "does not hold"
            },
        );
        // The measured ratio is what the loop's structure predicts (to the spread of the
        // window-by-window ratios, at most 0.5 %), not an artefact of one seed or window.
        let tolerance = (hi - lo).max(0.005);
        assert!(
            (measured - predicted).abs() < tolerance,
            "{case:?} {injection:?}: measured {measured}, predicted {predicted}"
        );
    }
    tidy(&output);
}

#[test]
fn identification_recovers_the_centre_plant() {
    let (_, _, output) = check(PlantCase::Centre);
    tidy(&output);
}

#[test]
fn identification_recovers_the_plant_at_minus_100um_and_cdob_with_its_model() {
    fitted_model_against_the_centre_model(PlantCase::Minus100um);
}

#[test]
fn identification_recovers_the_plant_at_plus_100um_and_cdob_with_its_model() {
    fitted_model_against_the_centre_model(PlantCase::Plus100um);
}
