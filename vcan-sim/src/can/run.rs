//! `vcan-sim run`: the plant and the real controller at 10 kHz, paced to the wall clock, with
//! the controller's CAN node (`controller::node::Node`) on a SocketCAN interface — a pump a
//! person can talk to with `host-tool`, or watch with `candump`.
//!
//! Each batch of steps is followed by a sleep to its deadline ([`crate::can::pace`]); the node
//! is polled between steps on a non-blocking `socketcan::CanSocket` (which implements
//! `embedded_can::nb::Can`), so no bus traffic can hold the loop. Parameters saved over the bus
//! go to a file ([`crate::can::storage`]).

use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use controller::link::Link;
use controller::node::{Counters, Node};
use controller::{Controller, Mode, ParamError};
use proto::NodeId;
use serde::Serialize;
use socketcan::{CanSocket, Socket};

use crate::can::count::Counting;
use crate::can::fault_bus::{FailingStorage, FaultBus, FaultBusStats, StoreSwitch};
use crate::can::inject::{LoopFaults, NEVER_POLL, PowerEdge, cold_start, discard_pending};
use crate::can::pace::{CpuClockError, PaceStats, Pacer};
use crate::can::pump_loop::{Board, Clock, LoopStats, step_batch};
use crate::can::ramp::SetpointRamp;
use crate::can::storage::FileStorage;
use crate::plant::cases::PlantCase;
use crate::sim::disturbance::{ImpactSpec, ImpactTrain, Injection, Signal};
use crate::sim::faults::{Fault, Injector};
use crate::sim::scenario::Scenario;
use crate::sim::{CONTROL_PERIOD_S, Simulation, Start};

/// Command-line arguments of `vcan-sim run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// SocketCAN interface the node sits on.
    #[arg(long, env = "AMB_CAN_IFACE", default_value = "vcan0")]
    pub iface: String,
    /// Node id (J1939 source address), 0..=247.
    #[arg(long, default_value_t = NodeId::DEFAULT.get())]
    pub node: u8,
    /// Plant case: centre, minus100um, plus100um, centre_0.4A, minus100um_0.4A, plus100um_0.4A.
    #[arg(long, default_value = "centre")]
    pub scenario: CaseArg,
    /// How the rotor starts: landed on the protective bearing at -0.3 mm (a power-up: the node
    /// lifts off when `levitate_at_power_up` is set, the default), landed-plus (at +0.3 mm), or
    /// levitated (at the centre, the setpoint ramped to the case's offset in 0.15 s).
    #[arg(long, value_enum, default_value = "landed")]
    pub start: StartArg,
    /// Run unpaced, as fast as the CPU allows (telemetry rates scale up with it).
    #[arg(long)]
    pub fast: bool,
    /// Stop after this much simulated time, s (default: until Ctrl-C / SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Sinusoidal disturbance AMPLITUDE,FREQ_HZ[,amplifier|rotor_force] (V or N; default
    /// amplifier). Repeatable.
    #[arg(long = "sine", value_name = "AMP,HZ[,AT]")]
    pub sines: Vec<SineArg>,
    /// Water-droplet impacts RATE_HZ,MEDIAN_PEAK[,amplifier|rotor_force] (peak in N or V;
    /// default rotor_force), 1.5 ms half-sine pulses.
    #[arg(long, value_name = "RATE,PEAK[,AT]")]
    pub impacts: Option<ImpactArg>,
    /// File backing the node's non-volatile parameter storage.
    #[arg(long, default_value = "vcan-sim-params.bin")]
    pub store: PathBuf,
    /// The node's provisioned AES-128 key (hex, a 0600 file as host-tool's `--key-file`;
    /// `host-tool keygen` writes one): every write must be signed with it
    /// (docs/security.md) and UDS SecurityAccess answers under it. Without it the node gets
    /// the per-user development key of its id (created when missing, in `$AMB_KEY_DIR`, else
    /// `$XDG_CONFIG_HOME/amb-pump/keys`, else `~/.config/amb-pump/keys`), where host-tool
    /// finds it.
    #[arg(long, value_name = "FILE")]
    pub key_file: Option<PathBuf>,
    /// Control steps per batch between sleeps (10 = 1 ms).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub batch: u32,
    /// Lag behind the wall clock that counts a batch as late, ms.
    #[arg(long, default_value_t = 5.0)]
    pub slack_ms: f64,
    /// Poll the CAN node every N steps.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub poll_every: u32,
    /// RK4 substeps of the plant per 100 us control step (10 = 10 us; 2 is still accurate for
    /// the ~5000 rad/s amplifier pole and lets an emulated or slow CPU keep real time).
    #[arg(long, default_value_t = crate::sim::DEFAULT_SUBSTEPS, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub substeps: u32,
    /// Seconds between status lines on stderr (0: none).
    #[arg(long, default_value_t = 1.0)]
    pub status_every: f64,
    /// Print the final summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Inject a fault, `KIND@START[+DURATION][:VALUE]`, times in s or ms on the simulated
    /// clock, e.g. `sensor-stuck@2s`, `sensor-open@2s+50ms`, `reboot@3s`, `frame-loss@0:20%`,
    /// `delay@1s+5s:30ms`, `amp-limit@2s+20ms:-`, `store-fail@0`. Kinds: sensor-stuck,
    /// sensor-noise (value um rms), sensor-open, current-sensor, amp-limit (+ or -), reboot,
    /// frame-loss (value %), delay (value ms), store-fail, bus-off. Repeatable;
    /// docs/faults.md says what each does and how the pump reacts.
    #[arg(long = "inject", value_name = "FAULT")]
    pub inject: Vec<Fault>,
    /// Seed of the injected frame losses and sensor noise (the same seed, the same losses).
    #[arg(long, default_value_t = 1)]
    pub inject_seed: u64,
}

/// A plant case by name.
#[derive(Debug, Clone, Copy)]
pub struct CaseArg(pub PlantCase);

impl FromStr for CaseArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        PlantCase::ALL
            .iter()
            .find(|c| c.name().eq_ignore_ascii_case(s))
            .map(|&c| CaseArg(c))
            .ok_or_else(|| {
                format!(
                    "unknown scenario `{s}`; one of: {}",
                    PlantCase::ALL.map(|c| c.name()).join(", ")
                )
            })
    }
}

fn parse_injection(s: Option<&str>, default: Injection) -> Result<Injection, String> {
    match s.map(str::trim) {
        None => Ok(default),
        Some("amplifier") => Ok(Injection::Amplifier),
        Some("rotor_force") => Ok(Injection::RotorForce),
        Some(other) => Err(format!(
            "`{other}`: injection point is amplifier or rotor_force"
        )),
    }
}

fn finite(s: &str, what: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: {what} must be a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}`: {what} must be finite"))
    }
}

/// A sinusoidal disturbance from the command line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineArg {
    /// Amplitude, V or N.
    pub amplitude: f64,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Where it enters.
    pub at: Injection,
}

impl FromStr for SineArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut it = s.split(',');
        let amplitude = finite(it.next().unwrap_or(""), "amplitude")?;
        let freq_hz = finite(it.next().ok_or("expected AMPLITUDE,FREQ_HZ")?, "frequency")?;
        if freq_hz <= 0.0 || freq_hz > 5_000.0 {
            return Err(format!(
                "frequency {freq_hz} Hz: must be in (0, 5000] (Nyquist of 10 kHz)"
            ));
        }
        let at = parse_injection(it.next(), Injection::Amplifier)?;
        Ok(SineArg {
            amplitude,
            freq_hz,
            at,
        })
    }
}

/// A droplet-impact train from the command line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactArg {
    /// Mean rate, 1/s.
    pub rate_hz: f64,
    /// Median peak, N or V.
    pub median: f64,
    /// Where they enter.
    pub at: Injection,
}

impl FromStr for ImpactArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut it = s.split(',');
        let rate_hz = finite(it.next().unwrap_or(""), "rate")?;
        let median = finite(it.next().ok_or("expected RATE_HZ,MEDIAN_PEAK")?, "peak")?;
        if !(rate_hz > 0.0 && rate_hz <= 1_000.0) {
            return Err(format!("impact rate {rate_hz}/s: must be in (0, 1000]"));
        }
        let at = parse_injection(it.next(), Injection::RotorForce)?;
        Ok(ImpactArg {
            rate_hz,
            median,
            at,
        })
    }
}

/// `--start`: how the simulated rotor starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StartArg {
    /// On the protective bearing at -0.3 mm, coil off.
    Landed,
    /// On the protective bearing at +0.3 mm, coil off.
    LandedPlus,
    /// At rest at the centre, the loop closed; at an offset case the setpoint then ramps to
    /// the offset in closed loop over 0.15 s, as in the paper's scenarios.
    Levitated,
}

impl StartArg {
    /// The simulator's start.
    pub fn start(self) -> Start {
        match self {
            StartArg::Landed => Start::LandedMinus,
            StartArg::LandedPlus => Start::LandedPlus,
            StartArg::Levitated => Start::Levitated,
        }
    }
}

/// Why `run` could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The interface could not be opened.
    #[error(
        "cannot open CAN interface `{iface}` (for a virtual bus: \
         sudo ip link add dev {iface} type vcan && sudo ip link set up {iface})"
    )]
    Socket {
        /// Interface.
        iface: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Node id out of range.
    #[error("node id {0} is not valid: 0..=247")]
    NodeId(u8),
    /// The controller refused the scenario's parameters.
    #[error("controller parameters refused: {0:?}")]
    Params(ParamError),
    /// The key file could not be read.
    #[error(transparent)]
    Key(#[from] host_tool::keys::KeyFileError),
    /// The loop could not time its steps (it stops rather than report no overrun).
    #[error(transparent)]
    Clock(#[from] CpuClockError),
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Control steps.
    pub steps: u64,
    /// Simulated time, s.
    pub sim_s: f64,
    /// Wall-clock time, s.
    pub wall_s: f64,
    /// Pacing counters: overruns (steps whose CPU time exceeded the 100 µs period), long polls,
    /// batch overruns (a batch's steps and polls did not fit its periods) and late batches
    /// (more than `--slack-ms` behind the wall clock, any cause); see [`crate::can::pace`].
    pub pace: PaceStats,
    /// CPU time of the longest `Node::poll`, µs.
    pub max_poll_cpu_us: u64,
    /// Most frames the node read in one poll (its bound is `controller::node::MAX_RX_PER_POLL`).
    pub max_rx_per_poll: u32,
    /// Most frames the node wrote in one poll.
    pub max_tx_per_poll: u32,
    /// Frames the node read from the bus in total.
    pub rx_frames: u64,
    /// Largest |z| while levitating (lift-off and landing excluded), m.
    pub max_abs_z_m: f64,
    /// Simulated time at which the rotor was first levitating, s (one step when started
    /// levitated; none if it never lifted off).
    pub levitating_at_s: Option<f64>,
    /// Bearing state at the end (`landed`, `lift_off`, `levitating`, `landing`).
    pub bearing_state: String,
    /// |z| at the end, m.
    pub final_z_m: f64,
    /// Touchdowns on the protective bearing.
    pub touchdowns: u64,
    /// The node's diagnostic counters.
    pub node: NodeCounters,
    /// Mode at the end.
    pub mode: String,
    /// Node flags at the end (`NodeState` bits).
    pub flags: u8,
    /// Steps in contact with the protective bearing on the -z and the +z side.
    pub contact_steps: [u64; 2],
    /// The injected faults, as given (`--inject`).
    pub injected: Vec<String>,
    /// What the injected bus faults did to the node's frames.
    pub fault_bus: FaultBusStats,
    /// Injected power cuts and what followed.
    pub power: PowerLog,
    /// Flash erases and programs refused by an injected `store-fail`.
    pub store_refused: u64,
    /// Lift-offs the node started by itself after a landing nobody asked for
    /// (`controller::node::recovery`), since its last power-up.
    pub relifts: u32,
}

/// Injected power cuts (`reboot`) and what followed the last one.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct PowerLog {
    /// Power cuts.
    pub cuts: u32,
    /// Frames that arrived while the node was dark (never seen by it).
    pub missed_while_dark: u64,
    /// Simulated time the power last came back, s.
    pub back_at_s: Option<f64>,
    /// From the power's return to levitating again, s (none: not again yet).
    pub relevitated_after_s: Option<f64>,
    /// Steps in contact with the protective bearing (-z, +z) at the last cut and at the
    /// power's return: the side it fell to while dark, and what came after.
    pub contact_at_cut: [u64; 2],
    /// See `contact_at_cut`.
    pub contact_at_back: [u64; 2],
}

/// The node's counters, serialisable.
#[derive(Debug, Clone, Serialize)]
pub struct NodeCounters {
    /// Everything the node reports, as its `Debug` text.
    pub counters: String,
}

/// Builds the simulation of `args` (plant case, disturbances; nothing recorded).
pub fn build_simulation(args: &RunArgs) -> Result<Simulation<Controller>, RunError> {
    let mut scenario = Scenario::new(args.scenario.0, Mode::Cdob, f64::INFINITY);
    for s in &args.sines {
        scenario
            .disturbances
            .push(s.at, Signal::sine(s.amplitude, s.freq_hz, 0.0));
    }
    if let Some(imp) = args.impacts {
        // The train is drawn in advance; one hour covers any interactive session.
        let horizon = args.duration.unwrap_or(3600.0);
        let spec = ImpactSpec {
            rate_hz: imp.rate_hz,
            median: imp.median,
            ..ImpactSpec::default()
        };
        scenario.disturbances.push(
            imp.at,
            Signal::Impacts(ImpactTrain::generate(spec, 0.0, horizon, 1)),
        );
    }
    // Levitated at an offset: at the centre, the setpoint ramped to the offset by the run's
    // loop (`setpoint_ramp`; `Scenario::build` starts such a run at the centre). Landed: the
    // lift-off goes to the offset. With the chosen substeps, and nothing recorded: a long run
    // must not grow memory.
    if setpoint_ramp(args).is_none() {
        scenario.ramp_s = 0.0;
    }
    scenario.start = args.start.start();
    scenario.integrator = crate::plant::integrator::Integrator::Rk4 {
        substeps: args.substeps,
    };
    scenario.record_every = 0;
    let mut sim = scenario.build().map_err(RunError::Params)?;
    sim.set_injector(Injector::new(
        &args.inject,
        args.inject_seed,
        sim.plant().params(),
    ));
    Ok(sim)
}

/// The setpoint ramp of a levitated start at an offset case (`None`: landed, or the centre).
pub fn setpoint_ramp(args: &RunArgs) -> Option<SetpointRamp> {
    let offset = args.scenario.0.offset_m();
    (matches!(args.start, StartArg::Levitated) && offset != 0.0)
        .then(|| SetpointRamp::new(offset, crate::sim::scenario::RAMP_S))
}

/// The node's storage: the flash file, failing while an injected `store-fail` lasts.
type RunStorage = FailingStorage<FileStorage>;

/// The node from its stored state, with its key, entropy for its seeds (the OS's, as a
/// target's TRNG) and a serial number for UDS (`F18C`) made of the node id.
fn start_node(
    node_id: NodeId,
    args: &RunArgs,
    key: Option<proto::auth::Key>,
    store: &StoreSwitch,
) -> Node<RunStorage> {
    let storage = FailingStorage::new(FileStorage::new(&args.store), store.clone());
    let mut node = Node::new(node_id, storage);
    node.set_serial_number(format!("SIM-NODE-{:03}", node_id.get()).as_bytes());
    node.set_security_key(key);
    node.add_entropy(&rand::random::<[u8; 16]>());
    node
}

/// Runs until `stop` is set or `--duration` passes; returns what happened.
pub fn run(args: &RunArgs, stop: Arc<AtomicBool>) -> Result<RunSummary, RunError> {
    let node_id = NodeId::new(args.node).ok_or(RunError::NodeId(args.node))?;
    // A bad key file stops the run before anything is on the bus.
    let (key, key_source) = crate::can::provision::node_key(args.key_file.as_deref(), node_id)?;
    let key = Some(key);
    let sock = CanSocket::open(&args.iface).map_err(|source| RunError::Socket {
        iface: args.iface.clone(),
        source,
    })?;
    sock.set_nonblocking(true)
        .map_err(|source| RunError::Socket {
            iface: args.iface.clone(),
            source,
        })?;
    let mut sock = Counting::new(FaultBus::new(sock, &args.inject, args.inject_seed));
    let mut loop_faults = LoopFaults::new(&args.inject);
    let store = loop_faults.store_switch();
    let sim = build_simulation(args)?;
    for f in &args.inject {
        eprintln!("vcan-sim run: will inject {f}");
    }
    eprintln!("vcan-sim run: node {node_id} provisioned with {key_source}: writes must be signed");
    let node = start_node(node_id, args, key.clone(), &store);
    let mut link = Link::new();
    let mut board = Board::new(sim, node, &mut link);
    let mut ramp = setpoint_ramp(args);

    let slack = Duration::from_secs_f64(args.slack_ms.max(0.0) / 1000.0);
    let mut pacer = Pacer::new(Duration::from_secs_f64(CONTROL_PERIOD_S), slack, !args.fast);
    let start = Instant::now();
    let status_every =
        (args.status_every > 0.0).then(|| Duration::from_secs_f64(args.status_every));
    let mut next_status = start + status_every.unwrap_or(Duration::MAX / 4);
    let (mut stats, mut k, mut clock) = (LoopStats::default(), 0u64, Clock::Wall(start));
    let mut power = PowerLog::default();
    let end_steps = args.duration.map(|d| (d / CONTROL_PERIOD_S).round() as u64);
    eprintln!(
        "vcan-sim run: node {} on {}, scenario {}, {}",
        node_id,
        args.iface,
        args.scenario.0.name(),
        if args.fast {
            "unpaced (--fast)"
        } else {
            "paced at 10 kHz"
        }
    );
    while !stop.load(Ordering::Relaxed) && end_steps.is_none_or(|n| k < n) {
        let t = board.sim.time();
        sock.inner_mut().set_time(t);
        match loop_faults.at(t) {
            Some(PowerEdge::Off) => {
                // Power cut: a controller that is off drives no current; the plant goes on.
                let (sim, _) = board.into_parts();
                let node = start_node(node_id, args, key.clone(), &store);
                let sim = cold_start(sim, &node).map_err(RunError::Params)?;
                eprintln!("vcan-sim run: power cut at t={t:.3} s: node dark, coil off");
                board = Board::new(sim, node, &mut link);
                ramp = None; // the cold start lifts off to the stored setpoint
                power.cuts += 1;
                power.contact_at_cut = stats.contact_steps;
            }
            Some(PowerEdge::On) => {
                // A cold start: controller and node anew (the ones made at the cut stood for
                // the dark hardware: coil off, nothing polled); the node's first poll is its
                // power-up (address claim, boot parameters, lift-off), its uptime from now.
                let (sim, _) = board.into_parts();
                let node = start_node(node_id, args, key.clone(), &store);
                let sim = cold_start(sim, &node).map_err(RunError::Params)?;
                board = Board::new(sim, node, &mut link);
                power.missed_while_dark += discard_pending(sock.inner_mut());
                clock = Clock::Wall(Instant::now());
                power.back_at_s = Some(t);
                power.contact_at_back = stats.contact_steps;
                power.relevitated_after_s = None;
                eprintln!("vcan-sim run: power back at t={t:.3} s: cold start from storage");
            }
            None => {}
        }
        let every = if loop_faults.dark() {
            NEVER_POLL
        } else {
            args.poll_every
        };
        if let Some(r) = ramp.as_mut() {
            r.apply(board.sim.time(), &mut board.background);
            if r.done() {
                eprintln!(
                    "vcan-sim run: setpoint at the case's offset, t={:.3} s",
                    board.sim.time()
                );
                ramp = None;
            }
        }
        let batch = args.batch;
        let timing = step_batch(&mut board, &mut sock, batch, every, clock, &mut stats)?;
        k += u64::from(args.batch);
        pacer.after_batch(&timing);
        if let Some(back) = power.back_at_s
            && power.relevitated_after_s.is_none()
            && board.controller().bearing_state() == controller::BearingState::Levitating
        {
            power.relevitated_after_s = Some(board.sim.time() - back);
            eprintln!(
                "vcan-sim run: levitating again {:.3} s after the power came back",
                board.sim.time() - back
            );
        }
        if board.node.take_reset().is_some() {
            // UDS ECUReset (accepted only when landed): the node and controller restart from
            // the stored state, as after a power cycle (a fresh split: nothing queued either
            // way survives); the plant goes on.
            let (sim, _) = board.into_parts();
            let node = start_node(node_id, args, key.clone(), &store);
            let sim = cold_start(sim, &node).map_err(RunError::Params)?;
            eprintln!("vcan-sim run: ECU reset at t={:.3} s", sim.time());
            board = Board::new(sim, node, &mut link);
            ramp = None;
            clock = Clock::Wall(Instant::now());
        }
        if Instant::now() >= next_status {
            next_status += status_every.unwrap_or_default();
            let (sim, ctl) = (&board.sim, board.controller());
            let s = ctl.sample();
            eprintln!(
                "t={:.1} s  z={:+.2} um  i={:+.3} A  {}  mode={}  overruns={} late={}  flags=0x{:02X}",
                sim.time(),
                f64::from(s.z) * 1e6,
                s.i,
                ctl.bearing_state().name(),
                s.mode.name(),
                pacer.stats().overruns,
                pacer.stats().late,
                board.node.flags()
            );
        }
    }
    let (sim, node, ctl) = (&board.sim, &board.node, board.controller());
    let s = ctl.sample();
    let counters: Counters = node.counters();
    Ok(RunSummary {
        steps: sim.steps(),
        sim_s: sim.time(),
        wall_s: start.elapsed().as_secs_f64(),
        pace: pacer.stats(),
        max_poll_cpu_us: u64::try_from(stats.max_poll_cpu.as_micros()).unwrap_or(u64::MAX),
        max_rx_per_poll: sock.max_rx_per_poll,
        max_tx_per_poll: sock.max_tx_per_poll,
        rx_frames: sock.rx_total,
        max_abs_z_m: stats.max_abs_z,
        levitating_at_s: stats.levitating_at_s,
        bearing_state: ctl.bearing_state().name().to_owned(),
        final_z_m: sim.plant().state().z,
        touchdowns: u64::from(sim.contact().touchdowns),
        node: NodeCounters {
            counters: format!("{counters:?}"),
        },
        mode: s.mode.name().to_owned(),
        flags: node.state(&board.background).0,
        contact_steps: stats.contact_steps,
        injected: args.inject.iter().map(Fault::to_string).collect(),
        fault_bus: sock.inner().stats(),
        power,
        store_refused: node.storage().refused(),
        relifts: node.relifts(),
    })
}

/// `vcan-sim run` as a command: installs Ctrl-C/SIGTERM handling, runs, prints the summary.
pub fn main(args: &RunArgs) -> Result<RunSummary, RunError> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    // Without a handler Ctrl-C still ends the process, only without the summary.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    let summary = run(args, stop)?;
    if args.json {
        println!("{}", serde_json::to_string(&summary).unwrap_or_default());
    } else {
        println!(
            "vcan-sim run: {} steps ({:.2} s simulated in {:.2} s), overruns {} (steps over 100 us; longest step {} us CPU), polls over 100 us {} (longest {} us), batch overruns {} (longest batch {} us), late batches {} (max lag {} us), max |z| {:.2} um, touchdowns {}, mode {}, flags 0x{:02X}",
            summary.steps,
            summary.sim_s,
            summary.wall_s,
            summary.pace.overruns,
            summary.pace.max_step_cpu_us,
            summary.pace.long_polls,
            summary.max_poll_cpu_us,
            summary.pace.batch_overruns,
            summary.pace.max_batch_cpu_us,
            summary.pace.late,
            summary.pace.max_lag_us,
            summary.max_abs_z_m * 1e6,
            summary.touchdowns,
            summary.mode,
            summary.flags
        );
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disturbance_arguments() {
        let s: SineArg = "0.5,50".parse().unwrap();
        assert_eq!(
            s,
            SineArg {
                amplitude: 0.5,
                freq_hz: 50.0,
                at: Injection::Amplifier
            }
        );
        let s: SineArg = "2,80,rotor_force".parse().unwrap();
        assert_eq!(s.at, Injection::RotorForce);
        assert!("1,nan".parse::<SineArg>().is_err());
        assert!("1,6000".parse::<SineArg>().is_err());
        assert!("1".parse::<SineArg>().is_err());
        let i: ImpactArg = "40,1.0".parse().unwrap();
        assert_eq!(i.at, Injection::RotorForce);
        assert!("0,1".parse::<ImpactArg>().is_err());
        assert!("centre".parse::<CaseArg>().is_ok());
        assert!("nowhere".parse::<CaseArg>().is_err());
    }
}
