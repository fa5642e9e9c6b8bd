//! `vcan-sim demo`: the Fig. 13 scenario in the terminal: a 50 Hz disturbance under PID, CDOB
//! switched on at 1.5 s, a table of peak-to-peak before and after, and plots.

use std::io::Write;
use std::path::{Path, PathBuf};

use controller::Mode;

use crate::disturbance::Injection;
use crate::experiments::rejection::{self, FIG13_DURATION_S, FIG13_SWITCH_S};
use crate::plot::{Axes, Series, plot};
use crate::sim::CONTROL_PERIOD_S;

/// Result of the demo.
#[derive(Debug, Clone)]
pub struct DemoResult {
    /// Disturbance amplitude (N or V).
    pub amplitude: f64,
    /// `(label, p-p µm)` per half-second window.
    pub windows: Vec<(f64, Mode, f64)>,
    /// Peak-to-peak in the 0.5 s before the switch, µm.
    pub pp_before_um: f64,
    /// Peak-to-peak in the last 0.5 s, µm.
    pub pp_after_um: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Run the demo at `injection`, printing to `out` as it goes, plots into `dir`.
pub fn run(injection: Injection, dir: &Path, out: &mut impl Write) -> anyhow::Result<DemoResult> {
    writeln!(
        out,
        "vcan-sim demo: axial AMB, 10 kHz loop with the real controller, plant with back-EMF"
    )?;
    let amplitude = rejection::calibrate(injection, true);
    writeln!(
        out,
        "50 Hz disturbance, {} ({:.4} {}, scaled so PID gives {} µm p-p); CDOB switched on at {} s\n",
        match injection {
            Injection::Amplifier => "a voltage at the amplifier input",
            Injection::RotorForce => "a force on the rotor",
        },
        amplitude,
        injection.unit(),
        rejection::PID_TARGET_PP_UM,
        FIG13_SWITCH_S
    )?;
    let scenario = rejection::fig13_scenario(injection, amplitude);
    let mut sim = scenario.build()?;
    let per = (0.1 / CONTROL_PERIOD_S).round() as u64;
    let mut windows = Vec::new();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut trace = Vec::new();
    let mut switched = false;
    writeln!(out, "   t [s]  law   p-p over 0.1 s")?;
    while sim.time() + 0.5 * CONTROL_PERIOD_S < FIG13_DURATION_S {
        if !switched && sim.time() + 1e-9 >= FIG13_SWITCH_S {
            let p = controller::Params {
                mode: Mode::Cdob,
                ..*sim.law().params()
            };
            sim.law_mut().apply(&p)?;
            switched = true;
            writeln!(out, "   ---- CDOB on ----")?;
        }
        sim.step();
        let r = *sim.recorder().records().last().expect("recording");
        lo = lo.min(r.z_meas);
        hi = hi.max(r.z_meas);
        if sim.steps() % 10 == 0 {
            trace.push((r.t, r.z_meas * 1e6));
        }
        if sim.steps() % per == 0 {
            let pp = (hi - lo) * 1e6;
            let mode = sim.law().sample().mode;
            let bar = "#".repeat((pp / 5.0).round().clamp(0.0, 60.0) as usize);
            writeln!(
                out,
                "  {:6.2}  {:<5} {:6.1} µm {}",
                sim.time(),
                mode.name(),
                pp,
                bar
            )?;
            windows.push((sim.time(), mode, pp));
            lo = f64::INFINITY;
            hi = f64::NEG_INFINITY;
        }
    }
    let rec = sim.recorder();
    let before = rec.z_pp(FIG13_SWITCH_S - 0.5, FIG13_SWITCH_S) * 1e6;
    let after = rec.z_pp(FIG13_DURATION_S - 0.5, FIG13_DURATION_S) * 1e6;
    writeln!(
        out,
        "\n  window            law    p-p        paper (Fig. 13)"
    )?;
    writeln!(
        out,
        "  {:.1}-{:.1} s       PID    {:6.1} µm  about 200 µm",
        FIG13_SWITCH_S - 0.5,
        FIG13_SWITCH_S,
        before
    )?;
    writeln!(
        out,
        "  {:.1}-{:.1} s       CDOB   {:6.1} µm  about 25 µm",
        FIG13_DURATION_S - 0.5,
        FIG13_DURATION_S,
        after
    )?;
    if sim.contact().touchdowns > 0 || !sim.law().faults().is_empty() {
        writeln!(
            out,
            "  note: touchdowns {}, faults {}",
            sim.contact().touchdowns,
            sim.law().faults()
        )?;
    }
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
    let d = |f: fn(&crate::recorder::Record) -> f64| {
        est.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>()
    };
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
    writeln!(out, "\nplots and data written to {}:", dir.display())?;
    for f in &files {
        writeln!(out, "  {}", f.display())?;
    }
    Ok(DemoResult {
        amplitude,
        windows,
        pp_before_um: before,
        pp_after_um: after,
        files,
    })
}
