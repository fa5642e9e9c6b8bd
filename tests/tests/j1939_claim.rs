//! J1939 address claiming of the node over real vcan against `vcan-sim run`, with `cansend`
//! as the other ECU: the claim at power-up carries the documented NAME, a Request for PGN
//! 60928 is answered with it, and a second ECU with a lower NAME claiming the same address
//! makes the pump send Cannot Claim Address and fall silent, while it keeps levitating.
//!
//! The ids and the NAME are written out from `docs/diagnostics.md`, not taken from the code.

#[path = "host_tool_common/mod.rs"]
mod common;

use std::process::Command;
use std::time::Duration;

use common::{HEARTBEAT_ID, Sim, next_frame, scratch, socket_for};
use vcan_tests::{DEFAULT_TIMEOUT, run_ok, vcan};

const CLAIM_ID: u32 = 0x18EE_FF80;
const CANNOT_CLAIM_ID: u32 = 0x18EE_FFFE;
/// DM1, once a second while the address is held (docs/diagnostics.md).
const DM1_ID: u32 = 0x18FE_CA80;
/// The NAME of node 0x80, little-endian (docs/diagnostics.md).
const NAME: [u8; 8] = [0x80, 0x00, 0x00, 0x00, 0x00, 0x82, 0x00, 0x00];

#[test]
fn claim_request_and_yielding_to_a_lower_name() {
    let iface = vcan("amb-j1939");
    let dir = scratch("j1939");
    let claims = socket_for(iface.name(), CLAIM_ID);
    let cannot = socket_for(iface.name(), CANNOT_CLAIM_ID);
    let sim = Sim::start(iface.name(), &dir, 600.0, &[]);
    let cansend = |frame: &str| {
        run_ok(
            Command::new("cansend").args([iface.name(), frame]),
            DEFAULT_TIMEOUT,
        )
    };
    let claim = next_frame(&claims, CLAIM_ID, DEFAULT_TIMEOUT).expect("a claim at power-up");
    assert_eq!(claim, NAME);
    let dm1 = socket_for(iface.name(), DM1_ID);
    assert!(
        next_frame(&dm1, DM1_ID, Duration::from_secs(3)).is_some(),
        "DM1 while the address is held"
    );
    // A global Request for PGN 60928 from the tool address 0xF9.
    cansend("18EAFFF9#00EE00");
    let again = next_frame(&claims, CLAIM_ID, DEFAULT_TIMEOUT).expect("the claim again");
    assert_eq!(again, NAME);
    // Another ECU claims 0x80 with a lower NAME (1): the pump yields.
    cansend("18EEFF80#0100000000000000");
    let yielded = next_frame(&cannot, CANNOT_CLAIM_ID, DEFAULT_TIMEOUT).expect("Cannot Claim");
    assert_eq!(yielded, NAME);
    let heartbeats = socket_for(iface.name(), HEARTBEAT_ID);
    let dm1 = socket_for(iface.name(), DM1_ID);
    assert_eq!(
        next_frame(&heartbeats, HEARTBEAT_ID, Duration::from_secs(2)),
        None,
        "no heartbeat from a lost address"
    );
    assert_eq!(
        next_frame(&dm1, DM1_ID, Duration::from_millis(1500)),
        None,
        "no DM1 from a lost address"
    );
    let summary = sim.stop(DEFAULT_TIMEOUT);
    assert_eq!(summary["bearing_state"], "levitating", "{summary}");
    assert_eq!(summary["touchdowns"], 0, "{summary}");
    let z = summary["final_z_m"].as_f64().unwrap();
    assert!(z.abs() < 10e-6, "the rotor within 10 um: {z}");
}
