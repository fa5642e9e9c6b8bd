//! The simulated pump's 10 kHz loop with its CAN node beside the controller, as `vcan-sim run`
//! and `vcan-sim demo` both drive it, split as on the target ([`controller::link`]): the plant
//! and the interrupt's half ([`Realtime::step`]: queued changes, step, report) every step,
//! [`Node::poll`] with the background's half on the driver every few steps, each step timed on
//! the thread's CPU clock ([`crate::can::pace`]). Pacing is the caller's business.

use std::time::{Duration, Instant};

use controller::Controller;
use controller::link::{Background, Link, Realtime};
use controller::node::{Node, Storage};
use embedded_can::nb::Can;

use crate::can::count::Counting;
use crate::can::pace::{BatchTiming, CpuClockError, thread_cpu_time};
use crate::sim::Simulation;

/// The node's clock (`now_us`, its uptime).
#[derive(Debug, Clone, Copy)]
pub enum Clock {
    /// Wall-clock time since this instant (a paced run on a real bus).
    Wall(Instant),
    /// Simulated time (steps x 100 µs): a run whose time is virtual, e.g. on an in-process bus.
    Simulated,
    /// Simulated time since the simulation's step `n` (a node started then: its uptime).
    SimulatedSince(u64),
}

/// One control step, µs (the loop runs at `proto::telemetry::LOOP_RATE_HZ`).
const STEP_US: u64 = 1_000_000 / proto::telemetry::LOOP_RATE_HZ as u64;

impl Clock {
    /// Microseconds since start for a simulation that has done `steps` steps.
    pub fn now_us(self, steps: u64) -> u64 {
        match self {
            Clock::Wall(start) => u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX),
            Clock::Simulated => steps * STEP_US,
            Clock::SimulatedSince(n) => steps.saturating_sub(n) * STEP_US,
        }
    }
}

/// What the loop measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopStats {
    /// Largest |z| seen while levitating (lift-off and landing excluded), m.
    pub max_abs_z: f64,
    /// Simulated time at which the rotor was first levitating, s.
    pub levitating_at_s: Option<f64>,
    /// CPU time of the longest `Node::poll`.
    pub max_poll_cpu: Duration,
    /// Steps in contact with the protective bearing, on the -z and the +z side.
    pub contact_steps: [u64; 2],
}

/// The simulated pump's controller board with its plant: the plant and the interrupt's half of
/// the controller in one [`Simulation`], the background's half and the CAN node beside them.
pub struct Board<'a, S: Storage> {
    /// The plant with the interrupt's half as its law.
    pub sim: Simulation<Realtime<'a>>,
    /// The background's half, which the node is polled with.
    pub background: Background<'a>,
    /// The CAN node.
    pub node: Node<S>,
}

impl<'a, S: Storage> Board<'a, S> {
    /// Splits `sim`'s controller on `link`: the interrupt's half stays in the loop, the
    /// background's goes beside `node`.
    pub fn new(sim: Simulation<Controller>, node: Node<S>, link: &'a mut Link) -> Self {
        let mut background = None;
        let sim = sim.map_law(|ctl| {
            let (realtime, bg) = link.split(ctl);
            background = Some(bg);
            realtime
        });
        Self {
            sim,
            background: background.expect("map_law calls its closure"),
            node,
        }
    }

    /// The controller in the loop (the simulator's own view, for its records and summaries).
    pub fn controller(&self) -> &Controller {
        self.sim.law().controller()
    }

    /// Joins the halves again: the simulation with its controller, and the node.
    pub fn into_parts(self) -> (Simulation<Controller>, Node<S>) {
        (self.sim.map_law(Realtime::into_controller), self.node)
    }
}

/// One `Node::poll` on `can` without a step (also what a loop does while it holds).
pub fn poll_node<S: Storage, C: Can>(
    board: &mut Board<'_, S>,
    can: &mut Counting<C>,
    clock: Clock,
    stats: &mut LoopStats,
) -> Result<(), CpuClockError> {
    let before = thread_cpu_time()?;
    timed_poll(board, can, clock, stats, before).map(|_| ())
}

/// Polls the node; `before` is the CPU time read just before. Returns the CPU time after.
fn timed_poll<S: Storage, C: Can>(
    board: &mut Board<'_, S>,
    can: &mut Counting<C>,
    clock: Clock,
    stats: &mut LoopStats,
    before: Duration,
) -> Result<Duration, CpuClockError> {
    let now_us = clock.now_us(board.sim.steps());
    board.node.poll(can, &mut board.background, now_us);
    can.end_poll();
    let after = thread_cpu_time()?;
    stats.max_poll_cpu = stats.max_poll_cpu.max(after.saturating_sub(before));
    Ok(after)
}

/// Runs `n` control steps, polling the node every `poll_every` steps (counted from the start
/// of the simulation, so batches of any size poll at the same steps), and times each step
/// (plant and `Realtime::step`) and each poll on the thread's CPU clock.
pub fn step_batch<S: Storage, C: Can>(
    board: &mut Board<'_, S>,
    can: &mut Counting<C>,
    n: u32,
    poll_every: u32,
    clock: Clock,
    stats: &mut LoopStats,
) -> Result<BatchTiming, CpuClockError> {
    let period = Duration::from_micros(STEP_US);
    let mut timing = BatchTiming::default();
    let mut step_start = thread_cpu_time()?;
    for _ in 0..n {
        let r = board.sim.step();
        if board.controller().bearing_state() == controller::BearingState::Levitating {
            stats.max_abs_z = stats.max_abs_z.max(r.state.z.abs());
            stats.levitating_at_s.get_or_insert(board.sim.time());
        }
        if r.touched {
            stats.contact_steps[usize::from(r.state.z > 0.0)] += 1;
        }
        let before_poll = thread_cpu_time()?;
        let step_end = if board
            .sim
            .steps()
            .is_multiple_of(u64::from(poll_every.max(1)))
        {
            timed_poll(board, can, clock, stats, before_poll)?
        } else {
            before_poll
        };
        timing.record_step(
            before_poll.saturating_sub(step_start),
            step_end.saturating_sub(before_poll),
            period,
        );
        step_start = step_end;
    }
    Ok(timing)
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

    #[test]
    fn a_batch_times_every_step_and_its_polls() {
        let sim = crate::sim::scenario::Scenario::new(
            crate::plant::cases::PlantCase::Centre,
            controller::Mode::Cdob,
            1.0,
        )
        .build()
        .expect("shipped settings");
        let node = Node::new(
            proto::NodeId::DEFAULT,
            controller::node::MemStorage::default(),
        );
        let mut link = Link::new();
        let mut board = Board::new(sim, node, &mut link);
        let bus = crate::can::inproc_bus::InprocBus::new();
        let mut can = Counting::new(bus.endpoint("node", 64));
        let mut stats = LoopStats::default();
        let t = step_batch(&mut board, &mut can, 20, 1, Clock::Simulated, &mut stats)
            .expect("the thread CPU clock");
        assert_eq!(t.steps, 20);
        assert_eq!(board.sim.steps(), 20);
        // Real work was measured: the batch and its longest step took CPU time, the longest
        // step at most the batch, and the polls (one per step) were timed too and counted in
        // the batch. (A poll may take longer than a step: since the split it reads the step's
        // report, and the first one does the power-up's work.)
        assert!(t.cpu > Duration::ZERO, "{t:?}");
        assert!(
            t.longest_step > Duration::ZERO && t.longest_step <= t.cpu,
            "{t:?}"
        );
        assert!(
            stats.max_poll_cpu > Duration::ZERO && stats.max_poll_cpu + t.longest_step <= t.cpu,
            "{stats:?} {t:?}"
        );
    }
}
