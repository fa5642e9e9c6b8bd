//! Injected faults on the simulated pump, in-process and in virtual time: each fault's
//! reaction as `docs/faults.md` writes it down (`cargo test -p vcan-sim --test faults --
//! --nocapture` prints the figures quoted there).

use std::time::Duration;

use controller::node::MemStorage;
use controller::node::recovery::{MAX_RELIFTS, RELIFT_DELAY_US};
use controller::{BearingState, Faults, Mode};
use host_tool::client::{Answer, Client};
use proto::catalogue::id;
use proto::messages::Op;
use proto::{NodeId, Value};
use socketcan::EmbeddedFrame;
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
    FaultyPump::new(sim, MemStorage::default(), NodeId::DEFAULT, key(), &f, 1)
}

fn host(p: FaultyPump) -> Client<FaultyPump> {
    Client::new(p, NodeId::DEFAULT, Duration::from_millis(50)).with_key(Some(key()))
}

/// The simulated node's key, which the test's host signs with.
fn key() -> proto::auth::Key {
    proto::auth::Key::from_bytes(*b"faults test key!")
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

/// What a run with a fault at 1 s did, sampled every step.
#[derive(Debug, Default)]
struct Trace {
    /// First time the coil went off after the fault (landed), and on which side (-1/+1).
    landed: Option<(f64, usize)>,
    /// First lift-off start after that landing.
    lift_off: Option<f64>,
    /// First time levitating after that lift-off.
    relevitated: Option<f64>,
    /// Contact steps per side at the landing, and at the end.
    contact_at_landing: [u64; 2],
    /// Largest |z| while levitating after the fault, m.
    max_abs_z: f64,
    /// Faults latched at the landing.
    faults_at_landing: Faults,
}

/// Runs `p` from its state to `t_end`, tracing the reaction to a fault injected at `t_fault`.
fn trace(p: &mut FaultyPump, t_fault: f64, t_end: f64) -> Trace {
    p.run_until(t_fault);
    assert_eq!(
        p.board().controller().bearing_state(),
        BearingState::Levitating,
        "levitating before the fault"
    );
    let mut tr = Trace::default();
    while p.time() < t_end {
        p.step();
        let (ctl, z) = (p.board().controller(), p.board().sim.plant().state().z);
        match ctl.bearing_state() {
            BearingState::Landed if tr.landed.is_none() => {
                tr.landed = Some((p.time(), usize::from(z > 0.0)));
                tr.contact_at_landing = p.stats.contact_steps;
                tr.faults_at_landing = ctl.faults();
            }
            BearingState::LiftOff if tr.landed.is_some() && tr.lift_off.is_none() => {
                tr.lift_off = Some(p.time());
            }
            BearingState::Levitating => {
                if tr.lift_off.is_some() && tr.relevitated.is_none() {
                    tr.relevitated = Some(p.time());
                }
                tr.max_abs_z = tr.max_abs_z.max(z.abs());
            }
            _ => {}
        }
    }
    tr
}

/// A touchdown (the rotor held on the protective bearing, or the coil switched off by a
/// fault): landed, lifted off again after the re-lift delay, levitating within the stated
/// time without touching the other side, no fault left, at the setpoint.
fn assert_relifted(spec: &str, p: &FaultyPump, tr: &Trace) {
    let (t_land, side) = tr
        .landed
        .unwrap_or_else(|| panic!("{spec}: never landed: {tr:?}"));
    let t_lift = tr.lift_off.expect("lifted off again");
    let t_lev = tr.relevitated.expect("levitating again");
    let end = p.stats.contact_steps;
    println!(
        "{spec}: landed at {t_land:.4} s on the {} side with {:?}, lift-off at {t_lift:.4} s, \
         levitating at {t_lev:.4} s ({:.3} s after the lift-off began); contact steps -z/+z \
         {:?} -> {end:?}",
        ["-z", "+z"][side],
        tr.faults_at_landing,
        t_lev - t_lift,
        tr.contact_at_landing
    );
    let delay = RELIFT_DELAY_US as f64 * 1e-6;
    assert!(
        t_lift - t_land >= delay - 1e-3,
        "{spec}: waited {} s",
        t_lift - t_land
    );
    assert!(
        t_lift - t_land <= delay + 0.01,
        "{spec}: waited {} s",
        t_lift - t_land
    );
    assert!(
        t_lev - t_lift <= RELEVITATE_WITHIN_S,
        "{spec}: {} s",
        t_lev - t_lift
    );
    assert_eq!(
        end[1 - side],
        tr.contact_at_landing[1 - side],
        "{spec}: touched the other side after the landing"
    );
    let ctl = p.board().controller();
    assert_eq!(ctl.bearing_state(), BearingState::Levitating, "{spec}");
    assert!(ctl.faults().is_empty(), "{spec}: {:?}", ctl.faults());
    assert!(p.board().sim.plant().state().z.abs() < 10e-6, "{spec}");
    assert_eq!(p.board().node.relifts(), 1, "{spec}");
}

#[test]
fn after_a_touchdown_the_rotor_lifts_off_again_without_touching_the_other_side() {
    // The amplifier at either rail for 20 ms throws the rotor onto that side's bearing, the
    // coil's current sensor reading out of range with it: the law cannot lift it from there, it
    // lands and lifts off again.
    for spec in ["amp-limit@1s+20ms:+", "amp-limit@1s+20ms:-"] {
        let mut p = pump(&[spec]);
        let tr = trace(&mut p, 1.0, 3.0);
        assert!(
            tr.faults_at_landing.contains(Faults::CLEARANCE),
            "{spec}: {tr:?}"
        );
        assert_relifted(spec, &p, &tr);
    }
}

#[test]
fn after_a_stuck_reading_or_a_noise_burst_the_law_lifts_the_rotor_off_the_bearing_by_itself() {
    // A displacement reading stuck for 0.3 s lets the rotor drift onto a bearing unseen (the
    // controller sees the stuck value, so its 20 ms on-the-bearing rule cannot fire); a 30 um
    // rms noise burst for 0.2 s throws it onto the bearings. When the reading is good again
    // the law lifts it straight off: on the flux-map plant the current stiffness near the
    // bearing at a few tenths of an ampere is about 50 N/A (docs/plant.md; the tabulated maps
    // extrapolated it to 16 N/A, and the rotor stayed there until it was landed). CLEARANCE
    // stays latched for a host to read and clear.
    for spec in ["sensor-stuck@1s+0.3s", "sensor-noise@1s+0.2s:30um"] {
        let mut p = pump(&[spec]);
        p.run_until(1.0);
        let before = p.stats.contact_steps;
        let tr = trace(&mut p, 1.0, 3.0);
        let after = p.stats.contact_steps;
        let contact = [after[0] - before[0], after[1] - before[1]];
        println!(
            "{spec}: contact steps -z/+z after the fault {contact:?}, largest |z| {:.1} um",
            tr.max_abs_z * 1e6
        );
        assert!(tr.landed.is_none(), "{spec}: {tr:?}");
        assert!(
            contact.iter().any(|&n| n > 10),
            "{spec}: on the bearing: {contact:?}"
        );
        let ctl = p.board().controller();
        assert_eq!(ctl.bearing_state(), BearingState::Levitating, "{spec}");
        assert!(
            ctl.faults().contains(Faults::CLEARANCE),
            "{spec}: {:?}",
            ctl.faults()
        );
        assert!(p.board().sim.plant().state().z.abs() < 10e-6, "{spec}");
        assert_eq!(p.board().node.relifts(), 0, "{spec}");
    }
}

#[test]
fn a_displacement_sensor_wire_break_lands_the_rotor_which_lifts_off_when_the_reading_returns() {
    let spec = "sensor-open@1s+0.1s";
    let mut p = pump(&[spec]);
    let tr = trace(&mut p, 1.0, 2.5);
    let (t_land, _) = tr.landed.expect("landed");
    // The last command is held for 1 ms (SENSOR_HOLD_SAMPLES), then the coil is off.
    assert!(
        t_land - 1.0 <= 1.5e-3,
        "coil off {} s after the break",
        t_land - 1.0
    );
    assert!(
        tr.faults_at_landing.contains(Faults::SENSOR_RANGE),
        "{tr:?}"
    );
    assert_relifted(spec, &p, &tr);
}

#[test]
fn a_reading_that_does_not_come_back_is_tried_three_times_then_left_landed() {
    let mut p = pump(&["sensor-open@1s+10s"]);
    p.run_until(1.0 + f64::from(MAX_RELIFTS + 2) * (RELIFT_DELAY_US as f64 * 1e-6 + 0.05));
    let ctl = p.board().controller();
    assert_eq!(p.board().node.relifts(), u32::from(MAX_RELIFTS));
    assert_eq!(ctl.bearing_state(), BearingState::Landed);
    assert!(
        ctl.faults().contains(Faults::SENSOR_RANGE),
        "{:?}",
        ctl.faults()
    );
}

#[test]
fn a_landing_the_host_asked_for_is_not_undone() {
    let mut c = host(pump(&["amp-limit@2s+20ms"]));
    c.bus_mut().run_until(0.5);
    c.request(Op::Land, "land").expect("land");
    c.bus_mut().run_until(3.0);
    let p = c.bus_mut();
    assert_eq!(p.board().controller().bearing_state(), BearingState::Landed);
    assert_eq!(p.board().node.relifts(), 0);
    // A fault came meanwhile (the amplifier's rail while landed): the host clears it and
    // enables, which hands unrequested landings back to the node.
    assert!(!c.bus_mut().board().controller().faults().is_empty());
    c.request(Op::ClearFaults, "clear faults").expect("clear");
    c.request(Op::Enable, "enable").expect("enable");
    let tr = trace(c.bus_mut(), 3.5, 5.5);
    assert!(tr.landed.is_none() && tr.max_abs_z < 10e-6, "{tr:?}");
}

#[test]
fn a_failed_current_sensor_leaves_the_rotor_levitating_on_dob_b() {
    let mut p = pump(&["current-sensor@1s+0.5s"]);
    let before = {
        p.run_until(1.0);
        p.stats.contact_steps
    };
    let tr = trace(&mut p, 1.0, 2.0);
    println!("current-sensor: largest |z| {:.1} um", tr.max_abs_z * 1e6);
    assert!(tr.landed.is_none(), "{tr:?}");
    assert!(tr.max_abs_z < 15e-6, "{tr:?}");
    assert_eq!(p.stats.contact_steps, before, "no contact");
    let ctl = p.board().controller();
    assert!(ctl.faults().contains(Faults::CURRENT_SENSOR), "latched");
    // DOB A is ignored: the compensation is DOB B's estimate alone.
    let s = ctl.sample();
    assert!(
        (s.comp - s.d2).abs() < 1e-6 && (s.d1 - s.d2).abs() > 1e-3,
        "{s:?}"
    );
}

#[test]
fn with_frame_loss_the_host_retries_and_counts_what_it_resent() {
    let mut c = host(pump(&["frame-loss@0:20%"])).with_retries(6);
    c.bus_mut().run_until(0.5);
    for _ in 0..50 {
        let a = c
            .request(Op::Get { id: id::G_OB }, "get g_ob")
            .expect("answered");
        assert!(matches!(a, Answer::Value { .. }), "{a:?}");
    }
    let stats = c.bus_mut().bus_stats();
    println!("frame loss 20 %: {} requests resent, {stats:?}", c.resent());
    assert!(c.resent() > 0, "a loss was noticed and resent");
    assert!(stats.rx_lost > 0 && stats.tx_lost > 0, "{stats:?}");
    let p = c.bus_mut();
    assert_eq!(
        p.board().controller().bearing_state(),
        BearingState::Levitating
    );
}

#[test]
fn delayed_frames_are_answered_late_and_the_loop_does_not_wait() {
    let mut c = Client::new(
        pump(&["delay@0:30ms"]),
        NodeId::DEFAULT,
        Duration::from_millis(200),
    )
    .with_key(Some(key()));
    c.bus_mut().run_until(0.5);
    let t0 = c.bus_mut().time();
    c.request(Op::Get { id: id::G_OB }, "get g_ob")
        .expect("answered");
    let rtt = c.bus_mut().time() - t0;
    println!(
        "delay 30 ms each way: answer after {:.1} ms simulated",
        rtt * 1e3
    );
    assert!((0.06..0.07).contains(&rtt), "{rtt}");
    assert_eq!(c.resent(), 0, "within the host's timeout: nothing resent");
    let p = c.bus_mut();
    p.run_until(1.0);
    assert_eq!(
        p.board().controller().bearing_state(),
        BearingState::Levitating
    );
    assert!(p.board().sim.plant().state().z.abs() < 10e-6);
}

#[test]
fn a_failing_flash_refuses_the_save_and_keeps_the_stored_set() {
    let mut c = host(pump(&["store-fail@0.6s+0.6s", "reboot@2s"]));
    c.bus_mut().run_until(0.5);
    set_f32(&mut c, id::G_OB, 0.4);
    c.bus_mut().run_until(0.7);
    let e = c.request(Op::Save, "save").expect_err("refused");
    assert!(e.to_string().contains("storage"), "{e}");
    assert!(c.bus_mut().board().node.storage().refused() > 0);
    // A write that needs a new freshness block stored is refused too (it could not be told
    // from a replay after a restart); this one is inside the block reserved at 0.5 s.
    set_f32(&mut c, id::G_OB, 0.45);
    c.bus_mut().run_until(1.3);
    set_f32(&mut c, id::G_OB, 0.5);
    c.request(Op::Save, "save").expect("the flash works again");
    c.bus_mut().run_until(2.5);
    // After the reboot: the set saved once the flash worked, not the refused one.
    let ctl = c.bus_mut().board().controller();
    assert_eq!(ctl.params().g_ob, 0.5);
    assert_eq!(ctl.bearing_state(), BearingState::Levitating);
}

#[test]
fn a_bus_off_silences_the_node_and_recovers_while_the_loop_levitates() {
    let mut p = pump(&["bus-off@1s+0.3s"]);
    p.run_until(0.9);
    let heartbeat = proto::ids::heartbeat_id(NodeId::DEFAULT);
    let mut beats = Vec::new();
    while p.time() < 2.0 {
        p.step();
        while let Some(f) = p.host_endpoint().try_receive() {
            if f.id() == embedded_can::Id::Extended(heartbeat) {
                beats.push(p.time());
            }
        }
    }
    let longest_gap = beats.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let stats = p.bus_stats();
    println!("bus-off 0.3 s: longest heartbeat gap {longest_gap:.3} s, {stats:?}");
    assert!(longest_gap >= 0.3, "{beats:?}");
    assert!(
        beats.iter().any(|&t| t > 1.3),
        "heartbeats after the recovery"
    );
    assert_eq!(stats.bus_off_events, 1);
    assert!(stats.bus_off_refused > 0);
    let ctl = p.board().controller();
    assert_eq!(ctl.bearing_state(), BearingState::Levitating);
    assert!(ctl.faults().is_empty());
    assert!(p.board().sim.plant().state().z.abs() < 10e-6);
}
