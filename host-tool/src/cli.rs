//! The command line, declared with clap's derive API.

use std::path::PathBuf;
use std::time::Duration;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use proto::{Mode, NodeId};

use crate::exit::EXIT_HELP;

/// Configure, monitor and log an AMB controller node over SocketCAN.
#[derive(Debug, Parser)]
#[command(name = "host-tool", version, about, long_about = None, after_help = EXIT_HELP)]
pub struct Cli {
    /// Options shared by every command.
    #[command(flatten)]
    pub global: Global,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Options accepted by every command.
#[derive(Debug, Clone, clap::Args)]
pub struct Global {
    /// SocketCAN interface, e.g. can0 or vcan0.
    #[arg(long, global = true, env = "AMB_CAN_IFACE", default_value = "can0")]
    pub iface: String,
    /// Node id (J1939 source address) of the pump controller on the bus, 0..=247, decimal or
    /// hex (128 or 0x80).
    #[arg(long, global = true, env = "AMB_NODE", default_value = "0x80", value_parser = parse_node)]
    pub node: NodeId,
    /// Seconds to wait for each answer (each attempt) before sending the request again.
    #[arg(long, global = true, default_value = "0.5", value_parser = parse_seconds)]
    pub timeout: Duration,
    /// Times a request whose answer was lost is sent again before the node counts as silent
    /// (exit 5); safe, as every request is idempotent (docs/host-tool.md).
    #[arg(long, global = true, default_value_t = crate::client::DEFAULT_RETRIES,
          value_parser = clap::value_parser!(u8).range(0..=10))]
    pub retries: u8,
    /// ISO-TP block size host-tool asks of the node for multi-frame answers: consecutive
    /// frames between two flow controls, 1..=255; 0 = no limit. For gateways with small buffers.
    #[arg(long, global = true, default_value_t = 0)]
    pub block_size: u8,
    /// ISO-TP STmin host-tool asks of the node: the gap between consecutive frames, 0..=127 ms
    /// (`5` or `5ms`) or 100..=900 µs (`300us`).
    #[arg(long, global = true, default_value = "0", value_parser = crate::isotp::FlowControl::parse_st_min)]
    pub stmin: u8,
    /// Folder of cached catalogues of nodes whose schema differs from this host-tool's
    /// [default: $XDG_CACHE_HOME/amb-host-tool, else ~/.cache/amb-host-tool].
    #[arg(long, global = true, env = "AMB_CATALOGUE_CACHE", value_name = "DIR")]
    pub catalogue_cache: Option<PathBuf>,
    /// Cache no catalogue: read it from such a node every time (overrides --catalogue-cache).
    #[arg(long, global = true)]
    pub no_catalogue_cache: bool,
    /// The node's key file (32 hex digits, mode 0600: refused if others can read it) that
    /// signs every write [default: the node's development key, `node-NN.key` in
    /// $AMB_KEY_DIR, else $XDG_CONFIG_HOME/amb-pump/keys, else ~/.config/amb-pump/keys, if it
    /// exists; else writes go unsigned and the node refuses them].
    #[arg(long, global = true, env = "AMB_KEY_FILE", value_name = "FILE")]
    pub key_file: Option<PathBuf>,
    /// Machine-readable JSON on stdout instead of text (errors too).
    #[arg(long, global = true)]
    pub json: bool,
}

/// The commands.
#[derive(Debug, Clone, Subcommand)]
pub enum Command {
    /// Versions, schema hash, state, faults and uptime of the node, and the bus load of its telemetry.
    Info,
    /// The node's parameter catalogue, read over the bus, with current values, units and ranges.
    Params,
    /// Read parameters (one `Get` request each; --json: one JSON object per line).
    Get {
        /// Parameter names, as listed by `params` (e.g. `get kp ki kd`).
        #[arg(required = true, num_args = 1..)]
        names: Vec<String>,
    },
    /// Write parameters in the order given: `set kp=2000 kd=0.0012` (or `set NAME VALUE`).
    /// Every value is checked against the catalogue before the first is sent; the node applies
    /// each atomically; if one is refused, the error names those already in force.
    Set {
        /// `NAME=VALUE` pairs, values in the parameter's unit (SI), modes by name (pid, dob, cdob).
        #[arg(required = true, num_args = 1.., allow_negative_numbers = true, value_name = "NAME=VALUE")]
        assignments: Vec<String>,
    },
    /// Set the fusion gain g_ob of the cascade observer (0..=1, dimensionless).
    SetGob {
        /// New g_ob, 0 (conventional DOB) ..= 1.
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
    /// Guarded, transactional tuning: `tune --set g_ob=0.5 --set tau_a=0.0004 --watch 2`.
    /// host-tool first checks the new set's closed loop on 20 plants (the node's six and the
    /// points half-way to ±0.1 mm, with and without back-EMF) and eq. 17's peak, and refuses
    /// naming the failing plant and margin; the node checks again, installs all values at one
    /// period boundary and, with --watch, restores the previous set by itself if the vibration
    /// grows beyond watch_ratio or a fault trips (exit status 8). docs/tuning.md.
    Tune {
        /// `NAME=VALUE`, repeated: control parameters (SI units), at most 8.
        #[arg(
            long = "set",
            required = true,
            value_name = "NAME=VALUE",
            allow_hyphen_values = true
        )]
        set: Vec<String>,
        /// Watch window, s (0 = none, at most 60): the node rolls back on growing vibration.
        #[arg(long, default_value_t = 0.0, value_name = "SECONDS", value_parser = parse_watch)]
        watch: f64,
        /// --force and --audit-log.
        #[command(flatten)]
        guard: GuardedChange,
    },
    /// The node's audit log of changes (applied, refused by the guard, rolled back), newest first.
    Audit,
    /// Switch the control mode (bumpless on the node), guarded like `tune`: host-tool checks
    /// the new law's closed loop on the plants of the operating region (the centre ones, and
    /// the offset ones when the setpoint is more than 25 µm off the centre) and refuses naming
    /// the failing plant (exit status 3); the node checks again (adding the measured position
    /// of a rotor that does not levitate). With --force and --watch it is applied under the
    /// watch and rolled back by the node if the vibration grows (exit status 8).
    /// docs/tuning.md.
    Mode {
        /// The control law.
        #[arg(value_parser = mode_parser())]
        mode: Mode,
        /// Watch window, s (0 = none, at most 60): the node rolls back on growing vibration.
        #[arg(long, default_value_t = 0.0, value_name = "SECONDS", value_parser = parse_watch)]
        watch: f64,
        /// --force and --audit-log.
        #[command(flatten)]
        guard: GuardedChange,
    },
    /// Store the node's current parameters in its non-volatile memory.
    Save,
    /// Load the parameters stored in the node's non-volatile memory.
    Load,
    /// Restore the factory defaults on the node (not saved until `save`).
    Defaults,
    /// Write every read-write parameter of the node to FILE (TOML, or JSON when FILE ends in .json).
    Backup {
        /// Output file.
        file: PathBuf,
    },
    /// Write the parameters in FILE to the node, after validating all of them against its catalogue.
    Restore {
        /// Input file written by `backup` (TOML or JSON).
        file: PathBuf,
    },
    /// Show the node's active and latched faults.
    Faults {
        /// Clear the latched faults after showing them.
        #[arg(long)]
        clear: bool,
    },
    /// Lift the rotor off its protective bearing (when landed; refused, exit 3, while a fault
    /// is latched or while landing). The node levitates in about 0.2 s.
    Enable,
    /// Set the rotor down on its protective bearing (a controlled landing; never refused).
    Land,
    /// Record telemetry to a CSV file (SI units) and a candump-format log, for --duration or until Ctrl-C.
    Log {
        /// Seconds to record; without it, record until Ctrl-C.
        #[arg(long, value_parser = parse_seconds)]
        duration: Option<Duration>,
        /// CSV output, one row per telemetry sample.
        #[arg(long, default_value = "telemetry.csv")]
        csv: PathBuf,
        /// candump -L format output of every frame from the node (canplayer/log2asc read it).
        #[arg(long, default_value = "telemetry.log")]
        candump: PathBuf,
        /// Overwrite the CSV and candump files if they exist (else `log` refuses, sending nothing).
        #[arg(long)]
        force: bool,
    },
    /// Full-rate capture: arms the node's ring (z, i, u, d1, d2, d_hat at every 100 µs step,
    /// 2048 steps), waits for the trigger, uploads it over ISO-TP while the loop runs and writes
    /// CSV (`plot` draws it).
    Capture {
        /// `manual` (triggered by request once the pre-trigger part filled), `fault` (a fault
        /// rising), `d_hat>LEVEL` (|d_hat| above LEVEL V) or `z>LEVEL` (|z| above LEVEL m).
        #[arg(long, default_value = "manual", value_parser = parse_trigger)]
        trigger: proto::capture::Trigger,
        /// Share of the capture before the trigger, 0% to 100%.
        #[arg(long, default_value = "20%", value_parser = parse_pre)]
        pre: u8,
        /// CSV output.
        #[arg(long, short, default_value = "capture.csv")]
        output: PathBuf,
        /// Overwrite the output if it exists (else `capture` refuses, sending nothing).
        #[arg(long)]
        force: bool,
        /// Seconds to wait for the trigger.
        #[arg(long, default_value = "60", value_parser = parse_seconds)]
        wait: Duration,
    },
    /// Send an identified nominal model to the node (docs/sysid.md, "set-model"): FILE is the
    /// model.json or sysid.json that `sysid` writes (or the same keys by hand: mass kg, kxz
    /// N/m, kiz N/A, k_wz A/V, w_pz rad/s). Each value is checked against the catalogue
    /// (model_*) first; then the five are checked as `tune` checks a change (host-tool's 20
    /// plants, then the node's guard), staged and committed together, the observers rebuilt
    /// from the model, under a watch window. A refused model changes nothing (exit 2 for a bad
    /// file, 3 for a guard's refusal, 8 for a rollback).
    SetModel {
        /// The model file (JSON).
        file: PathBuf,
        /// Watch window, s (0 = none, at most 60): the node rolls back on growing vibration.
        #[arg(long, default_value_t = 2.0, value_name = "SECONDS", value_parser = parse_watch)]
        watch: f64,
        /// Keep the designed loop: retune kp, ki, kd from the node's PID and model so that
        /// C' + 1/G_n' = C + 1/G_n (docs/sysid.md), staged with the model in one commit.
        #[arg(long)]
        keep_loop: bool,
        /// --force and --audit-log.
        #[command(flatten)]
        guard: GuardedChange,
    },
    /// System identification in closed loop (docs/sysid.md): at each of --points log-spaced
    /// frequencies the node adds a sine of --amplitude volts to the amplifier input and
    /// correlates i, z and u with it; host-tool fits G_w (k_wz, w_pz) and G_n (Kxz, Kiz; the
    /// mass given) to i/u and z/u and writes sysid.json (points, fit, residuals), model.json
    /// (for set-model) and Bode plots measured beside fitted into the output folder. The rotor
    /// must levitate; the node stops the excitation on a fault, a landing, a mode change, or
    /// when host-tool goes silent.
    Sysid {
        /// Lowest frequency, Hz (1 ..= 4500).
        #[arg(long, default_value_t = 10.0)]
        from: f64,
        /// Highest frequency, Hz (up to 4500: 0.45 of the 10 kHz sampling rate).
        #[arg(long, default_value_t = 2000.0)]
        to: f64,
        /// Frequencies, log-spaced (5 ..= 200).
        #[arg(long, default_value_t = 40)]
        points: u32,
        /// Excitation amplitude at the amplifier input, V (the node refuses more than its
        /// sysid_max_amplitude, 0.2 V by default).
        #[arg(long, default_value_t = 0.02)]
        amplitude: f64,
        /// Fewest whole periods correlated per frequency (1 ..= 255).
        #[arg(long, default_value_t = 10)]
        periods: u8,
        /// Shortest correlation per frequency, s: more periods where they fit in 255.
        #[arg(long, default_value_t = 0.2)]
        min_time: f64,
        /// Rotor mass, kg: given, not fitted (only Kxz/m and Kiz/m are identifiable).
        #[arg(long, default_value_t = controller::nominal::ROTOR_MASS)]
        mass: f64,
        /// Output folder.
        #[arg(long, short, default_value = "sysid")]
        output: PathBuf,
    },
    /// Live view of the node's telemetry, updated in place until Ctrl-C (or --duration).
    Monitor {
        /// Seconds to run; without it, until Ctrl-C.
        #[arg(long, value_parser = parse_seconds)]
        duration: Option<Duration>,
    },
    /// List the nodes on the bus, their J1939 address claims and DM1s (active DTCs): sends one
    /// J1939 Request for Address Claimed, then listens for heartbeats and telemetry and
    /// shows each node's id, protocol version, mode, flags and uptime. --node is not used.
    Scan {
        /// Seconds to listen.
        #[arg(long, value_parser = parse_seconds, default_value = "2")]
        duration: Duration,
    },
    /// Plot a `log` or `capture` CSV as SVG: displacement, coil current, command and the disturbance
    /// estimates (d1, d2 and the fused d_hat) over the node's time. Needs no bus.
    Plot {
        /// The CSV written by `host-tool log` or `host-tool capture`.
        csv: PathBuf,
        /// SVG output; default: the CSV's path with `.svg`.
        #[arg(long, short)]
        output: Option<PathBuf>,
    },
    /// Generate a random node key (AES-128, from the operating system) into FILE, mode 0600,
    /// never overwriting one; without FILE into the development key of --node (the file
    /// `vcan-sim run` provisions and host-tool finds). Needs no bus.
    Keygen {
        /// Output file.
        file: Option<PathBuf>,
    },
    /// The node's diagnostic trouble codes over UDS (ISO 14229-1): those that failed since the
    /// last clear, with status bits, snapshots and counters (docs/diagnostics.md).
    Dtc {
        /// Every supported DTC, with its status (also those that never failed).
        #[arg(long)]
        all: bool,
        /// Clear every DTC after showing them (extended session and SecurityAccess with the
        /// node's key, done by host-tool; the latched faults behind them are cleared too).
        #[arg(long)]
        clear: bool,
    },
    /// Read or write UDS data identifiers (identification, parameters, live data).
    Did {
        /// Read or write.
        #[command(subcommand)]
        action: DidAction,
    },
    /// UDS SecurityAccess with the node's key (writes that need it unlock on their own).
    Security {
        /// What to do.
        #[command(subcommand)]
        action: SecurityAction,
    },
    /// Write the DBC database of the node's telemetry and heartbeat frames.
    Dbc {
        /// Output file; stdout when absent.
        #[arg(long, short)]
        output: Option<PathBuf>,
    },
}

/// The options every guarded change shares (`tune`, `mode`, `set-model`).
#[derive(Debug, Clone, clap::Args)]
pub struct GuardedChange {
    /// Apply even if a guard refuses: skips host-tool's refusal and asks the node to apply
    /// under the watch window, which is then mandatory.
    #[arg(long)]
    pub force: bool,
    /// Append a JSON line per change here [default: $XDG_STATE_HOME/amb-host-tool/audit.jsonl].
    #[arg(long, value_name = "FILE")]
    pub audit_log: Option<PathBuf>,
}

/// `did` actions.
#[derive(Debug, Clone, Subcommand)]
pub enum DidAction {
    /// Read DIDs (UDS 22): hex ids (F195, 0x4002) or parameter names (g_ob).
    Read {
        /// The DIDs.
        #[arg(required = true)]
        ids: Vec<String>,
    },
    /// Write a parameter's DID (UDS 2E, after SecurityAccess) and read it back.
    Write {
        /// The DID (hex) or parameter name.
        id: String,
        /// The value, in the parameter's unit.
        value: String,
    },
}

/// `security` actions.
#[derive(Debug, Clone, Subcommand)]
pub enum SecurityAction {
    /// Unlock SecurityAccess level 1 (checks the key).
    Unlock,
}

/// The control laws as typed on the command line: `proto`'s names, parsed into `proto`'s
/// [`Mode`] (no mode enum of the host's own).
fn mode_parser() -> impl TypedValueParser<Value = Mode> {
    let help = |m: Mode| match m {
        Mode::Pid => "PID only (eq. 5)",
        Mode::Dob => "Conventional disturbance observer (CDOB with g_ob = 0)",
        Mode::Cdob => "Cascade-structured disturbance observer",
    };
    let values = Mode::ALL.map(|m| PossibleValue::new(m.name()).help(help(m)));
    PossibleValuesParser::new(values).map(|name| {
        // Only the possible values above get here, and each names a mode.
        Mode::from_name(&name).unwrap_or_default()
    })
}

/// Parses a node id, decimal (`128`) or hex (`0x80`), 0..=247.
pub fn parse_node(s: &str) -> Result<NodeId, String> {
    let t = s.trim();
    let parsed = match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => t.parse::<u32>(),
    };
    let range = format!("0..={0} (0x00..=0x{0:02X})", NodeId::MAX);
    let raw =
        parsed.map_err(|_| format!("`{s}` is not a node id: give {range}, decimal or 0x-hex"))?;
    u8::try_from(raw).ok().and_then(NodeId::new).ok_or_else(|| {
        format!("node id {s} is out of range: J1939 source addresses of nodes are {range}")
    })
}

fn parse_trigger(s: &str) -> Result<proto::capture::Trigger, String> {
    crate::commands::capture::parse_trigger(s).map_err(|e| e.to_string())
}

fn parse_pre(s: &str) -> Result<u8, String> {
    crate::commands::capture::parse_pre(s).map_err(|e| e.to_string())
}

/// Parses a non-negative, finite number of seconds.
pub fn parse_seconds(s: &str) -> Result<Duration, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if !v.is_finite() || !(0.0..=1.0e7).contains(&v) {
        return Err(format!("`{s}`: seconds must be finite, 0..=1e7"));
    }
    Ok(Duration::from_secs_f64(v))
}

/// A watch window in seconds, checked before the bus: finite, `0 ..= MAX_WATCH_MS / 1000`.
fn parse_watch(s: &str) -> Result<f64, String> {
    let max = f64::from(proto::tune::MAX_WATCH_MS) / 1000.0;
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=max).contains(&v) => Ok(v),
        _ => Err(format!("`{s}`: a watch window is seconds in 0..={max}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn globals_after_the_command_and_negative_values() {
        for (value, args) in [
            ("-1e-4", ["z_ref=-1e-4", "kp=2000"].as_slice()),
            ("-0.0001", ["z_ref", "-0.0001"].as_slice()),
        ] {
            let cli = Cli::try_parse_from(
                [&["host-tool", "set"], args, &["--iface", "vcan9", "--json"]].concat(),
            )
            .unwrap();
            assert_eq!(cli.global.iface, "vcan9", "{value}");
            assert!(cli.global.json);
            match cli.command {
                Command::Set { assignments } => assert_eq!(assignments, args),
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn mode_names_are_protos() {
        for m in Mode::ALL {
            let cli = Cli::try_parse_from(["host-tool", "mode", m.name()]).unwrap();
            assert!(
                matches!(cli.command, Command::Mode { mode, .. } if mode == m),
                "{m:?}"
            );
        }
        assert!(Cli::try_parse_from(["host-tool", "mode", "lqr"]).is_err());
    }

    #[test]
    fn node_ids_in_hex_or_decimal_range_checked() {
        let node = |args: &[&str]| {
            Cli::try_parse_from([&["host-tool"], args, &["info"]].concat())
                .map(|c| c.global.node.get())
                .map_err(|e| e.to_string())
        };
        assert_eq!(node(&[]), Ok(0x80));
        assert_eq!(node(&["--node", "0x80"]), Ok(128));
        assert_eq!(node(&["--node", "0X2a"]), Ok(42));
        assert_eq!(node(&["--node", "247"]), Ok(247));
        assert_eq!(node(&["--node", "0"]), Ok(0));
        for (bad, says) in [
            ("248", "out of range"),
            ("0xF8", "out of range"),
            ("300", "out of range"),
            ("0x", "not a node id"),
            ("-1", "not a node id"),
            ("eighty", "not a node id"),
        ] {
            let e = node(&[&format!("--node={bad}")]).unwrap_err();
            assert!(e.contains(says) && e.contains("0..=247"), "{bad}: {e}");
        }
    }

    #[test]
    fn several_names_and_values_per_command() {
        let cli = Cli::try_parse_from(["host-tool", "get", "kp", "ki", "kd"]).unwrap();
        assert!(matches!(cli.command, Command::Get { names } if names == ["kp", "ki", "kd"]));
        let cli = Cli::try_parse_from(["host-tool", "set", "kp=2000", "z_ref=-1e-4"]).unwrap();
        assert!(
            matches!(cli.command, Command::Set { assignments } if assignments == ["kp=2000", "z_ref=-1e-4"])
        );
        assert!(Cli::try_parse_from(["host-tool", "get"]).is_err());
    }

    #[test]
    fn diagnostics_commands_parse() {
        let cli = Cli::try_parse_from(["host-tool", "did", "read", "F195", "g_ob"]).unwrap();
        assert!(matches!(cli.command,
            Command::Did { action: DidAction::Read { ids } } if ids == ["F195", "g_ob"]));
        let cli = Cli::try_parse_from(["host-tool", "did", "write", "g_ob", "0.5"]).unwrap();
        assert!(matches!(cli.command,
            Command::Did { action: DidAction::Write { id, value } } if id == "g_ob" && value == "0.5"));
        assert!(Cli::try_parse_from(["host-tool", "did", "read"]).is_err());
        let cli = Cli::try_parse_from(["host-tool", "dtc", "--clear", "--json"]).unwrap();
        assert!(
            matches!(
                cli.command,
                Command::Dtc {
                    all: false,
                    clear: true
                }
            ) && cli.global.json
        );
        let cli = Cli::try_parse_from(["host-tool", "security", "unlock"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Security {
                action: SecurityAction::Unlock
            }
        ));
    }

    #[test]
    fn iso_tp_flow_control_options() {
        let cli =
            Cli::try_parse_from(["host-tool", "--block-size", "4", "--stmin", "300us", "info"])
                .unwrap();
        assert_eq!((cli.global.block_size, cli.global.stmin), (4, 0xF3));
        let cli = Cli::try_parse_from(["host-tool", "--stmin", "20ms", "info"]).unwrap();
        assert_eq!(cli.global.stmin, 20);
        for bad in ["128", "150us", "1000us", "fast", "-1"] {
            let e =
                Cli::try_parse_from(["host-tool", &format!("--stmin={bad}"), "info"]).unwrap_err();
            assert!(e.to_string().contains("STmin"), "{bad}: {e}");
        }
        assert!(Cli::try_parse_from(["host-tool", "--block-size", "256", "info"]).is_err());
        assert!(Cli::try_parse_from(["host-tool", "--retries", "11", "info"]).is_err());
    }

    #[test]
    fn seconds() {
        assert_eq!(parse_seconds("0.25").unwrap(), Duration::from_millis(250));
        assert!(parse_seconds("nan").is_err());
        assert!(parse_seconds("-1").is_err());
    }

    #[test]
    fn help_documents_exit_codes() {
        let help = Cli::command().render_long_help().to_string();
        assert!(
            help.contains("Exit status:") && help.contains("5  node silent"),
            "{help}"
        );
    }
}
