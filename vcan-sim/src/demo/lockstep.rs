//! The demo on the in-process bus, in one thread and in virtual time: the simulated pump
//! advances while the host waits for a frame. The host's [`Bus`] is this loop itself: when its
//! receive queue is empty, `recv_until` runs the next control step (plant and the interrupt's
//! half, then `Node::poll` with the background's half on the node's endpoint) and looks again.
//! The run is deterministic, and the host sees the node as it would at 10 kHz on an idle bus: a
//! request sent after sample `k` is served in the poll that follows step `k + 1`, and a change
//! it makes is in force from step `k + 2` (the next period boundary).

use std::time::Instant;

use controller::node::MemStorage;
use host_tool::transport::{Bus, Received, TransportError};
use socketcan::CanFrame;

use crate::can::count::Counting;
use crate::can::inproc_bus::{Endpoint, InprocBus};
use crate::can::pace::CpuClockError;
use crate::can::pump_loop::{Board, Clock, LoopStats, poll_node, step_batch};

/// Receive queue of the host's endpoint, frames (a small socket buffer).
pub const HOST_QUEUE: usize = 1024;
/// Receive queue of the node's endpoint, frames (a CAN controller's FIFO plus driver ring).
pub const NODE_QUEUE: usize = 64;

/// The simulated pump and its node on an in-process bus, driven by the host's reads.
pub struct Lockstep<'a> {
    /// The simulation (recorder included), the background's half and the node.
    pub board: Board<'a, MemStorage>,
    /// The node's endpoint, counted per poll.
    pub node_end: Counting<Endpoint>,
    host_end: Endpoint,
    end_steps: u64,
    /// Loop measurements.
    pub stats: LoopStats,
}

impl<'a> Lockstep<'a> {
    /// Puts the board's node and a host endpoint on a new in-process bus; the simulation stops
    /// stepping after `end_steps` (the node keeps answering).
    pub fn new(board: Board<'a, MemStorage>, end_steps: u64) -> Self {
        let bus = InprocBus::new();
        Self {
            board,
            node_end: Counting::new(bus.endpoint("node", NODE_QUEUE)),
            host_end: bus.endpoint("inproc", HOST_QUEUE),
            end_steps,
            stats: LoopStats::default(),
        }
    }

    /// The host's endpoint (its counters).
    pub fn host_end(&self) -> &Endpoint {
        &self.host_end
    }
}

impl Bus for Lockstep<'_> {
    fn iface(&self) -> &str {
        self.host_end.iface()
    }

    fn send(
        &mut self,
        frame: &CanFrame,
        _timeout: std::time::Duration,
    ) -> Result<(), TransportError> {
        self.host_end.send_frame(frame);
        Ok(())
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        loop {
            if let Some(frame) = self.host_end.try_receive() {
                return Ok(Some(Received {
                    frame,
                    time: std::time::SystemTime::now(),
                }));
            }
            let (board, can) = (&mut self.board, &mut self.node_end);
            let iface = self.host_end.iface();
            let clock_failed = |e: CpuClockError| TransportError::Io {
                iface: iface.to_owned(),
                action: "timing the simulated pump's step",
                source: std::io::Error::from(e.0),
            };
            if board.sim.steps() < self.end_steps {
                step_batch(board, can, 1, 1, Clock::Simulated, &mut self.stats)
                    .map_err(clock_failed)?;
            } else {
                // The run is over; the node still answers (its clock stands still).
                poll_node(board, can, Clock::Simulated, &mut self.stats).map_err(clock_failed)?;
                if self.host_end.stats().queued == 0 {
                    if Instant::now() >= deadline {
                        return Ok(None);
                    }
                    std::thread::yield_now();
                }
            }
        }
    }

    fn dropped(&self) -> u32 {
        Bus::dropped(&self.host_end)
    }
}
