//! The simulator with the real controller in the loop: levitation, determinism, integrator
//! convergence, and that the stability check can fail.

use controller::{Mode, Params};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::integrator::Integrator;
use vcan_sim::plant::sensor::SensorNoise;
use vcan_sim::sim::disturbance::{Disturbances, Injection, Signal};
use vcan_sim::sim::scenario::Scenario;
use vcan_sim::sim::{SimConfig, Simulation};

#[test]
fn pid_levitates_at_the_centre_and_at_the_offsets() {
    for case in PlantCase::POSITIONS {
        let o = Scenario::new(case, Mode::Pid, 0.4).run().unwrap();
        assert!(
            o.stable(),
            "{}: {:?} {:?}",
            case.name(),
            o.contact,
            o.faults
        );
        let last = o.recorder.window(0.3, 0.4);
        let mean = last.iter().map(|r| r.z).sum::<f64>() / last.len() as f64;
        assert!(
            (mean - case.offset_m()).abs() < 2e-6,
            "{}: mean {mean}",
            case.name()
        );
    }
}

#[test]
fn same_seed_same_run_other_seed_other_noise() {
    let run = |seed| {
        let s = Scenario {
            seed,
            ..Scenario::new(PlantCase::Centre, Mode::Cdob, 0.05)
        };
        s.run()
            .unwrap()
            .recorder
            .records()
            .iter()
            .map(|r| r.z_meas)
            .collect::<Vec<_>>()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn closed_loop_converges_against_a_finer_step() {
    let run = |substeps| {
        let config = SimConfig {
            noise: SensorNoise::NONE,
            integrator: Integrator::Rk4 { substeps },
            disturbances: Disturbances::single(Injection::RotorForce, Signal::sine(3.0, 50.0, 0.0)),
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(
            config,
            controller::Controller::new(&Params {
                mode: Mode::Pid,
                ..Params::default()
            })
            .unwrap(),
        );
        sim.run_until(0.1);
        sim.recorder()
            .records()
            .iter()
            .map(|r| r.z)
            .collect::<Vec<_>>()
    };
    let (coarse, fine) = (run(10), run(40));
    let scale = fine.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = coarse
        .iter()
        .zip(&fine)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(scale > 10e-6, "the case must move the rotor: {scale}");
    // The integration error itself is ~1e-13 m (see the plant's unit test); in the loop, the
    // ADC turns a 1e-13 m difference into a whole code now and then, which the loop then carries
    // as a small transient. So the closed-loop runs agree to the quantisation floor: 2 codes.
    let code = vcan_sim::plant::sensor::VOLT_PER_LSB / vcan_sim::plant::sensor::Z_SENSOR_V_PER_M;
    assert!(err < 2.0 * code, "max difference {err} m of {scale} m");
}

/// The exponential integrator in the loop with the real controller agrees with RK4 at 40
/// substeps as closely as RK4 at its default 10 does: to the quantisation floor, 2 codes, on
/// every sample (its own error on this motion is about 1e-4 of it, see the unit tests; the ADC
/// turns any difference into an occasional one-code flip).
#[test]
fn exponential_integrator_agrees_with_the_reference_in_closed_loop() {
    for (injection, amplitude) in [(Injection::RotorForce, 3.0), (Injection::Amplifier, 0.05)] {
        let run = |integrator| {
            let config = SimConfig {
                noise: SensorNoise::NONE,
                integrator,
                disturbances: Disturbances::single(injection, Signal::sine(amplitude, 50.0, 0.0)),
                ..SimConfig::default()
            };
            let mut sim = Simulation::new(
                config,
                controller::Controller::new(&Params {
                    mode: Mode::Pid,
                    ..Params::default()
                })
                .unwrap(),
            );
            sim.run_until(0.3);
            let z: Vec<f64> = sim.recorder().records().iter().map(|r| r.z).collect();
            (z, sim.plant().exponential_counts())
        };
        let (fast, counts) = run(Integrator::Exponential);
        let (fine, _) = run(Integrator::Rk4 { substeps: 40 });
        assert_eq!(counts, Some((3000, 0)), "no period near a kink");
        let scale = fine.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = fast
            .iter()
            .zip(&fine)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(scale > 10e-6, "the case must move the rotor: {scale}");
        let code =
            vcan_sim::plant::sensor::VOLT_PER_LSB / vcan_sim::plant::sensor::Z_SENSOR_V_PER_M;
        assert!(
            err < 2.0 * code,
            "{injection:?}: max difference {err} m of {scale} m"
        );
    }
}

#[test]
fn an_insufficient_gain_is_reported_unstable() {
    // below the minimum gain of the unstable plant the rotor falls onto the protective bearing
    let s = Scenario {
        params: Params {
            mode: Mode::Pid,
            kp: 300.0,
            ..Params::default()
        },
        ..Scenario::new(PlantCase::Centre, Mode::Pid, 0.2)
    };
    let s = Scenario {
        disturbances: Disturbances::single(
            Injection::Amplifier,
            Signal::Step {
                amplitude: 0.02,
                t0: 0.01,
            },
        ),
        ..s
    };
    let o = s.run().unwrap();
    assert!(!o.stable());
    assert!(o.pp_um(0.0, 0.2).is_none());
}

#[test]
fn fig13_cdob_reduces_the_50_hz_vibration() {
    let a = vcan_sim::experiments::rejection::calibrate(
        Injection::Amplifier,
        vcan_sim::experiments::RunOptions::quiet(Integrator::default()),
    );
    let f = vcan_sim::experiments::rejection::fig13(Injection::Amplifier, a, Integrator::default());
    let (before, after) = (f.pp_before_um.unwrap(), f.pp_after_um.unwrap());
    assert!((before - 200.0).abs() < 10.0, "{before}");
    assert!(after < 0.5 * before, "{before} -> {after}");
}
