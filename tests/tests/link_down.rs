//! The CAN link going down under a levitating node (a cable pulled, a controller reset, here
//! `ip link set down` on the vcan interface): the control loop keeps running and the rotor
//! stays up; when the link returns, the node is heard and answers again with its parameters
//! as they were. Needs `CAP_NET_ADMIN` (root in the VM).

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::Duration;

use common::{HEARTBEAT_ID, Sim, get_number, next_frame, scratch, socket};
use vcan_tests::{DEFAULT_TIMEOUT, run_ok, vcan};

fn set_link(iface: &str, state: &str) {
    run_ok(
        Command::new("ip").args(["link", "set", "dev", iface, state]),
        DEFAULT_TIMEOUT,
    );
}

#[test]
fn node_rides_through_the_link_going_down_and_answers_when_it_returns() {
    let iface = vcan("amb-linkdown");
    let dir = scratch("linkdown");
    let mut sim = Sim::start(iface.name(), &dir, 600.0, &[]);
    let g_before = get_number(iface.name(), "g_ob");

    set_link(iface.name(), "down");
    std::thread::sleep(Duration::from_secs(2)); // every transmit fails meanwhile
    if let Some(status) = sim.proc.try_status() {
        panic!(
            "vcan-sim ended ({status}) while the link was down: {}",
            common::stderr_of(&sim)
        );
    }
    set_link(iface.name(), "up");

    let watch = socket(iface.name());
    assert!(
        next_frame(&watch, HEARTBEAT_ID, Duration::from_secs(10)).is_some(),
        "heartbeats again once the link is up"
    );
    assert_eq!(
        get_number(iface.name(), "g_ob"),
        g_before,
        "the node answers, its parameters as they were"
    );

    let summary = sim.stop(Duration::from_secs(60));
    assert_eq!(summary["touchdowns"], 0, "{summary}");
    let sim_s = summary["sim_s"].as_f64().unwrap();
    assert!(
        sim_s >= 2.0,
        "the loop ran through the 2 s without a link: {summary}"
    );
    let z = summary["max_abs_z_m"].as_f64().unwrap();
    assert!(
        z < 10e-6,
        "the rotor stayed levitated: max |z| {z} m; {summary}"
    );
}
