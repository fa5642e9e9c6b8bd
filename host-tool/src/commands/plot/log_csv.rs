//! Reading a `host-tool log` CSV for `plot`: checked whole (columns, numbers, a time that runs
//! forward) before anything is drawn.

use std::path::Path;

use super::PANELS;
use crate::error::{Error, Result};

pub(super) const TIME_COLUMN: &str = "node_time_s";
const HOST_TIME_COLUMN: &str = "host_time_s";

/// Largest magnitude drawn: beyond it a value is no measurement, and plotters' ranges overflow.
const PLOTTABLE: f64 = 1e30;
/// One row's values, scaled to their panel's unit (`None`: left out).
pub(super) struct Row {
    node_time: f64,
    host_time: Option<f64>,
    /// The plotted columns in [`PANELS`] order.
    pub values: Vec<Option<f64>>,
}

/// The rows of a log CSV, checked whole.
pub(super) struct Log {
    /// One per sample, in file order.
    pub rows: Vec<Row>,
    /// Values left out (empty, not finite, or beyond [`PLOTTABLE`]).
    pub skipped: usize,
}

fn bad_log(path: &Path, message: impl Into<String>) -> Error {
    Error::BadLog {
        path: path.to_owned(),
        message: message.into(),
    }
}

/// The plotted columns in [`PANELS`] order, with their panel's scale.
fn plotted_columns() -> impl Iterator<Item = (&'static str, f64)> {
    PANELS
        .iter()
        .flat_map(|p| p.columns.iter().map(move |&c| (c, p.scale)))
}

pub(super) fn read_log(path: &Path) -> Result<Log> {
    let file = std::fs::File::open(path).map_err(|source| Error::File {
        path: path.to_owned(),
        source,
    })?;
    let mut reader = csv::Reader::from_reader(file);
    let headers = reader
        .headers()
        .map_err(|e| bad_log(path, format!("not a CSV: {e}")))?
        .clone();
    let index = |name: &str| headers.iter().position(|h| h == name);
    let missing: Vec<&str> = std::iter::once(TIME_COLUMN)
        .chain(plotted_columns().map(|(c, _)| c))
        .filter(|c| index(c).is_none())
        .collect();
    if !missing.is_empty() {
        return Err(bad_log(
            path,
            format!(
                "not a `host-tool log` CSV: no column {} (it has: {})",
                missing.join(", "),
                headers.iter().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    let node_time_at = index(TIME_COLUMN).unwrap_or_default();
    let host_time_at = index(HOST_TIME_COLUMN);
    let columns: Vec<(&str, usize, f64)> = plotted_columns()
        .map(|(c, scale)| (c, index(c).unwrap_or_default(), scale))
        .collect();
    let (mut rows, mut skipped) = (Vec::new(), 0);
    for record in reader.records() {
        let record = record.map_err(|e| bad_log(path, format!("{e}")))?;
        let line = record.position().map_or(0, |p| p.line());
        let number = |at: usize, name: &str| -> Result<Option<f64>> {
            let text = record.get(at).unwrap_or("").trim();
            if text.is_empty() {
                return Ok(None);
            }
            text.parse::<f64>().map(Some).map_err(|_| {
                bad_log(
                    path,
                    format!("line {line}, column {name}: `{text}` is not a number"),
                )
            })
        };
        let node_time = number(node_time_at, TIME_COLUMN)?
            .filter(|t| t.is_finite())
            .ok_or_else(|| {
                bad_log(
                    path,
                    format!("line {line}, column {TIME_COLUMN}: no finite time"),
                )
            })?;
        let host_time = match host_time_at {
            Some(at) => number(at, HOST_TIME_COLUMN)?.filter(|t| t.is_finite()),
            None => None,
        };
        let mut values = Vec::with_capacity(columns.len());
        for &(name, at, scale) in &columns {
            let v = number(at, name)?
                .map(|v| v * scale)
                .filter(|v| v.abs() <= PLOTTABLE);
            skipped += usize::from(v.is_none());
            values.push(v);
        }
        rows.push(Row {
            node_time,
            host_time,
            values,
        });
    }
    if rows.is_empty() {
        return Err(bad_log(path, "no samples: the CSV has a header only"));
    }
    Ok(Log { rows, skipped })
}

fn non_decreasing(times: impl Iterator<Item = Option<f64>>) -> Option<Vec<f64>> {
    let times: Vec<f64> = times.collect::<Option<_>>()?;
    times.windows(2).all(|w| w[1] >= w[0]).then_some(times)
}

/// The time of each row from its start: the node's sample time, or the host's receive time
/// when the node's goes back (a restart mid-log).
pub(super) fn time_axis(path: &Path, log: &Log) -> Result<(Vec<f64>, &'static str)> {
    let (times, axis) = if let Some(t) = non_decreasing(log.rows.iter().map(|r| Some(r.node_time)))
    {
        (t, "node")
    } else if let Some(t) = non_decreasing(log.rows.iter().map(|r| r.host_time)) {
        (t, "host")
    } else {
        return Err(bad_log(
            path,
            format!("neither {TIME_COLUMN} nor {HOST_TIME_COLUMN} runs forward through the log"),
        ));
    };
    let t0 = times[0];
    Ok((times.into_iter().map(|t| t - t0).collect(), axis))
}
