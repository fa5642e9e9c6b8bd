//! The demo over SocketCAN: the simulated pump runs paced to the wall clock in its own thread
//! with the node on one `CanSocket`, as `vcan-sim run` does, while the host talks to it through
//! host-tool's `CanBus` on another socket of the same interface.
//!
//! Paced, not `--fast`: unpaced, the loop would produce telemetry many times faster than real
//! time, and the point of this path is the real stack at its real rates (kernel queues, the
//! host's reads, a switch request landing whenever it arrives).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use controller::Controller;
use controller::link::Link;
use controller::node::{MemStorage, Node};
use socketcan::{CanSocket, Socket};

use crate::can::count::Counting;
use crate::can::pace::{CpuClockError, PaceStats, Pacer};
use crate::can::pump_loop::{Board, Clock, LoopStats, poll_node, step_batch};
use crate::sim::{CONTROL_PERIOD_S, Simulation};

/// Steps per paced batch (1 ms), as `vcan-sim run` defaults to.
const BATCH: u32 = 10;
/// Lag that counts a batch as late.
const SLACK: Duration = Duration::from_millis(5);

/// What the pump thread hands back.
pub struct Pump {
    /// The simulation (recorder included).
    pub sim: Simulation<Controller>,
    /// The node.
    pub node: Node<MemStorage>,
    /// Frames the node read from its socket.
    pub node_rx: u64,
    /// Pacing counters.
    pub pace: PaceStats,
    /// Loop measurements.
    pub stats: LoopStats,
}

/// A running pump thread.
pub struct PumpThread {
    stop: Arc<AtomicBool>,
    handle: thread::JoinHandle<Result<Pump, CpuClockError>>,
}

/// Opens the node's socket on `iface` (non-blocking, as `vcan-sim run` does).
pub fn node_socket(iface: &str) -> anyhow::Result<CanSocket> {
    let open = || -> std::io::Result<CanSocket> {
        let s = CanSocket::open(iface)?;
        s.set_nonblocking(true)?;
        Ok(s)
    };
    open().map_err(|e| anyhow::anyhow!("opening the node's CAN socket on `{iface}`: {e}"))
}

impl PumpThread {
    /// Starts the paced loop: `end_steps` steps, then the node keeps answering (polled every
    /// millisecond) until [`PumpThread::finish`].
    pub fn start(
        sim: Simulation<Controller>,
        node: Node<MemStorage>,
        sock: CanSocket,
        end_steps: u64,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = thread::spawn(move || pump(sim, node, sock, end_steps, &flag));
        Self { stop, handle }
    }

    /// Stops the thread and returns what it ran.
    pub fn finish(self) -> anyhow::Result<Pump> {
        self.stop.store(true, Ordering::SeqCst);
        let pump = self
            .handle
            .join()
            .map_err(|_| anyhow::anyhow!("the simulated pump's thread panicked"))?;
        Ok(pump?)
    }
}

fn pump(
    sim: Simulation<Controller>,
    node: Node<MemStorage>,
    sock: CanSocket,
    end_steps: u64,
    stop: &AtomicBool,
) -> Result<Pump, CpuClockError> {
    // the thread's own link: the controller is split for the run, joined again at its end
    let mut link = Link::new();
    let mut board = Board::new(sim, node, &mut link);
    let mut can = Counting::new(sock);
    let start = Instant::now();
    let clock = Clock::Wall(start);
    let mut stats = LoopStats::default();
    let mut pacer = Pacer::new(Duration::from_secs_f64(CONTROL_PERIOD_S), SLACK, true);
    while board.sim.steps() < end_steps && !stop.load(Ordering::Relaxed) {
        let n = BATCH.min(u32::try_from(end_steps - board.sim.steps()).unwrap_or(BATCH));
        let timing = step_batch(&mut board, &mut can, n, 1, clock, &mut stats)?;
        pacer.after_batch(&timing);
    }
    while !stop.load(Ordering::Relaxed) {
        poll_node(&mut board, &mut can, clock, &mut stats)?;
        thread::sleep(Duration::from_millis(1));
    }
    let (sim, node) = board.into_parts();
    Ok(Pump {
        sim,
        node,
        node_rx: can.rx_total,
        pace: pacer.stats(),
        stats,
    })
}
