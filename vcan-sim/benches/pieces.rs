//! Where a simulated control period goes: the pieces of `Simulation::step` measured one by one
//! on what the closed loop of `benches/realtime.rs` feeds them (CDOB, the exponential
//! integrator, sensor noise, a 0.05 V 50 Hz sine at the amplifier), all on the benchmark
//! thread's CPU clock, 1000 periods per iteration, in one run:
//!
//! - `loop`: the whole period, nothing recorded (`realtime.rs`'s `exponential_unrecorded`);
//! - `controller_step`: `Controller::step` on the loop's ADC codes;
//! - `plant_period`: `Plant::step_period` (the exponential step: disturbance fit, derivative,
//!   the period's matrix products) under the loop's commands;
//! - `plant_derivative`: one derivative of the plant (the flux map, the coil, the rotor);
//! - `sensors_sample`: the two sensors' Gaussian noise and the ADC;
//! - `disturbance_fit`: the disturbance's affine fit over a period (`affine_cached`);
//! - `record`: one `Record` pushed (what a recorded run adds);
//! - `sweep_run_setup`: what a sweep run costs before its first period (its point, the plant's
//!   flux-map fit, the controller's coefficients, the impact train), per run of
//!   `examples/throughput.toml`.

#![allow(missing_docs)] // criterion_group! generates an undocumented fn

mod support;

use std::hint::black_box;

use controller::units::AdcCode;
use controller::{Controller, Measurement, Mode, Params};
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use support::ThreadCpuTime;
use vcan_sim::plant::PlantState;
use vcan_sim::plant::integrator::Integrator;
use vcan_sim::plant::sensor::{SensorNoise, Sensors};
use vcan_sim::sim::disturbance::{Disturbances, Injection, PhasorCache, Signal};
use vcan_sim::sim::recorder::Recorder;
use vcan_sim::sim::{CONTROL_PERIOD_S, SimConfig, Simulation};
use vcan_sim::sweep::Spec;
use vcan_sim::sweep::run::Point;

const STEPS: usize = 1000;

fn disturbances() -> Disturbances {
    Disturbances::single(Injection::Amplifier, Signal::sine(0.05, 50.0, 0.0))
}

fn simulation(record_every: u32) -> Simulation<Controller> {
    let config = SimConfig {
        integrator: Integrator::Exponential,
        record_every,
        disturbances: disturbances(),
        ..SimConfig::default()
    };
    let params = Params {
        mode: Mode::Cdob,
        ..Params::default()
    };
    Simulation::new(config, Controller::new(&params).expect("shipped settings"))
}

/// What the loop's pieces see over `STEPS` periods after `STEPS` untimed ones: the loop as it
/// was at the window's start, and per period its state, the command applied and the codes.
struct Window {
    start: Simulation<Controller>,
    states: Vec<PlantState>,
    applied: Vec<f64>,
    codes: Vec<Measurement>,
}

fn window() -> Window {
    let mut sim = simulation(0);
    let mut applied = 0.0;
    for _ in 0..STEPS {
        applied = sim.step().u;
    }
    let start = sim.clone();
    let mut sensors = Sensors::new(SensorNoise::default(), 7);
    let (mut states, mut applied_seq, mut codes) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..STEPS {
        let s = sim.plant().state();
        let c = sensors.sample(s.z, s.i);
        states.push(s);
        applied_seq.push(applied);
        codes.push(Measurement {
            z_code: AdcCode::saturating(c.z),
            i_code: AdcCode::saturating(c.i),
        });
        applied = sim.step().u;
    }
    Window {
        start,
        states,
        applied: applied_seq,
        codes,
    }
}

fn pieces(c: &mut Criterion<ThreadCpuTime>) {
    let mut g = c.benchmark_group("pieces_1000_periods");
    let w = window();
    let t_start = w.start.time();
    g.throughput(Throughput::Elements(STEPS as u64));
    g.bench_function("loop", |b| {
        b.iter_batched(
            || w.start.clone(),
            |mut sim| {
                for _ in 0..STEPS {
                    black_box(sim.step());
                }
                sim
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("controller_step", |b| {
        b.iter_batched(
            || w.start.law().clone(),
            |mut ctl| {
                for &m in &w.codes {
                    black_box(ctl.step(black_box(m)));
                }
                ctl
            },
            BatchSize::LargeInput,
        )
    });
    let dist = disturbances();
    g.bench_function("plant_period", |b| {
        b.iter_batched(
            || w.start.plant().clone(),
            |mut plant| {
                for (k, &u) in w.applied.iter().enumerate() {
                    let t0 = t_start + k as f64 * CONTROL_PERIOD_S;
                    plant.step_period(t0, black_box(u), &dist);
                }
                plant
            },
            BatchSize::LargeInput,
        )
    });
    let plant = w.start.plant().clone();
    g.bench_function("plant_derivative", |b| {
        b.iter(|| {
            for (s, &u) in w.states.iter().zip(&w.applied) {
                black_box(plant.derivative(black_box(s), u, Default::default()));
            }
        })
    });
    g.bench_function("sensors_sample", |b| {
        b.iter_batched(
            || Sensors::new(SensorNoise::default(), 7),
            |mut sensors| {
                for s in &w.states {
                    black_box(sensors.sample(black_box(s.z), s.i));
                }
                sensors
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("disturbance_fit", |b| {
        b.iter_batched(
            PhasorCache::default,
            |mut cache| {
                for k in 0..STEPS {
                    let t0 = t_start + k as f64 * CONTROL_PERIOD_S;
                    black_box(dist.affine_cached(black_box(t0), CONTROL_PERIOD_S, &mut cache));
                }
                cache
            },
            BatchSize::LargeInput,
        )
    });
    // what a recorded loop records, pushed again
    let records = {
        let mut sim = simulation(1);
        for _ in 0..STEPS {
            sim.step();
        }
        sim.take_recorder().records().to_vec()
    };
    g.bench_function("record", |b| {
        b.iter_batched(
            Recorder::default,
            |mut rec| {
                for &r in &records {
                    rec.push(black_box(r));
                }
                rec
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();

    let spec = Spec::parse(include_str!("../../examples/throughput.toml")).expect("the example");
    let mut g = c.benchmark_group("per_run");
    let mut index = 0u64;
    g.bench_function("sweep_run_setup", |b| {
        b.iter(|| {
            // a different run each time: another pump, another train (the cells are shared)
            index = (index + 1) % spec.runs();
            let point = Point::of(&spec, index);
            black_box(point.scenario(&spec).build().expect("valid settings"))
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = pieces
}
criterion_main!(benches);
