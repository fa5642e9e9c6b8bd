//! Closed-loop tests against a simulated nominal plant (eq. 1-4, RK4, one-sample delay).

use super::*;
use crate::nominal::PhysicalParams;

/// The continuous plant of eq. 1-4 with a disturbance at the amplifier input, integrated by RK4
/// over each 100 µs sample; the command computed at step k is applied from k+1.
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
