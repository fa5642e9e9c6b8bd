//! Injected faults on the simulated pump, in-process and in virtual time: each fault's
//! reaction as `docs/faults.md` writes it down (`cargo test -p vcan-sim --test faults --
//! --nocapture` prints the figures quoted there).

use std::time::Duration;

use controller::node::MemStorage;
use controller::{BearingState, Mode};
use host_tool::client::{Answer, Client};
use proto::catalogue::id;
use proto::messages::Op;
use proto::{NodeId, Value};
use vcan_sim::can::faulty_pump::FaultyPump;
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::sim::Start;
use vcan_sim::sim::faults::{Fault, Injector};
use vcan_sim::sim::scenario::Scenario;

/// Lift-off to levitating after a cold start, as stated in docs/faults.md (measured 0.157 s).
const RELEVITATE_WITHIN_S: f64 = 0.25;

fn faults(specs: &[&str]) -> Vec<Fault> {
    specs.iter().map(|s| s.parse().unwrap()).collect()
}

/// A pump at power-up (landed at -0.3 mm; the node lifts it off) with `specs` injected.
fn pump(specs: &[&str]) -> FaultyPump {
    let f = faults(specs);
    let mut s = Scenario::new(PlantCase::Centre, Mode::Cdob, f64::INFINITY);
    s.ramp_s = 0.0;
    s.start = Start::LandedMinus;
    s.record_every = 0;
    let mut sim = s.build().unwrap();
    sim.set_injector(Injector::new(&f, 1, sim.plant().params()));
    FaultyPump::new(sim, MemStorage::default(), NodeId::DEFAULT, &f, 1)
}

fn host(p: FaultyPump) -> Client<FaultyPump> {
    Client::new(p, NodeId::DEFAULT, Duration::from_millis(50))
}

fn set_f32(c: &mut Client<FaultyPump>, key: proto::ParamId, v: f32) {
    let raw = Value::F32(v).to_raw();
    let a = c.request(Op::Set { id: key, raw }, "set").expect("set");
    assert!(matches!(a, Answer::Value { .. }), "{a:?}");
}

#[test]
fn a_reboot_while_levitating_drops_the_rotor_then_lifts_off_with_the_stored_set() {
    let mut c = host(pump(&["reboot@1.5s+0.1s"]));
    c.bus_mut().run_until(0.5);
    assert_eq!(
        c.bus_mut().board().controller().bearing_state(),
        BearingState::Levitating
    );
    // A tuned set, saved; then one more change that is not saved (lost in the reboot).
    set_f32(&mut c, id::G_OB, 0.4);
    c.request(Op::Save, "save").expect("save");
    set_f32(&mut c, id::TAU_A, 0.0004);
    let p = c.bus_mut();
    p.run_until(1.5);
    assert_eq!(p.board().controller().params().g_ob, 0.4);
    let before = p.stats.contact_steps;
    p.run_until(1.6);
    // Dark: coil off, the rotor on the protective bearing on the side it fell to.
    assert_eq!(p.power.cuts, 1);
    let fell = p.stats.contact_steps;
    assert!(fell[0] > before[0] + 100, "landed on -0.3 mm: {fell:?}");
    p.run_until(2.5);
    let after = p.stats.contact_steps;
    let relevitated = p.power.relevitated_after_s.expect("levitating again");
    println!(
        "reboot: power back at {:.3} s, levitating again {:.3} s later; contact steps -z/+z {before:?} -> {fell:?} -> {after:?}",
        p.power.back_at_s.unwrap(),
        relevitated
    );
    assert!(relevitated <= RELEVITATE_WITHIN_S, "{relevitated} s");
    assert_eq!(after[1], before[1], "never touched the other side");
    let ctl = p.board().controller();
    assert_eq!(ctl.bearing_state(), BearingState::Levitating);
    assert!(ctl.faults().is_empty(), "{:?}", ctl.faults());
    // The stored set is back, the unsaved change gone; the rotor at its setpoint.
    assert_eq!(ctl.params().g_ob, 0.4);
    assert_eq!(
        ctl.params().tau_a,
        Scenario::new(PlantCase::Centre, Mode::Cdob, 1.0)
            .params
            .tau_a
    );
    assert!(p.board().sim.plant().state().z.abs() < 10e-6);
}
