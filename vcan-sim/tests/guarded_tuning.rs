//! Guarded and transactional tuning against the simulated pump with the real node, over the
//! in-process bus (virtual time): at −0.1 mm with the 0.4 A current stiffness a destabilising
//! change is refused by host-tool's check and by the node's guard, naming that plant; forced
//! under a watch window it is applied, the vibration grows, and the node rolls back by itself
//! before any touchdown; the audit logs (the node's and host-tool's JSON lines) show both.

use std::time::Duration;

use controller::link::Link;
use controller::node::{MemStorage, Node};
use controller::{Mode, Params};
use host_tool::client::Client;
use host_tool::commands::params::Writes;
use host_tool::commands::tune::{TuneOptions, audit, mode, tune};
use host_tool::error::Error;
use proto::catalogue::id;
use proto::tune::Outcome;
use proto::{NodeId, Op, Value};
use vcan_sim::can::pump_loop::{Board, Clock, LoopStats, step_batch};
use vcan_sim::demo::lockstep::Lockstep;
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::sim::scenario::Scenario;

/// The destabilising change: the conventional DOB's fusion (`g_ob = 0`), unstable on the 0.4 A
/// offsets (docs/control.md). No `τ` in the catalogue's range destabilises this design with
/// the shipped `g_ob` (docs/tuning.md shows the radii), so `g_ob` carries the test.
const BAD: &str = "g_ob=0";

/// The simulated pump on `case`, levitated at the centre and moved to the case's offset in
/// closed loop (as the paper's tests), settled, with the real node on the in-process bus and
/// host-tool's client; and the parameters in force.
fn pump_at_offset(case: PlantCase) -> (Client<Lockstep<'static>>, Params) {
    let mut sim = Scenario::new(case, Mode::Cdob, 10.0).build().unwrap();
    // Levitated at the centre, moved to −0.1 mm in closed loop (as the paper's tests), settled.
    let offset = case.offset_m();
    for k in 0..5000u32 {
        if k <= 1500 && k % 10 == 0 {
            let p = Params {
                z_ref: (offset * f64::from(k) / 1500.0) as f32,
                ..*sim.law().params()
            };
            sim.law_mut().apply(&p).unwrap();
        }
        sim.step();
    }
    let before = *sim.law().params();
    assert!((f64::from(before.z_ref) - offset).abs() < 1e-9);
    let node_id = NodeId::DEFAULT;
    // the link outlives the test's pump (leaked: one per pump)
    let link = Box::leak(Box::new(Link::new()));
    let key = proto::auth::Key::from_bytes(*b"guarded test key");
    let mut node = Node::new(node_id, MemStorage::default());
    node.set_security_key(Some(key.clone()));
    let board = Board::new(sim, node, link);
    let client = Client::new(
        Lockstep::new(board, u64::MAX),
        node_id,
        Duration::from_secs(2),
    )
    .with_key(Some(key));
    (client, before)
}

#[test]
fn a_destabilising_change_is_refused_then_forced_and_rolled_back_before_touchdown() {
    let (mut client, before) = pump_at_offset(PlantCase::Minus100um04A);
    let log = std::env::temp_dir().join(format!("guarded-tuning-{}.jsonl", std::process::id()));
    let _ = std::fs::remove_file(&log);
    let opts = |force: bool, watch_s: f64| TuneOptions {
        writes: Writes::parse(&[BAD.to_owned()]).unwrap(),
        watch_s,
        force,
        audit_log: Some(log.clone()),
    };

    // host-tool's fuller check refuses, naming the plant and the margin.
    let e = tune(&mut client, &opts(false, 2.0)).unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(matches!(e, Error::Unstable { .. }), "{text}");
    assert!(text.contains("host-tool's check"), "{text}");
    assert!(text.contains("plant minus100um_0.4A"), "{text}");
    assert!(text.contains("margin -"), "{text}");

    // The node's own guard refuses the same change sent as a plain write.
    let e = client
        .request(
            Op::Set {
                id: id::G_OB,
                raw: Value::F32(0.0).to_raw(),
            },
            "set g_ob",
        )
        .unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(text.contains("node 128's guard"), "{text}");
    assert!(text.contains("unstable on plant minus100um_0.4A"), "{text}");
    assert_eq!(client.bus_mut().board.controller().params(), &before);

    // Forced under a 2 s watch: applied, the rotor starts to shake, the node restores the set
    // before by itself.
    let t_forced = client.bus_mut().board.sim.time();
    let e = tune(&mut client, &opts(true, 2.0)).unwrap_err();
    let text = e.to_string();
    let Error::RolledBack { after_ms, .. } = e else {
        panic!("{text}")
    };
    assert!(text.contains("vibration"), "{text}");
    assert!(after_ms < 500, "rolled back after {after_ms} ms: {text}");
    let board = &client.bus_mut().board;
    assert_eq!(board.sim.contact().touchdowns, 0, "no touchdown");
    assert_eq!(
        board.controller().params(),
        &before,
        "the set before is back"
    );
    assert!(board.controller().faults().is_empty());
    // The vibration grew while g_ob = 0 ran (the fusion's step at the offset and the unstable
    // mode), and dies down once the set before is back: 0.5 s more of the loop and its node.
    let ls = client.bus_mut();
    let mut stats = LoopStats::default();
    step_batch(
        &mut ls.board,
        &mut ls.node_end,
        5000,
        1,
        Clock::Simulated,
        &mut stats,
    )
    .unwrap();
    let board = &ls.board;
    assert_eq!(
        board.sim.contact().touchdowns,
        0,
        "no touchdown after the rollback either"
    );
    let t_end = board.sim.time();

    // The node's audit log: the guard's refusals and the rollback.
    let report = audit(&mut client).unwrap();
    // When the node was asked to commit and when it rolled back: its clock is the simulator's
    // step count (the staging before the commit takes virtual time of its own).
    let rolled = &report.records[0];
    let (t_commit, t_back) = (rolled.at_s, rolled.decided_s);
    assert!(((rolled.decided_s - rolled.at_s) * 1e3 - f64::from(after_ms)).abs() < 0.5);
    assert!(t_commit >= t_forced);
    let rec = client.bus_mut().board.sim.recorder();
    let quiet_um = rec.z_pp(t_forced - 0.1, t_forced) * 1e6;
    let shaking_um = rec.z_pp(t_commit, t_back) * 1e6;
    let ringing_um = rec.z_pp(t_back, t_back + 0.05) * 1e6;
    let settled_um = rec.z_pp(t_end - 0.1, t_end) * 1e6;
    eprintln!(
        "z p-p {quiet_um:.2} um in the 0.1 s before, {shaking_um:.2} um in the {after_ms} ms \
         under g_ob = 0, {ringing_um:.2} um in the 50 ms after the rollback, {settled_um:.2} um \
         in the last 0.1 s ({:.2} s after the rollback): {text}",
        t_end - t_back
    );
    // The simulator's own record agrees with the node's windows (which saw more than 2x).
    assert!(shaking_um > 1.5 * quiet_um, "the vibration grew");
    assert!(
        settled_um < 1.5 * quiet_um,
        "and died down after the rollback"
    );

    let outcomes: Vec<&str> = report.records.iter().map(|r| r.outcome).collect();
    assert_eq!(
        outcomes,
        [Outcome::RolledBackVibration.name(), Outcome::Refused.name()],
        "{report:?}"
    );
    assert!(rolled.ratio > 2.0, "{rolled:?}");
    assert_eq!(rolled.changes, ["g_ob = 0"]);
    assert!(rolled.verdict.contains("minus100um_0.4A"), "{rolled:?}");

    // host-tool's local log: one JSON line per attempt.
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let outcomes: Vec<&str> = lines
        .iter()
        .map(|l| l["outcome"].as_str().unwrap())
        .collect();
    assert_eq!(outcomes, ["refused_by_host_check", "rolled_back_vibration"]);
    let _ = std::fs::remove_file(&log);
}

/// A switch to the conventional DOB is judged where the rotor is: at the centre it is
/// applied; at −0.1 mm on the 0.4 A plant host-tool's check and the node's guard refuse it
/// naming `minus100um_0.4A`, and forced under a watch the node takes it back before any
/// touchdown; the audit log shows the refusal and the rollback.
#[test]
fn a_switch_to_dob_is_judged_where_the_rotor_is() {
    let opts = |force: bool, watch_s: f64, log: &std::path::Path| TuneOptions {
        writes: Writes::one("mode", "dob").unwrap(),
        watch_s,
        force,
        audit_log: Some(log.to_owned()),
    };
    let log = std::env::temp_dir().join(format!("guarded-mode-{}.jsonl", std::process::id()));
    let _ = std::fs::remove_file(&log);

    let (mut client, _) = pump_at_offset(PlantCase::Centre04A);
    // one SetMode, judged by host-tool and by the node on the centre plants
    let r = mode(&mut client, Mode::Dob, &opts(false, 0.0, &log)).unwrap();
    assert_eq!(r.outcome, "applied");
    assert!(r.node_verdict.contains("stable on plant"), "{r:?}");
    assert_eq!(client.bus_mut().board.controller().params().mode, Mode::Dob);

    let (mut client, before) = pump_at_offset(PlantCase::Minus100um04A);
    let e = mode(&mut client, Mode::Dob, &opts(false, 0.0, &log)).unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(matches!(e, Error::Unstable { .. }), "{text}");
    assert!(text.contains("host-tool's check"), "{text}");
    assert!(text.contains("plant minus100um_0.4A"), "{text}");
    let e = client
        .request(Op::SetMode(Mode::Dob), "mode dob")
        .unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    assert!(text.contains("node 128's guard"), "{text}");
    assert!(text.contains("unstable on plant minus100um_0.4A"), "{text}");
    assert_eq!(client.bus_mut().board.controller().params(), &before);

    let e = mode(&mut client, Mode::Dob, &opts(true, 2.0, &log)).unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    let Error::RolledBack { after_ms, .. } = e else {
        panic!("{text}")
    };
    assert!(after_ms < 500, "rolled back after {after_ms} ms: {text}");
    let board = &client.bus_mut().board;
    assert_eq!(board.sim.contact().touchdowns, 0, "no touchdown");
    assert_eq!(board.controller().params(), &before, "CDOB is back");
    let report = audit(&mut client).unwrap();
    let outcomes: Vec<&str> = report.records.iter().map(|r| r.outcome).collect();
    assert_eq!(
        outcomes,
        [Outcome::RolledBackVibration.name(), Outcome::Refused.name()],
        "{report:?}"
    );
    let rolled = &report.records[0];
    let rec = client.bus_mut().board.sim.recorder();
    eprintln!(
        "z p-p {:.2} um in the 0.1 s before, {:.2} um in the {after_ms} ms under DOB, {:.2} um \
         in the 50 ms after the rollback; ratio {:.2}",
        rec.z_pp(rolled.at_s - 0.1, rolled.at_s) * 1e6,
        rec.z_pp(rolled.at_s, rolled.decided_s) * 1e6,
        rec.z_pp(rolled.decided_s, rolled.decided_s + 0.05) * 1e6,
        rolled.ratio
    );
    assert_eq!(report.records[0].changes, ["mode = dob"]);
    let lines = std::fs::read_to_string(&log).unwrap();
    let outcomes: Vec<&str> = lines
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            match v["outcome"].as_str().unwrap() {
                "applied" => "applied",
                "refused_by_host_check" => "refused_by_host_check",
                "rolled_back_vibration" => "rolled_back_vibration",
                other => panic!("{other}"),
            }
        })
        .collect();
    assert_eq!(
        outcomes,
        ["applied", "refused_by_host_check", "rolled_back_vibration"]
    );
    let _ = std::fs::remove_file(&log);
}
