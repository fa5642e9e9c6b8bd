//! `plot`: a `log` CSV as an SVG of stacked panels over the node's time: displacement, coil
//! current, control command, and the two channel estimates beside the fused one — the picture
//! of the observer at work that the numbers alone do not give.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::output::Report;

/// The columns a plot needs, as `log` writes them, and how each is drawn.
const PANELS: [Panel; 4] = [
    Panel {
        title: "displacement z [µm]",
        columns: &["z_m"],
        scale: 1e6,
    },
    Panel {
        title: "coil current i [A]",
        columns: &["i_A"],
        scale: 1.0,
    },
    Panel {
        title: "control command u [V]",
        columns: &["u_V"],
        scale: 1.0,
    },
    Panel {
        title: "disturbance estimates [V]",
        columns: &["d1_V", "d2_V", "d_hat_V"],
        scale: 1.0,
    },
];
const TIME_COLUMN: &str = "node_time_s";
const HOST_TIME_COLUMN: &str = "host_time_s";
const TIME_DESC: &str = "time from the first sample";
const COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

struct Panel {
    title: &'static str,
    columns: &'static [&'static str],
    scale: f64,
}

/// What `plot` wrote.
#[derive(Debug, Serialize)]
pub struct PlotReport {
    /// The SVG file.
    pub file: String,
    /// Samples (CSV rows) read.
    pub samples: usize,
    /// Time covered, s.
    pub seconds: f64,
    /// The time axis: `node` (sample counter, exact spacing) or `host` (receive time, used when
    /// the node's time goes back: the node restarted during the log).
    pub time_axis: &'static str,
    /// Values left out because the field was empty (channel not received), not finite, or too
    /// large to be a measurement (|value| > 1e30).
    pub skipped_values: usize,
}

impl Report for PlotReport {
    fn human(&self) -> String {
        format!(
            "wrote {}: {} samples over {:.3} s ({} time){}",
            self.file,
            self.samples,
            self.seconds,
            self.time_axis,
            if self.skipped_values > 0 {
                format!(
                    "; {} empty or unplottable values left out",
                    self.skipped_values
                )
            } else {
                String::new()
            }
        )
    }
}

/// Largest magnitude drawn: beyond it a value is no measurement, and plotters' ranges overflow.
const PLOTTABLE: f64 = 1e30;
/// Points kept per trace: a min/max envelope per bucket of time keeps a long log's SVG small
/// while every excursion stays visible.
const BUCKETS: usize = 1500;

/// One row's values, scaled to their panel's unit (`None`: left out).
struct Row {
    node_time: f64,
    host_time: Option<f64>,
    values: Vec<Option<f64>>,
}

/// The rows of a log CSV, checked whole.
struct Log {
    rows: Vec<Row>,
    skipped: usize,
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

fn read_log(path: &Path) -> Result<Log> {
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
fn time_axis(path: &Path, log: &Log) -> Result<(Vec<f64>, &'static str)> {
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

/// One column's points, cut into runs wherever a value is missing or the samples leave a gap
/// (more than 3 times the typical spacing), so that a line never bridges missing data.
fn runs(times: &[f64], values: impl Iterator<Item = Option<f64>>) -> Vec<Vec<(f64, f64)>> {
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let gap = steps
        .get(steps.len() / 2)
        .map_or(f64::INFINITY, |s| 3.0 * s);
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    let mut last_t = f64::NEG_INFINITY;
    for (&t, v) in times.iter().zip(values) {
        let current = out.last_mut().expect("never empty");
        match v {
            Some(v) => {
                if !current.is_empty() && t - last_t > gap {
                    out.push(vec![(t, v)]);
                } else {
                    current.push((t, v));
                }
                last_t = t;
            }
            None if !current.is_empty() => out.push(Vec::new()),
            None => {}
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

/// At most four points per time bucket (first, lowest, highest, last, in time order).
fn envelope(run: &[(f64, f64)], t_end: f64) -> Vec<(f64, f64)> {
    if run.len() <= 2 * BUCKETS {
        return run.to_vec();
    }
    let width = t_end.max(f64::MIN_POSITIVE) / BUCKETS as f64;
    let mut out = Vec::new();
    for bucket in run.chunk_by(|a, b| (a.0 / width).floor() == (b.0 / width).floor()) {
        let lowest = bucket.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1));
        let highest = bucket.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
        let mut keep: Vec<(f64, f64)> = [
            bucket.first().copied(),
            lowest,
            highest,
            bucket.last().copied(),
        ]
        .into_iter()
        .flatten()
        .collect();
        keep.sort_by(|a, b| a.0.total_cmp(&b.0));
        keep.dedup();
        out.extend(keep);
    }
    out
}

/// `(lo, hi)` of the values with 5 % room; a flat trace gets a visible band around it.
fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        span * 0.05
    } else if hi != 0.0 {
        hi.abs() * 0.1
    } else {
        1.0
    };
    (lo - pad, hi + pad)
}

/// A trace: legend name and its runs of points.
struct Trace {
    name: &'static str,
    runs: Vec<Vec<(f64, f64)>>,
}

fn draw(
    panels: &[Vec<Trace>],
    t_end: f64,
    title: &str,
    out: &Path,
) -> std::result::Result<(), String> {
    let root = SVGBackend::new(out, (1000, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let x_end = if t_end > 0.0 { t_end } else { 1e-3 };
    for ((panel, traces), area) in PANELS
        .iter()
        .zip(panels)
        .zip(root.split_evenly((PANELS.len(), 1)))
    {
        let (y0, y1) = value_range(
            traces
                .iter()
                .flat_map(|t| t.runs.iter().flatten().map(|p| p.1)),
        );
        let mut chart = ChartBuilder::on(&area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .caption(panel.title, ("sans-serif", 15))
            .build_cartesian_2d(0.0..x_end, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(format!("{} [s]", TIME_DESC))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, trace) in traces.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            for (n, run) in trace.runs.iter().enumerate() {
                let drawn = if run.len() == 1 {
                    chart
                        .draw_series(run.iter().map(|&p| Circle::new(p, 2, color.filled())))
                        .map_err(|e| e.to_string())?
                } else {
                    chart
                        .draw_series(LineSeries::new(envelope(run, x_end), color.stroke_width(1)))
                        .map_err(|e| e.to_string())?
                };
                if n == 0 {
                    drawn
                        .label(trace.name)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
                }
            }
        }
        if traces.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}

/// The SVG path for `csv` when none is given: the same path with `.svg`.
pub fn default_output(csv: &Path) -> PathBuf {
    csv.with_extension("svg")
}

/// `plot`: reads the `log` CSV at `csv` (checked whole before anything is drawn) and writes the
/// SVG to `out` (through a temporary file, so a failed drawing leaves no partial SVG).
pub fn plot(csv: &Path, out: &Path) -> Result<PlotReport> {
    let same_file = out == csv
        || matches!(
            (std::fs::canonicalize(out), std::fs::canonicalize(csv)),
            (Ok(a), Ok(b)) if a == b
        );
    if same_file {
        return Err(Error::BadValue {
            name: "--output".into(),
            value: out.display().to_string(),
            expected: "a file other than the CSV being plotted".into(),
        });
    }
    let log = read_log(csv)?;
    let (times, axis) = time_axis(csv, &log)?;
    let t_end = times.last().copied().unwrap_or_default();
    let mut column = 0;
    let panels: Vec<Vec<Trace>> = PANELS
        .iter()
        .map(|panel| {
            panel
                .columns
                .iter()
                .map(|&name| {
                    let at = column;
                    column += 1;
                    Trace {
                        name: name.rsplit_once('_').map_or(name, |(n, _)| n),
                        runs: runs(&times, log.rows.iter().map(|r| r.values[at])),
                    }
                })
                .collect()
        })
        .collect();
    let title = format!(
        "{}: {} samples, {t_end:.3} s",
        csv.file_name().map_or_else(
            || csv.display().to_string(),
            |n| n.to_string_lossy().into_owned()
        ),
        log.rows.len(),
    );
    let partial = out.with_extension("svg.partial");
    let failed = |message: String| {
        let _ = std::fs::remove_file(&partial);
        Error::File {
            path: out.to_owned(),
            source: std::io::Error::other(message),
        }
    };
    draw(&panels, t_end, &title, &partial).map_err(failed)?;
    std::fs::rename(&partial, out).map_err(|e| failed(e.to_string()))?;
    Ok(PlotReport {
        file: out.display().to_string(),
        samples: log.rows.len(),
        seconds: t_end,
        time_axis: axis,
        skipped_values: log.skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::csv_header;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("host-tool-plot-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A log CSV of `n` samples at 100 Hz: a 5 Hz sine in every channel.
    fn log_csv(dir: &Path, n: usize) -> PathBuf {
        let path = dir.join("telemetry.csv");
        let mut w = csv::Writer::from_path(&path).unwrap();
        w.write_record(csv_header()).unwrap();
        for k in 0..n {
            let t = k as f64 / 100.0;
            let s = (std::f64::consts::TAU * 5.0 * t).sin();
            let mut row = vec![
                format!("{}", 1.7e9 + t),
                (k * 100).to_string(),
                format!("{t:.4}"),
            ];
            row.extend([s * 1e-6, s * 0.1, s, s * 0.2, s * 0.3, s * 0.25].map(|v| v.to_string()));
            row.extend(["cdob".into(), "0x02".into(), "0x0000".into()]);
            w.write_record(&row).unwrap();
        }
        w.flush().unwrap();
        path
    }

    #[test]
    fn a_log_becomes_four_panels_with_every_channel() {
        let dir = scratch("ok");
        let csv = log_csv(&dir, 200);
        let out = default_output(&csv);
        let report = plot(&csv, &out).unwrap();
        assert_eq!(report.samples, 200);
        assert!((report.seconds - 1.99).abs() < 1e-9, "{}", report.seconds);
        assert_eq!(report.skipped_values, 0);
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..80.min(svg.len())]);
        for label in PANELS.iter().map(|p| p.title).chain(["d1", "d2", "d_hat"]) {
            assert!(svg.contains(label), "{label} in the SVG");
        }
        // Each trace in its colour: z, i, u in the first; d1, d2, d_hat in the three.
        let strokes = |c: RGBColor| {
            svg.matches(&format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2))
                .count()
        };
        assert!(strokes(COLORS[0]) >= 4, "z, i, u and d1 drawn");
        assert!(
            strokes(COLORS[1]) >= 1 && strokes(COLORS[2]) >= 1,
            "d2 and d_hat drawn"
        );
        assert_eq!(report.time_axis, "node");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn empty_and_non_finite_fields_are_left_out_and_counted() {
        let dir = scratch("gaps");
        let csv = dir.join("gaps.csv");
        let header = csv_header().join(",");
        std::fs::write(
            &csv,
            format!(
                "{header}\n1,0,0.0000,1e-6,0.1,,0.2,0.3,0.25,cdob,0x02,0x0000\n2,100,0.0100,NaN,0.1,1,0.2,0.3,0.25,cdob,0x02,0x0000\n"
            ),
        )
        .unwrap();
        let report = plot(&csv, &dir.join("gaps.svg")).unwrap();
        assert_eq!((report.samples, report.skipped_values), (2, 2));
        // Finite but absurd values would overflow the axis ranges: left out too.
        std::fs::write(
            &csv,
            format!(
                "{header}\n1,0,0.0000,1e303,1e308,-1e308,0.2,0.3,0.25,cdob,0x02,0x0000\n2,100,0.0100,1e-6,0.1,1,0.2,0.3,0.25,cdob,0x02,0x0000\n"
            ),
        )
        .unwrap();
        let report = plot(&csv, &dir.join("huge.svg")).unwrap();
        assert_eq!(report.skipped_values, 3);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_node_restart_mid_log_switches_to_host_time() {
        let dir = scratch("restart");
        let csv = log_csv(&dir, 50);
        // Rows after the 20th: the node's counter starts again from 0.
        let text = std::fs::read_to_string(&csv).unwrap();
        let restarted: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(k, line)| {
                if k <= 20 {
                    return line.to_owned();
                }
                let mut f: Vec<String> = line.split(',').map(str::to_owned).collect();
                f[2] = format!("{:.4}", (k - 21) as f64 / 100.0);
                f.join(",")
            })
            .collect();
        std::fs::write(&csv, restarted.join("\n") + "\n").unwrap();
        let report = plot(&csv, &dir.join("restart.svg")).unwrap();
        assert_eq!(report.time_axis, "host");
        assert!((report.seconds - 0.49).abs() < 1e-6, "{}", report.seconds);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn lines_break_at_missing_values_and_gaps() {
        let times = [0.0, 0.01, 0.02, 0.03, 0.04, 0.20, 0.21];
        let values = [
            Some(1.0),
            Some(2.0),
            None,
            Some(3.0),
            Some(4.0),
            Some(5.0),
            Some(6.0),
        ];
        let r = runs(&times, values.into_iter());
        let lens: Vec<usize> = r.iter().map(Vec::len).collect();
        assert_eq!(
            lens,
            [2, 2, 2],
            "cut at the empty value and at the 160 ms gap"
        );
    }

    #[test]
    fn a_long_trace_is_reduced_to_its_envelope() {
        let run: Vec<(f64, f64)> = (0..100_000)
            .map(|k| {
                (
                    k as f64 * 1e-4,
                    if k == 54_321 { 9.0 } else { (k % 7) as f64 },
                )
            })
            .collect();
        let kept = envelope(&run, 10.0);
        assert!(kept.len() <= 4 * BUCKETS, "{} points", kept.len());
        assert!(kept.contains(&run[54_321]), "the spike survives");
        assert!(kept.windows(2).all(|w| w[1].0 >= w[0].0), "in time order");
        assert_eq!(
            envelope(&run[..100], 10.0),
            run[..100],
            "short traces are kept whole"
        );
    }

    #[test]
    fn a_file_that_is_not_a_log_is_refused_and_nothing_is_written() {
        let dir = scratch("bad");
        let out = dir.join("out.svg");
        let cases = [
            ("other.csv", "a,b\n1,2\n", "no column node_time_s"),
            (
                "header-only.csv",
                &format!("{}\n", csv_header().join(",")),
                "no samples",
            ),
            (
                "word.csv",
                &format!(
                    "{}\n1,0,0.0,abc,0.1,1,0.2,0.3,0.25,cdob,0x02,0x0000\n",
                    csv_header().join(",")
                ),
                "line 2, column z_m: `abc` is not a number",
            ),
        ];
        for (name, text, expected) in cases {
            let csv = dir.join(name);
            std::fs::write(&csv, text).unwrap();
            let err = plot(&csv, &out).unwrap_err();
            assert!(err.to_string().contains(expected), "{name}: {err}");
            assert_eq!(err.exit(), crate::exit::Exit::Usage, "{name}");
            assert!(!out.exists(), "{name}: nothing drawn");
        }
        let csv = log_csv(&dir, 3);
        let onto_itself = plot(&csv, &csv).unwrap_err();
        assert_eq!(
            onto_itself.exit(),
            crate::exit::Exit::Usage,
            "{onto_itself}"
        );
        let kept = std::fs::read_to_string(&csv).unwrap();
        assert!(kept.starts_with("host_time_s"), "the log is kept");
        let missing = plot(&dir.join("absent.csv"), &out).unwrap_err();
        assert_eq!(missing.exit(), crate::exit::Exit::Failure, "{missing}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
