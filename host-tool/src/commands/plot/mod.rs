//! `plot`: a `log` CSV as an SVG of stacked panels over the node's time: displacement, coil
//! current, control command, and the two channel estimates beside the fused one — the picture
//! of the observer at work that the numbers alone do not give.
//!
//! `log_csv` reads and checks the CSV, `trace` turns columns into drawable runs, `draw`
//! renders them.

mod draw;
mod log_csv;
mod trace;

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::output::Report;
use log_csv::{read_log, time_axis};
use trace::{Trace, runs};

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

/// One stacked panel: its title and the log columns it draws, scaled to the title's unit.
pub(super) struct Panel {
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
    draw::draw(&panels, t_end, &title, &partial).map_err(failed)?;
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
    use draw::COLORS;
    use plotters::style::RGBColor;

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
