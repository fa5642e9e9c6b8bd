//! `capture`: the node's full-rate capture (every control step of z, i, u, d1, d2, d̂) armed
//! with a trigger and a pre-trigger share, waited for, read chunk by chunk over ISO-TP while
//! the loop runs (a progress bar on a terminal), written as CSV in the columns `plot` draws.
//!
//! Everything that can be checked without the bus is checked first: the trigger expression,
//! its level against the capture's code range, the pre-trigger share, the output file.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use proto::U16Le;
use proto::capture::{CHUNK_SAMPLES, CaptureState, CaptureStatus, Codes, Signal, Trigger};
use proto::messages::Op;
use proto::telemetry::LOOP_RATE_HZ;
use serde::Serialize;

use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// How often `host-tool capture` asks for the status while waiting for the trigger.
pub const STATUS_PERIOD: Duration = Duration::from_millis(20);

/// What `capture` does.
#[derive(Debug, Clone)]
pub struct CaptureOptions {
    /// The trigger, as on the wire.
    pub trigger: Trigger,
    /// Pre-trigger share of the capture, %.
    pub pre_percent: u8,
    /// CSV output.
    pub output: PathBuf,
    /// Overwrite the output if it exists.
    pub force: bool,
    /// How long to wait for the trigger.
    pub wait: Duration,
    /// Pause between status requests while waiting ([`STATUS_PERIOD`]; a simulated node in
    /// virtual time, which steps while the host waits for frames, needs none).
    pub status_period: Duration,
    /// Show a progress bar on stderr (only when it is a terminal).
    pub progress: bool,
}

impl CaptureOptions {
    /// Refuses, before the bus is opened, an output that exists (without `force`).
    pub fn check_output(&self) -> Result<()> {
        if !self.force && self.output.exists() {
            return Err(Error::WouldOverwrite {
                path: self.output.clone(),
            });
        }
        Ok(())
    }
}

fn bad_trigger(text: &str, expected: String) -> Error {
    Error::BadValue {
        name: "--trigger".into(),
        value: text.into(),
        expected,
    }
}

/// Parses a trigger: `manual`, `fault`, or `SIGNAL>LEVEL` with SIGNAL `z` (m) or `d_hat`
/// (V) and LEVEL in SI (`|z|>` and `|d_hat|>` too: the node compares magnitudes), e.g.
/// `d_hat>0.05` or `z>50e-6`. The level must be at least one code step of the signal and
/// within its code range.
pub fn parse_trigger(text: &str) -> Result<Trigger> {
    let forms = "manual, fault, d_hat>LEVEL (V) or z>LEVEL (m), e.g. d_hat>0.05";
    let t = text.trim();
    if t.eq_ignore_ascii_case("manual") {
        return Ok(Trigger::Manual);
    }
    if t.eq_ignore_ascii_case("fault") {
        return Ok(Trigger::Fault);
    }
    let (name, level) = t
        .split_once('>')
        .ok_or_else(|| bad_trigger(text, forms.into()))?;
    let name = name.trim().trim_matches('|').trim();
    let signal = match name {
        "z" => Signal::Z,
        "d_hat" => Signal::DHat,
        _ => return Err(bad_trigger(text, forms.into())),
    };
    let level: f64 = level
        .trim()
        .parse()
        .map_err(|_| bad_trigger(text, forms.into()))?;
    let lsb = f64::from(signal.lsb());
    let (lo, hi) = (lsb, i16::MAX as f64 * lsb);
    if !(lo * (1.0 - 1e-6)..=hi * (1.0 + 1e-6)).contains(&level) {
        // shown as f32: the wire constants' shortest decimal form
        let (lsb, lo, hi) = (signal.lsb(), lo as f32, hi as f32);
        return Err(bad_trigger(
            text,
            format!(
                "a level of {} from {lo:e} to {hi} {} (the capture's codes of {lsb:e} {})",
                name,
                signal.unit(),
                signal.unit()
            ),
        ));
    }
    let code = U16Le((level / lsb).round().clamp(1.0, i16::MAX as f64) as u16);
    Ok(match signal {
        Signal::Z => Trigger::AbsZ { level: code },
        _ => Trigger::AbsDHat { level: code },
    })
}

/// Parses the pre-trigger share: `0`..`100`, with or without `%`.
pub fn parse_pre(text: &str) -> Result<u8> {
    let t = text.trim();
    let t = t.strip_suffix('%').unwrap_or(t).trim();
    t.parse::<u8>()
        .ok()
        .filter(|p| *p <= 100)
        .ok_or_else(|| Error::BadValue {
            name: "--pre".into(),
            value: text.into(),
            expected: "a share of the capture from 0% to 100%".into(),
        })
}

/// A finished capture as read from the node.
#[derive(Debug, Clone)]
pub struct Captured {
    /// The node's status when done.
    pub status: CaptureStatus,
    /// Every step's codes, oldest first.
    pub samples: Vec<Codes>,
}

impl Captured {
    /// The controller's step counter of sample `k` (with one gap exact; with more, samples
    /// past the first gap are placed as if every lost step were lost there).
    pub fn step(&self, k: usize) -> u64 {
        let s = &self.status;
        let lost = if s.gap_at.0 != CaptureStatus::NO_GAP && k >= s.gap_at.0 as usize {
            s.lost.0 as u64
        } else {
            0
        };
        s.first_counter.0 as u64 + k as u64 + lost
    }

    /// The value of signal `sig` at sample `k`, SI.
    pub fn value(&self, k: usize, sig: Signal) -> f32 {
        let at = Signal::ALL.iter().position(|s| *s == sig).unwrap_or(0);
        sig.value(self.samples[k][at])
    }
}

/// Arms the capture, waits for it (triggering it by request for a manual trigger once the
/// pre-trigger part has filled), and reads it whole.
pub fn capture<B: Bus>(client: &mut Client<B>, opts: &CaptureOptions) -> Result<Captured> {
    client.info()?;
    let arm = Op::CaptureArm {
        trigger: opts.trigger,
        pre_percent: opts.pre_percent,
    };
    let answer = client.request(arm, "capture arm")?;
    let mut status = expect_status(client, answer, "capture arm")?;
    let pre_target = status.length.0 as usize * opts.pre_percent as usize / 100;
    let deadline = Instant::now() + opts.wait;
    while status.state != CaptureState::Done {
        if opts.trigger == Trigger::Manual
            && status.state == CaptureState::Armed
            && status.recorded.0 as usize >= pre_target
        {
            let answer = client.request(Op::CaptureTrigger, "capture trigger")?;
            status = expect_status(client, answer, "capture trigger")?;
            continue;
        }
        if Instant::now() >= deadline {
            return Err(Error::NotTriggered {
                node: client.node().get(),
                seconds: opts.wait.as_secs_f64(),
                state: format!("{:?}", status.state).to_lowercase(),
            });
        }
        std::thread::sleep(
            opts.status_period
                .min(deadline.saturating_duration_since(Instant::now())),
        );
        let answer = client.request(Op::CaptureStatus, "capture status")?;
        status = expect_status(client, answer, "capture status")?;
    }
    let samples = read_samples(client, status.length.0 as usize, opts.progress)?;
    Ok(Captured { status, samples })
}

fn expect_status<B: Bus>(client: &Client<B>, answer: Answer, what: &str) -> Result<CaptureStatus> {
    match answer {
        Answer::Capture(s) => Ok(s),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: what.into(),
            detail: format!("expected the capture's status, got {other:?}"),
        }),
    }
}

fn read_samples<B: Bus>(
    client: &mut Client<B>,
    length: usize,
    progress: bool,
) -> Result<Vec<Codes>> {
    let bar = if progress && std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(length as u64);
        bar.set_style(
            ProgressStyle::with_template("uploading {bar:40} {pos}/{len} steps ({eta} left)")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut samples = Vec::with_capacity(length);
    while samples.len() < length {
        let index = samples.len();
        let op = Op::CaptureRead {
            index: U16Le(index as u16),
        };
        let codes = match client.request(op, "capture read")? {
            Answer::CaptureChunk { index: at, codes }
                if at as usize == index && !codes.is_empty() && codes.len() <= CHUNK_SAMPLES =>
            {
                codes
            }
            other => {
                return Err(Error::BadAnswer {
                    node: client.node().get(),
                    what: "capture read".into(),
                    detail: format!(
                        "expected 1 to {CHUNK_SAMPLES} steps from step {index}, got {other:?}"
                    ),
                });
            }
        };
        let take = codes.len().min(length - index);
        samples.extend_from_slice(&codes[..take]);
        bar.set_position(samples.len() as u64);
    }
    bar.finish_and_clear();
    Ok(samples)
}

/// The CSV's columns: the sample's place, the node's time, then the signals in SI (the
/// names `plot` reads).
pub const CSV_HEADER: [&str; 11] = [
    "sample",
    "step",
    "node_time_s",
    "trigger_time_s",
    "part",
    "z_m",
    "i_A",
    "u_V",
    "d1_V",
    "d2_V",
    "d_hat_V",
];

/// Writes `cap` as CSV at `path`.
pub fn write_csv(cap: &Captured, path: &Path) -> Result<()> {
    let file_error = |source: std::io::Error| Error::File {
        path: path.to_owned(),
        source,
    };
    let csv_error = |e: csv::Error| file_error(std::io::Error::other(e));
    let mut w = csv::Writer::from_path(path).map_err(csv_error)?;
    w.write_record(CSV_HEADER).map_err(csv_error)?;
    let rate = LOOP_RATE_HZ as f64;
    let pre = cap.status.pre.0 as usize;
    let trigger_step = cap.step(pre.min(cap.samples.len().saturating_sub(1)));
    for k in 0..cap.samples.len() {
        let step = cap.step(k);
        let mut row = vec![
            k.to_string(),
            step.to_string(),
            format!("{:.4}", step as f64 / rate),
            format!("{:.4}", (step as f64 - trigger_step as f64) / rate),
            if k < pre { "pre" } else { "post" }.to_string(),
        ];
        row.extend(
            Signal::ALL
                .iter()
                .map(|&s| format!("{:e}", cap.value(k, s))),
        );
        w.write_record(&row).map_err(csv_error)?;
    }
    w.flush().map_err(file_error)
}

/// What `capture` wrote.
#[derive(Debug, Serialize)]
pub struct CaptureReport {
    /// The CSV file.
    pub file: String,
    /// Steps captured.
    pub samples: usize,
    /// Steps before the trigger.
    pub pre: usize,
    /// The controller's step counter of the first sample.
    pub first_step: u32,
    /// The first sample after steps were lost (the node's loop outran its background), if any.
    pub gap_at: Option<usize>,
    /// Steps lost after the trigger.
    pub lost: u32,
    /// Time covered, s.
    pub seconds: f64,
}

impl CaptureReport {
    /// The report of `cap` written to `file`.
    pub fn new(cap: &Captured, file: &Path) -> Self {
        let s = &cap.status;
        Self {
            file: file.display().to_string(),
            samples: cap.samples.len(),
            pre: s.pre.0 as usize,
            first_step: s.first_counter.0,
            gap_at: (s.gap_at.0 != CaptureStatus::NO_GAP).then_some(s.gap_at.0 as usize),
            lost: s.lost.0 as u32,
            seconds: cap.samples.len() as f64 / LOOP_RATE_HZ as f64,
        }
    }
}

impl Report for CaptureReport {
    fn human(&self) -> String {
        let gap = match self.gap_at {
            Some(at) => format!(
                "; {} steps lost after sample {at} (the node's background fell behind)",
                self.lost
            ),
            None => String::new(),
        };
        format!(
            "wrote {}: {} steps at 10 kHz ({:.1} ms), {} before the trigger, from step {}{gap}",
            self.file,
            self.samples,
            self.seconds * 1e3,
            self.pre,
            self.first_step
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triggers_parse_to_codes_and_bad_ones_are_refused() {
        assert_eq!(parse_trigger("manual").unwrap(), Trigger::Manual);
        assert_eq!(parse_trigger("Fault").unwrap(), Trigger::Fault);
        assert_eq!(
            parse_trigger("d_hat>0.05").unwrap(),
            Trigger::AbsDHat { level: U16Le(500) }
        );
        assert_eq!(
            parse_trigger("|z| > 50e-6").unwrap(),
            Trigger::AbsZ { level: U16Le(5000) }
        );
        for bad in [
            "i>0.1",
            "d_hat<0.05",
            "d_hat>x",
            "d_hat>0",
            "d_hat>4",
            "z>1e-3",
            "z>-1",
        ] {
            let e = parse_trigger(bad).unwrap_err();
            assert!(matches!(e, Error::BadValue { .. }), "{bad}: {e}");
        }
        assert!(
            parse_trigger("d_hat>4")
                .unwrap_err()
                .to_string()
                .contains("from 1e-4 to 3.2767 V")
        );
    }

    #[test]
    fn pre_shares_parse_from_0_to_100_percent() {
        assert_eq!(parse_pre("20%").unwrap(), 20);
        assert_eq!(parse_pre("100").unwrap(), 100);
        assert_eq!(parse_pre("0 %").unwrap(), 0);
        for bad in ["101%", "-1", "20.5%", "", "x"] {
            assert!(parse_pre(bad).is_err(), "{bad}");
        }
    }
}
