//! `vcan-sim run`'s start at an offset case, in-process (the loop of `run` without a socket):
//! levitated at the centre and the setpoint ramped to −0.1 mm through the background half, the
//! 0.4 A plant levitates there in CDOB with no fault, and the node's view of the parameters
//! is the controller's; started at the offset without the ramp, the same plant faults into
//! the PID fallback (why the ramp is there).

use clap::Parser;
use controller::link::Link;
use controller::node::{MemStorage, Node};
use controller::{BearingState, Mode};
use proto::NodeId;
use vcan_sim::can::count::Counting;
use vcan_sim::can::inproc_bus::InprocBus;
use vcan_sim::can::pump_loop::{Board, Clock, LoopStats, step_batch};
use vcan_sim::can::run::{RunArgs, build_simulation, setpoint_ramp};
use vcan_sim::plant::cases::PlantCase;
use vcan_sim::sim::scenario::Scenario;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    run: RunArgs,
}

fn args(extra: &[&str]) -> RunArgs {
    let mut v = vec!["run", "--scenario", "minus100um_0.4A"];
    v.extend_from_slice(extra);
    Cli::try_parse_from(v).unwrap().run
}

/// Runs `args`' pump 0.5 s in-process with its ramp (when it has one); the board after it.
fn run_half_a_second<'a>(args: &RunArgs, link: &'a mut Link) -> Board<'a, MemStorage> {
    let sim = build_simulation(args).unwrap();
    let node = Node::new(NodeId::DEFAULT, MemStorage::default());
    let mut board = Board::new(sim, node, link);
    let bus = InprocBus::new();
    let mut can = Counting::new(bus.endpoint("node", 64));
    let mut stats = LoopStats::default();
    let mut ramp = setpoint_ramp(args);
    for _ in 0..500 {
        if let Some(r) = ramp.as_mut() {
            r.apply(board.sim.time(), &mut board.background);
        }
        step_batch(&mut board, &mut can, 10, 1, Clock::Simulated, &mut stats).unwrap();
    }
    assert!(ramp.is_none_or(|r| r.done()), "the ramp ended");
    board
}

#[test]
fn a_levitated_start_ramps_to_the_offset_and_levitates_there() {
    let args = args(&["--start", "levitated"]);
    let mut link = Link::new();
    let board = run_half_a_second(&args, &mut link);
    let ctl = board.controller();
    let z_um = f64::from(ctl.sample().z) * 1e6;
    eprintln!(
        "after 0.5 s: z {z_um:+.2} um, {} in {}, faults {:?}, touchdowns {}",
        ctl.bearing_state().name(),
        ctl.sample().mode.name(),
        ctl.faults(),
        board.sim.contact().touchdowns
    );
    assert!(ctl.faults().is_empty(), "{:?}", ctl.faults());
    assert_eq!(ctl.bearing_state(), BearingState::Levitating);
    assert_eq!(ctl.sample().mode, Mode::Cdob);
    assert!((z_um + 100.0).abs() < 5.0, "at the offset: {z_um} um");
    assert_eq!(board.sim.contact().touchdowns, 0);
    assert_eq!(ctl.params().z_ref, -1e-4);
    assert_eq!(board.background.params(), ctl.params(), "the node's view");
}

/// What `run` did before the ramp: levitated at −0.1 mm from the first step, the observers'
/// zero state meets the whole offset, and the 0.4 A plant faults.
#[test]
fn without_the_ramp_the_offset_start_faults() {
    let mut scenario = Scenario::new(PlantCase::Minus100um04A, Mode::Cdob, 0.5);
    scenario.ramp_s = 0.0;
    let out = scenario.run().unwrap();
    eprintln!(
        "without the ramp: faulted at {:?} s ({:?}), touchdowns {}",
        out.faulted_at, out.faults, out.contact.touchdowns
    );
    assert!(out.faulted_at.is_some());
    assert!(setpoint_ramp(&args(&["--start", "levitated"])).is_some());
    assert!(
        setpoint_ramp(&args(&[])).is_none(),
        "landed: the lift-off goes there"
    );
}
