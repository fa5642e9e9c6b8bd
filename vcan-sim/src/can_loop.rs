//! The simulated pump's 10 kHz loop with its CAN node beside the controller, as `vcan-sim run`
//! and `vcan-sim demo` both drive it: plant and controller step, [`Node::after_step`] after
//! every step, [`Node::poll`] on the driver every few steps. Pacing is the caller's business.

use std::time::{Duration, Instant};

use controller::Controller;
use controller::node::{Node, Storage};
use embedded_can::nb::Can;

use crate::can_count::Counting;
use crate::can_pace::thread_cpu_time;
use crate::sim::Simulation;

/// The node's clock (`now_us`, its uptime).
#[derive(Debug, Clone, Copy)]
pub enum Clock {
    /// Wall-clock time since this instant (a paced run on a real bus).
    Wall(Instant),
    /// Simulated time (steps x 100 µs): a run whose time is virtual, e.g. on an in-process bus.
    Simulated,
}

/// One control step, µs (the loop runs at `proto::telemetry::LOOP_RATE_HZ`).
const STEP_US: u64 = 1_000_000 / proto::telemetry::LOOP_RATE_HZ as u64;

impl Clock {
    /// Microseconds since start for a simulation that has done `steps` steps.
    pub fn now_us(self, steps: u64) -> u64 {
        match self {
            Clock::Wall(start) => u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX),
            Clock::Simulated => steps * STEP_US,
        }
    }
}

/// What the loop measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopStats {
    /// Largest |z| seen, m.
    pub max_abs_z: f64,
    /// CPU time of the longest `Node::poll`.
    pub max_poll_cpu: Duration,
}

/// One `Node::poll` on `can` without a step (also what a loop does while it holds).
pub fn poll_node<S: Storage, C: Can>(
    sim: &mut Simulation<Controller>,
    node: &mut Node<S>,
    can: &mut Counting<C>,
    clock: Clock,
    stats: &mut LoopStats,
) {
    let now_us = clock.now_us(sim.steps());
    let poll_cpu = thread_cpu_time();
    node.poll(can, sim.law_mut(), now_us);
    can.end_poll();
    stats.max_poll_cpu = stats
        .max_poll_cpu
        .max(thread_cpu_time().saturating_sub(poll_cpu));
}

/// Runs `n` control steps, polling the node every `poll_every` steps (counted from the start
/// of the simulation, so batches of any size poll at the same steps).
pub fn step_batch<S: Storage, C: Can>(
    sim: &mut Simulation<Controller>,
    node: &mut Node<S>,
    can: &mut Counting<C>,
    n: u32,
    poll_every: u32,
    clock: Clock,
    stats: &mut LoopStats,
) {
    for _ in 0..n {
        let r = sim.step();
        stats.max_abs_z = stats.max_abs_z.max(r.state.z.abs());
        node.after_step(sim.law());
        if sim.steps().is_multiple_of(u64::from(poll_every.max(1))) {
            poll_node(sim, node, can, clock, stats);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_clock_counts_control_periods() {
        let period_us = crate::sim::CONTROL_PERIOD_S * 1e6;
        assert_eq!(
            STEP_US as f64,
            period_us.round(),
            "one step is the control period"
        );
        assert_eq!(Clock::Simulated.now_us(0), 0);
        assert_eq!(
            Clock::Simulated.now_us(10_000),
            1_000_000,
            "10 000 steps are 1 s"
        );
    }
}
