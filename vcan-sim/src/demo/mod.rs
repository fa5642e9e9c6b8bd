//! `vcan-sim demo`: the Fig. 13 scenario through the real stack. The plant and the controller
//! run at 10 kHz with the controller's CAN node beside them ([`crate::can::pump_loop`], as `vcan-sim
//! run`); a host — host-tool's [`Client`] — configures the telemetry, switches PID to CDOB at
//! 1.5 s over the protocol and reads the mode back; the peak-to-peak before and after comes
//! from the telemetry the host received, beside the simulator's own record.
//!
//! By default the bus is in-process ([`crate::can::inproc_bus`]) and the run is one thread in
//! virtual time ([`lockstep`]); with `--iface` it is SocketCAN, paced to the wall clock
//! ([`iface`]).

pub mod host;
pub mod iface;
pub mod lockstep;
mod plots;
mod summary;
pub mod tap;

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use controller::Mode;
use controller::link::Link;
use controller::node::{Counters, MemStorage, Node};
use host_tool::client::Client;
use host_tool::transport::{Bus, CanBus};
use proto::NodeId;

use crate::can::pump_loop::Board;
use crate::experiments::rejection::{self, FIG13_DURATION_S, FIG13_SWITCH_S};
use crate::sim::disturbance::Injection;
use crate::sim::recorder::Recorder;
use crate::sim::{CONTROL_PERIOD_S, Start};
use host::{HostRun, Plan};
use tap::{Tap, TelemetryLog};

/// Command-line arguments of `vcan-sim demo`.
#[derive(Debug, Clone, clap::Args)]
pub struct DemoArgs {
    /// Where the disturbance enters: the amplifier input (the paper's lumped d) or the rotor.
    #[arg(long, value_enum, default_value = "amplifier")]
    pub injection: Injection,
    /// Folder for the plots and the CSV of the run.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Run over this SocketCAN interface (paced to the wall clock) instead of the in-process bus;
    /// no other node with the same `--node` id may be on it (e.g. a `vcan-sim run`).
    #[arg(long)]
    pub iface: Option<String>,
    /// Node id (J1939 source address), 0..=247.
    #[arg(long, default_value_t = NodeId::DEFAULT.get())]
    pub node: u8,
    /// Telemetry decimation the host asks for (1 = every 10 kHz sample; more than a shared
    /// 500 kbit/s vehicle bus carries, fine in-process and on vcan).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub decimation: u32,
    /// Simulated seconds of the run (the switch stays at 1.5 s; at least 2 s).
    #[arg(long, default_value_t = FIG13_DURATION_S)]
    pub duration: f64,
    /// Inject a sensor or amplifier fault into the session, `KIND@START[+DURATION][:VALUE]`
    /// (sensor-stuck, sensor-noise, sensor-open, current-sensor, amp-limit; docs/faults.md),
    /// repeatable; the bus, storage and power faults are `vcan-sim run --inject`'s.
    #[arg(long = "inject", value_name = "FAULT")]
    pub inject: Vec<crate::sim::faults::Fault>,
    /// The node's key, which host-tool's client signs the demo's writes with (as `vcan-sim
    /// run --key-file`); without it the per-user development key of the node's id.
    #[arg(long, value_name = "FILE")]
    pub key_file: Option<PathBuf>,
}

impl DemoArgs {
    /// The defaults of the command line: in-process, amplifier injection, plots to `out/demo`.
    pub fn new(out: PathBuf) -> Self {
        Self {
            injection: Injection::Amplifier,
            out,
            iface: None,
            node: NodeId::DEFAULT.get(),
            decimation: 1,
            duration: FIG13_DURATION_S,
            inject: Vec::new(),
            key_file: None,
        }
    }
}

/// Frames on the bus, as the two ends counted them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameCounts {
    /// Frames the host sent (requests).
    pub host_sent: u64,
    /// Frames the host received (telemetry, heartbeats, answers).
    pub host_received: u64,
    /// Frames dropped at the host's receive queue (in-process queue, or the socket's
    /// `SO_RXQ_OVFL` counter).
    pub host_dropped: u32,
    /// Frames the node read.
    pub node_received: u64,
    /// Frames dropped at the node's receive queue (in-process only; SocketCAN does not say).
    pub node_dropped: Option<u64>,
    /// Frames the node dropped from its own full transmit queue.
    pub node_tx_overflow: u32,
}

/// Result of the demo.
#[derive(Debug, Clone)]
pub struct DemoResult {
    /// Disturbance amplitude (N or V).
    pub amplitude: f64,
    /// The bus: `in-process` or the SocketCAN interface.
    pub bus: String,
    /// `(end of window s, mode, p-p µm)` per 0.1 s window, from the telemetry.
    pub windows: Vec<(f64, Mode, f64)>,
    /// Peak-to-peak in the 0.5 s before the switch, from the telemetry, µm.
    pub pp_before_um: f64,
    /// Peak-to-peak in the last 0.5 s, from the telemetry, µm.
    pub pp_after_um: f64,
    /// The same two from the simulator's record (every sample), µm.
    pub record_pp_um: (f64, f64),
    /// Telemetry samples in the two windows.
    pub samples: (usize, usize),
    /// What the host asked and was answered.
    pub host: HostRun,
    /// First sample counter the status channel showed in CDOB.
    pub cdob_from: Option<u32>,
    /// Frame counters.
    pub frames: FrameCounts,
    /// The node's diagnostic counters at the end.
    pub node: Counters,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Simulated time at which the rotor was first levitating after its power-up lift-off, s.
    pub levitating_at_s: Option<f64>,
    /// Measured displacement at the first recorded sample, µm (on the bearing at power-up).
    pub record_liftoff_from_um: f64,
}

/// What a run on either bus leaves behind.
struct Ran {
    recorder: Recorder,
    log: TelemetryLog,
    host: HostRun,
    frames: FrameCounts,
    node: Counters,
    touchdowns: u32,
    /// Simulated time at which the rotor was first levitating after the lift-off, s.
    levitating_at_s: Option<f64>,
    faults: String,
    pacing: Option<String>,
}

const SAMPLES_PER_S: f64 = 1.0 / CONTROL_PERIOD_S;

/// The counter of the sample taken at `t` (the sample of step `k`, at `(k - 1) x 100 µs`,
/// carries counter `k`).
fn counter_at(t: f64) -> u32 {
    (t * SAMPLES_PER_S).round() as u32 + 1
}

/// Runs the demo, printing to `out` as it goes, plots into `args.out`.
pub fn run(args: &DemoArgs, out: &mut impl Write) -> anyhow::Result<DemoResult> {
    let node_id = NodeId::new(args.node)
        .ok_or_else(|| anyhow::anyhow!("node id {} is not valid: 0..=247", args.node))?;
    anyhow::ensure!(
        args.duration.is_finite() && (FIG13_SWITCH_S + 0.5..=60.0).contains(&args.duration),
        "--duration {}: must be in [{}, 60] s",
        args.duration,
        FIG13_SWITCH_S + 0.5
    );
    if let Some(f) = args.inject.iter().find(|f| !f.kind.acts_on_the_plant()) {
        anyhow::bail!(
            "--inject {f}: the demo injects sensor and amplifier faults; bus, storage and power faults are vcan-sim run --inject's"
        );
    }
    let bus = args.iface.clone().unwrap_or_else(|| "in-process".into());
    // Open the sockets first: a missing interface fails before any simulating. host-tool's
    // error names the commands that create a vcan.
    let sockets = match &args.iface {
        None => None,
        Some(iface) => Some((CanBus::open(iface)?, iface::node_socket(iface)?)),
    };
    writeln!(
        out,
        "vcan-sim demo: axial AMB, 10 kHz loop with the real controller and its CAN node, plant with back-EMF"
    )?;
    match &args.iface {
        None => writeln!(
            out,
            "bus: in-process (one thread, virtual time: the loop steps while the host waits for frames)"
        )?,
        Some(i) => writeln!(
            out,
            "bus: SocketCAN `{i}` (node and host on two sockets, loop paced to the wall clock)"
        )?,
    }
    let amplitude = rejection::calibrate(
        args.injection,
        crate::experiments::RunOptions::quiet(crate::plant::integrator::Integrator::default()),
    );
    writeln!(
        out,
        "50 Hz disturbance, {} ({:.4} {}, scaled so PID gives {} µm p-p); the host switches to CDOB at {} s\n",
        match args.injection {
            Injection::Amplifier => "a voltage at the amplifier input",
            Injection::RotorForce => "a force on the rotor",
        },
        amplitude,
        args.injection.unit(),
        rejection::PID_TARGET_PP_UM,
        FIG13_SWITCH_S
    )?;
    let mut scenario = rejection::fig13_scenario(args.injection, amplitude);
    scenario.switches.clear(); // the host switches, over the bus
    // A power-up: the rotor rests on the protective bearing and the node lifts it off at its
    // first poll (levitate_at_power_up, the default).
    scenario.start = Start::LandedMinus;
    let mut sim = scenario.build()?;
    sim.set_injector(crate::sim::faults::Injector::new(
        &args.inject,
        1,
        sim.plant().params(),
    ));
    for f in &args.inject {
        writeln!(out, "injected: {f} (docs/faults.md)")?;
    }
    let (key, key_source) = crate::can::provision::node_key(args.key_file.as_deref(), node_id)?;
    writeln!(out, "key: node {node_id} provisioned with {key_source}")?;
    let mut node = Node::new(node_id, MemStorage::default());
    node.set_security_key(Some(key.clone()));
    let end_steps = (args.duration * SAMPLES_PER_S).round() as u64;
    // The plant runs one telemetry pair past the last sample the host waits for: the node
    // sends a pair's displacements with its second sample.
    let run_steps = end_steps + 2 * u64::from(args.decimation.max(1));
    let plan = Plan {
        switch_after: counter_at(FIG13_SWITCH_S) - 1,
        end_at: u32::try_from(end_steps).unwrap_or(u32::MAX),
        decimation: args.decimation,
        keepalive: (0.25 * SAMPLES_PER_S) as u32,
        keepalive_wall: args.iface.as_ref().map(|_| Duration::from_millis(250)),
    };
    let timeout = Duration::from_secs(1);
    let ran = match sockets {
        None => {
            let mut link = Link::new();
            let board = Board::new(sim, node, &mut link);
            let mut client = Client::new(
                Tap::new(lockstep::Lockstep::new(board, run_steps), node_id),
                node_id,
                timeout,
            )
            .with_key(Some(key));
            let host = host::drive(&mut client, &plan)?;
            let tap = client.bus_mut();
            let log = std::mem::take(&mut tap.log);
            let dropped = tap.dropped();
            let ls = tap.inner_mut();
            let host_end = ls.host_end().stats();
            let node_end = ls.node_end.inner().stats();
            Ran {
                frames: FrameCounts {
                    host_sent: host_end.sent,
                    host_received: host_end.received,
                    host_dropped: dropped,
                    node_received: ls.node_end.rx_total,
                    node_dropped: Some(node_end.dropped),
                    node_tx_overflow: ls.board.node.counters().tx_overflow,
                },
                node: ls.board.node.counters(),
                touchdowns: ls.board.sim.contact().touchdowns,
                levitating_at_s: ls.stats.levitating_at_s,
                faults: ls.board.controller().faults().to_string(),
                recorder: ls.board.sim.take_recorder(),
                log,
                host,
                pacing: None,
            }
        }
        Some((host_bus, sock)) => {
            let pump = iface::PumpThread::start(sim, node, sock, run_steps);
            let mut client =
                Client::new(Tap::new(host_bus, node_id), node_id, timeout).with_key(Some(key));
            let host = host::drive(&mut client, &plan);
            let mut p = pump.finish()?;
            let host = host?;
            let tap = client.bus_mut();
            Ran {
                frames: FrameCounts {
                    host_sent: tap.log.sent,
                    host_received: tap.log.frames,
                    host_dropped: tap.dropped(),
                    node_received: p.node_rx,
                    node_dropped: None,
                    node_tx_overflow: p.node.counters().tx_overflow,
                },
                node: p.node.counters(),
                touchdowns: p.sim.contact().touchdowns,
                levitating_at_s: p.stats.levitating_at_s,
                faults: p.sim.law().faults().to_string(),
                recorder: p.sim.take_recorder(),
                log: std::mem::take(&mut tap.log),
                host,
                pacing: Some(format!(
                    "paced: overruns {} (steps over 100 µs; longest step {} µs CPU), batch overruns {}, late batches {} (max lag {} µs), longest poll {} µs",
                    p.pace.overruns,
                    p.pace.max_step_cpu_us,
                    p.pace.batch_overruns,
                    p.pace.late,
                    p.pace.max_lag_us,
                    p.stats.max_poll_cpu.as_micros()
                )),
            }
        }
    };
    summary::report(args, bus, amplitude, ran, out)
}
