//! Sweep throughput: `examples/throughput.toml` (10,296 simulated closed-loop seconds, the
//! issue's check) run by the sweep's own executor on every core, timed on the wall clock and
//! on the process's CPU clock, beside one closed-loop run of the same kind timed on its
//! thread's CPU clock in the same invocation. On a shared machine the wall figure depends on
//! what else runs; the ratio of the sweep's simulated seconds per CPU second to the single
//! run's does not (much), and shows what the sweep's per-run work costs on top of the loop.
//!
//! `cargo bench -p vcan-sim --bench sweep_throughput` (prints its figures; no criterion: one
//! sweep is the measurement). `SWEEP_BENCH_SPEC` names another spec, `SWEEP_BENCH_THREADS`
//! the thread count (default: one per core).

#![allow(missing_docs)]

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use controller::{Controller, Mode, Params};
use vcan_sim::plant::integrator::Integrator;
use vcan_sim::sim::disturbance::{Disturbances, ImpactSpec, ImpactTrain, Injection, Signal};
use vcan_sim::sim::{SimConfig, Simulation};
use vcan_sim::sweep::{Spec, exec::progress_bar, execute};

fn cpu_s(clock: nix::time::ClockId) -> f64 {
    let t = nix::time::clock_gettime(clock).expect("a CPU clock");
    t.tv_sec() as f64 + t.tv_nsec() as f64 * 1e-9
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".to_owned())
}

/// One closed loop as the sweep runs it (CDOB, the exponential integrator, impacts on the
/// rotor at the example's level, nothing recorded) at the centre, for `seconds`: simulated
/// seconds per CPU second of this thread.
fn single_run(seconds: f64) -> f64 {
    let impacts = ImpactSpec {
        rate_hz: 40.0,
        pulse_s: 1.5e-3,
        median: 5.6,
        log_sigma: 0.5,
        positive_fraction: 1.0,
    };
    let train = ImpactTrain::generate(impacts, 0.0, seconds, 12);
    let config = SimConfig {
        integrator: Integrator::Exponential,
        record_every: 0,
        disturbances: Disturbances::single(Injection::RotorForce, Signal::Impacts(train)),
        ..SimConfig::default()
    };
    let ctl = Controller::new(&Params {
        mode: Mode::Cdob,
        ..Params::default()
    })
    .expect("shipped settings");
    let mut sim = Simulation::new(config, ctl);
    let start = cpu_s(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID);
    sim.run_until(seconds);
    let cpu = cpu_s(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID) - start;
    std::hint::black_box(sim.plant().state());
    seconds / cpu
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken from the command line
    let path = std::env::var("SWEEP_BENCH_SPEC").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/throughput.toml").to_owned()
    });
    let threads = std::env::var("SWEEP_BENCH_THREADS")
        .ok()
        .and_then(|t| t.parse().ok());
    let text = std::fs::read_to_string(&path).expect("the sweep spec");
    let spec = Spec::parse(&text).expect("a valid spec");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("spec {path}: {} runs of {} s", spec.runs(), spec.duration_s);
    println!("cores {cores}, threads {}", threads.unwrap_or(cores));
    println!("load average before: {}", load_average());
    let single_before = single_run(10.0);
    let stop = AtomicBool::new(false);
    let pb = progress_bar(spec.runs(), spec.duration_s, false);
    let cpu0 = cpu_s(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID);
    let wall0 = Instant::now();
    let done = execute(&spec, 0..spec.runs(), threads, &pb, &stop).expect("every run accepted");
    let wall = wall0.elapsed().as_secs_f64();
    let cpu = cpu_s(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID) - cpu0;
    pb.finish_and_clear();
    let single_after = single_run(10.0);
    let single = 0.5 * (single_before + single_after);
    let sweep_per_cpu = done.simulated_s / cpu;
    println!("load average after: {}", load_average());
    println!(
        "sweep: {:.0} simulated s in {wall:.1} s wall, {cpu:.1} s CPU: {:.0} simulated s per wall s, {sweep_per_cpu:.0} per CPU s",
        done.simulated_s,
        done.simulated_s / wall
    );
    println!(
        "single run (centre, CDOB, exponential, impacts, unrecorded), thread CPU: {single_before:.0} and {single_after:.0} simulated s per CPU s"
    );
    println!(
        "ratio sweep per CPU s / single run: {:.2}; wall time on {cores} idle cores at the sweep's CPU rate: {:.1} s",
        sweep_per_cpu / single,
        cpu / cores as f64
    );
}
