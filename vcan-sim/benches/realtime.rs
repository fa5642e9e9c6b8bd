//! Real-time factor of the simulator: simulated time per wall-clock time, with the real
//! controller in PID, DOB and CDOB mode (plant RK4 with 10 substeps, sensor noise on, 50 Hz
//! disturbance, recording on). Throughput is in control steps per second; the real-time factor
//! is that divided by 10 000.

#![allow(missing_docs)] // criterion_group! generates an undocumented fn

use std::hint::black_box;

use controller::{Controller, Mode, Params};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vcan_sim::disturbance::{Disturbances, Injection, Signal};
use vcan_sim::sim::{SimConfig, Simulation};

const STEPS: u64 = 1000; // 0.1 s simulated

fn realtime(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulate_0.1s");
    g.throughput(Throughput::Elements(STEPS));
    for mode in Mode::ALL {
        g.bench_function(mode.name(), |b| {
            b.iter_batched(
                || {
                    let config = SimConfig {
                        disturbances: Disturbances::single(
                            Injection::Amplifier,
                            Signal::sine(0.05, 50.0, 0.0),
                        ),
                        ..SimConfig::default()
                    };
                    Simulation::new(
                        config,
                        Controller::new(&Params {
                            mode,
                            ..Params::default()
                        })
                        .expect("shipped settings"),
                    )
                },
                |mut sim| {
                    for _ in 0..STEPS {
                        black_box(sim.step());
                    }
                    sim
                },
                criterion::BatchSize::LargeInput,
            );
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default();
    targets = realtime
}
criterion_main!(benches);
