use super::*;
use crate::filter::SAMPLE_PERIOD as T;
use crate::nominal::{NominalModel, PhysicalParams};
use crate::params::{Mode, Params};
use crate::pid::PidCoeffs;

extern crate std;
use std::println;

#[test]
#[ignore]
fn design_search() {
    let plant = DiscretePlant::new(&PhysicalParams::CENTRE, false, T);
    let six: std::vec::Vec<_> = PhysicalParams::SIX
        .iter()
        .map(|(_, p)| DiscretePlant::new(p, false, T))
        .collect();
    for kf_min in [5e-5, 1e-4] {
        let mut best = (0.0, 0.0, 0.0, 0.0, 0.0);
        for kp_i in 0..30 {
            let kp = 1500.0 * libm::pow(1.05, kp_i as f64);
            for kd_i in 0..30 {
                let kd = 6e-4 * libm::pow(1.06, kd_i as f64);
                for kf_i in 0..12 {
                    let kf = kf_min * libm::pow(1.1, kf_i as f64);
                    let Ok(pid) = PidCoeffs::new(kp, 0.02, kd, kf, T) else {
                        continue;
                    };
                    let m = pid_margins(&pid, &plant);
                    if m.lower_gain_margin_db > -6.5 || m.gain_margin_db < 4.5 {
                        continue;
                    }
                    if m.phase_margin_deg > best.0 {
                        let worst = six
                            .iter()
                            .map(|p| pid_margins(&pid, p).phase_margin_deg)
                            .fold(f64::MAX, f64::min);
                        best = (m.phase_margin_deg, kp, kd, kf, m.crossover_hz);
                        println!(
                            "{best:?} gm {:.2} lgm {:.2} worst six pm {worst:.1}",
                            m.gain_margin_db, m.lower_gain_margin_db
                        );
                    }
                }
            }
        }
    }
}

#[test]
#[ignore]
fn candidates() {
    for (kp, ki, kd, kf) in [
        (2100.0, 0.05, 1.3e-3, 5e-5),
        (2000.0, 0.05, 1.3e-3, 5e-5),
        (1900.0, 0.05, 1.4e-3, 5e-5),
        (2100.0, 0.02, 1.3e-3, 5e-5),
        (2200.0, 0.05, 1.3e-3, 6e-5),
        (2000.0, 0.05, 1.2e-3, 5e-5),
    ] {
        let pid = PidCoeffs::new(kp, ki, kd, kf, T).unwrap();
        println!("kp {kp} ki {ki} kd {kd} kf {kf}");
        for emf in [false, true] {
            for (name, p) in PhysicalParams::SIX {
                let plant = DiscretePlant::new(&p, emf, T);
                let m = pid_margins(&pid, &plant);
                println!(
                    "  emf {emf} {name:16} pm {:5.1} fc {:5.0} gm {:5.2} lgm {:5.2} ms {:4.2}",
                    m.phase_margin_deg,
                    m.crossover_hz,
                    m.gain_margin_db,
                    m.lower_gain_margin_db,
                    m.sensitivity_peak
                );
            }
        }
    }
}

#[test]
#[ignore]
fn modes_radius() {
    for emf in [false, true] {
        for (name, p) in PhysicalParams::SIX {
            let plant = DiscretePlant::new(&p, emf, T);
            std::print!("emf {emf} {name:16}");
            for mode in Mode::ALL {
                for g in [0.0f32, 0.3, 0.7, 1.0] {
                    let params = Params {
                        mode,
                        g_ob: g,
                        ..Params::default()
                    };
                    let law = Law::new(&params, &NominalModel::centre()).unwrap();
                    std::print!(
                        " {}:{g} {:.4}",
                        mode.name(),
                        closed_loop_radius(&law, &plant)
                    );
                    if mode != Mode::Cdob {
                        break;
                    }
                }
            }
            println!();
        }
    }
}
