//! The commands: each turns the parsed command line into requests and a [`Report`].

pub mod bearing;
pub mod capture;
pub mod did;
pub mod dtc;
pub mod faults;
pub mod info;
pub mod j1939_watch;
pub mod log;
pub mod monitor;
pub mod params;
pub mod plot;
pub mod scan;
pub mod security;
pub mod set_model;
pub mod sysid;
pub mod tune;
pub mod uds;

use std::time::Duration;

use serde::Serialize;

use crate::catalogue_cache::CatalogueCache;
use crate::cli::{Cli, Command, DidAction, Global, SecurityAction};
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::exit::Exit;
use crate::isotp::FlowControl;
use crate::output::{Report, emit};
use crate::transport::{Bus, CanBus};

pub use info::{BusLoadReport, bus_load_report};
pub use log::{LogOptions, LogSummary, log_telemetry};

/// Runs the parsed command line; the result's [`Exit`] is the process status. Whatever can be
/// checked without the bus (values against this build's catalogue, input files, output files)
/// is checked before the interface is opened.
pub fn run(cli: &Cli) -> Result<Exit> {
    let g = &cli.global;
    match &cli.command {
        Command::Dbc { output } => {
            let text = crate::schema::dbc_text();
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
        Command::Keygen { file } => {
            let path = match file {
                Some(f) => f.clone(),
                None => crate::keys::dev_key_path(&crate::keys::dev_key_dir()?, g.node),
            };
            crate::keys::write_key_file(&path, &crate::keys::generate()?)?;
            print_result(
                g,
                KeyWritten {
                    file: path.display().to_string(),
                    node: g.node.get(),
                },
            )
        }
        Command::Scan { duration } => {
            let mut bus = CanBus::open(&g.iface)?;
            print_result(g, scan::scan(&mut bus, *duration)?)
        }
        Command::Info => on_client(g, info::info),
        Command::Params => on_client(g, params::params),
        Command::Get { names } => {
            let reads = params::Reads::new(names)?;
            on_client_all(g, |c| params::get(c, &reads))
        }
        Command::Set { assignments } => {
            let writes = params::Writes::parse(assignments)?;
            on_client_all(g, |c| params::set(c, &writes))
        }
        Command::SetGob { value } => {
            let writes = params::Writes::one("g_ob", value)?;
            on_client_all(g, |c| params::set(c, &writes))
        }
        Command::Tune { set, watch, guard } => {
            let opts = tune::TuneOptions {
                writes: params::Writes::parse(set)?,
                watch_s: *watch,
                force: guard.force,
                audit_log: guard.audit_log.clone().or_else(tune::default_audit_log),
            };
            on_client(g, |c| tune::tune(c, &opts))
        }
        Command::SetModel {
            file,
            watch,
            keep_loop,
            guard,
        } => {
            let opts = set_model::SetModelOptions {
                file: file.clone(),
                watch_s: *watch,
                force: guard.force,
                keep_loop: *keep_loop,
                audit_log: guard.audit_log.clone().or_else(tune::default_audit_log),
            };
            set_model::model_writes(file)?; // the file, checked before the bus
            on_client(g, |c| set_model::set_model(c, &opts))
        }
        Command::Audit => on_client(g, tune::audit),
        Command::Mode { mode, watch, guard } => {
            let opts = tune::TuneOptions {
                writes: params::Writes::one("mode", mode.name())?,
                watch_s: *watch,
                force: guard.force,
                audit_log: guard.audit_log.clone().or_else(tune::default_audit_log),
            };
            on_client(g, |c| tune::mode(c, *mode, &opts))
        }
        Command::Save => on_client(g, |c| simple(c, proto::messages::Op::Save, "save")),
        Command::Load => on_client(g, |c| simple(c, proto::messages::Op::Load, "load")),
        Command::Defaults => on_client(g, |c| simple(c, proto::messages::Op::Defaults, "defaults")),
        Command::Backup { file } => {
            params::check_backup_target(file)?;
            on_client(g, |c| params::backup(c, file))
        }
        Command::Restore { file } => {
            let restore = params::Restore::read(file)?;
            on_client(g, |c| params::restore(c, &restore))
        }
        Command::Faults { clear } => on_client(g, |c| faults::faults(c, *clear)),
        Command::Enable => on_client(g, bearing::enable),
        Command::Land => on_client(g, bearing::land),
        Command::Log {
            duration,
            csv,
            candump,
            force,
        } => {
            let opts = LogOptions {
                duration: *duration,
                csv: csv.clone(),
                candump: candump.clone(),
                progress: !g.json,
                force: *force,
            };
            opts.check_outputs()?;
            let mut client = connect(g)?;
            let summary = counted(log_telemetry(&mut client, &opts), client.resent())?;
            print_counted(g, &summary, client.resent())?;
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
        Command::Capture {
            trigger,
            pre,
            output,
            force,
            wait,
        } => {
            let opts = capture::CaptureOptions {
                trigger: *trigger,
                pre_percent: *pre,
                output: output.clone(),
                force: *force,
                wait: *wait,
                status_period: capture::STATUS_PERIOD,
                progress: !g.json,
            };
            opts.check_output()?;
            let mut client = connect(g)?;
            let cap = counted(capture::capture(&mut client, &opts), client.resent())?;
            capture::write_csv(&cap, output)?;
            print_counted(
                g,
                &capture::CaptureReport::new(&cap, output),
                client.resent(),
            )?;
            Ok(Exit::Success)
        }
        Command::Sysid {
            from,
            to,
            points,
            amplitude,
            periods,
            min_time,
            mass,
            output,
        } => {
            let opts = sysid::SysidOptions {
                from_hz: *from,
                to_hz: *to,
                points: *points,
                amplitude_v: *amplitude,
                periods: *periods,
                min_time_s: *min_time,
                mass_kg: *mass,
                output: output.clone(),
                status_period: sysid::STATUS_PERIOD,
                progress: !g.json,
            };
            opts.check()?;
            print_result(g, sysid::sysid(&mut connect(g)?, &opts)?)
        }
        Command::Dtc { all, clear } => {
            print_result(g, dtc::dtc(&mut uds_tester(g)?, *all, *clear)?)
        }
        Command::Did { action } => match action {
            DidAction::Read { ids } => {
                let dids = ids
                    .iter()
                    .map(|t| did::parse_did(t))
                    .collect::<Result<Vec<_>>>()?;
                let mut t = uds_tester(g)?;
                let values = did::read(&mut t, &dids)?;
                print_result(
                    g,
                    did::DidReport {
                        node: g.node.get(),
                        dids: values,
                    },
                )
            }
            DidAction::Write { id, value } => {
                let d = did::parse_did(id)?;
                let req = did::write_request(d, value)?;
                print_result(g, did::send_write(&mut uds_tester(g)?, d, &req)?)
            }
        },
        Command::Security {
            action: SecurityAction::Unlock,
        } => print_result(g, security::unlock(&mut uds_tester(g)?)?),
        Command::Monitor { duration } => {
            let mut client = connect(g)?;
            counted(
                monitor::monitor(&mut client, *duration, g.json),
                client.resent(),
            )?;
            Ok(Exit::Success)
        }
    }
}

/// Opens the interface and a client for `--node` with the retries, flow control, catalogue
/// cache and key the options ask for (a key file that is given but unusable is an error
/// before anything is sent).
pub fn connect(g: &Global) -> Result<Client<CanBus>> {
    let key = crate::keys::resolve(g.key_file.as_deref(), g.node)?;
    let bus = CanBus::open(&g.iface)?;
    let cache = match (&g.catalogue_cache, g.no_catalogue_cache) {
        (_, true) => CatalogueCache::disabled(),
        (Some(dir), false) => CatalogueCache::at(dir),
        (None, false) => CatalogueCache::user_default(),
    };
    Ok(Client::new(bus, g.node, g.timeout)
        .with_retries(g.retries)
        .with_flow_control(FlowControl {
            block_size: g.block_size,
            st_min: g.stmin,
        })
        .with_catalogue_cache(cache)
        .with_key(key))
}

/// Opens the interface and a UDS tester of `--node` with the node's key (as [`connect`]
/// finds it), `--timeout`, `--retries` and the flow control asked.
pub fn uds_tester(g: &Global) -> Result<uds::Tester<CanBus>> {
    let key = crate::keys::resolve(g.key_file.as_deref(), g.node)?;
    let bus = CanBus::open(&g.iface)?;
    // linux/can.h: CAN_EFF_FLAG marks the extended format, CAN_EFF_MASK its 29 id bits.
    const EFF_FLAG: u32 = 0x8000_0000;
    const EFF_MASK: u32 = 0x1FFF_FFFF;
    let rx = proto::uds::response_id(g.node).as_raw();
    bus.set_filters(&[(rx | EFF_FLAG, EFF_MASK | EFF_FLAG)])?;
    Ok(uds::Tester::new(
        bus,
        g.node,
        g.timeout,
        g.retries,
        FlowControl {
            block_size: g.block_size,
            st_min: g.stmin,
        },
        key,
    ))
}

/// Runs `f` on a client of `--node` ([`connect`]) and prints its report with the number of
/// requests that had to be resent ([`print_counted`]).
fn on_client<R: Report>(
    g: &Global,
    f: impl FnOnce(&mut Client<CanBus>) -> Result<R>,
) -> Result<Exit> {
    on_client_all(g, |c| f(c).map(|r| vec![r]))
}

/// [`on_client`] for a command with a report per item (`get`, `set`: one line each).
fn on_client_all<R: Report>(
    g: &Global,
    f: impl FnOnce(&mut Client<CanBus>) -> Result<Vec<R>>,
) -> Result<Exit> {
    let mut client = connect(g)?;
    for r in &counted(f(&mut client), client.resent())? {
        print_counted(g, r, client.resent())?;
    }
    Ok(Exit::Success)
}

/// Says on stderr how many requests had to be resent (`resent`, when any), whatever `out`
/// is: a failed command lost frames too.
fn counted<T>(out: Result<T>, resent: u32) -> Result<T> {
    if let Some(note) = crate::output::resent_note(resent) {
        eprintln!("{note}");
    }
    out
}

/// Prints `r` with the resent count (`resent` in the JSON object; the text form has the
/// stderr note of [`counted`]).
fn print_counted<R: Report>(g: &Global, r: &R, resent: u32) -> Result<()> {
    crate::output::emit_counted(g.json, r, resent).map_err(|source| Error::File {
        path: "<stdout>".into(),
        source,
    })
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

/// A key file written by `keygen`.
#[derive(Debug, Serialize)]
struct KeyWritten {
    file: String,
    node: u8,
}

impl Report for KeyWritten {
    fn human(&self) -> String {
        format!(
            "wrote a new key to {} (mode 0600); provision it into node 0x{:02x} (vcan-sim run --key-file {0}) before using it",
            self.file, self.node
        )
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
