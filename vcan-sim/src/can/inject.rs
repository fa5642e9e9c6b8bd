//! The injected faults the pump's loop carries out itself ([`crate::sim::faults`]): the
//! power cut of a `reboot` (the node and controller dark, then a cold start from storage
//! while the plant runs on) and a `store-fail`'s failing flash, on the simulated clock.

use controller::node::{Node, Storage};
use controller::{Controller, ParamError};

use crate::can::fault_bus::StoreSwitch;
use crate::sim::Simulation;
use crate::sim::faults::{Fault, FaultKind};

/// `poll_every` for a loop whose node is dark: a poll falls only every 2^32 - 1 steps
/// (about five days simulated), never within a power cut.
pub const NEVER_POLL: u32 = u32::MAX;

/// A change of the node's power.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerEdge {
    /// The power goes: coil off, nothing on the bus.
    Off,
    /// The power is back: the node starts from storage.
    On,
}

/// The power cuts and storage failures of a run.
#[derive(Debug, Clone)]
pub struct LoopFaults {
    cuts: Vec<Fault>,
    store_fails: Vec<Fault>,
    store: StoreSwitch,
    dark: bool,
}

impl LoopFaults {
    /// The `reboot` and `store-fail` faults among `faults`.
    pub fn new(faults: &[Fault]) -> Self {
        let of = |k: FaultKind| faults.iter().filter(|f| f.kind == k).copied().collect();
        Self {
            cuts: of(FaultKind::Reboot),
            store_fails: of(FaultKind::StoreFail),
            store: StoreSwitch::default(),
            dark: false,
        }
    }

    /// The switch of the node's storage (give it to [`crate::can::fault_bus::FailingStorage`]).
    pub fn store_switch(&self) -> StoreSwitch {
        self.store.clone()
    }

    /// Whether the node is dark now.
    pub fn dark(&self) -> bool {
        self.dark
    }

    /// Call before each batch with the simulated time, s: sets the storage's switch and
    /// returns the power's change, if any.
    pub fn at(&mut self, t: f64) -> Option<PowerEdge> {
        self.store
            .set_failing(self.store_fails.iter().any(|f| f.active(t)));
        let dark = self.cuts.iter().any(|f| f.active(t));
        let edge = match (self.dark, dark) {
            (false, true) => Some(PowerEdge::Off),
            (true, false) => Some(PowerEdge::On),
            _ => None,
        };
        self.dark = dark;
        edge
    }
}

/// The simulation with its controller as at power-up: built from what `node` (just made from
/// its storage) would boot with, its parameters and nominal model, coil off on the protective
/// bearing; the plant, its state and its clock go on. The caller pairs it with `node` (whose
/// first poll lifts off when `levitate_at_power_up` is set).
pub fn cold_start<S: Storage>(
    mut sim: Simulation<Controller>,
    node: &Node<S>,
) -> Result<Simulation<Controller>, ParamError> {
    *sim.law_mut() = Controller::with_model(&node.boot_params(), &node.boot_model())?.landed();
    Ok(sim)
}

/// Reads and discards what waits on `can` (what arrived while the node was dark never reached
/// it); returns how many frames.
pub fn discard_pending<C: embedded_can::nb::Can>(can: &mut C) -> u64 {
    let mut n = 0;
    // Bounded: a flood cannot keep the loop here.
    while n < 10_000 && can.receive().is_ok() {
        n += 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_edges_and_store_switch_follow_the_schedule() {
        let faults: Vec<Fault> = ["reboot@1s+0.2s", "store-fail@2s+1s"]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        let mut lf = LoopFaults::new(&faults);
        let switch = lf.store_switch();
        assert_eq!(lf.at(0.5), None);
        assert_eq!(lf.at(1.0), Some(PowerEdge::Off));
        assert!(lf.dark());
        assert_eq!(lf.at(1.1), None);
        assert_eq!(lf.at(1.2), Some(PowerEdge::On));
        assert!(!lf.dark() && !switch.failing());
        assert_eq!(lf.at(2.5), None);
        assert!(switch.failing());
        lf.at(3.0);
        assert!(!switch.failing());
    }
}
