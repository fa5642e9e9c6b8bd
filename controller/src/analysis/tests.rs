//! The design figures, asserted. `cargo test -p controller --lib analysis -- --nocapture`
//! prints them (the numbers in `docs/control.md` come from here).

use super::*;
use crate::filter::SAMPLE_PERIOD as T;
use crate::nominal::{IdentifiedModel, NominalModel, PhysicalParams};
use crate::params::{Mode, Params};
use crate::pid::PidCoeffs;
use crate::tf::Poly;
use num_complex::Complex64;

extern crate std;
use std::println;

fn law(mode: Mode, g_ob: f32) -> Law {
    let p = Params {
        mode,
        g_ob,
        ..Params::default()
    };
    Law::new(&p, &NominalModel::centre()).unwrap()
}

fn shipped_pid() -> PidCoeffs {
    law(Mode::Pid, 0.0).pid
}

#[test]
fn eq17_peak_reproduces_and_falls_with_g_ob() {
    let mut last = f64::INFINITY;
    for g in [0.0, 0.3, 0.5, 0.7, 1.0] {
        let p = sensitivity_peak(g, 3e-4, 3e-4);
        println!("eq. 17 g_ob {g}: peak {:.4} at {:.0} Hz", p.value, p.hz);
        if g == 0.0 {
            assert!((p.value - 1.61).abs() <= 0.02, "{}", p.value);
        }
        if g <= 0.7 {
            assert!(p.value < last, "not falling at g_ob = {g}");
        }
        // |S| -> 1 (from below) at high frequency: without a resonant peak the sup over the sweep
        // is its top-end value, just under 1
        assert!(p.value >= 0.999);
        last = p.value;
    }
}

#[test]
fn implemented_filters_give_the_same_sensitivity_peak() {
    let obs = law(Mode::Dob, 0.0).obs;
    let p = peak(|w| {
        if w * T >= core::f64::consts::PI {
            return 0.0;
        }
        let [_, qa, _, qb] = obs.responses(w, T);
        let _ = qa;
        (1.0 - qb).norm()
    });
    println!(
        "discrete eq. 17 g_ob 0: peak {:.4} at {:.0} Hz",
        p.value, p.hz
    );
    assert!((p.value - 1.61).abs() < 0.03);
}

#[test]
fn shipped_pid_margins_on_the_centre_plant() {
    let pid = shipped_pid();
    let p = Params::default();
    for emf in [false, true] {
        let plant = DiscretePlant::new(&PhysicalParams::CENTRE, emf, T);
        let m = pid_margins(&pid, &plant);
        println!(
            "PID kp {} ki {} kd {} kf {} back-EMF {emf}: PM {:.1} deg at {:.0} Hz, GM +{:.2} dB / {:.2} dB, |S| peak {:.2}",
            p.kp,
            p.ki,
            p.kd,
            p.kf,
            m.phase_margin_deg,
            m.crossover_hz,
            m.gain_margin_db,
            m.lower_gain_margin_db,
            m.sensitivity_peak
        );
        assert!(m.phase_margin_deg >= 25.0);
        assert!((250.0..350.0).contains(&m.crossover_hz));
        assert!(m.gain_margin_db > 5.5 && m.lower_gain_margin_db < -6.0);
        assert!(is_stable(&law(Mode::Pid, 0.0), &plant));
    }
}

#[test]
fn six_plants() {
    let pid = shipped_pid();
    for emf in [false, true] {
        for (name, p) in PhysicalParams::SIX {
            let plant = DiscretePlant::new(&p, emf, T);
            let m = pid_margins(&pid, &plant);
            let r: std::vec::Vec<f64> = [(Mode::Pid, 0.0), (Mode::Dob, 0.0), (Mode::Cdob, 0.7)]
                .iter()
                .map(|&(mode, g)| closed_loop_radius(&law(mode, g), &plant))
                .collect();
            println!(
                "{name:16} emf {emf:5}: PID PM {:5.1} fc {:4.0} GM +{:.2}/{:.2} dB; radius pid {:.4} dob {:.4} cdob {:.4}",
                m.phase_margin_deg,
                m.crossover_hz,
                m.gain_margin_db,
                m.lower_gain_margin_db,
                r[0],
                r[1],
                r[2]
            );
            assert!(r[0] < 1.0, "PID unstable on {name}");
            assert!(r[2] < 1.0, "CDOB unstable on {name}");
            // Finding: the conventional DOB (g_ob = 0) loses stability where the current
            // stiffness has fallen to its 0.4 A value at an offset.
            let dob_stable = r[1] < 1.0;
            assert_eq!(dob_stable, !name.ends_with("um_0.4A"), "{name}");
        }
    }
}

#[test]
fn tracking_at_5_hz_is_within_2_percent_and_2_degrees() {
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, false, T);
    for (mode, g) in [(Mode::Dob, 0.0), (Mode::Cdob, 0.7), (Mode::Cdob, 1.0)] {
        for hz in [5.0, 80.0] {
            let (r, ph) = tracking(&law(mode, g), &plant, Injection::Amplifier, hz);
            println!(
                "tracking {} g_ob {g} at {hz} Hz: ratio {r:.4} phase {ph:.2} deg",
                mode.name()
            );
            if hz == 5.0 {
                assert!((r - 1.0).abs() <= 0.02 && ph.abs() <= 2.0);
            }
        }
    }
}

#[test]
fn estimate_tracks_in_pid_mode_too() {
    // with the observers only watching, the estimate of a 5 Hz disturbance is still accurate
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, false, T);
    let (r, ph) = estimate_tracking(&law(Mode::Pid, 0.0), &plant, Injection::Amplifier, 5.0, 0.7);
    assert!((r - 1.0).abs() < 0.02 && ph.abs() < 2.0, "{r} {ph}");
}

#[test]
fn rotor_force_is_invisible_to_dob_a_without_back_emf() {
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, false, T);
    let (r, _) = estimate_tracking(
        &law(Mode::Pid, 0.0),
        &plant,
        Injection::RotorForce,
        5.0,
        1.0,
    );
    // DOB A sees only the PID's own reaction (through i), which it attributes to u: d1 ~ 0
    assert!(r < 0.02, "{r}");
    let (r2, _) = estimate_tracking(
        &law(Mode::Pid, 0.0),
        &plant,
        Injection::RotorForce,
        5.0,
        0.0,
    );
    assert!((r2 - 1.0).abs() < 0.02, "{r2}");
}

#[test]
fn eq13_14_for_the_six_plants() {
    let nominal = NominalModel::centre();
    for (name, p) in PhysicalParams::SIX {
        let c = eq13_14_for(&nominal, &p, 3e-4, 3e-4);
        println!(
            "eq. 13-14 {name:16}: ||G_LA Dw|| {:.4} at {:.0} Hz, ||G_LB Dn|| {:.4} at {:.0} Hz",
            c.dob_a.value, c.dob_a.hz, c.dob_b.value, c.dob_b.hz
        );
        assert!(c.holds(), "{name}");
    }
    // a bound that is too loose fails the test
    assert!(!eq13_14(3e-4, 3e-4, |_| 0.5, |_| 1.2).holds());
}

/// Continuous closed loop `1 + k C G = 0` is Hurwitz.
fn hurwitz(p: &Poly) -> bool {
    let mut r = [Complex64::new(0.0, 0.0); crate::tf::POLY_CAP];
    let n = roots::roots(p, &mut r);
    r[..n].iter().all(|z| z.re < 0.0)
}

#[test]
fn table2_has_no_stabilising_gain() {
    let t = IdentifiedModel::TABLE2;
    let c = crate::pid::continuous(t.kp, t.ki, t.kd, t.kf);
    for g_n in [t.g_n(), t.g_w().series(&t.g_n())] {
        let mut stable = 0;
        for sign in [1.0, -1.0] {
            for k in 0..=240 {
                let gain = sign * libm::pow(10.0, -6.0 + 0.05 * f64::from(k));
                let l = c.series(&g_n).scale(gain);
                if hurwitz(&l.den.add(&l.num)) {
                    stable += 1;
                }
            }
        }
        assert_eq!(stable, 0, "Table 2 has a stabilising gain");
    }
    // The SI design does: the same check on the centre plant with the shipped continuous PID.
    let p = Params::default();
    let c = crate::pid::continuous(p.kp.into(), p.ki.into(), p.kd.into(), p.kf.into());
    let l = c.series(&NominalModel::centre().g_n());
    assert!(hurwitz(&l.den.add(&l.num)));
}

/// The grid search that produced the shipped gains (`--ignored --nocapture` prints the path):
/// maximise the centre phase margin subject to an upper gain margin >= 4.5 dB and a lower gain
/// margin <= -6.5 dB (the 0.4 A plants lose up to ~5.5 dB of low-frequency loop gain). The
/// optimum sits at `kf = T/2`; the shipped gains are rounded from it.
#[test]
#[ignore]
fn design_search() {
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, false, T);
    let mut best = (0.0, 0.0, 0.0, 0.0, 0.0);
    for kp_i in 0..30 {
        let kp = 1500.0 * libm::pow(1.05, f64::from(kp_i));
        for kd_i in 0..30 {
            let kd = 6e-4 * libm::pow(1.06, f64::from(kd_i));
            for kf_i in 0..12 {
                let kf = 5e-5 * libm::pow(1.1, f64::from(kf_i));
                let Ok(pid) = PidCoeffs::new(kp, 0.05, kd, kf, T) else {
                    continue;
                };
                let m = pid_margins(&pid, &plant);
                if m.lower_gain_margin_db > -6.5 || m.gain_margin_db < 4.5 {
                    continue;
                }
                if m.phase_margin_deg > best.0 {
                    best = (m.phase_margin_deg, kp, kd, kf, m.crossover_hz);
                    println!(
                        "pm {:.1} kp {kp:.0} kd {kd:.2e} kf {kf:.2e} fc {:.0}",
                        best.0, best.4
                    );
                }
            }
        }
    }
    assert!(best.0 >= 25.0);
}

/// Linear 50 Hz rejection relative to PID (the paper's Fig. 13 scales the disturbance so that PID
/// gives 200 µm p-p; 25 µm is a ratio of 0.125), at both injection points.
#[test]
fn rejection_at_50_hz() {
    for emf in [false, true] {
        let plant = DiscretePlant::new(&PhysicalParams::CENTRE, emf, T);
        for inj in [Injection::Amplifier, Injection::RotorForce] {
            let amp =
                |mode, g| disturbance_to_displacement(&law(mode, g), &plant, inj, 50.0).norm();
            let pid = amp(Mode::Pid, 0.0);
            let dob = amp(Mode::Dob, 0.0) / pid;
            let cdob = amp(Mode::Cdob, 0.7) / pid;
            println!(
                "50 Hz back-EMF {emf:5} {inj:?}: DOB/PID {dob:.4} ({:.1} µm of 200), CDOB/PID {cdob:.4} ({:.1} µm)",
                200.0 * dob,
                200.0 * cdob
            );
            assert!(dob <= 0.125);
            match inj {
                Injection::Amplifier => assert!(cdob <= 0.125 && cdob < dob),
                // DOB A barely sees a force on the rotor, so weighting it by 0.7 throws away
                // most of DOB B's estimate: CDOB is much worse than DOB here.
                Injection::RotorForce => assert!(cdob > 5.0 * dob),
            }
        }
    }
}

#[test]
fn dob_a_hardly_sees_a_rotor_force_even_with_back_emf() {
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, true, T);
    for hz in [5.0, 80.0] {
        let (r, _) =
            estimate_tracking(&law(Mode::Pid, 0.0), &plant, Injection::RotorForce, hz, 1.0);
        println!("DOB A alone, rotor force, back-EMF, {hz} Hz: ratio {r:.4}");
        assert!(r < 0.1);
    }
}
