//! The demo's plots and CSV, from the simulator's record.

use std::path::{Path, PathBuf};

use crate::experiments::rejection::FIG13_SWITCH_S;
use crate::plot::{Axes, Series, plot};
use crate::sim::disturbance::Injection;
use crate::sim::recorder::{Record, Recorder};

/// Writes the displacement plot, the estimates plot and the CSV into `dir`.
pub fn write(rec: &Recorder, injection: Injection, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut files = Vec::new();
    let path = dir.join(format!("fig13_{}.svg", injection.name()));
    let axes = Axes {
        title: format!(
            "50 Hz disturbance ({} injection): PID, CDOB from {FIG13_SWITCH_S} s",
            injection.name()
        ),
        x_label: "t [s]".into(),
        y_label: "z [µm]".into(),
        log_x: false,
    };
    let trace: Vec<_> = rec
        .records()
        .iter()
        .step_by(10)
        .map(|r| (r.t, r.z_meas * 1e6))
        .collect();
    plot(&path, &axes, &[Series::line("z (measured)", trace)])?;
    files.push(path);
    let est: Vec<_> = rec.records().iter().step_by(10).collect();
    let path = dir.join(format!("estimates_{}.svg", injection.name()));
    let axes = Axes {
        title: "disturbance and its estimates (V at the amplifier input)".into(),
        x_label: "t [s]".into(),
        y_label: "V".into(),
        log_x: false,
    };
    let d = |f: fn(&Record) -> f64| est.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    plot(
        &path,
        &axes,
        &[
            Series::line(
                "d",
                est.iter()
                    .map(|r| (r.t, r.disturbance_volts(injection)))
                    .collect(),
            ),
            Series::line("d1 (DOB A)", d(|r| r.d1)),
            Series::line("d2 (DOB B)", d(|r| r.d2)),
            Series::line("d_hat", d(|r| r.d_hat)),
        ],
    )?;
    files.push(path);
    let csv = dir.join(format!("fig13_{}.csv", injection.name()));
    rec.write_csv(std::fs::File::create(&csv)?)?;
    files.push(csv);
    Ok(files)
}
