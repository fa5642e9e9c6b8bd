//! The "done when" targets of the paper reproduction, computed by the same code as
//! `vcan-sim paper` (some tables shortened to the rows the targets concern).

use controller::Mode;
use vcan_sim::experiments::{RunOptions, pid_check, rejection, sensitivity, stability, tracking};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::sim::disturbance::Injection;

/// Quiet, with the integrator `vcan-sim paper` uses.
const QUIET: RunOptions = RunOptions::quiet(vcan_sim::experiments::report::PAPER_INTEGRATOR);

#[test]
fn eq17_peak_is_1_61_at_g_ob_0_and_falls_to_g_ob_0_7() {
    let rows = sensitivity::table();
    assert_eq!(rows[0].g_ob, 0.0);
    assert!((rows[0].peak - 1.61).abs() <= 0.02, "peak {}", rows[0].peak);
    let upto_07: Vec<f64> = rows
        .iter()
        .filter(|r| r.g_ob <= 0.7)
        .map(|r| r.peak)
        .collect();
    assert!(
        upto_07.windows(2).all(|w| w[1] < w[0] + 1e-9),
        "{upto_07:?}"
    );
    assert!(upto_07.last().unwrap() < &upto_07[0]);
}

#[test]
fn pid_phase_margin_at_least_25_degrees_on_the_centre_plant() {
    let r = pid_check::check(pid_check::gains(&controller::Params::default()));
    assert!(
        r.phase_margin_deg >= 25.0,
        "PM {:.1}° at {:.0} Hz",
        r.phase_margin_deg,
        r.crossover_hz
    );
}

#[test]
fn tracking_at_5_hz_amplifier_injection_is_within_2_percent_and_2_degrees() {
    let settings = tracking::settings(&[]);
    let rows = tracking::table(&settings, QUIET);
    let at5: Vec<_> = rows
        .iter()
        .map(|(r, _)| r)
        .filter(|r| r.freq_hz == 5.0 && r.injection == Injection::Amplifier)
        .collect();
    assert_eq!(at5.len(), 1, "the shipped setting");
    for r in at5 {
        assert!(r.stable, "{r:?}");
        assert!((r.amplitude_ratio - 1.0).abs() <= 0.02, "{r:?}");
        assert!(r.phase_deg.abs() <= 2.0, "{r:?}");
    }
}

#[test]
fn amplifier_injection_at_centre_dob_and_cdob_within_25_um_where_pid_gives_200() {
    let a = rejection::calibrate(Injection::Amplifier, QUIET);
    let run = |mode| {
        let s = vcan_sim::sim::scenario::Scenario {
            disturbances: vcan_sim::sim::disturbance::Disturbances::single(
                Injection::Amplifier,
                vcan_sim::sim::disturbance::Signal::sine(
                    a,
                    rejection::FREQ_HZ,
                    vcan_sim::experiments::SETTLE_S,
                ),
            ),
            ..vcan_sim::sim::scenario::Scenario::new(
                PlantCase::Centre,
                mode,
                vcan_sim::experiments::SETTLE_S + rejection::WINDOW_S.1,
            )
        };
        let o = s.run().unwrap();
        o.pp_um(
            vcan_sim::experiments::SETTLE_S + rejection::WINDOW_S.0,
            vcan_sim::experiments::SETTLE_S + rejection::WINDOW_S.1,
        )
    };
    let pid = run(Mode::Pid).expect("PID stable");
    assert!((pid - 200.0).abs() < 5.0, "calibration: PID {pid}");
    for mode in [Mode::Dob, Mode::Cdob] {
        let pp = run(mode);
        assert!(pp.is_some_and(|v| v <= 25.0), "{mode:?}: {pp:?}");
    }
}

#[test]
fn cdob_is_stable_on_all_six_plants() {
    for case in PlantCase::ALL {
        let o = stability::scenario(case, Mode::Cdob).run().unwrap();
        assert!(
            stability::settled(&o, case.offset_m()),
            "{}: contact {:?}, faults {:?}",
            case.name(),
            o.contact,
            o.faults
        );
    }
}

/// The closed loop at a fit's setting must give the paper's figure within this much gain
/// ratio and phase: the estimate there differs from eq. 8/16's ideal by the observers'
/// discretisation, the half sample of the zero-order hold and the back-EMF the nominal model
/// leaves out.
const CLOSED_LOOP_RATIO_TOL: f64 = 0.03;
const CLOSED_LOOP_PHASE_TOL_DEG: f64 = 3.0;
/// The simulated closed loop must agree with the linear analysis of the same loop within this
/// much (the simulation adds the ADC, sensor noise and the position- and current-dependent
/// stiffness of the maps).
const LINEAR_RATIO_TOL: f64 = 0.01;
const LINEAR_PHASE_TOL_DEG: f64 = 0.5;

#[test]
fn the_papers_80_hz_figures_are_reached_by_eq_8_16_and_in_closed_loop() {
    use vcan_sim::experiments::fig12_fit::{self, Constraint, HIT_TOLERANCE};
    let fits = fig12_fit::fits();
    let find = |name: &str, c: Constraint| {
        *fits
            .iter()
            .find(|f| f.figure.name == name && f.constraint == c)
            .unwrap()
    };
    let untuned = find("untuned", Constraint::PaperGob);
    let tuned = find("tuned", Constraint::FreeGob);
    // the paper's figures are reachable: untuned at Table 2's g_ob = 0.7, tuned with g_ob moved
    for f in [untuned, tuned] {
        assert!(f.hits && f.miss <= HIT_TOLERANCE, "{f:?}");
    }
    assert_eq!(untuned.g_ob, 0.7);
    assert!(
        (tuned.g_ob - 0.7).abs() <= 0.1,
        "tuned g_ob near 0.7: {tuned:?}"
    );
    // what the docs say does not reach: the tuned figure at g_ob = 0.7, and either figure with
    // one tau for both filters
    for f in [
        find("tuned", Constraint::PaperGob),
        find("untuned", Constraint::EqualTaus),
        find("tuned", Constraint::EqualTaus),
    ] {
        assert!(f.miss > 0.05, "{f:?}");
    }
    // the closed loop with the real controller at the settings found
    let settings: Vec<_> = [untuned, tuned].iter().map(tracking::setting_of).collect();
    let rows: Vec<_> = tracking::table(&settings, QUIET)
        .into_iter()
        .map(|(r, _)| r)
        .collect();
    for (f, s) in [untuned, tuned].iter().zip(&settings) {
        let r = rows
            .iter()
            .find(|r| {
                r.setting == s.name && r.freq_hz == 80.0 && r.injection == Injection::Amplifier
            })
            .unwrap();
        assert!(r.stable, "{r:?}");
        // an independent check of the simulated loop: the linear discrete loop of
        // controller::analysis (back-EMF plant, as simulated) at the same setting
        let law =
            controller::analysis::Law::new(&s.params, &controller::NominalModel::centre()).unwrap();
        let plant = controller::analysis::DiscretePlant::new(
            &controller::nominal::PhysicalParams::CENTRE,
            true,
            controller::filter::SAMPLE_PERIOD,
        );
        let (ratio, phase) = controller::analysis::tracking(
            &law,
            &plant,
            controller::analysis::Injection::Amplifier,
            80.0,
        );
        // the analysis holds d over each sample (ZOH) where the simulated d is continuous and
        // acts half a sample earlier on average: ωT/2 of phase (1.44° at 80 Hz)
        let phase = phase + (80.0 * 360.0 * controller::filter::SAMPLE_PERIOD) / 2.0;
        assert!(
            (r.amplitude_ratio - ratio).abs() <= LINEAR_RATIO_TOL
                && (r.phase_deg - phase).abs() <= LINEAR_PHASE_TOL_DEG,
            "simulated {:.4} at {:+.2}° vs linear {ratio:.4} at {phase:+.2}°",
            r.amplitude_ratio,
            r.phase_deg
        );
        assert!(
            (r.amplitude_ratio - f.figure.ratio).abs() <= CLOSED_LOOP_RATIO_TOL
                && (r.phase_deg - f.figure.phase_deg).abs() <= CLOSED_LOOP_PHASE_TOL_DEG,
            "closed loop {:.3} at {:+.1}° vs the paper's {:.3} at {:+.0}° ({f:?})",
            r.amplitude_ratio,
            r.phase_deg,
            f.figure.ratio,
            f.figure.phase_deg
        );
    }
}

#[test]
fn pid_margins_on_all_six_plants() {
    // controller::analysis (exact ZOH discretisation, crossings bisected) on each case's
    // operating point, as the report prints them
    let gains = pid_check::gains(&controller::Params::default());
    for case in PlantCase::ALL {
        let m = pid_check::margins(&gains, case);
        let name = case.name();
        assert!(
            m.gain_margin_up_db.is_some_and(|up| up > 0.0),
            "{name}: {m:?}"
        );
        // the 0.4 A plants at ±0.1 mm: the PID loop is unstable (negative phase margin at a
        // crossover below the 139 Hz pole, no lower gain margin), as the docs print
        let low_gain = matches!(case, PlantCase::Minus100um04A | PlantCase::Plus100um04A);
        if low_gain {
            assert!(
                m.phase_margin_deg < 0.0 && m.crossover_hz < 50.0,
                "{name}: {m:?}"
            );
            assert!(m.gain_margin_down_db.is_none(), "{name}: {m:?}");
        } else {
            assert!(m.phase_margin_deg >= 25.0, "{name}: {m:?}");
            assert!(
                m.gain_margin_down_db.is_some_and(|d| d < 0.0),
                "{name}: {m:?}"
            );
        }
    }
}
