//! Every simulated figure of `docs/paper-results.md` from the exponential integrator against
//! the RK4 reference (10 substeps), within the tolerances of `docs/plant.md` ("Accuracy of the
//! paper's figures"). The linear analyses (PID margins, eq. 17, the Fig. 12 fits) do not
//! simulate and are the same whatever the integrator.

use controller::Mode;
use vcan_sim::experiments::report::{PaperOptions, PaperReport, compute};
use vcan_sim::experiments::{RunOptions, impacts};
use vcan_sim::plant::integrator::Integrator;
use vcan_sim::sim::disturbance::Injection;

/// Displacement p-p, µm: 0.5 µm is under three ADC codes (0.176 µm each). Halving RK4's own
/// step moves these figures by up to 0.5 µm (the quantiser turns 1e-13 m into a code flip).
const PP_UM: f64 = 0.5;
/// Estimate tracking: ratio and degrees.
const RATIO: f64 = 0.005;
const PHASE_DEG: f64 = 0.5;
/// The impact figures (means over seeds), relative. Near the current limit the runs are
/// chaotic: RK4 itself at 10, 20 and 40 substeps gives DOB's centre mean (amplifier) as 198.7,
/// 195.7 and 207.8 µm, single seeds 148-186 µm, and 10 -> 20 substeps moves the ablation's
/// DOB (rotor force, 1.5 ms) by 9 %. PID and CDOB agree far closer (about 1 %).
const IMPACT_REL: f64 = 0.10;

fn report(integrator: Integrator) -> PaperReport {
    compute(PaperOptions {
        seeds: 5,
        quiet: true,
        integrator,
    })
}

fn close(a: Option<f64>, b: Option<f64>, tol: f64, what: &str) {
    match (a, b) {
        (Some(a), Some(b)) => assert!((a - b).abs() <= tol, "{what}: {a} vs {b}"),
        (None, None) => {}
        _ => panic!("{what}: stable under one integrator only: {a:?} vs {b:?}"),
    }
}

fn close_rel(a: Option<f64>, b: Option<f64>, rel: f64, what: &str) {
    close(a, b, rel * a.unwrap_or(0.0).abs(), what);
}

#[test]
fn paper_figures_agree_between_the_integrators() {
    let reference = report(Integrator::REFERENCE);
    let fast = report(Integrator::Exponential);

    assert_eq!(reference.tracking.len(), fast.tracking.len());
    for (r, f) in reference.tracking.iter().zip(&fast.tracking) {
        let what = format!(
            "tracking {} {} Hz {}",
            r.injection.name(),
            r.freq_hz,
            r.setting
        );
        assert_eq!(r.stable, f.stable, "{what}");
        for (a, b) in [
            (r.amplitude_ratio, f.amplitude_ratio),
            (r.d1_ratio, f.d1_ratio),
            (r.d2_ratio, f.d2_ratio),
        ] {
            assert!((a - b).abs() <= RATIO, "{what}: {r:?} vs {f:?}");
        }
        assert!(
            (r.phase_deg - f.phase_deg).abs() <= PHASE_DEG,
            "{what}: {r:?} vs {f:?}"
        );
    }

    assert_eq!(reference.rejection_50hz.len(), fast.rejection_50hz.len());
    for (r, f) in reference.rejection_50hz.iter().zip(&fast.rejection_50hz) {
        let what = format!("50 Hz {} {}", r.injection.name(), r.plant);
        // each integrator calibrates PID to 200 µm within 0.5 %
        assert!((r.amplitude / f.amplitude - 1.0).abs() < 0.005, "{what}");
        close(r.pid_pp_um, f.pid_pp_um, PP_UM, &format!("{what} PID"));
        close(r.dob_pp_um, f.dob_pp_um, PP_UM, &format!("{what} DOB"));
        close(r.cdob_pp_um, f.cdob_pp_um, PP_UM, &format!("{what} CDOB"));
    }
    for (r, f) in reference.fig13.iter().zip(&fast.fig13) {
        let what = format!("Fig. 13 {}", r.injection.name());
        close(r.pp_before_um, f.pp_before_um, PP_UM, &what);
        close(r.pp_after_um, f.pp_after_um, PP_UM, &what);
    }

    assert_eq!(reference.stability.len(), fast.stability.len());
    for (r, f) in reference.stability.iter().zip(&fast.stability) {
        assert_eq!(
            (r.pid, r.dob, r.cdob, r.pid_alternative),
            (f.pid, f.dob, f.cdob, f.pid_alternative),
            "stability {}",
            r.plant
        );
    }

    for (r, f) in reference
        .impacts_pulse_ablation
        .iter()
        .zip(&fast.impacts_pulse_ablation)
    {
        let what = format!("ablation {} {} ms", r.injection.name(), r.pulse_ms);
        close_rel(r.pid_pp_um, f.pid_pp_um, IMPACT_REL, &format!("{what} PID"));
        close_rel(r.dob_pp_um, f.dob_pp_um, IMPACT_REL, &format!("{what} DOB"));
        close_rel(
            r.cdob_pp_um,
            f.cdob_pp_um,
            IMPACT_REL,
            &format!("{what} CDOB"),
        );
    }

    // The impact table at the reference's calibration: the calibration stops within 2 % of its
    // target, a discontinuous function of the runs, so each integrator's own calibration can
    // land 0.6 % apart, and a seed at the edge of the current limit then flips.
    let seeds: Vec<u64> = (1..=5).collect();
    for injection in Injection::ALL {
        let rows: Vec<_> = reference
            .impacts
            .iter()
            .filter(|r| r.injection == injection)
            .collect();
        let scale = rows[0].median_peak / impacts::unit_spec(injection).median;
        let mode = Mode::ALL
            .into_iter()
            .find(|m| Some(m.name()) == rows[0].calibrated_on);
        let (fast_rows, _) = impacts::table_at(
            injection,
            &seeds,
            (scale, mode),
            RunOptions::quiet(Integrator::Exponential),
        );
        for (r, f) in rows.iter().zip(&fast_rows) {
            let what = format!("impacts {} {} µm", injection.name(), r.offset_um);
            for m in 0..3 {
                for (a, b) in r.per_seed[m].iter().zip(&f.per_seed[m]) {
                    assert_eq!(
                        a.is_some(),
                        b.is_some(),
                        "{what} method {m}: {r:?} vs {f:?}"
                    );
                }
            }
            let mean = |v: &Option<vcan_sim::experiments::MeanStd>| v.map(|m| m.mean);
            close_rel(mean(&r.pid_pp_um), mean(&f.pid_pp_um), IMPACT_REL, &what);
            close_rel(mean(&r.dob_pp_um), mean(&f.dob_pp_um), IMPACT_REL, &what);
            close_rel(mean(&r.cdob_pp_um), mean(&f.cdob_pp_um), IMPACT_REL, &what);
        }
    }
}
