//! Lift-off and landing on the simulated plant (nonlinear bearing, protective bearing at
//! ±0.3 mm) with the real controller: the rotor starts on the bearing, lifts off to the
//! setpoint without touching the other side and levitates without a latched fault; a landing
//! request sets it down softly. The figures printed here are the ones in `docs/control.md`
//! ("Lift-off and landing"): `cargo test -p vcan-sim --test liftoff -- --nocapture`.

use controller::supervisor::BearingState;
use controller::{Controller, Mode};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::sim::scenario::Scenario;
use vcan_sim::sim::{CONTROL_PERIOD_S, Simulation, Start};

/// What one lift-off did.
struct Lift {
    /// Time from the enable request to the hand-over to the requested law, s.
    lift_s: f64,
    /// Time to the "levitating and stable" interlock, s.
    stable_s: f64,
    /// Largest excursion beyond the setpoint, away from the resting side, m.
    overshoot_m: f64,
    /// Largest |z| on the side opposite to the resting one, m.
    far_side_peak_m: f64,
    /// Peak coil current, A.
    peak_i: f64,
    sim: Simulation<Controller>,
}

fn lift(case: PlantCase, start: Start) -> Lift {
    let side = if start == Start::LandedPlus {
        1.0
    } else {
        -1.0
    };
    let s = Scenario {
        start,
        ..Scenario::new(case, Mode::Cdob, 1.0)
    };
    let mut sim = s.build().unwrap();
    let z_ref = case.offset_m();
    assert_eq!(sim.law().bearing_state(), BearingState::Landed);
    sim.law_mut().enable().unwrap();
    assert_eq!(sim.law().bearing_state(), BearingState::LiftOff);
    let (mut lift_s, mut stable_s) = (None, None);
    let (mut overshoot_m, mut far_side_peak_m, mut peak_i) = (0.0f64, 0.0f64, 0.0f64);
    while sim.time() < 1.0 {
        let r = sim.step();
        let z = r.state.z;
        overshoot_m = overshoot_m.max(-side * (z - z_ref));
        far_side_peak_m = far_side_peak_m.max(-side * z);
        peak_i = peak_i.max(r.state.i.abs());
        let ctl = sim.law();
        if lift_s.is_none() && ctl.bearing_state() == BearingState::Levitating {
            lift_s = Some(sim.time());
        }
        if stable_s.is_none() && ctl.levitating_stable() {
            stable_s = Some(sim.time());
        }
    }
    Lift {
        lift_s: lift_s.expect("lift-off ends"),
        stable_s: stable_s.expect("the interlock is given"),
        overshoot_m,
        far_side_peak_m,
        peak_i,
        sim,
    }
}

#[test]
fn a_landed_rotor_lifts_off_to_the_setpoint_without_touching_the_other_side() {
    for case in PlantCase::POSITIONS {
        for start in [Start::LandedMinus, Start::LandedPlus] {
            let l = lift(case, start);
            let ctl = l.sim.law();
            println!(
                "{} from {start:?}: lift-off {:.3} s, stable {:.3} s, overshoot {:.1} um, \
                 far-side peak {:.1} um, peak current {:.3} A",
                case.name(),
                l.lift_s,
                l.stable_s,
                l.overshoot_m * 1e6,
                l.far_side_peak_m * 1e6,
                l.peak_i
            );
            assert!(ctl.faults().is_empty(), "{:?}", ctl.faults());
            assert_eq!(ctl.bearing_state(), BearingState::Levitating);
            assert!(ctl.levitating_stable());
            assert_eq!(ctl.active_mode(), Mode::Cdob);
            assert_eq!(l.sim.contact().touchdowns, 0, "{:?}", l.sim.contact());
            // the documented figures (docs/control.md): overshoot within 10 um, the other
            // side never approached, lift-off within 0.25 s, interlock within 0.4 s
            assert!(l.overshoot_m < 10e-6, "overshoot {}", l.overshoot_m);
            assert!(
                l.far_side_peak_m < 0.15e-3,
                "far side {}",
                l.far_side_peak_m
            );
            assert!(l.lift_s < 0.25, "lift-off {}", l.lift_s);
            assert!(l.stable_s < 0.4, "stable {}", l.stable_s);
            let z = l.sim.plant().state().z;
            assert!((z - case.offset_m()).abs() < 5e-6, "{z}");
        }
    }
}

#[test]
fn a_landing_request_sets_the_rotor_down_softly_and_it_lifts_off_again() {
    for start in [Start::LandedMinus, Start::LandedPlus] {
        let side = if start == Start::LandedPlus {
            1.0
        } else {
            -1.0
        };
        let mut sim = lift(PlantCase::Centre, start).sim;
        // the same rotor dropped: the coil switched off from levitation
        let mut drop = sim.clone();
        *drop.law_mut() = Controller::new(&controller::Params::default())
            .unwrap()
            .landed();
        let drop_v = loop {
            let before = drop.plant().state();
            if drop.step().touched {
                break before.v.abs();
            }
            assert!(drop.time() < 2.0, "the dropped rotor lands");
        };
        sim.law_mut().land();
        assert_eq!(sim.law().bearing_state(), BearingState::Landing);
        assert!(
            !sim.law().levitating_stable(),
            "the interlock drops at once"
        );
        let mut impact_v = None;
        let mut was_touching = true;
        let mut landed_at = None;
        let t0 = sim.time();
        while sim.time() < t0 + 0.6 {
            let before = sim.plant().state();
            let r = sim.step();
            if r.touched && impact_v.is_none() && !was_touching {
                impact_v = Some(before.v.abs());
            }
            was_touching = r.touched;
            if landed_at.is_none() && sim.law().bearing_state() == BearingState::Landed {
                landed_at = Some(sim.time() - t0);
            }
        }
        let impact_v = impact_v.expect("the rotor touches down");
        let landed_at = landed_at.expect("landed");
        println!(
            "landing on {start:?}: landed after {landed_at:.3} s, impact {impact_v:.3} m/s \
             (dropped: {drop_v:.3} m/s), touchdowns (bounces included) {}",
            sim.contact().touchdowns
        );
        assert!(sim.law().faults().is_empty(), "{:?}", sim.law().faults());
        assert!(sim.plant().in_contact() && sim.plant().state().v.abs() < 1e-3);
        let z = sim.plant().state().z;
        assert!(z * side > 0.3e-3, "on the side it lifted from: {z}");
        // the documented figures: under 0.06 m/s, less than a quarter of a drop's speed
        assert!(impact_v < 0.06, "{impact_v}");
        assert!(impact_v < 0.25 * drop_v, "{impact_v} vs {drop_v}");
        assert_eq!(sim.law().sample().u, 0.0, "coil off");
        // and it lifts off again on request
        sim.law_mut().enable().unwrap();
        let t1 = sim.time();
        while sim.time() < t1 + 0.5 {
            sim.step();
        }
        assert_eq!(sim.law().bearing_state(), BearingState::Levitating);
        assert!(sim.law().levitating_stable());
        assert!(sim.plant().state().z.abs() < 5e-6);
    }
}

#[test]
fn a_rotor_that_cannot_break_away_trips_liftoff_and_stays_landed() {
    // a current limit the lift-off cannot overcome: a plant whose current stiffness is a tenth
    let mut s = Scenario {
        start: Start::LandedMinus,
        ..Scenario::new(PlantCase::Centre, Mode::Cdob, 1.0)
    };
    s.noise = vcan_sim::plant::sensor::SensorNoise::NONE;
    let mut sim = s.build().unwrap();
    let mut weak = sim.plant().params().clone();
    for k in [&mut weak.kiz_small, &mut weak.kiz_04a] {
        k.minus *= 0.1;
        k.centre *= 0.1;
        k.plus *= 0.1;
    }
    let config = vcan_sim::sim::SimConfig {
        plant: weak,
        start: Start::LandedMinus,
        noise: vcan_sim::plant::sensor::SensorNoise::NONE,
        ..Default::default()
    };
    let mut ctl = Controller::new(&controller::Params::default())
        .unwrap()
        .landed();
    ctl.enable().unwrap();
    sim = Simulation::new(config, ctl);
    let steps = (0.6 / CONTROL_PERIOD_S) as u32;
    for _ in 0..steps {
        sim.step();
    }
    let ctl = sim.law();
    assert!(
        ctl.faults().contains(controller::Faults::LIFTOFF),
        "{:?}",
        ctl.faults()
    );
    assert!(!ctl.faults().contains(controller::Faults::CLEARANCE));
    assert_eq!(ctl.bearing_state(), BearingState::Landed);
    assert_eq!(ctl.sample().u, 0.0);
    assert!(
        ctl.clone().enable().is_err(),
        "refused until the fault is cleared"
    );
}
