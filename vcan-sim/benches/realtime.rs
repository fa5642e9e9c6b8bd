//! Real-time factor of the simulator: simulated time per wall-clock (and per CPU) time, with
//! the real controller in the loop in PID, DOB and CDOB mode, sensor noise on, a 50 Hz
//! disturbance, each plant integrator in the same run: the RK4 reference (10 substeps) and the
//! exponential integrator, every step recorded; and the exponential integrator with nothing
//! recorded (`CDOB/exponential_unrecorded`). Throughput is in control steps per second; the
//! real-time factor is that divided by 10 000.
//!
//! `simulate_0.1s` is measured on the wall clock (criterion's default), `simulate_0.1s_cpu` the
//! same runs on the benchmark thread's CPU clock (`CLOCK_THREAD_CPUTIME_ID`): on a shared
//! machine the wall clock also counts the time other processes hold the core.
//!
//! `run_loop_0.1s`: the loop of `vcan-sim run` as it runs (`pump_loop::step_batch`: plant,
//! the controller's interrupt half `Realtime::step` and a `Node::poll` with its background half
//! every step on an idle in-process bus, each step and poll timed on the thread's CPU clock;
//! nothing recorded), with 2 RK4 substeps (what the vcan tests use) and 10 (the default).

#![allow(missing_docs)] // criterion_group! generates an undocumented fn

mod support;

use std::hint::black_box;

use controller::link::Link;
use controller::node::{MemStorage, Node};
use controller::{Controller, Mode, Params};
use criterion::measurement::Measurement;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use support::ThreadCpuTime;
use vcan_sim::can::count::Counting;
use vcan_sim::can::inproc_bus::InprocBus;
use vcan_sim::can::pump_loop::{Board, Clock, LoopStats, step_batch};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::integrator::Integrator;
use vcan_sim::sim::disturbance::{Disturbances, Injection, Signal};
use vcan_sim::sim::scenario::Scenario;
use vcan_sim::sim::{SimConfig, Simulation};

const STEPS: u64 = 1000; // 0.1 s simulated

fn simulation(mode: Mode, integrator: Integrator, record_every: u32) -> Simulation<Controller> {
    let config = SimConfig {
        integrator,
        record_every,
        disturbances: Disturbances::single(Injection::Amplifier, Signal::sine(0.05, 50.0, 0.0)),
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
}

fn simulate<M: Measurement>(mut g: BenchmarkGroup<'_, M>) {
    g.throughput(Throughput::Elements(STEPS));
    let mut cases: Vec<(Mode, Integrator, u32, &str)> = Vec::new();
    for mode in Mode::ALL {
        cases.push((mode, Integrator::REFERENCE, 1, "rk4_10"));
        cases.push((mode, Integrator::Exponential, 1, "exponential"));
    }
    cases.push((
        Mode::Cdob,
        Integrator::Exponential,
        0,
        "exponential_unrecorded",
    ));
    for (mode, integrator, record_every, name) in cases {
        g.bench_function(format!("{}/{name}", mode.name()), |b| {
            b.iter_batched(
                || {
                    // the cells the rotor visits are linearised before the timed steps
                    let mut sim = simulation(mode, integrator, record_every);
                    for _ in 0..STEPS {
                        sim.step();
                    }
                    sim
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

fn realtime(c: &mut Criterion) {
    simulate(c.benchmark_group("simulate_0.1s"));
}

fn realtime_cpu(c: &mut Criterion<ThreadCpuTime>) {
    simulate(c.benchmark_group("simulate_0.1s_cpu"));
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
                |(sim, node, mut can, bus)| {
                    let mut stats = LoopStats::default();
                    let steps = u32::try_from(STEPS).unwrap();
                    let mut link = Link::new();
                    let mut board = Board::new(sim, node, &mut link);
                    let t =
                        step_batch(&mut board, &mut can, steps, 1, Clock::Simulated, &mut stats)
                            .expect("the thread CPU clock");
                    black_box(t);
                    let (sim, node) = board.into_parts();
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
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = realtime_cpu
}
criterion_main!(benches, cpu_benches);
