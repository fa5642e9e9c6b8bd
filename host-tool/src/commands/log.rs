//! `log`: telemetry to a CSV file (SI units, one row per sample) and every frame of the node to
//! a candump `-L` log, with lost-frame accounting from the frames' pair counters and
//! the socket's drop counter. Both files are flushed at least every 100 ms and when the socket runs
//! empty (at most every 20 ms), so a killed logger keeps all but its last ~0.1 s.
//!
//! The logger holds a host session for its whole run ([`crate::session`]): it asks for the
//! node's stored telemetry settings inside it, keeps it alive from the receive loop and closes
//! it at the end, so the node streams for exactly as long as someone logs.

use std::fs::File;
use std::io::{BufWriter, IsTerminal};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use proto::ids::Kind;
use proto::telemetry::TelemetryFrame;
use serde::Serialize;

use super::FLUSH_PERIOD;
use super::info::telemetry_settings;
use crate::candump::CandumpWriter;
use crate::client::Client;
use crate::error::{Error, Result};
use crate::gaps::CounterTracker;
use crate::output::Report;
use crate::session::{HostSession, Stream};
use crate::telemetry::{Assembler, Sample, StepClock, csv_header, csv_record, decode};
use crate::transport::Bus;

/// Shortest interval between flushes when the socket runs empty.
const IDLE_FLUSH: Duration = Duration::from_millis(20);

/// What `log` does.
#[derive(Debug, Clone)]
pub struct LogOptions {
    /// How long; `None` until Ctrl-C.
    pub duration: Option<Duration>,
    /// CSV output.
    pub csv: PathBuf,
    /// candump log output.
    pub candump: PathBuf,
    /// Show progress on stderr (only when it is a terminal).
    pub progress: bool,
    /// Overwrite existing output files (else refuse before anything is sent).
    pub force: bool,
}

impl LogOptions {
    /// Refuses, before the bus is opened, outputs that exist (without `force`) or that are
    /// the same file twice.
    pub fn check_outputs(&self) -> Result<()> {
        if self.csv == self.candump {
            return Err(Error::BadValue {
                name: "--csv/--candump".into(),
                value: self.csv.display().to_string(),
                expected: "two different files".into(),
            });
        }
        if !self.force {
            for path in [&self.csv, &self.candump] {
                if path.exists() {
                    return Err(Error::WouldOverwrite { path: path.clone() });
                }
            }
        }
        Ok(())
    }

    /// Creates an output file: without `force` only a new one (so a file that appeared since
    /// [`LogOptions::check_outputs`] is not overwritten either).
    fn create(&self, path: &PathBuf) -> Result<File> {
        let mut open = std::fs::OpenOptions::new();
        open.write(true);
        if self.force {
            open.create(true).truncate(true);
        } else {
            open.create_new(true);
        }
        open.open(path).map_err(|source| match source.kind() {
            std::io::ErrorKind::AlreadyExists => Error::WouldOverwrite { path: path.clone() },
            _ => Error::File {
                path: path.clone(),
                source,
            },
        })
    }
}

/// Counts of one telemetry frame of the pair (`measured`, `estimates_first`, `estimates_second`).
#[derive(Debug, Clone, Serialize)]
pub struct FrameCount {
    /// Frame name.
    pub frame: &'static str,
    /// Frames received.
    pub frames: u64,
    /// Frames missing by the sample number.
    pub lost: u64,
}

/// What a log recorded.
#[derive(Debug, Clone, Serialize)]
pub struct LogSummary {
    /// Seconds recorded.
    pub seconds: f64,
    /// Frames written to the candump log.
    pub frames: u64,
    /// Telemetry frames.
    pub telemetry_frames: u64,
    /// Rows written to the CSV (samples).
    pub samples: u64,
    /// Telemetry frames per second.
    pub frames_per_s: f64,
    /// Frames missing by the pair counters (every telemetry frame).
    pub lost_by_counter: u64,
    /// Frames the socket's receive queue dropped (`SO_RXQ_OVFL`).
    pub dropped_by_socket: u64,
    /// Frames of the node that did not decode.
    pub undecodable: u64,
    /// Decimation the node reported (`None` when it did not answer: listen-only).
    pub decimation: Option<u32>,
    /// Times the node had lost the logger's session (a restart, or a stall past the comm
    /// timeout) and it was opened again.
    pub sessions_reopened: u32,
    /// Counts per telemetry frame.
    pub frames_by_kind: Vec<FrameCount>,
    /// CSV file.
    pub csv: String,
    /// candump file.
    pub candump: String,
}

impl LogSummary {
    /// All losses.
    pub fn lost_total(&self) -> u64 {
        self.lost_by_counter + self.dropped_by_socket
    }
}

impl Report for LogSummary {
    fn human(&self) -> String {
        let mut s = format!(
            "logged {:.2} s: {} samples to {}, {} frames to {} ({:.0} telemetry frames/s)\n",
            self.seconds, self.samples, self.csv, self.frames, self.candump, self.frames_per_s
        );
        s.push_str(&format!(
            "lost: {} by sample counter, {} dropped by the socket{}\n",
            self.lost_by_counter,
            self.dropped_by_socket,
            if self.undecodable > 0 {
                format!(", {} undecodable frames", self.undecodable)
            } else {
                String::new()
            }
        ));
        if self.sessions_reopened > 0 {
            s.push_str(&format!(
                "the node lost the session {} time(s) (restart or stall): reopened\n",
                self.sessions_reopened
            ));
        }
        if self.decimation.is_none() {
            s.push_str(
                "(node did not answer: listen-only; the CSV counts samples, no node time)\n",
            );
        }
        s
    }
}

/// Stop flag set by Ctrl-C / SIGTERM.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Installs the Ctrl-C/SIGTERM handler once; later calls are no-ops.
pub(crate) fn install_stop_handler() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // If a handler cannot be installed the command still runs; only Ctrl-C is cruder.
        let _ = ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::SeqCst));
    });
}

pub(crate) fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::SeqCst)
}

/// Opens a session on the node and streams its stored telemetry settings in it; `None` when
/// the node does not answer (listen-only: whatever it streams by itself is recorded).
pub(crate) fn open_streaming<B: Bus>(
    client: &mut Client<B>,
) -> Result<Option<(HostSession, Stream)>> {
    match client.info() {
        Ok(_) => {}
        Err(Error::Silent { .. }) => return Ok(None),
        Err(e) => return Err(e),
    }
    let (decimation, channels) = telemetry_settings(client)?;
    let stream = Stream {
        decimation,
        channels,
    };
    Ok(Some((HostSession::open(client, Some(stream))?, stream)))
}

/// Runs `body` with the session open, then closes it whatever `body` returned (the loop ends
/// on its duration, Ctrl-C or SIGTERM; an error is reported after the close).
pub(crate) fn in_session<B: Bus, T>(
    client: &mut Client<B>,
    session: Option<HostSession>,
    body: impl FnOnce(&mut Client<B>, &mut Option<HostSession>) -> Result<T>,
) -> Result<T> {
    let mut session = session;
    let out = body(client, &mut session);
    let closed = session.map_or(Ok(()), |s| s.close(client));
    let out = out?;
    closed?;
    Ok(out)
}

/// Keeps `session` alive from a receive loop; `true` when `frame` was its answer.
pub(crate) fn session_frame<B: Bus>(
    client: &Client<B>,
    session: &mut Option<HostSession>,
    frame: &socketcan::CanFrame,
) -> bool {
    session.as_mut().is_some_and(|s| s.take(client, frame))
}

/// The node's step counter now (`sample_counter`), the anchor that puts telemetry samples
/// at their control step.
pub(crate) fn sample_anchor<B: Bus>(client: &mut Client<B>) -> Result<u32> {
    let id = proto::catalogue::id::SAMPLE_COUNTER;
    match client.request(proto::Op::Get { id }, "get sample_counter")? {
        crate::client::Answer::Value { raw, .. } => Ok(raw),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: "get sample_counter".into(),
            detail: format!("expected a value, got {other:?}"),
        }),
    }
}

/// The clock that places samples: anchored when the node answers, counting otherwise.
pub(crate) fn step_clock<B: Bus>(
    client: &mut Client<B>,
    config: Option<(u32, u32)>,
) -> Result<StepClock> {
    Ok(match config {
        Some((decimation, _)) => StepClock::anchored(sample_anchor(client)?, decimation),
        None => StepClock::counting(),
    })
}

/// Records telemetry as `opts` says; see the module docs.
pub fn log_telemetry<B: Bus>(client: &mut Client<B>, opts: &LogOptions) -> Result<LogSummary> {
    opts.check_outputs()?;
    install_stop_handler();
    let (session, config) = match open_streaming(client)? {
        Some((s, st)) => (Some(s), Some((st.decimation, st.channels))),
        None => (None, None),
    };
    in_session(client, session, |client, session| {
        record(client, session, config, opts)
    })
}

fn record<B: Bus>(
    client: &mut Client<B>,
    session: &mut Option<HostSession>,
    config: Option<(u32, u32)>,
    opts: &LogOptions,
) -> Result<LogSummary> {
    let node = client.node();
    let file = |path: &PathBuf| opts.create(path);
    let mut csv = csv::Writer::from_writer(file(&opts.csv)?);
    let csv_io = |source: std::io::Error| Error::File {
        path: opts.csv.clone(),
        source,
    };
    let dump_io = |source: std::io::Error| Error::File {
        path: opts.candump.clone(),
        source,
    };
    let csv_err = |e: csv::Error| csv_io(std::io::Error::other(e));
    csv.write_record(csv_header()).map_err(csv_err)?;
    csv.flush().map_err(csv_io)?;
    let iface = client.bus_mut().iface().to_owned();
    let mut dump = CandumpWriter::new(BufWriter::new(file(&opts.candump)?), &iface);

    let stride = config.map(|(d, _)| d);
    // Each frame's pair counter grows by one per pair whatever the decimation, so listen-only
    // counts losses too.
    let mut trackers: Vec<CounterTracker> = TelemetryFrame::ALL
        .iter()
        .map(|f| CounterTracker::new(f.counter_bits(), 1))
        .collect();
    let clock = step_clock(client, config)?;
    let mut assembler = Assembler::new(config.map(|(_, m)| m), clock);
    let (mut frames, mut telemetry, mut samples, mut undecodable) = (0u64, 0u64, 0u64, 0u64);
    let drops_at_start = client.bus_mut().dropped();
    let start = Instant::now();
    let stop_at = opts.duration.map(|d| start + d);
    let mut last_flush = Instant::now();
    let show = opts.progress && std::io::stderr().is_terminal();

    let write_sample = |csv: &mut csv::Writer<File>, s: &Sample, samples: &mut u64| -> Result<()> {
        csv.write_record(csv_record(s)).map_err(csv_err)?;
        *samples += 1;
        Ok(())
    };
    let flush =
        |csv: &mut csv::Writer<File>, dump: &mut CandumpWriter<BufWriter<File>>| -> Result<()> {
            csv.flush().map_err(csv_io)?;
            dump.flush().map_err(dump_io)
        };

    loop {
        let now = Instant::now();
        if stop_requested() || stop_at.is_some_and(|t| now >= t) {
            break;
        }
        if let Some(s) = session.as_mut() {
            s.tick(client)?;
        }
        let mut wake = stop_at.map_or(now + FLUSH_PERIOD, |t| t.min(now + FLUSH_PERIOD));
        if let Some(s) = session.as_ref() {
            wake = wake.min(s.next_due());
        }
        // Drain without waiting first; wait only when the queue is empty (and flush then).
        let rx = match client.bus_mut().recv_until(now)? {
            Some(rx) => Some(rx),
            None => {
                // Idle: push what was written to the files, at most every IDLE_FLUSH so a
                // bursty stream does not cost two writes per burst.
                if last_flush.elapsed() >= IDLE_FLUSH {
                    flush(&mut csv, &mut dump)?;
                    last_flush = Instant::now();
                }
                client.bus_mut().recv_until(wake)?
            }
        };
        if let Some(rx) = rx {
            if session_frame(client, session, &rx.frame) {
                continue;
            }
            let decoded = decode(node, &rx.frame);
            if decoded == Err(crate::telemetry::Skip::NotOurs) {
                continue;
            }
            // Every frame of the node goes to the candump log, decodable or not.
            dump.write(rx.time, &rx.frame).map_err(dump_io)?;
            frames += 1;
            let Ok(b) = decoded else {
                undecodable += 1;
                continue;
            };
            if let (Some((counter, _)), Kind::Telemetry(f)) = (b.pair_counter(), b.kind()) {
                telemetry += 1;
                trackers[f as usize].observe(u32::from(counter));
                for s in assembler.push(&b, rx.time) {
                    write_sample(&mut csv, &s, &mut samples)?;
                }
            }
        }
        if last_flush.elapsed() >= FLUSH_PERIOD {
            flush(&mut csv, &mut dump)?;
            last_flush = Instant::now();
            if show {
                let lost: u64 = trackers.iter().map(CounterTracker::lost).sum();
                eprint!("\r{samples} samples, {frames} frames, {lost} lost   ");
            }
        }
    }
    for s in assembler.finish() {
        write_sample(&mut csv, &s, &mut samples)?;
    }
    flush(&mut csv, &mut dump)?;
    if show {
        eprintln!();
    }
    let seconds = start.elapsed().as_secs_f64();
    let frames_by_kind: Vec<FrameCount> = TelemetryFrame::ALL
        .iter()
        .zip(&trackers)
        .filter(|(_, t)| t.received() > 0)
        .map(|(f, t)| FrameCount {
            frame: f.name(),
            frames: t.received(),
            lost: t.lost(),
        })
        .collect();
    Ok(LogSummary {
        seconds,
        frames,
        telemetry_frames: telemetry,
        samples,
        frames_per_s: telemetry as f64 / seconds.max(1e-9),
        lost_by_counter: frames_by_kind.iter().map(|c| c.lost).sum(),
        dropped_by_socket: u64::from(client.bus_mut().dropped().wrapping_sub(drops_at_start)),
        undecodable,
        decimation: stride,
        sessions_reopened: session.as_ref().map_or(0, HostSession::reopened),
        frames_by_kind,
        csv: opts.csv.display().to_string(),
        candump: opts.candump.display().to_string(),
    })
}
