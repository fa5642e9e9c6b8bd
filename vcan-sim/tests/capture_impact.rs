//! Full-rate capture of a droplet impact over the in-process bus: `host-tool capture`'s code
//! arms the real node's ring on |d̂|, the simulated pump takes one droplet, and the capture read
//! back over ISO-TP has its pre-trigger part, matches the simulator's own record step for step
//! (within half a code of the capture), and plots.

use std::time::Duration;

use controller::Mode;
use controller::link::Link;
use controller::node::{MemStorage, Node};
use host_tool::client::Client;
use host_tool::commands::capture::{self, CaptureOptions, Captured};
use proto::NodeId;
use proto::capture::{CaptureStatus, Signal};
use vcan_sim::can::pump_loop::Board;
use vcan_sim::demo::lockstep::Lockstep;
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::sim::disturbance::{
    Disturbances, ImpactSpec, ImpactTrain, Injection, Signal as Dist,
};
use vcan_sim::sim::recorder::Record;
use vcan_sim::sim::scenario::Scenario;

/// The droplet: one half-sine force pulse (ImpactSpec's 1.5 ms) at this time, s.
const IMPACT_AT_S: f64 = 0.3;
/// Its peak, N.
const PEAK_N: f64 = 10.0;
/// The trigger level on |d̂|, V.
const LEVEL_V: &str = "0.03";

fn run_capture() -> (Captured, Vec<Record>) {
    let train = ImpactTrain::from_pulses(ImpactSpec::default(), vec![(IMPACT_AT_S, PEAK_N)]);
    let scenario = Scenario {
        disturbances: Disturbances::single(Injection::RotorForce, Dist::Impacts(train)),
        ..Scenario::new(PlantCase::Centre, Mode::Cdob, 1.0)
    };
    let key = proto::auth::Key::from_bytes(*b"capture test key");
    let mut node = Node::new(NodeId::DEFAULT, MemStorage::default());
    node.set_security_key(Some(key.clone()));
    let mut link = Link::new();
    let board = Board::new(scenario.build().unwrap(), node, &mut link);
    let bus = Lockstep::new(board, 10_000);
    let mut client = Client::new(bus, NodeId::DEFAULT, Duration::from_secs(2)).with_key(Some(key));
    let opts = CaptureOptions {
        trigger: capture::parse_trigger(&format!("d_hat>{LEVEL_V}")).unwrap(),
        pre_percent: capture::parse_pre("20%").unwrap(),
        output: "unused.csv".into(),
        force: true,
        wait: Duration::from_secs(20),
        status_period: Duration::ZERO,
        progress: false,
    };
    let cap = capture::capture(&mut client, &opts).unwrap();
    let records = client
        .bus_mut()
        .board
        .sim
        .take_recorder()
        .records()
        .to_vec();
    (cap, records)
}

fn signal_of(r: &Record, s: Signal) -> f64 {
    match s {
        Signal::Z => r.z_meas,
        Signal::I => r.i_meas,
        Signal::U => r.u_cmd,
        Signal::D1 => r.d1,
        Signal::D2 => r.d2,
        Signal::DHat => r.d_hat,
    }
}

#[test]
fn a_droplet_capture_has_its_pre_trigger_part_matches_the_record_and_plots() {
    let (cap, records) = run_capture();
    let s = cap.status;
    let pre = s.pre.0 as usize;
    assert_eq!(cap.samples.len(), 2048);
    assert_eq!(pre, 2048 * 20 / 100, "the pre-trigger part asked for");
    assert_eq!(s.gap_at.0, CaptureStatus::NO_GAP, "no report lost");
    let level: f64 = LEVEL_V.parse().unwrap();

    // The trigger is the droplet's: the first step past the level, within 3 ms after the
    // impact began, the pre-trigger part all below it and starting before the impact.
    // (Record k holds step k + 1's signals: the controller's counter counts steps done.)
    let time_of = |k: usize| records[cap.step(k) as usize - 1].t;
    let t_trigger = time_of(pre);
    assert!(
        (IMPACT_AT_S..IMPACT_AT_S + 3e-3).contains(&t_trigger),
        "triggered at {t_trigger} s"
    );
    assert!(time_of(0) < IMPACT_AT_S - 0.03);
    assert!(f64::from(cap.value(pre, Signal::DHat)).abs() > level);
    assert!((0..pre).all(|k| f64::from(cap.value(k, Signal::DHat)).abs() <= level));
    // the droplet is in the post-trigger part: z moves by micrometres
    let z_pp = |ks: std::ops::Range<usize>| {
        let z: Vec<f32> = ks.map(|k| cap.value(k, Signal::Z)).collect();
        let max = z.iter().cloned().fold(f32::MIN, f32::max);
        let min = z.iter().cloned().fold(f32::MAX, f32::min);
        f64::from(max - min)
    };
    assert!(
        z_pp(pre..2048) > 3.0 * z_pp(0..pre),
        "the impact shows after the trigger"
    );

    // Step for step what the simulator recorded, within half a code of each signal.
    for k in 0..cap.samples.len() {
        let r = &records[cap.step(k) as usize - 1];
        for sig in Signal::ALL {
            let got = f64::from(cap.value(k, sig));
            let want = signal_of(r, sig);
            let tol = 0.5 * f64::from(sig.lsb()) * (1.0 + 1e-3);
            assert!(
                (got - want).abs() <= tol,
                "sample {k} (t = {} s) {}: captured {got}, recorded {want}",
                r.t,
                sig.name()
            );
        }
    }

    // And it plots.
    let dir = std::env::temp_dir().join(format!("capture_impact_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("cap.csv");
    capture::write_csv(&cap, &csv).unwrap();
    let svg = dir.join("cap.svg");
    let plotted = host_tool::commands::plot::plot(&csv, &svg).unwrap();
    assert_eq!(plotted.samples, 2048);
    assert_eq!(plotted.skipped_values, 0);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.starts_with("<svg") && text.contains("<polyline"),
        "an SVG with traces"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
