//! The command line, declared with clap's derive API.

use std::path::PathBuf;
use std::time::Duration;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use proto::Mode;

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
    /// Node id (J1939 source address) of the pump controller on the bus, 0..=247.
    #[arg(long, global = true, env = "AMB_NODE", default_value_t = proto::NodeId::DEFAULT.get())]
    pub node: u8,
    /// Seconds to wait for each answer before declaring the node silent.
    #[arg(long, global = true, default_value = "0.5", value_parser = parse_seconds)]
    pub timeout: Duration,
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
    /// Read one parameter.
    Get {
        /// Parameter name, as listed by `params` (e.g. g_ob).
        name: String,
    },
    /// Write one parameter (validated against the node's catalogue first; a refused write changes nothing).
    Set {
        /// Parameter name, as listed by `params`.
        name: String,
        /// New value in the parameter's unit (SI); modes by name (pid, dob, cdob).
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
    /// Set the fusion gain g_ob of the cascade observer (0..=1, dimensionless).
    SetGob {
        /// New g_ob, 0 (conventional DOB) ..= 1.
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
    /// Switch the control mode (bumpless on the node).
    Mode {
        /// The control law.
        #[arg(value_parser = mode_parser())]
        mode: Mode,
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
    },
    /// Live view of the node's telemetry, updated in place until Ctrl-C (or --duration).
    Monitor {
        /// Seconds to run; without it, until Ctrl-C.
        #[arg(long, value_parser = parse_seconds)]
        duration: Option<Duration>,
    },
    /// List the nodes on the bus: listens (sends nothing) for heartbeats and telemetry and
    /// shows each node's id, protocol version, mode, flags and uptime. --node is not used.
    Scan {
        /// Seconds to listen.
        #[arg(long, value_parser = parse_seconds, default_value = "2")]
        duration: Duration,
    },
    /// Plot a `log` CSV as SVG: displacement, coil current, command and the disturbance
    /// estimates (d1, d2 and the fused d_hat) over the node's time. Needs no bus.
    Plot {
        /// The CSV written by `host-tool log`.
        csv: PathBuf,
        /// SVG output; default: the CSV's path with `.svg`.
        #[arg(long, short)]
        output: Option<PathBuf>,
    },
    /// Write the DBC database of the node's telemetry and heartbeat frames.
    Dbc {
        /// Output file; stdout when absent.
        #[arg(long, short)]
        output: Option<PathBuf>,
    },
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
        let cli = Cli::try_parse_from([
            "host-tool",
            "set",
            "z_ref",
            "-1e-4",
            "--iface",
            "vcan9",
            "--json",
        ])
        .unwrap();
        assert_eq!(cli.global.iface, "vcan9");
        assert!(cli.global.json);
        match cli.command {
            Command::Set { name, value } => {
                assert_eq!((name.as_str(), value.as_str()), ("z_ref", "-1e-4"))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn mode_names_are_protos() {
        for m in Mode::ALL {
            let cli = Cli::try_parse_from(["host-tool", "mode", m.name()]).unwrap();
            assert!(
                matches!(cli.command, Command::Mode { mode } if mode == m),
                "{m:?}"
            );
        }
        assert!(Cli::try_parse_from(["host-tool", "mode", "lqr"]).is_err());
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
