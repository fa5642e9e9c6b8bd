//! The image's report lines ([`firmware_core::report`]), parsed.

use std::collections::BTreeMap;

use anyhow::{Context, Result, bail};
use firmware_core::report::{Item, PREFIX, Stats, TICKS_PER_INSTRUCTION};

/// One verdict of the image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Check {
    /// What was checked.
    pub name: String,
    /// Whether it held.
    pub ok: bool,
    /// The figures behind it.
    pub detail: String,
}

/// Mean and maximum of one item, instructions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instructions {
    /// Measurements.
    pub count: u32,
    /// Mean.
    pub mean: f64,
    /// Largest.
    pub max: f64,
}

/// Everything the image printed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Report {
    /// Timer ticks per item.
    pub stats: BTreeMap<&'static str, Stats>,
    /// Named figures.
    pub values: BTreeMap<String, f64>,
    /// Verdicts, in order.
    pub checks: Vec<Check>,
    /// The replay's outputs: `(u, d_hat)` bit patterns per step.
    pub trace: Vec<(u32, u32)>,
    /// The image's last line said `ok`.
    pub end_ok: bool,
    /// The panic message, if the image panicked.
    pub panic: Option<String>,
}

fn field<'a>(part: Option<&'a str>, key: &str) -> Result<&'a str> {
    part.and_then(|p| p.strip_prefix(key))
        .and_then(|p| p.strip_prefix('='))
        .with_context(|| format!("expected {key}=..."))
}

impl Report {
    /// Parses the image's standard output (lines without [`PREFIX`] are ignored).
    pub fn parse(stdout: &str) -> Result<Report> {
        let mut r = Report::default();
        for line in stdout.lines() {
            let Some(rest) = line.strip_prefix(PREFIX).and_then(|l| l.strip_prefix(' ')) else {
                continue;
            };
            let mut p = rest.split(' ');
            let parsed: Result<()> = (|| {
                match p.next() {
                    Some("stat") => {
                        let name = p.next().context("item")?;
                        let item = Item::from_name(name).context("unknown item")?;
                        let count = field(p.next(), "count")?.parse()?;
                        let sum = field(p.next(), "sum")?.parse()?;
                        let max = field(p.next(), "max")?.parse()?;
                        r.stats.insert(item.name(), Stats { count, sum, max });
                    }
                    Some("value") => {
                        let name = p.next().context("name")?;
                        let v = p.next().context("value")?.parse()?;
                        r.values.insert(name.to_owned(), v);
                    }
                    Some("check") => {
                        let name = p.next().context("name")?.to_owned();
                        let ok = match p.next() {
                            Some("ok") => true,
                            Some("FAIL") => false,
                            other => bail!("verdict {other:?}"),
                        };
                        let detail = p.collect::<Vec<_>>().join(" ");
                        r.checks.push(Check { name, ok, detail });
                    }
                    Some("trace") => {
                        let k: usize = p.next().context("step")?.parse()?;
                        anyhow::ensure!(k == r.trace.len(), "trace step {k} out of order");
                        let u = u32::from_str_radix(p.next().context("u")?, 16)?;
                        let d = u32::from_str_radix(p.next().context("d_hat")?, 16)?;
                        r.trace.push((u, d));
                    }
                    Some("end") => r.end_ok = p.next() == Some("ok"),
                    Some("panic") => r.panic = Some(p.collect::<Vec<_>>().join(" ")),
                    other => bail!("unknown line kind {other:?}"),
                }
                Ok(())
            })();
            parsed.with_context(|| format!("report line {line:?}"))?;
        }
        Ok(r)
    }

    /// An item in instructions: ticks over [`TICKS_PER_INSTRUCTION`], with the timer's own
    /// reads taken off the intervals measured between two reads.
    pub fn instructions(&self, item: Item) -> Option<Instructions> {
        let s = self.stats.get(item.name())?;
        if s.count == 0 {
            return None;
        }
        let overhead = if item.is_interval() {
            let o = self.stats.get(Item::TimerOverhead.name())?;
            o.sum as f64 / f64::from(o.count)
        } else {
            0.0
        };
        Some(Instructions {
            count: s.count,
            mean: (s.sum as f64 / f64::from(s.count) - overhead) / TICKS_PER_INSTRUCTION,
            max: (f64::from(s.max) - overhead) / TICKS_PER_INSTRUCTION,
        })
    }
}
