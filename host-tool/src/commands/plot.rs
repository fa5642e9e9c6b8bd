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
    /// Node time covered, s.
    pub seconds: f64,
    /// Values left out because the field was empty (channel not received) or not finite.
    pub skipped_values: usize,
}

impl Report for PlotReport {
    fn human(&self) -> String {
        format!(
            "wrote {}: {} samples over {:.3} s{}",
            self.file,
            self.samples,
            self.seconds,
            if self.skipped_values > 0 {
                format!(
                    " ({} empty or non-finite values left out)",
                    self.skipped_values
                )
            } else {
                String::new()
            }
        )
    }
}

/// The series of one CSV: time and, per plotted column, its points.
struct Traces {
    /// `(column, points (t - t0, value))` in [`PANELS`] order.
    series: Vec<(&'static str, Vec<(f64, f64)>)>,
    samples: usize,
    seconds: f64,
    skipped: usize,
}

fn bad_file(path: &Path, message: impl Into<String>) -> Error {
    Error::BadLog {
        path: path.to_owned(),
        message: message.into(),
    }
}

fn read_traces(path: &Path) -> Result<Traces> {
    let file = std::fs::File::open(path).map_err(|source| Error::File {
        path: path.to_owned(),
        source,
    })?;
    let mut reader = csv::Reader::from_reader(file);
    let headers = reader
        .headers()
        .map_err(|e| bad_file(path, format!("not a CSV: {e}")))?
        .clone();
    let index = |name: &str| headers.iter().position(|h| h == name);
    let wanted: Vec<&'static str> = std::iter::once(TIME_COLUMN)
        .chain(PANELS.iter().flat_map(|p| p.columns.iter().copied()))
        .collect();
    let missing: Vec<&str> = wanted
        .iter()
        .copied()
        .filter(|c| index(c).is_none())
        .collect();
    if !missing.is_empty() {
        return Err(bad_file(
            path,
            format!(
                "not a `host-tool log` CSV: no column {} (it has: {})",
                missing.join(", "),
                headers.iter().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    let time_at = index(TIME_COLUMN).unwrap_or_default();
    let columns: Vec<(&'static str, usize)> = wanted[1..]
        .iter()
        .map(|&c| (c, index(c).unwrap_or_default()))
        .collect();
    let mut series: Vec<(&'static str, Vec<(f64, f64)>)> =
        columns.iter().map(|&(c, _)| (c, Vec::new())).collect();
    let (mut t0, mut t_last, mut samples, mut skipped) = (None, 0.0, 0, 0);
    for (k, record) in reader.records().enumerate() {
        let row = k + 2; // 1-based, after the header line
        let record = record.map_err(|e| bad_file(path, format!("row {row}: {e}")))?;
        let number = |at: usize, name: &str| -> Result<Option<f64>> {
            let text = record.get(at).unwrap_or("").trim();
            if text.is_empty() {
                return Ok(None);
            }
            text.parse::<f64>().map(Some).map_err(|_| {
                bad_file(
                    path,
                    format!("row {row}, column {name}: `{text}` is not a number"),
                )
            })
        };
        let t = number(time_at, TIME_COLUMN)?
            .filter(|t| t.is_finite())
            .ok_or_else(|| bad_file(path, format!("row {row}: no finite {TIME_COLUMN}")))?;
        let t = t - *t0.get_or_insert(t);
        t_last = t;
        samples += 1;
        for ((name, at), (_, points)) in columns.iter().zip(series.iter_mut()) {
            match number(*at, name)? {
                Some(v) if v.is_finite() => points.push((t, v)),
                _ => skipped += 1,
            }
        }
    }
    if samples == 0 {
        return Err(bad_file(path, "no samples: the CSV has a header only"));
    }
    Ok(Traces {
        series,
        samples,
        seconds: t_last,
        skipped,
    })
}

/// `(lo, hi)` of the points with 5 % room; a flat trace gets a visible band around it.
fn value_range<'a>(points: impl Iterator<Item = &'a (f64, f64)>) -> (f64, f64) {
    let (lo, hi) = points.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
        (lo.min(p.1), hi.max(p.1))
    });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-12);
    (lo - pad, hi + pad)
}

fn draw(traces: &Traces, title: &str, out: &Path) -> std::result::Result<(), String> {
    let root = SVGBackend::new(out, (1000, 1000)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let x_end = if traces.seconds > 0.0 {
        traces.seconds
    } else {
        1e-3
    };
    let mut columns = traces.series.iter();
    for (panel, area) in PANELS.iter().zip(root.split_evenly((PANELS.len(), 1))) {
        let series: Vec<(&str, Vec<(f64, f64)>)> = panel
            .columns
            .iter()
            .filter_map(|_| columns.next())
            .map(|(name, pts)| {
                (
                    name.trim_end_matches(['V', 'A', 'm']).trim_end_matches('_'),
                    pts.iter().map(|&(t, v)| (t, v * panel.scale)).collect(),
                )
            })
            .collect();
        let (y0, y1) = value_range(series.iter().flat_map(|(_, p)| p.iter()));
        let mut chart = ChartBuilder::on(&area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .caption(panel.title, ("sans-serif", 15))
            .build_cartesian_2d(0.0..x_end, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("node time [s]")
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (name, points)) in series.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    color.stroke_width(1),
                ))
                .map_err(|e| e.to_string())?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        if series.len() > 1 {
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
/// SVG to `out`.
pub fn plot(csv: &Path, out: &Path) -> Result<PlotReport> {
    let traces = read_traces(csv)?;
    let title = format!(
        "{}: {} samples, {:.3} s",
        csv.file_name().map_or_else(
            || csv.display().to_string(),
            |n| n.to_string_lossy().into_owned()
        ),
        traces.samples,
        traces.seconds
    );
    draw(&traces, &title, out).map_err(|message| Error::File {
        path: out.to_owned(),
        source: std::io::Error::other(message),
    })?;
    Ok(PlotReport {
        file: out.display().to_string(),
        samples: traces.samples,
        seconds: traces.seconds,
        skipped_values: traces.skipped,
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
        // One polyline per channel: z, i, u, d1, d2, d_hat (legend marks are paths too).
        assert!(svg.matches("<polyline").count() >= 6, "six traces");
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
        let _ = std::fs::remove_dir_all(dir);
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
                "row 2, column z_m: `abc` is not a number",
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
        let missing = plot(&dir.join("absent.csv"), &out).unwrap_err();
        assert_eq!(missing.exit(), crate::exit::Exit::Failure, "{missing}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
