//! What the in-process node tests share: a rotor levitated at an operating point beside its
//! node and host-tool's client (signed writes), and running the loop on.

use std::time::Duration;

use controller::link::Link;
use controller::node::{MemStorage, Node};
use controller::{Controller, Params};
use host_tool::client::Client;
use proto::NodeId;
use vcan_sim::can::pump_loop::{Board, Clock, LoopStats, step_batch};
use vcan_sim::demo::lockstep::Lockstep;
use vcan_sim::sim::Simulation;

/// `sim`'s rotor (levitated at the centre) moved to `offset_m` in closed loop over 0.15 s
/// and settled to 0.5 s, then split beside a node holding `key` and host-tool's client
/// signing with it.
pub fn levitated_at(
    mut sim: Simulation<Controller>,
    offset_m: f64,
    key: [u8; 16],
) -> Client<Lockstep<'static>> {
    for k in 0..5000u32 {
        if k <= 1500 && k % 10 == 0 {
            let p = Params {
                z_ref: (offset_m * f64::from(k) / 1500.0) as f32,
                ..*sim.law().params()
            };
            sim.law_mut().apply(&p).unwrap();
        }
        sim.step();
    }
    let node_id = NodeId::DEFAULT;
    let key = proto::auth::Key::from_bytes(key);
    let mut node = Node::new(node_id, MemStorage::default());
    node.set_security_key(Some(key.clone()));
    let link: &'static mut Link = Box::leak(Box::new(Link::new()));
    let board = Board::new(sim, node, link);
    Client::new(
        Lockstep::new(board, u64::MAX),
        node_id,
        Duration::from_secs(2),
    )
    .with_key(Some(key))
}

/// Runs the loop and its node `steps` more steps (one poll per step).
pub fn run(client: &mut Client<Lockstep<'static>>, steps: u32) {
    let ls = client.bus_mut();
    let mut stats = LoopStats::default();
    step_batch(
        &mut ls.board,
        &mut ls.node_end,
        steps,
        1,
        Clock::Simulated,
        &mut stats,
    )
    .unwrap();
}
