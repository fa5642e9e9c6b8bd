//! Closed-loop tests against a simulated nominal plant (eq. 1-4, RK4, one-sample delay).

use super::*;
use crate::filter::SAMPLE_PERIOD;
use crate::nominal::PhysicalParams;
use crate::params::Field;

/// The continuous plant of eq. 1-4 with a disturbance at the amplifier input, integrated by RK4
/// over each 100 µs sample; the command computed at step k is applied from k+1; inelastic
/// contact with the protective bearing at ±0.3 mm.
struct Plant {
    p: PhysicalParams,
    x: [f64; 3], // z, z', i
    /// The command computed at the previous step: applied during this sample.
    pending: f64,
}

impl Plant {
    fn new(p: PhysicalParams) -> Self {
        Self {
            p,
            x: [0.0; 3],
            pending: 0.0,
        }
    }

    fn deriv(&self, x: &[f64; 3], v: f64) -> [f64; 3] {
        let p = &self.p;
        [
            x[1],
            (p.kxz * x[0] + p.kiz * x[2]) / p.mass,
            p.w_pz() * (p.k_wz() * v - x[2]),
        ]
    }

    fn measure(&self) -> Measurement {
        Measurement::from_si(self.x[0] as f32, self.x[2] as f32)
    }

    /// Advances one sample with the command computed at the previous step, then queues `u`.
    fn advance(&mut self, u: f32, d: f64) {
        let v = self.pending + d;
        let n = 10;
        let h = SAMPLE_PERIOD / n as f64;
        for _ in 0..n {
            let x = self.x;
            let add = |a: &[f64; 3], b: &[f64; 3], s: f64| {
                [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
            };
            let k1 = self.deriv(&x, v);
            let k2 = self.deriv(&add(&x, &k1, h / 2.0), v);
            let k3 = self.deriv(&add(&x, &k2, h / 2.0), v);
            let k4 = self.deriv(&add(&x, &k3, h), v);
            for j in 0..3 {
                self.x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
        }
        self.pending = f64::from(u);
        // protective bearing at ±0.3 mm: inelastic contact
        let gap = 0.3e-3;
        if self.x[0].abs() >= gap {
            self.x[0] = self.x[0].clamp(-gap, gap);
            if self.x[0] * self.x[1] > 0.0 {
                self.x[1] = 0.0;
            }
        }
    }
}

fn run(ctl: &mut Controller, plant: &mut Plant, steps: usize, d: f64) -> (f32, f32) {
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for _ in 0..steps {
        let u = ctl.step(plant.measure()).u_volts;
        plant.advance(u, d);
        let z = plant.x[0] as f32;
        lo = lo.min(z);
        hi = hi.max(z);
    }
    (lo, hi)
}

fn with_mode(mode: Mode) -> Params {
    Params {
        mode,
        ..Params::default()
    }
}

#[test]
fn pid_levitates_from_an_offset_and_settles_to_z_ref() {
    let mut ctl = Controller::new(&with_mode(Mode::Pid)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    plant.x[0] = 50e-6;
    run(&mut ctl, &mut plant, 5000, 0.0);
    assert!(plant.x[0].abs() < 1e-6, "z = {}", plant.x[0]);
    // setpoint step to +100 µm: settles, and the current is the one that balances Kxz z
    let mut p = *ctl.params();
    p.z_ref = 100e-6;
    ctl.apply(&p).unwrap();
    run(&mut ctl, &mut plant, 10_000, 0.0);
    assert!((plant.x[0] - 100e-6).abs() < 0.5e-6, "z = {}", plant.x[0]);
    let c = PhysicalParams::CENTRE;
    let i_hand = -c.kxz * 100e-6 / c.kiz; // -0.0893 A
    assert!((i_hand + 0.0893).abs() < 1e-3);
    assert!((plant.x[2] - i_hand).abs() < 2e-3, "i = {}", plant.x[2]);
    assert!(ctl.faults().is_empty(), "{:?}", ctl.faults());
}

#[test]
fn every_mode_settles_and_rejects_a_constant_amplifier_disturbance() {
    for mode in Mode::ALL {
        let mut ctl = Controller::new(&with_mode(mode)).unwrap();
        let mut plant = Plant::new(PhysicalParams::CENTRE);
        run(&mut ctl, &mut plant, 2000, 0.0);
        // 50 mV at the amplifier input ≈ 49 mA ≈ 3.6 N
        run(&mut ctl, &mut plant, 20_000, 0.05);
        assert!(plant.x[0].abs() < 0.3e-6, "{mode:?}: z = {}", plant.x[0]);
        let s = ctl.sample();
        if mode != Mode::Pid {
            // the observer supplies the compensation, the PID returns to ~0
            assert!((s.comp - 0.05).abs() < 2e-3, "{mode:?}: comp {}", s.comp);
            assert!(s.u_pid.abs() < 2e-3, "{mode:?}: u_pid {}", s.u_pid);
        } else {
            assert!((s.u_pid + 0.05).abs() < 2e-3);
        }
        assert!((s.d_hat - 0.05).abs() < 2e-3, "{mode:?}: d_hat {}", s.d_hat);
    }
}

/// Runs PID under a constant disturbance to steady state, then switches through the laws. At
/// each switch the command must equal (within 0.5 mV) what an unswitched twin commands from the
/// same measurement, and the rotor must not move afterwards.
#[test]
fn mode_switches_are_bumpless() {
    let mut ctl = Controller::new(&with_mode(Mode::Pid)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 20_000, 0.05);
    // the observers are warm although unused
    assert!((ctl.sample().d_hat - 0.05).abs() < 2e-3);
    for (mode, g) in [
        (Mode::Cdob, 0.7),
        (Mode::Dob, 0.7),
        (Mode::Cdob, 0.3),
        (Mode::Pid, 0.3),
        (Mode::Cdob, 1.0),
    ] {
        let mut twin = ctl.clone();
        let mut p = *ctl.params();
        p.mode = mode;
        p.g_ob = g;
        ctl.apply(&p).unwrap();
        let m = plant.measure();
        let u = ctl.step(m).u_volts;
        let u_twin = twin.step(m).u_volts;
        assert!((u - u_twin).abs() < 5e-4, "{mode:?}: {u_twin} -> {u}");
        plant.advance(u, 0.05);
        let (lo, hi) = run(&mut ctl, &mut plant, 2000, 0.05);
        assert!(hi - lo < 1e-6, "{mode:?}: transient {} m", hi - lo);
        assert_eq!(ctl.sample().mode, mode);
    }
}

/// Within CDOB a new `g_ob` slews at `G_OB_SLEW_PER_STEP` (the reported fusion with it), the
/// command staying continuous at every step; a mode switch still takes its weights at once.
#[test]
fn a_new_g_ob_slews_and_a_mode_switch_does_not() {
    use super::G_OB_SLEW_PER_STEP;
    let mut ctl = Controller::new(&with_mode(Mode::Cdob)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 20_000, 0.05);
    let g0 = ctl.params().g_ob;
    let mut p = *ctl.params();
    p.g_ob = 0.0;
    ctl.apply(&p).unwrap();
    let steps = (g0 / G_OB_SLEW_PER_STEP).ceil() as usize;
    let mut twin = ctl.clone();
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for k in 1..=steps + 1 {
        let m = plant.measure();
        let u = ctl.step(m).u_volts;
        if k == 1 {
            let u_twin = twin.step(m).u_volts;
            assert!((u - u_twin).abs() < 5e-4, "continuous: {u_twin} -> {u}");
        }
        plant.advance(u, 0.05);
        let want = (g0 - k as f32 * G_OB_SLEW_PER_STEP).max(0.0);
        assert!(
            (ctl.weights.0 - want).abs() < 1e-5,
            "step {k}: {:?}",
            ctl.weights
        );
        assert!((ctl.weights.0 + ctl.weights.1 - 1.0).abs() < 1e-5);
        assert!(
            (ctl.sample().d_hat - ctl.sample().comp).abs() < 1e-4,
            "the fusion in force"
        );
        lo = lo.min(ctl.sample().z);
        hi = hi.max(ctl.sample().z);
    }
    assert_eq!(ctl.weights, (0.0, 1.0), "reached in {steps} steps");
    assert!(hi - lo < 1e-6, "the rotor stays: {} m", hi - lo);
    // PID, then CDOB again: each at once.
    p.mode = Mode::Pid;
    ctl.apply(&p).unwrap();
    ctl.step(plant.measure());
    assert_eq!(ctl.weights, (0.0, 0.0));
    p.mode = Mode::Cdob;
    p.g_ob = 0.7;
    ctl.apply(&p).unwrap();
    ctl.step(plant.measure());
    assert_eq!(ctl.weights, (0.7, 1.0 - 0.7));
}

/// Without the integrator shift the same switch would jump by the whole estimate: the test
/// above can fail.
#[test]
fn without_bumpless_transfer_the_switch_would_jump() {
    let mut ctl = Controller::new(&with_mode(Mode::Pid)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 20_000, 0.05);
    let mut twin = ctl.clone();
    let mut p = *ctl.params();
    p.mode = Mode::Cdob;
    ctl.apply(&p).unwrap();
    ctl.weights = ctl.weights_for(Mode::Cdob); // pretend the law had always been CDOB
    let m = plant.measure();
    let jump = ctl.step(m).u_volts - twin.step(m).u_volts;
    assert!((jump + 0.05).abs() < 3e-3, "{jump}");
}

#[test]
fn pid_retune_is_bumpless_and_a_refused_set_changes_nothing() {
    let mut ctl = Controller::new(&with_mode(Mode::Cdob)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 10_000, 0.05);
    let snapshot = ctl.clone();
    // refused: nothing changes, and the next step equals the one the untouched copy takes
    let mut bad = *ctl.params();
    bad.kp = 3000.0;
    bad.tau_b = f32::NAN;
    assert!(ctl.apply(&bad).is_err());
    bad.tau_b = 3e-4;
    bad.g_ob = -0.1;
    assert!(ctl.apply(&bad).is_err());
    assert_eq!(ctl.params(), snapshot.params());
    let m = plant.measure();
    let mut twin = snapshot.clone();
    assert_eq!(ctl.step(m), twin.step(m));
    assert_eq!(ctl.sample(), twin.sample());
    let u = ctl.sample().u;
    plant.advance(u, 0.05);
    // accepted retune: the integrator absorbs the new law's step
    let mut twin = ctl.clone();
    let mut p = *ctl.params();
    p.kp = 2300.0;
    p.kd = 1.2e-3;
    ctl.apply(&p).unwrap();
    let m = plant.measure();
    let (u, u_twin) = (ctl.step(m).u_volts, twin.step(m).u_volts);
    assert!((u - u_twin).abs() < 1e-5, "{u_twin} -> {u}");
    assert_eq!(ctl.params().kp, 2300.0);
    plant.advance(u, 0.05);
    let (lo, hi) = run(&mut ctl, &mut plant, 5000, 0.05);
    assert!(hi - lo < 1e-6);
}

#[test]
fn setpoint_offsets_hold_in_every_mode() {
    for mode in Mode::ALL {
        for z_ref in [-100e-6, 100e-6] {
            let p = Params {
                mode,
                z_ref,
                ..Params::default()
            };
            let mut ctl = Controller::new(&p).unwrap();
            let mut plant = Plant::new(PhysicalParams::CENTRE);
            run(&mut ctl, &mut plant, 10_000, 0.0);
            assert!(
                (plant.x[0] - f64::from(z_ref)).abs() < 0.5e-6,
                "{mode:?} {z_ref}"
            );
        }
    }
}

#[test]
fn touchdown_drops_to_pid_resets_and_relevitates() {
    let mut ctl = Controller::new(&with_mode(Mode::Cdob)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 5000, 0.0);
    // rotor lying on the protective bearing
    plant.x = [0.29e-3, 0.0, 0.0];
    ctl.step(plant.measure());
    assert!(ctl.faults().contains(Faults::CLEARANCE));
    assert_eq!(ctl.sample().mode, Mode::Pid);
    assert_eq!(ctl.pid.integrator(), 0.0);
    // it lifts off and recentres in PID, fault still latched
    run(&mut ctl, &mut plant, 10_000, 0.0);
    assert!(plant.x[0].abs() < 1e-6, "{}", plant.x[0]);
    assert_eq!(ctl.sample().mode, Mode::Pid);
    ctl.clear_faults();
    let prev = ctl.sample().u;
    let u = ctl.step(plant.measure()).u_volts;
    plant.advance(u, 0.0);
    assert!(ctl.faults().is_empty());
    assert_eq!(ctl.sample().mode, Mode::Cdob);
    assert!((u - prev).abs() < 5e-3);
}

#[test]
fn invalid_displacement_holds_then_commands_zero() {
    let mut ctl = Controller::new(&Params::default()).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 3000, 0.05);
    let held = ctl.sample().u;
    let broken = Measurement {
        z_code: AdcCode::saturating(0),
        i_code: plant.measure().i_code,
    };
    for k in 1..=faults::SENSOR_HOLD_SAMPLES {
        assert_eq!(ctl.step(broken).u_volts, held, "sample {k}");
    }
    assert_eq!(ctl.step(broken).u_volts, 0.0);
    assert!(ctl.faults().contains(Faults::SENSOR_RANGE));
    // a short glitch is ridden through: sensor back, loop resumes (in PID until cleared)
    let mut ctl = Controller::new(&Params::default()).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 3000, 0.0);
    for _ in 0..3 {
        let u = ctl.step(broken).u_volts;
        plant.advance(u, 0.0);
    }
    run(&mut ctl, &mut plant, 3000, 0.0);
    assert!(plant.x[0].abs() < 1e-6);
    assert_eq!(ctl.sample().mode, Mode::Pid);
}

#[test]
fn sustained_saturation_trips() {
    // a disturbance larger than the command limit can hold
    let mut ctl = Controller::new(&with_mode(Mode::Cdob)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 1000, 0.0);
    let mut tripped_at = None;
    for k in 0..3000 {
        let u = ctl.step(plant.measure()).u_volts;
        assert!(u.abs() <= ctl.command_limit());
        plant.advance(u, 1.0);
        // keep the rotor off the bearing so only saturation can trip
        plant.x[0] = plant.x[0].clamp(-0.2e-3, 0.2e-3);
        if tripped_at.is_none() && ctl.faults().contains(Faults::SATURATION) {
            tripped_at = Some(k);
        }
    }
    let k = tripped_at.expect("saturation fault");
    assert!(k >= faults::SATURATION_TRIP_SAMPLES as usize - 1);
    assert_eq!(ctl.sample().mode, Mode::Pid);
}

#[test]
fn current_sensor_fault_degrades_cdob_to_dob() {
    let mut ctl = Controller::new(&with_mode(Mode::Cdob)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 3000, 0.0);
    let m = Measurement {
        z_code: plant.measure().z_code,
        i_code: AdcCode::saturating(4095),
    };
    let u = ctl.step(m).u_volts;
    plant.advance(u, 0.0);
    assert!(ctl.faults().contains(Faults::CURRENT_SENSOR));
    assert_eq!(ctl.weights, (0.0, 1.0));
    assert_eq!(ctl.sample().mode, Mode::Cdob);
}

#[test]
fn any_code_sequence_is_survived() {
    // xorshift codes, including rails and wild jumps: never a panic, never a non-finite command
    let mut ctl = Controller::new(&Params::default()).unwrap();
    let mut x: u32 = 0x1234_5678;
    for _ in 0..200_000 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        let m = Measurement {
            z_code: AdcCode::saturating((x & 0xfff) as u16),
            i_code: AdcCode::saturating(((x >> 12) & 0xfff) as u16),
        };
        let u = ctl.step(m).u_volts;
        assert!(u.is_finite() && u.abs() <= ctl.command_limit());
    }
    // and afterwards it levitates once faults are cleared (lifting off first if a sensor
    // outage had set it down)
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    ctl.clear_faults();
    ctl.enable().unwrap();
    run(&mut ctl, &mut plant, 10_000, 0.0);
    assert!(plant.x[0].abs() < 1e-6, "{} {:?}", plant.x[0], ctl.sample());
    assert_eq!(ctl.bearing_state(), BearingState::Levitating);
}

#[test]
fn non_finite_state_is_recovered() {
    let mut ctl = Controller::new(&Params::default()).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 3000, 0.0);
    let last = ctl.sample().u;
    // an infinite integrator is clamped by the anti-windup bound; NaN is what can get through
    ctl.pid.shift_integrator(f32::NAN);
    let u = ctl.step(plant.measure()).u_volts;
    assert_eq!(u, last);
    assert!(ctl.faults().contains(Faults::NON_FINITE));
    assert!(ctl.pid.is_finite());
    plant.advance(u, 0.0);
    run(&mut ctl, &mut plant, 5000, 0.0);
    assert!(plant.x[0].abs() < 1e-6);
}

#[test]
fn start_up_primes_the_observers() {
    // rotor at rest 50 µm high, no current: the first estimates are the steady-state ones
    // (G_n⁻¹(0) z for DOB B, 0 for DOB A), not the filters' start-up transient
    let mut ctl = Controller::new(&Params::default()).unwrap();
    let m = Measurement::from_si(50e-6, 0.0);
    ctl.step(m);
    let z = ctl.sample().z;
    let n = NominalModel::centre();
    let want = (-n.kxz / (n.kiz * n.k_wz)) as f32 * z;
    assert!(
        (ctl.sample().d2 - want).abs() < 1e-4,
        "{} vs {want}",
        ctl.sample().d2
    );
    assert!(ctl.sample().d1.abs() < 1e-4);
    // and it levitates from there in every mode
    for mode in Mode::ALL {
        let mut ctl = Controller::new(&with_mode(mode)).unwrap();
        let mut plant = Plant::new(PhysicalParams::CENTRE);
        plant.x[0] = 50e-6;
        let (lo, hi) = run(&mut ctl, &mut plant, 5000, 0.0);
        assert!(plant.x[0].abs() < 1e-6 && hi - lo < 150e-6, "{mode:?}");
    }
}

#[test]
fn construction_refuses_bad_params_and_models() {
    let bad = Params {
        kf: 1e-6,
        ..Params::default()
    };
    assert!(matches!(
        Controller::new(&bad),
        Err(ParamError::OutOfRange {
            field: Field::Kf,
            ..
        })
    ));
    let model = NominalModel {
        kiz: f64::NAN,
        ..NominalModel::centre()
    };
    assert!(matches!(
        Controller::with_model(&Params::default(), &model),
        Err(ParamError::InvalidModel)
    ));
    let ctl = Controller::new(&Params::default()).unwrap();
    assert!((ctl.command_limit() - 0.4 / 0.983).abs() < 1e-3);
    assert_eq!(ctl.active_mode(), Mode::Cdob);
}

#[test]
fn observer_retune_is_bumpless() {
    let mut ctl = Controller::new(&with_mode(Mode::Cdob)).unwrap();
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    run(&mut ctl, &mut plant, 10_000, 0.05);
    let mut twin = ctl.clone();
    let mut p = *ctl.params();
    p.tau_a = 6e-4;
    p.tau_b = 1e-3;
    p.g_ob = 0.5;
    ctl.apply(&p).unwrap();
    let m = plant.measure();
    let (u, u_twin) = (ctl.step(m).u_volts, twin.step(m).u_volts);
    assert!((u - u_twin).abs() < 5e-4, "{u_twin} -> {u}");
    plant.advance(u, 0.05);
    let (lo, hi) = run(&mut ctl, &mut plant, 5000, 0.05);
    assert!(hi - lo < 1e-6, "{}", hi - lo);
    assert!((ctl.sample().comp - 0.05).abs() < 2e-3);
}

#[test]
fn install_of_an_earlier_prepared_tuning_equals_apply() {
    let p = Params::default();
    let q = Params {
        tau_b: p.tau_b * 2.0,
        kp: p.kp * 1.2,
        g_ob: 0.3,
        ..p
    };
    let m = |k: u32| Measurement::from_si(1e-6 * (k % 5) as f32, 0.01 * (k % 3) as f32);
    let mut a = Controller::new(&p).unwrap();
    for k in 0..200 {
        a.step(m(k));
    }
    let mut b = a.clone();
    let tuning = Tuning::new(&q, b.model()).unwrap();
    assert_eq!(tuning.params(), &q);
    assert!(Tuning::new(&Params { kp: f32::NAN, ..q }, b.model()).is_err());
    // Prepared apart from b, installed 50 steps later.
    for k in 0..50 {
        a.step(m(k));
        b.step(m(k));
    }
    // Installed: exactly what apply does, from the retune step on.
    a.apply(&q).unwrap();
    b.install(tuning);
    assert_eq!(b.params(), &q);
    for k in 0..500 {
        assert_eq!(a.step(m(k)), b.step(m(k)), "step {k}");
        assert_eq!(a.sample(), b.sample(), "step {k}");
    }
}

/// `set_z_ref` is `apply` with only the setpoint changed: the same tuning in force, the same
/// commands step for step, and a refused setpoint changes nothing.
#[test]
fn set_z_ref_is_apply_with_the_setpoint_alone() {
    let base = with_mode(Mode::Cdob);
    let (mut a, mut b) = (
        Controller::new(&base).unwrap(),
        Controller::new(&base).unwrap(),
    );
    let mut plant = Plant::new(PhysicalParams::CENTRE);
    for k in 0..400u32 {
        let z_ref = 50e-6 * (k as f32 / 200.0).min(1.0);
        a.apply(&Params { z_ref, ..base }).unwrap();
        b.set_z_ref(z_ref).unwrap();
        assert_eq!(a.tuning(), b.tuning(), "step {k}");
        let m = plant.measure();
        let (ua, ub) = (a.step(m).u_volts, b.step(m).u_volts);
        assert_eq!(ua.to_bits(), ub.to_bits(), "step {k}");
        plant.advance(ua, 0.0);
    }
    assert!(
        plant.x[0] > 40e-6,
        "the setpoint moved the rotor: {}",
        plant.x[0]
    );
    let before = b.tuning();
    assert!(b.set_z_ref(f32::NAN).is_err());
    assert_eq!(b.tuning(), before, "a refused setpoint changes nothing");
}
