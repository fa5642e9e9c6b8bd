//! The commands: each turns the parsed command line into requests and a [`Report`].

pub mod faults;
pub mod info;
pub mod log;
pub mod monitor;
pub mod params;
pub mod plot;
pub mod scan;

use std::time::Duration;

use proto::ids::NodeId;
use serde::Serialize;

use crate::cli::{Cli, Command, Global};
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::exit::Exit;
use crate::output::{Report, emit};
use crate::transport::{Bus, CanBus};

pub use info::{BusLoadReport, bus_load_report};
pub use log::{LogOptions, LogSummary, log_telemetry};
pub use params::fetch_catalogue;

/// Runs the parsed command line; the result's [`Exit`] is the process status.
pub fn run(cli: &Cli) -> Result<Exit> {
    let g = &cli.global;
    match &cli.command {
        Command::Dbc { output } => {
            let text = crate::schema::dbc_text(node_id(g)?);
            match output {
                Some(path) => {
                    std::fs::write(path, &text).map_err(|source| Error::File {
                        path: path.clone(),
                        source,
                    })?;
                    print(
                        g,
                        &Written {
                            file: path.display().to_string(),
                            bytes: text.len(),
                        },
                    )?;
                }
                None => print!("{text}"),
            }
            Ok(Exit::Success)
        }
        Command::Scan { duration } => {
            let mut bus = CanBus::open(&g.iface)?;
            print_result(g, scan::scan(&mut bus, *duration)?)
        }
        Command::Info => print_result(g, info::info(&mut connect(g)?)?),
        Command::Params => print_result(g, params::params(&mut connect(g)?)?),
        Command::Get { name } => print_result(g, params::get(&mut connect(g)?, name)?),
        Command::Set { name, value } => {
            print_result(g, params::set(&mut connect(g)?, name, value)?)
        }
        Command::SetGob { value } => print_result(g, params::set(&mut connect(g)?, "g_ob", value)?),
        Command::Mode { mode } => print_result(g, params::mode(&mut connect(g)?, *mode)?),
        Command::Save => print_result(
            g,
            simple(&mut connect(g)?, proto::messages::Op::Save, "save")?,
        ),
        Command::Load => print_result(
            g,
            simple(&mut connect(g)?, proto::messages::Op::Load, "load")?,
        ),
        Command::Defaults => print_result(
            g,
            simple(&mut connect(g)?, proto::messages::Op::Defaults, "defaults")?,
        ),
        Command::Backup { file } => print_result(g, params::backup(&mut connect(g)?, file)?),
        Command::Restore { file } => print_result(g, params::restore(&mut connect(g)?, file)?),
        Command::Faults { clear } => print_result(g, faults::faults(&mut connect(g)?, *clear)?),
        Command::Log {
            duration,
            csv,
            candump,
        } => {
            let mut client = connect(g)?;
            let opts = LogOptions {
                duration: *duration,
                csv: csv.clone(),
                candump: candump.clone(),
                progress: !g.json,
            };
            let summary = log_telemetry(&mut client, &opts)?;
            print(g, &summary)?;
            Ok(if summary.lost_total() > 0 {
                Exit::Lost
            } else {
                Exit::Success
            })
        }
        Command::Plot { csv, output } => {
            let out = output.clone().unwrap_or_else(|| plot::default_output(csv));
            print_result(g, plot::plot(csv, &out)?)
        }
        Command::Monitor { duration } => {
            monitor::monitor(&mut connect(g)?, *duration, g.json)?;
            Ok(Exit::Success)
        }
    }
}

fn node_id(g: &Global) -> Result<NodeId> {
    NodeId::new(g.node).ok_or_else(|| Error::BadValue {
        name: "--node".into(),
        value: g.node.to_string(),
        expected: format!("a node id 0..={}", NodeId::MAX),
    })
}

/// Opens the interface and a client for `--node`.
pub fn connect(g: &Global) -> Result<Client<CanBus>> {
    let node = node_id(g)?;
    let bus = CanBus::open(&g.iface)?;
    Ok(Client::new(bus, node, g.timeout))
}

fn print<R: Report>(g: &Global, r: &R) -> Result<()> {
    emit(g.json, r).map_err(|source| Error::File {
        path: "<stdout>".into(),
        source,
    })
}

fn print_result<R: Report>(g: &Global, r: R) -> Result<Exit> {
    print(g, &r)?;
    Ok(Exit::Success)
}

/// A file written.
#[derive(Debug, Serialize)]
struct Written {
    file: String,
    bytes: usize,
}

impl Report for Written {
    fn human(&self) -> String {
        format!("wrote {} ({} bytes)", self.file, self.bytes)
    }
}

/// The result of a request without data.
#[derive(Debug, Serialize)]
pub struct Done {
    /// The request.
    pub request: &'static str,
    /// Node id.
    pub node: u8,
    /// Always "ok".
    pub status: &'static str,
}

impl Report for Done {
    fn human(&self) -> String {
        format!("{}: ok (node {})", self.request, self.node)
    }
}

fn simple<B: Bus>(
    client: &mut Client<B>,
    op: proto::messages::Op,
    what: &'static str,
) -> Result<Done> {
    client.info()?;
    match client.request(op, what)? {
        Answer::Done => Ok(Done {
            request: what,
            node: client.node().get(),
            status: "ok",
        }),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: what.into(),
            detail: format!("expected Done, got {other:?}"),
        }),
    }
}

/// How long the logger waits between progress lines and flushes.
pub(crate) const FLUSH_PERIOD: Duration = Duration::from_millis(100);
