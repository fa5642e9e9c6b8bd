//! System identification against the simulated pump with the real node and host-tool's
//! `sysid`, over the in-process bus (virtual time): the fitted model is compared with the
//! simulator plant's own small-signal model at the operating point (`SmallSignal::at`, from
//! its maps, not from a table), at the centre and at ±0.1 mm.

use std::time::Duration;

use controller::link::Link;
use controller::node::{MemStorage, Node};
use controller::{Mode, Params};
use host_tool::client::Client;
use host_tool::commands::sysid::{SysidOptions, SysidReport, sysid};
use proto::NodeId;
use vcan_sim::demo::lockstep::Lockstep;
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::plant::linear::SmallSignal;
use vcan_sim::sim::scenario::Scenario;

/// The rotor levitated at the centre, moved to the case's offset in closed loop and settled,
/// then identified through the node.
fn identify(case: PlantCase, tag: &str) -> (SysidReport, SmallSignal) {
    let mut scenario = Scenario::new(case, Mode::Cdob, 60.0);
    scenario.record_every = 0;
    let mut sim = scenario.build().unwrap();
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
    let node_id = NodeId::DEFAULT;
    let mut link = Link::new();
    // every write is signed: the node holds a key, the client the same
    let key = proto::auth::Key::from_bytes(*b"sysid test key!!");
    let mut node = Node::new(node_id, MemStorage::default());
    node.set_security_key(Some(key.clone()));
    let board = Board::new(sim, node, &mut link);
    let mut client = Client::new(
        Lockstep::new(board, u64::MAX),
        node_id,
        Duration::from_secs(2),
    )
    .with_key(Some(key));
    let output = std::env::temp_dir().join(format!("sysid-{tag}-{}", std::process::id()));
    let opts = SysidOptions {
        from_hz: 10.0,
        to_hz: 2000.0,
        points: 40,
        amplitude_v: 0.02,
        periods: 10,
        min_time_s: 0.2,
        mass_kg: controller::nominal::ROTOR_MASS,
        output: output.clone(),
        status_period: Duration::ZERO,
        progress: false,
    };
    let report = sysid(&mut client, &opts).unwrap();
    let board = &client.bus_mut().board;
    assert_eq!(board.sim.contact().touchdowns, 0, "no touchdown");
    assert!(board.controller().faults().is_empty());
    assert!(
        !board.controller().sysid().phase.running(),
        "the excitation is off at the end"
    );
    for f in &report.files {
        assert!(std::fs::metadata(f).unwrap().len() > 100, "{f}");
    }
    let _ = std::fs::remove_dir_all(&output);
    (report, SmallSignal::at(&case.params(), offset))
}

use vcan_sim::can::pump_loop::Board;

fn check(case: PlantCase) {
    let (report, truth) = identify(case, case.name());
    let m = &report.model;
    let rel = |a: f64, b: f64| (a - b) / b;
    let e_w = rel(m.w_pz, truth.w_pz);
    let e_kiz = rel(m.kiz, truth.kiz);
    let e_kxz = rel(m.kxz, truth.kxz);
    let e_kwz = rel(m.k_wz, truth.k_wz);
    eprintln!(
        "{}: w_pz {:.1} vs {:.1} rad/s ({:+.2} %), Kiz {:.3} vs {:.3} N/A ({:+.2} %), \
         Kxz {:.0} vs {:.0} N/m ({:+.2} %), k_wz {:.4} vs {:.4} ({:+.2} %), back-EMF/L {:.0} vs {:.0}; \
         rms residuals i/u {:.2} %, z/u {:.2} %",
        case.name(),
        m.w_pz,
        truth.w_pz,
        100.0 * e_w,
        m.kiz,
        truth.kiz,
        100.0 * e_kiz,
        m.kxz,
        truth.kxz,
        100.0 * e_kxz,
        m.k_wz,
        truth.k_wz,
        100.0 * e_kwz,
        m.back_emf,
        truth.back_emf,
        100.0 * report.quality.rms_i_u,
        100.0 * report.quality.rms_z_u,
    );
    assert!(e_w.abs() < 0.03, "w_pz off by {:.2} %", 100.0 * e_w);
    assert!(e_kiz.abs() < 0.03, "Kiz off by {:.2} %", 100.0 * e_kiz);
    assert!(e_kxz.abs() < 0.05, "Kxz off by {:.2} %", 100.0 * e_kxz);
}

#[test]
fn identification_recovers_the_centre_plant() {
    check(PlantCase::Centre);
}

#[test]
fn identification_recovers_the_plant_at_minus_100um() {
    check(PlantCase::Minus100um);
}

#[test]
fn identification_recovers_the_plant_at_plus_100um() {
    check(PlantCase::Plus100um);
}
