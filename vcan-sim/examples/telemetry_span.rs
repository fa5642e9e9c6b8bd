//! What the telemetry's volt channels (`u`, `d1`, `d2`, `d_hat`) span in the paper's scenarios
//! and in lift-offs, against the range of their 12-bit codes (`proto::telemetry`): the figures
//! behind the resolution chosen in `docs/protocol.md`, "Telemetry".
//!
//! Runs the Fig. 13 scenario, the 50 Hz rejection and the droplet impacts (at the amplitudes of
//! `docs/paper-results.md`) at both injection points, on the three plants and under the three
//! laws, stable or not, and a lift-off from either side of the protective bearing under each
//! law. Prints each run's extremes and whether any value would saturate a code.
//!
//! `cargo run --release -p vcan-sim --example telemetry_span`

use controller::Mode;
use proto::telemetry::{CODE_MAX, VOLT_PER_LSB_F64};
use vcan_sim::experiments::SETTLE_S;
use vcan_sim::experiments::rejection::{FREQ_HZ, fig13_scenario};
use vcan_sim::experiments::runner::{progress, run_all};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::integrator::Integrator;
use vcan_sim::sim::Start;
use vcan_sim::sim::disturbance::{Disturbances, ImpactSpec, ImpactTrain, Injection, Signal};
use vcan_sim::sim::recorder::Record;
use vcan_sim::sim::scenario::{Outcome, Scenario};

/// Fig. 13's calibrated amplitudes and the impacts' median peaks (docs/paper-results.md).
const AMPLITUDES: [(Injection, f64, f64); 2] = [
    (Injection::Amplifier, 0.1195, 0.04),
    (Injection::RotorForce, 7.6789, 4.0),
];

/// The smallest and largest value of `f` over a run.
fn span(o: &Outcome, f: fn(&Record) -> f64) -> (f64, f64) {
    o.recorder
        .records()
        .iter()
        .map(f)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        })
}

fn main() {
    let plants = [
        PlantCase::Centre,
        PlantCase::at_offset_um(-100).expect("paper offset"),
        PlantCase::at_offset_um(100).expect("paper offset"),
    ];
    let laws = [Mode::Pid, Mode::Dob, Mode::Cdob];
    let mut runs: Vec<(String, Scenario)> = Vec::new();
    for (injection, amplitude, impact) in AMPLITUDES {
        runs.push((
            format!("fig13 {}", injection.name()),
            fig13_scenario(injection, amplitude),
        ));
        for case in plants {
            for mode in laws {
                let sine = Signal::sine(amplitude, FREQ_HZ, SETTLE_S);
                runs.push((
                    format!("sine {} {} {mode:?}", injection.name(), case.name()),
                    Scenario {
                        disturbances: Disturbances::single(injection, sine),
                        ..Scenario::new(case, mode, SETTLE_S + 0.7)
                    },
                ));
                let spec = ImpactSpec {
                    median: impact,
                    ..ImpactSpec::default()
                };
                let train = ImpactTrain::generate(spec, SETTLE_S, SETTLE_S + 1.0, 1);
                runs.push((
                    format!("impacts {} {} {mode:?}", injection.name(), case.name()),
                    Scenario {
                        disturbances: Disturbances::single(injection, Signal::Impacts(train)),
                        seed: 1,
                        ..Scenario::new(case, mode, SETTLE_S + 1.0)
                    },
                ));
            }
        }
    }
    for mode in laws {
        for start in [Start::LandedMinus, Start::LandedPlus] {
            runs.push((
                format!("lift-off {start:?} {mode:?}"),
                Scenario {
                    start,
                    ..Scenario::new(PlantCase::Centre, mode, 1.0)
                },
            ));
        }
    }
    let scenarios: Vec<Scenario> = runs.iter().map(|(_, s)| s.clone()).collect();
    let pb = progress(scenarios.len(), "scenarios", false);
    let spans = run_all(&scenarios, Integrator::REFERENCE, &pb, |_, o| {
        let s = [
            span(&o, |r| r.u_cmd),
            span(&o, |r| r.d1),
            span(&o, |r| r.d2),
            span(&o, |r| r.d_hat),
        ];
        (o.stable(), s)
    });
    pb.finish_and_clear();

    let limit = f64::from(CODE_MAX) * VOLT_PER_LSB_F64;
    println!("telemetry code range of u, d1, d2, d_hat: +-{limit:.3} V");
    println!(
        "{:<36} {:>6}  {:>17} {:>17} {:>17} {:>17}",
        "run", "stable", "u V", "d1 V", "d2 V", "d_hat V"
    );
    let mut widest = [0.0f64; 4];
    let mut saturated = Vec::new();
    for ((name, _), (stable, s)) in runs.iter().zip(&spans) {
        let cells: Vec<String> = s
            .iter()
            .map(|(lo, hi)| format!("{lo:+.3}..{hi:+.3}"))
            .collect();
        println!(
            "{name:<36} {stable:>6}  {:>17} {:>17} {:>17} {:>17}",
            cells[0], cells[1], cells[2], cells[3]
        );
        for (k, (lo, hi)) in s.iter().enumerate() {
            widest[k] = widest[k].max(lo.abs()).max(hi.abs());
            if lo.abs().max(hi.abs()) >= limit {
                saturated.push(name.clone());
            }
        }
    }
    println!(
        "widest: u {:.3} V, d1 {:.3} V, d2 {:.3} V, d_hat {:.3} V; saturating runs: {}",
        widest[0],
        widest[1],
        widest[2],
        widest[3],
        if saturated.is_empty() {
            "none".to_owned()
        } else {
            saturated.join(", ")
        }
    );
}
