//! The simulated pump with injected faults on the in-process bus, in virtual time: what
//! `vcan-sim run --inject` does on SocketCAN, for tests and scenarios that need no kernel.
//!
//! The node's storage is flash in RAM ([`MemStorage`]) behind a [`FailingStorage`]; its
//! driver is its in-process endpoint behind a [`FaultBus`]. A power cut (`reboot`) makes the
//! controller and node anew as at power-up (coil off; the node is not polled until the power
//! is back, and what arrived meanwhile is lost), the plant running on. The host's side is
//! [`FaultyPump`] itself as a `host_tool` [`Bus`]: waiting for a frame runs the loop, one
//! simulated step per 100 µs of the wait, so a host's timeouts are simulated time too and a
//! run is deterministic.

use std::time::{Duration, Instant, SystemTime};

use controller::Controller;
use controller::link::Link;
use controller::node::{MemStorage, Node};
use host_tool::transport::{Bus, Received, TransportError};
use proto::NodeId;
use proto::auth::Key;
use socketcan::CanFrame;

use crate::can::count::Counting;
use crate::can::fault_bus::{FailingStorage, FaultBus, FaultBusStats};
use crate::can::inject::{LoopFaults, NEVER_POLL, PowerEdge, cold_start, discard_pending};
use crate::can::inproc_bus::{Endpoint, InprocBus};
use crate::can::pump_loop::{Board, Clock, LoopStats, step_batch};
use crate::can::run::PowerLog;
use crate::sim::faults::Fault;
use crate::sim::{CONTROL_PERIOD_S, Simulation};

/// The node's storage in a [`FaultyPump`].
pub type PumpStorage = FailingStorage<MemStorage>;

/// The simulated pump, its node and its faults on an in-process bus.
pub struct FaultyPump {
    board: Option<Board<'static, PumpStorage>>,
    can: Counting<FaultBus<Endpoint>>,
    host: Endpoint,
    faults: LoopFaults,
    node_id: NodeId,
    /// The node's provisioned key (kept across power cuts, as a target's key store).
    key: Key,
    clock: Clock,
    /// Loop measurements (contact steps per side, longest poll, ...).
    pub stats: LoopStats,
    /// Power cuts and what followed.
    pub power: PowerLog,
}

/// A link for one power-up of the node. On a target it is a static made anew by the reset;
/// here each power-up takes a fresh one and the old one (a few kB) is left behind.
fn fresh_link() -> &'static mut Link {
    Box::leak(Box::new(Link::new()))
}

impl FaultyPump {
    /// The pump of `sim` (sensor and amplifier faults set on it by the caller, e.g. with
    /// [`Simulation::set_injector`]) with a node `node_id` provisioned with `key` on flash
    /// `storage`, and the bus,
    /// storage and power faults among `faults` (losses drawn from `seed`).
    pub fn new(
        sim: Simulation<Controller>,
        storage: MemStorage,
        node_id: NodeId,
        key: Key,
        faults: &[Fault],
        seed: u64,
    ) -> Self {
        let bus = InprocBus::new();
        let loop_faults = LoopFaults::new(faults);
        let mut node = Node::new(
            node_id,
            FailingStorage::new(storage, loop_faults.store_switch()),
        );
        node.set_security_key(Some(key.clone()));
        Self {
            board: Some(Board::new(sim, node, fresh_link())),
            can: Counting::new(FaultBus::new(bus.endpoint("node", 64), faults, seed)),
            host: bus.endpoint("inproc", 4096),
            faults: loop_faults,
            node_id,
            key,
            clock: Clock::SimulatedSince(0),
            stats: LoopStats::default(),
            power: PowerLog::default(),
        }
    }

    /// The board (simulation, background half, node).
    pub fn board(&self) -> &Board<'static, PumpStorage> {
        self.board.as_ref().expect("always present between steps")
    }

    /// The simulated time, s.
    pub fn time(&self) -> f64 {
        self.board().sim.time()
    }

    /// What the bus faults did.
    pub fn bus_stats(&self) -> FaultBusStats {
        self.can.inner().stats()
    }

    /// A peer endpoint on the same bus (a second host, or `candump`'s view).
    pub fn host_endpoint(&self) -> &Endpoint {
        &self.host
    }

    /// One control step, with the faults due at its start.
    pub fn step(&mut self) {
        let t = self.time();
        self.can.inner_mut().set_time(t);
        match self.faults.at(t) {
            Some(PowerEdge::Off) => self.power_cut(),
            Some(PowerEdge::On) => {
                // A cold start: controller and node anew (the ones made at the cut stood for
                // the dark hardware: coil off, nothing polled).
                self.power_up();
                self.power.missed_while_dark += discard_pending(self.can.inner_mut());
                let steps = self.board().sim.steps();
                self.clock = Clock::SimulatedSince(steps);
                self.power.back_at_s = Some(t);
                self.power.contact_at_back = self.stats.contact_steps;
                self.power.relevitated_after_s = None;
            }
            None => {}
        }
        let every = if self.faults.dark() { NEVER_POLL } else { 1 };
        let (board, can) = (self.board.as_mut().expect("present"), &mut self.can);
        step_batch(board, can, 1, every, self.clock, &mut self.stats)
            .expect("the thread's CPU clock");
        if let Some(back) = self.power.back_at_s
            && self.power.relevitated_after_s.is_none()
            && self.board().controller().bearing_state() == controller::BearingState::Levitating
        {
            self.power.relevitated_after_s = Some(self.time() - back);
        }
    }

    /// Steps until simulated time `t`, s.
    pub fn run_until(&mut self, t: f64) {
        while self.time() + 0.5 * CONTROL_PERIOD_S < t {
            self.step();
        }
    }

    /// The power goes: coil off, the node dark (not polled until the power is back).
    fn power_cut(&mut self) {
        self.power_up();
        self.power.cuts += 1;
        self.power.contact_at_cut = self.stats.contact_steps;
    }

    /// Controller and node as at power-up, from storage: coil off, the node not yet polled.
    fn power_up(&mut self) {
        let board = self.board.take().expect("present");
        let (sim, old) = board.into_parts();
        let mut node = Node::new(self.node_id, old.storage().clone());
        // The key is in the target's key store, which a power cut does not touch.
        node.set_security_key(Some(self.key.clone()));
        let sim = cold_start(sim, &node).expect("the stored set was validated when saved");
        self.board = Some(Board::new(sim, node, fresh_link()));
    }
}

impl Bus for FaultyPump {
    fn iface(&self) -> &str {
        self.host.iface()
    }

    fn send(&mut self, frame: &CanFrame, _timeout: Duration) -> Result<(), TransportError> {
        self.host.send_frame(frame);
        Ok(())
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        // The wait in simulated steps: a host's timeout is the pump's time, whatever the CPU.
        let wait = deadline.saturating_duration_since(Instant::now());
        let mut steps = (wait.as_secs_f64() / CONTROL_PERIOD_S).ceil() as u64;
        loop {
            if let Some(frame) = self.host.try_receive() {
                return Ok(Some(Received {
                    frame,
                    time: SystemTime::now(),
                }));
            }
            if steps == 0 {
                return Ok(None);
            }
            self.step();
            steps -= 1;
        }
    }

    fn dropped(&self) -> u32 {
        Bus::dropped(&self.host)
    }
}
