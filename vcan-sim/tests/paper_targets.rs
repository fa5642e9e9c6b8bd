//! The "done when" targets of the paper reproduction, computed by the same code as
//! `vcan-sim paper` (some tables shortened to the rows the targets concern).

use controller::Mode;
use vcan_sim::cases::PlantCase;
use vcan_sim::disturbance::Injection;
use vcan_sim::experiments::{pid_check, rejection, sensitivity, stability, tracking};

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
    let rows = tracking::table(true);
    let at5: Vec<_> = rows
        .iter()
        .map(|(r, _)| r)
        .filter(|r| r.freq_hz == 5.0 && r.injection == Injection::Amplifier)
        .collect();
    assert_eq!(at5.len(), 2, "untuned and shipped");
    for r in at5 {
        assert!(r.stable, "{r:?}");
        assert!((r.amplitude_ratio - 1.0).abs() <= 0.02, "{r:?}");
        assert!(r.phase_deg.abs() <= 2.0, "{r:?}");
    }
}

#[test]
fn amplifier_injection_at_centre_dob_and_cdob_within_25_um_where_pid_gives_200() {
    let a = rejection::calibrate(Injection::Amplifier, true);
    let run = |mode| {
        let s = vcan_sim::scenario::Scenario {
            disturbances: vcan_sim::disturbance::Disturbances::single(
                Injection::Amplifier,
                vcan_sim::disturbance::Signal::sine(
                    a,
                    rejection::FREQ_HZ,
                    vcan_sim::experiments::SETTLE_S,
                ),
            ),
            ..vcan_sim::scenario::Scenario::new(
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
            stability::settled(&o),
            "{}: contact {:?}, faults {:?}",
            case.name(),
            o.contact,
            o.faults
        );
    }
}

#[test]
fn the_papers_80_hz_untuned_figure_is_out_of_reach_of_eq_16() {
    // documented in docs/paper-results.md: no tau, g_ob gives 0.582 at -36 deg
    let c = tracking::paper_80hz_consistency();
    let miss = (num_complex::Complex64::from_polar(c.ratio, c.phase_deg.to_radians())
        - num_complex::Complex64::from_polar(0.582, (-36.0f64).to_radians()))
    .norm();
    assert!(miss > 0.1, "{c:?}");
}

#[test]
fn pid_margins_agree_with_the_controllers_own_analysis() {
    // two independent implementations: vcan-sim's (continuous plant, ZOH and delay as factors)
    // and controller::analysis (exact ZOH discretisation)
    use controller::analysis::{DiscretePlant, pid_margins};
    let p = controller::Params::default();
    let pid = controller::pid::PidCoeffs::new(
        p.kp.into(),
        p.ki.into(),
        p.kd.into(),
        p.kf.into(),
        controller::filter::SAMPLE_PERIOD,
    )
    .unwrap();
    for case in PlantCase::ALL {
        let lin = vcan_sim::linear::LinearPlant::of_case(case);
        let theirs = pid_margins(
            &pid,
            &DiscretePlant::new(&lin.physical(), true, controller::filter::SAMPLE_PERIOD),
        );
        let ours = vcan_sim::linear::margins(&pid_check::gains(&p), &lin);
        if theirs.phase_margin_deg.abs() < 90.0 && ours.crossover_hz > 50.0 {
            assert!(
                (theirs.phase_margin_deg - ours.phase_margin_deg).abs() < 1.5,
                "{}: {theirs:?} vs {ours:?}",
                case.name()
            );
            assert!(
                (theirs.crossover_hz / ours.crossover_hz - 1.0).abs() < 0.03,
                "{}: {theirs:?} vs {ours:?}",
                case.name()
            );
        }
    }
}
