//! Real-time factor of the simulator: simulated time per wall-clock time, with the real
//! controller in PID, DOB and CDOB mode (plant RK4 with 10 substeps, sensor noise on, 50 Hz
//! disturbance, recording on). Throughput is in control steps per second; the real-time factor
//! is that divided by 10 000.
//!
//! `run_loop_0.1s`: the loop of `vcan-sim run` as it runs (`can_loop::step_batch`: plant,
//! controller, the CAN node's `after_step` and a poll every step on an idle in-process bus,
//! each step and poll timed on the thread's CPU clock; nothing recorded), with 2 RK4 substeps
//! (what the vcan tests use) and 10 (the default).

#![allow(missing_docs)] // criterion_group! generates an undocumented fn

use std::hint::black_box;

use controller::node::{MemStorage, Node};
use controller::{Controller, Mode, Params};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vcan_sim::can_count::Counting;
use vcan_sim::can_loop::{Clock, LoopStats, step_batch};
use vcan_sim::cases::PlantCase;
use vcan_sim::disturbance::{Disturbances, Injection, Signal};
use vcan_sim::inproc_bus::InprocBus;
use vcan_sim::integrator::Integrator;
use vcan_sim::scenario::Scenario;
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

fn run_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("run_loop_0.1s");
    g.throughput(Throughput::Elements(STEPS));
    for substeps in [2, 10] {
        g.bench_function(format!("substeps_{substeps}"), |b| {
            b.iter_batched(
                || {
                    // As `vcan-sim run` builds it: centre, CDOB, no ramp, nothing recorded.
                    let mut scenario = Scenario::new(PlantCase::Centre, Mode::Cdob, f64::INFINITY);
                    scenario.ramp_s = 0.0;
                    scenario.integrator = Integrator::Rk4 { substeps };
                    scenario.record_every = 0;
                    let sim = scenario.build().expect("shipped settings");
                    let node = Node::new(proto::NodeId::DEFAULT, MemStorage::default());
                    let bus = InprocBus::new();
                    let can = Counting::new(bus.endpoint("node", 64));
                    (sim, node, can, bus)
                },
                |(mut sim, mut node, mut can, bus)| {
                    let mut stats = LoopStats::default();
                    let steps = u32::try_from(STEPS).unwrap();
                    let t = step_batch(
                        &mut sim,
                        &mut node,
                        &mut can,
                        steps,
                        1,
                        Clock::Simulated,
                        &mut stats,
                    )
                    .expect("the thread CPU clock");
                    black_box(t);
                    (sim, node, can, bus)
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
    targets = realtime, run_loop
}
criterion_main!(benches);
