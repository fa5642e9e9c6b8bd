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
use host_tool::commands::set_model::{GainChange, SetModelOptions, set_model};
use host_tool::commands::sysid::{SysidOptions, SysidReport, sysid};
use num_complex::Complex64;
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

/// One CDOB run through the node: z rms and p-p in each of [`WINDOWS`] (µm), the estimate's
/// error in each (amplifier injection only, else empty), the model and parameters the loop
/// ran, and the PID change `set-model --keep-loop` staged.
struct Run {
    rms: Vec<f64>,
    pp: Vec<f64>,
    estimate: Vec<Complex64>,
    model: NominalModel,
    params: Params,
    kept_loop: Vec<GainChange>,
}

/// `d̂/d` at 50 Hz over `records` (a whole number of periods), by correlation with the
/// 50 Hz phasor: what the sensor noise adds is not in it.
fn estimate_tracking(records: &[vcan_sim::sim::recorder::Record]) -> Complex64 {
    let w = 2.0 * std::f64::consts::PI * 50.0;
    let phasor = |f: &dyn Fn(&vcan_sim::sim::recorder::Record) -> f64| -> Complex64 {
        records
            .iter()
            .map(|r| f(r) * Complex64::from_polar(1.0, -w * r.t))
            .sum()
    };
    phasor(&|r| r.d_hat) / phasor(&|r| r.amplifier_v)
}

/// CDOB at the case's offset under a 50 Hz disturbance at `injection` (amplitude in its
/// unit), the observers inverting the model of `file`, pushed with `host-tool set-model`
/// (with `--keep-loop` if `keep_loop`) over the in-process bus (0.2 s watch) before the
/// disturbance starts.
fn cdob_through_the_node(
    case: PlantCase,
    file: &Path,
    keep_loop: bool,
    injection: Injection,
    amplitude: f64,
    seed: u64,
) -> Run {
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
        keep_loop,
        audit_log: None,
    };
    let report = set_model(&mut client, &opts).unwrap();
    assert_eq!(report.tune.outcome, "applied", "{case:?} {file:?}");
    let t = client.bus_mut().board.sim.time();
    assert!(t < DISTURBANCE_AT_S - 0.1, "set-model done at {t} s");
    common::run(&mut client, ((3.0 - t) / 1e-4).round() as u32);
    let board = &client.bus_mut().board;
    assert_eq!(board.sim.contact().touchdowns, 0, "{case:?} {injection:?}");
    assert!(board.controller().faults().is_empty());
    let rec = board.sim.recorder();
    let estimate = match injection {
        Injection::Amplifier => WINDOWS
            .iter()
            .map(|&(a, b)| estimate_tracking(rec.window(a, b)))
            .collect(),
        Injection::RotorForce => vec![],
    };
    Run {
        rms: WINDOWS
            .iter()
            .map(|&(a, b)| rms_um(rec.window(a, b)))
            .collect(),
        pp: WINDOWS.iter().map(|&(a, b)| rec.z_pp(a, b) * 1e6).collect(),
        estimate,
        model: *board.controller().model(),
        params: *board.controller().params(),
        kept_loop: report.kept_loop,
    }
}

/// The linearised plant at the case's offset, sampled (with back-EMF).
fn offset_plant(truth: &SmallSignal) -> DiscretePlant {
    let plant = PhysicalParams {
        mass: truth.mass,
        kxz: truth.kxz,
        kiz: truth.kiz,
        inductance: truth.inductance,
        ..PhysicalParams::CENTRE
    };
    DiscretePlant::new(&plant, true, SAMPLE_PERIOD)
}

fn analysis_injection(injection: Injection) -> analysis::Injection {
    match injection {
        Injection::Amplifier => analysis::Injection::Amplifier,
        Injection::RotorForce => analysis::Injection::RotorForce,
    }
}

/// The implemented discrete loop's `|z/d|` at 50 Hz for `params` with observers for
/// `model`, on the linearised plant at the offset (`controller::analysis`).
fn predicted_gain(
    truth: &SmallSignal,
    params: &Params,
    model: &NominalModel,
    injection: Injection,
) -> f64 {
    let law = Law::new(params, model).unwrap();
    analysis::disturbance_to_displacement(
        &law,
        &offset_plant(truth),
        analysis_injection(injection),
        50.0,
    )
    .norm()
}

/// `d̂/d` at 50 Hz in the linear loop (amplifier injection).
fn predicted_tracking(truth: &SmallSignal, params: &Params, model: &NominalModel) -> Complex64 {
    let law = Law::new(params, model).unwrap();
    let (a, deg) = analysis::tracking(
        &law,
        &offset_plant(truth),
        analysis::Injection::Amplifier,
        50.0,
    );
    Complex64::from_polar(a, deg.to_radians())
}

/// Largest closed-loop pole radius on the node guard's six plants (with back-EMF), and the
/// plant it is on.
fn six_plants_radius(params: &Params, model: &NominalModel) -> (f64, &'static str) {
    let law = Law::new(params, model).unwrap();
    PhysicalParams::SIX
        .iter()
        .map(|(name, p)| {
            let r = analysis::closed_loop_radius(&law, &DiscretePlant::new(p, true, SAMPLE_PERIOD));
            (r, *name)
        })
        .fold((0.0, ""), |a, b| if b.0 > a.0 { b } else { a })
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// The sets compared: the centre model with the shipped PID, the identified model with the
/// shipped PID, the identified model with the PID that keeps the loop (`--keep-loop`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Set {
    Centre,
    Fitted,
    KeptLoop,
}

/// With the model identified at the offset pushed to the node (`set-model`, and `set-model
/// --keep-loop`), CDOB there against the centre model the shipped controller inverts (pushed
/// the same way, so all runs see the same requests), at both injection points, over 3 noise
/// seeds x 5 windows.
///
/// Issue 11 expects "at least as well". With the shipped PID it does not, and not by noise:
/// the fitted model is 1.5-2.5 % worse in rms, in every window of every seed, by what the
/// implemented linear loop predicts. Why (docs/sysid.md): within the observers' band the loop
/// follows the nominal model, not the plant (`z/d ≈ (1 − Q)/(C + 1/G_n)`); the centre model
/// has the smallest `Kxz/Kiz` of the three operating points, so inverting it at an offset
/// adds stiffness the fixed PID gains from, and the identified model takes it away. With the
/// PID retuned to keep `C + 1/G_n` (`--keep-loop`) the stiffness is given back. Asserted: each
/// measured ratio agrees with the linear prediction, and the claim where it holds.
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
    let shipped = Params::default();
    let mut held: Vec<(Set, Params, NominalModel)> = vec![];
    for (injection, amplitude) in [(Injection::Amplifier, 0.2), (Injection::RotorForce, 2.0)] {
        let mut runs: Vec<(Set, Vec<Run>)> = vec![];
        for set in [Set::Centre, Set::Fitted, Set::KeptLoop] {
            let (file, keep) = match set {
                Set::Centre => (&centre_file, false),
                Set::Fitted => (&fitted_file, false),
                Set::KeptLoop => (&fitted_file, true),
            };
            let seeds: Vec<Run> = SEEDS
                .iter()
                .map(|&seed| cdob_through_the_node(case, file, keep, injection, amplitude, seed))
                .collect();
            for r in &seeds {
                let want = if set == Set::Centre {
                    c.kxz
                } else {
                    fitted.kxz
                };
                assert_eq!(
                    r.model.kxz,
                    f64::from(want as f32),
                    "{set:?}: the model ran"
                );
                assert_eq!(r.kept_loop.is_empty(), !keep);
                for g in &r.kept_loop {
                    let ran = match g.name {
                        "kp" => r.params.kp,
                        "ki" => r.params.ki,
                        _ => r.params.kd,
                    };
                    assert_eq!(ran, g.new as f32, "{set:?}: {} ran", g.name);
                }
                if !keep {
                    assert_eq!(
                        (r.params.kp, r.params.ki, r.params.kd),
                        (shipped.kp, shipped.ki, shipped.kd)
                    );
                }
            }
            if !held.iter().any(|h| h.0 == set) {
                held.push((set, seeds[0].params, seeds[0].model));
            }
            runs.push((set, seeds));
        }
        let all = |set: usize, f: &dyn Fn(&Run) -> &Vec<f64>| -> Vec<f64> {
            runs[set].1.iter().flat_map(|r| f(r).clone()).collect()
        };
        let centre_rms = all(0, &|r| &r.rms);
        let h_centre = predicted_gain(&truth, &shipped, &c, injection);
        for set in [1, 2] {
            let rms = all(set, &|r| &r.rms);
            let paired: Vec<f64> = rms.iter().zip(&centre_rms).map(|(f, c)| f / c).collect();
            let measured = mean(&rms) / mean(&centre_rms);
            let (lo, hi) = range(&paired);
            let (name, params, model) = &held[set];
            let predicted = predicted_gain(&truth, params, model, injection) / h_centre;
            let (pp_c, pp_f) = (range(&all(0, &|r| &r.pp)), range(&all(set, &|r| &r.pp)));
            eprintln!(
                "{} CDOB, 50 Hz at {injection:?} ({amplitude}), {name:?} against Centre, {} seeds x \
                 {} windows: z rms {:.3} um against {:.3} um ({:+.2} %, window by window \
                 {:+.2} .. {:+.2} %; the linear loop predicts {:+.2} %); p-p {:.2}-{:.2} um \
                 against {:.2}-{:.2} um; issue 11's claim (no worse than centre): {}",
                case.name(),
                SEEDS.len(),
                WINDOWS.len(),
                mean(&rms),
                mean(&centre_rms),
                100.0 * (measured - 1.0),
                100.0 * (lo - 1.0),
                100.0 * (hi - 1.0),
                100.0 * (predicted - 1.0),
                pp_f.0,
                pp_f.1,
                pp_c.0,
                pp_c.1,
                if measured <= 1.0 {
                    "holds"
                } else {
                    "does not hold"
                },
            );
            // The measured ratio is what the loop's structure predicts (to the spread of the
            // window-by-window ratios, at least 0.5 %), not an artefact of one seed or window.
            let tolerance = (hi - lo).max(0.005);
            assert!(
                (measured - predicted).abs() < tolerance,
                "{case:?} {injection:?} {name:?}: measured {measured}, predicted {predicted}"
            );
            if *name == Set::KeptLoop && predicted < 1.0 - tolerance {
                // the claim, asserted where the prediction makes it (beyond the spread)
                assert!(
                    hi < 1.0,
                    "{case:?} {injection:?}: kept loop worse in a window ({hi})"
                );
            }
        }
        if injection == Injection::Amplifier {
            let mut centre_estimate = None;
            for (set, seeds) in &runs {
                let t: Vec<Complex64> = seeds.iter().flat_map(|r| r.estimate.clone()).collect();
                let measured = t.iter().sum::<Complex64>() / t.len() as f64;
                let (_, params, model) = held.iter().find(|h| h.0 == *set).unwrap();
                let predicted = predicted_tracking(&truth, params, model);
                let errors: Vec<f64> = t.iter().map(|t| (t - 1.0).norm()).collect();
                let (lo, hi) = range(&errors);
                eprintln!(
                    "{} {set:?}: estimate at 50 Hz d_hat/d = {:.4} at {:+.3} deg, |d_hat/d - 1| \
                     {:.2} % (windows {:.2} .. {:.2} %); the linear loop: {:.4} at {:+.3} deg, \
                     {:.2} %",
                    case.name(),
                    measured.norm(),
                    measured.arg().to_degrees(),
                    100.0 * (measured - 1.0).norm(),
                    100.0 * lo,
                    100.0 * hi,
                    predicted.norm(),
                    predicted.arg().to_degrees(),
                    100.0 * (predicted - 1.0).norm()
                );
                // The magnitude is the linear loop's; the phase is offset by the same half
                // sample (0.9 deg at 50 Hz) for every set, where the simulator and the linear
                // loop time the disturbance differently: compared to the centre set's.
                let tolerance = (hi - lo).max(0.002);
                assert!(
                    (measured.norm() - predicted.norm()).abs() < tolerance,
                    "{set:?}: estimate {measured} measured, {predicted} predicted"
                );
                let (m0, p0) = *centre_estimate.get_or_insert((measured, predicted));
                assert!(
                    (measured / m0 - predicted / p0).norm() < tolerance,
                    "{set:?}: estimate {measured} measured, {predicted} predicted, against \
                     {m0}, {p0} with the centre model"
                );
            }
        }
    }
    for (set, params, model) in &held {
        let (radius, plant) = six_plants_radius(params, model);
        eprintln!(
            "{} {set:?}: kp {} ki {} kd {}; largest pole radius on the guard's six plants {radius:.5} \
             ({plant}; the node's limit 0.9999)",
            case.name(),
            params.kp,
            params.ki,
            params.kd
        );
        assert!(radius < 0.9999, "{set:?} on {plant}: {radius}");
        let gains = |p: &Params| analysis::PidGains {
            kp: p.kp.into(),
            ki: p.ki.into(),
            kd: p.kd.into(),
            kf: p.kf.into(),
        };
        let mismatch = analysis::loop_mismatch(&gains(&shipped), &c, &gains(params), model, 50.0);
        eprintln!(
            "{} {set:?}: |C + 1/G_n| at 50 Hz off the centre design's by {:.2} %",
            case.name(),
            100.0 * mismatch
        );
        if *set == Set::KeptLoop {
            assert!(mismatch < 0.005, "the kept loop is off by {mismatch}");
        }
    }
    // Why the kept loop does better than the centre design, not just as well: with
    // `C' = C + Δ`, `1/G_n' = 1/G_n − Δ`, the denominator `1 − Q + G_p (C + Q/G_n)` gains
    // `G_p (1 − Q) Δ`: the PID change acts on the whole loop, the model change only through
    // `Q`. Not the offset plant's stiffness: on the centre plant the linear loop gives the
    // kept loop's gain too.
    let centre_plant = SmallSignal::at(&PlantCase::Centre.params(), 0.0);
    let (_, kept_params, kept_model) = &held[2];
    for injection in [Injection::Amplifier, Injection::RotorForce] {
        let ratio = predicted_gain(&centre_plant, kept_params, kept_model, injection)
            / predicted_gain(&centre_plant, &shipped, &c, injection);
        eprintln!(
            "{} KeptLoop on the centre plant, {injection:?}: the linear loop predicts {:+.2} % \
             against the centre design",
            case.name(),
            100.0 * (ratio - 1.0)
        );
        assert!(ratio < 0.99, "{injection:?}: {ratio}");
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
