//! `vcan-sim paper`: every result of the paper computed on the simulator, printed beside the
//! paper's figure, as one JSON object, and as SVG plots.

use std::path::Path;

use controller::Params;
use serde::Serialize;

use crate::experiments::RunOptions;
use crate::experiments::impacts::{self, ImpactRow};
use crate::experiments::pid_check::{self, PidReport};
use crate::experiments::rejection::{self, Fig13, RejectionRow};
use crate::experiments::sensitivity::{self, SensitivityRow};
use crate::experiments::stability::{self, StabilityRow};
use crate::experiments::tracking::{self, TrackingRow};
use crate::plant::integrator::Integrator;
use crate::plant::sensor::SensorNoise;
use crate::plot::{Axes, PlotError, Series, plot};
use crate::sim::disturbance::{ImpactSpec, Injection};

/// The integrator `vcan-sim paper` uses by default: the exponential one, whose figures agree
/// with the RK4 reference's within the tolerances of `docs/plant.md`
/// (`tests/integrator_accuracy.rs`), about ten times faster.
pub const PAPER_INTEGRATOR: Integrator = Integrator::Exponential;

/// Options of a paper run.
#[derive(Debug, Clone, Copy)]
pub struct PaperOptions {
    /// Number of impact seeds (≥ 3).
    pub seeds: usize,
    /// No progress bars.
    pub quiet: bool,
    /// The plant's integrator.
    pub integrator: Integrator,
}

impl Default for PaperOptions {
    fn default() -> Self {
        Self {
            seeds: 3,
            quiet: false,
            integrator: PAPER_INTEGRATOR,
        }
    }
}

/// What the runs assumed, for the record.
#[derive(Debug, Clone, Serialize)]
pub struct Settings {
    /// Sensor noise.
    pub sensor_noise: SensorNoise,
    /// Impact train before calibration (per injection: the median is scaled).
    pub impact_spec: ImpactSpec,
    /// Impact seeds.
    pub seeds: Vec<u64>,
    /// Shipped controller settings.
    pub shipped: ParamsView,
}

/// Controller settings in the report (f64 for JSON).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ParamsView {
    /// Fusion weight.
    pub g_ob: f64,
    /// `G_LA` time constant, s.
    pub tau_a: f64,
    /// `G_LB` time constant, s.
    pub tau_b: f64,
    /// Current limit, A.
    pub current_limit: f64,
}

impl From<&Params> for ParamsView {
    fn from(p: &Params) -> Self {
        Self {
            g_ob: crate::experiments::dec(p.g_ob),
            tau_a: crate::experiments::dec(p.tau_a),
            tau_b: crate::experiments::dec(p.tau_b),
            current_limit: crate::experiments::dec(p.current_limit),
        }
    }
}

/// The JSON object of `vcan-sim paper --json`.
#[derive(Debug, Clone, Serialize)]
pub struct PaperReport {
    /// PID of eq. 5 (shipped gains) and its margins.
    pub pid: PidReport,
    /// The alternative PID of [`pid_check::ALTERNATIVE`] on the same plants.
    pub pid_alternative: PidReport,
    /// Eq. 17 peaks.
    pub sensitivity_eq17: Vec<SensitivityRow>,
    /// Fig. 12 tracking.
    pub tracking: Vec<TrackingRow>,
    /// Fig. 13 numbers on three positions.
    pub rejection_50hz: Vec<RejectionRow>,
    /// Stability on the six plants.
    pub stability: Vec<StabilityRow>,
    /// Table 3 analogue.
    pub impacts: Vec<ImpactRow>,
    /// Ablation: the impacts' pulse duration (same impulse) at the centre.
    pub impacts_pulse_ablation: Vec<impacts::PulseRow>,
    /// Fig. 13 itself (PID, then CDOB at 1.5 s), per injection.
    pub fig13: Vec<Fig13>,
    /// Fig. 12 at 80 Hz: the settings that produce the paper's untuned and tuned figures
    /// (eq. 8/16) and the closed loop at them.
    pub fig12_80hz: Vec<tracking::Fig12Row>,
    /// Assumptions.
    pub settings: Settings,
    #[serde(skip)]
    traces: Traces,
}

#[derive(Debug, Clone, Default)]
struct Traces {
    tracking: Vec<(TrackingRow, tracking::Trace)>,
    impacts: Vec<(Injection, Vec<[impacts::Trace; 3]>)>,
}

/// Compute everything.
pub fn compute(opts: PaperOptions) -> PaperReport {
    let seeds: Vec<u64> = (1..=opts.seeds.max(3) as u64).collect();
    let run = RunOptions {
        quiet: opts.quiet,
        integrator: opts.integrator,
    };
    let shipped = Params::default();
    let pid = pid_check::check(pid_check::gains(&shipped));
    let sens = sensitivity::table();
    let fits = crate::experiments::fig12_fit::fits();
    let tracking_all = tracking::table(&tracking::settings(&fits), run);
    let tracking_rows: Vec<TrackingRow> = tracking_all.iter().map(|(r, _)| r.clone()).collect();
    let rejection = rejection::table(run);
    let fig13 = Injection::ALL
        .iter()
        .map(|&inj| {
            let a = rejection
                .iter()
                .find(|r| r.injection == inj)
                .map_or(0.0, |r| r.amplitude);
            rejection::fig13(inj, a, opts.integrator)
        })
        .collect();
    let stability = stability::table(run);
    let mut impact_rows = Vec::new();
    let mut impact_traces = Vec::new();
    for inj in Injection::ALL {
        let (rows, traces) = impacts::table(inj, &seeds, run);
        impact_rows.extend(rows);
        impact_traces.push((inj, traces));
    }
    PaperReport {
        pid,
        pid_alternative: pid_check::check(pid_check::ALTERNATIVE),
        sensitivity_eq17: sens,
        fig12_80hz: tracking::compare(&fits, &tracking_rows),
        tracking: tracking_rows,
        rejection_50hz: rejection,
        stability,
        impacts: impact_rows,
        impacts_pulse_ablation: impacts::pulse_ablation(run),
        fig13,
        settings: Settings {
            sensor_noise: SensorNoise::default(),
            impact_spec: ImpactSpec::default(),
            seeds,
            shipped: (&shipped).into(),
        },
        traces: Traces {
            tracking: tracking_all,
            impacts: impact_traces,
        },
    }
}

fn um(v: Option<f64>) -> String {
    v.map_or_else(|| "unstable".to_owned(), |v| format!("{v:.1} µm"))
}

fn ms(v: &Option<crate::experiments::MeanStd>) -> String {
    v.map_or_else(
        || "unstable".to_owned(),
        |m| format!("{:.1} ± {:.1} µm", m.mean, m.std),
    )
}

fn reduction(a: Option<f64>, b: Option<f64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => format!("{:.0} %", 100.0 * (1.0 - a / b)),
        _ => "n/a".to_owned(),
    }
}

impl PaperReport {
    /// The people-readable comparison, paper beside project.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let p = &self.pid;
        s += "PID (eq. 5, shipped gains, loop with ZOH + one-sample delay, plant with back-EMF)\n";
        s += &format!(
            "  gains: kp {:.1} V/m, ki {} s, kd {} s, kf {} s   (paper Table 2: 0.0005, 0.05, 0.01, 0.0002 in undisclosed DSP units)\n",
            p.kp, p.ki, p.kd, p.kf
        );
        for m in &p.plants {
            let g = &m.margins;
            s += &format!(
                "  {:<16} PM {:5.1}°  crossover {:5.0} Hz  GM up {:>6}  GM down {:>7}  |S| peak {:.2}\n",
                m.plant,
                g.phase_margin_deg,
                g.crossover_hz,
                g.gain_margin_up_db
                    .map_or("-".into(), |v| format!("{v:.1} dB")),
                g.gain_margin_down_db
                    .map_or("-".into(), |v| format!("{v:.1} dB")),
                g.sensitivity_peak
            );
        }
        s += "\nFig. 11 / eq. 17: sensitivity peak, tau_a = tau_b = 0.3 ms   (paper: about 1.62 at most, falling as g_ob grows)\n";
        for r in &self.sensitivity_eq17 {
            match r.peak_hz {
                Some(f) => {
                    s += &format!("  g_ob {:.1}: peak {:.3} at {:.0} Hz\n", r.g_ob, r.peak, f)
                }
                None => {
                    s += &format!(
                        "  g_ob {:.1}: no resonant peak (sup |S| = {:.3}, approached as f -> inf)\n",
                        r.g_ob, r.peak
                    )
                }
            }
        }
        s += "\nFig. 12: estimate tracking, CDOB, centre   (paper: 5 Hz negligible deviation; 80 Hz untuned 58.2 % amplitude (41.8 % attenuation), 36° lag; tuned ≈100 %, 14° lag)\n";
        for r in &self.tracking {
            s += &format!(
                "  {:<11} {:>4.0} Hz {:<13} g_ob {:.2} tau {:.1e}/{:.1e}: |d_hat/d| {:.3}, phase {:+6.1}°   (d1 {:.3}, d2 {:.3}){}\n",
                r.injection.name(),
                r.freq_hz,
                r.setting,
                r.g_ob,
                r.tau_a,
                r.tau_b,
                r.amplitude_ratio,
                r.phase_deg,
                r.d1_ratio,
                r.d2_ratio,
                if r.stable { "" } else { "  UNSTABLE" }
            );
        }
        s += "  80 Hz: the settings of eq. 8/16 closest to the paper's figures, and the closed loop there\n";
        for r in &self.fig12_80hz {
            let f = &r.fit;
            s += &format!(
                "  {:<7} {:.3} / {:+.0}°  {:<48} g_ob {:.2} tau {:.3}/{:.3} ms: eq. 8/16 {:.3} / {:+.1}° (miss {:.4}){}",
                f.figure.name,
                f.figure.ratio,
                f.figure.phase_deg,
                f.constraint.label(),
                f.g_ob,
                f.tau_a * 1e3,
                f.tau_b * 1e3,
                f.ratio,
                f.phase_deg,
                f.miss,
                if f.hits { ", hits" } else { "" }
            );
            for c in &r.closed_loop {
                s += &format!(
                    "; closed loop {} {:.3} / {:+.1}°{}",
                    c.injection.name(),
                    c.ratio,
                    c.phase_deg,
                    if c.stable { "" } else { " UNSTABLE" }
                );
            }
            s += "\n";
        }
        s += "\nFig. 13: 50 Hz disturbance, PID then CDOB at 1.5 s   (paper: about 200 µm p-p -> about 25 µm)\n";
        for f in &self.fig13 {
            s += &format!(
                "  {:<11} amplitude {:.4} {}: before {} -> after {}\n",
                f.injection.name(),
                f.amplitude,
                f.injection.unit(),
                um(f.pp_before_um),
                um(f.pp_after_um)
            );
        }
        s += "  50 Hz on three positions (same amplitude):\n";
        for r in &self.rejection_50hz {
            s += &format!(
                "  {:<11} {:<11} PID {:>10}  DOB {:>10}  CDOB {:>10}\n",
                r.injection.name(),
                r.plant,
                um(r.pid_pp_um),
                um(r.dob_pp_um),
                um(r.cdob_pp_um)
            );
        }
        s += "\nStability on the six plants (simulated step response settles, no touchdown, no fault)   (paper: CDOB robust across positions; PID unstable at offsets under impacts)\n";
        for r in &self.stability {
            let l = |x: &crate::experiments::stability::LinearStability| {
                format!("{}/{}/{}", x.pid, x.dob, x.cdob)
            };
            s += &format!(
                "  {:<16} PID {:<5} DOB {:<5} CDOB {:<5}   linear PID/DOB/CDOB: tabulated point {}, operating point {}\n",
                r.plant,
                r.pid,
                r.dob,
                r.cdob,
                l(&r.linear_tabulated),
                l(&r.linear_operating_point)
            );
        }
        s += "\nFigs. 15-17: impacts, first seed   (paper, single runs: centre PID 238, DOB 180, CDOB 110 µm; +0.1 mm PID unstable, DOB 264, CDOB 162; -0.1 mm PID unstable, DOB 256, CDOB 174)\n";
        for r in &self.impacts {
            let first = |m: usize| r.per_seed[m].first().copied().flatten();
            s += &format!(
                "  {:<11} {:+4} µm: PID {:>10}  DOB {:>10}  CDOB {:>10}   CDOB vs DOB {}\n",
                r.injection.name(),
                r.offset_um,
                um(first(0)),
                um(first(1)),
                um(first(2)),
                reduction(first(2), first(1))
            );
        }
        s += "\nTable 3 / Figs. 18-20: impacts over seeds, mean ± std   (paper: 0 µm CDOB 126.7 ± 14.5, DOB 196.0 ± 10.7 (-35 %); -100 µm 189.3 ± 7.5 vs 246.3 ± 14.1 (-23 %); +100 µm 190.3 ± 4.0 vs 250.0 ± 5.3 (-24 %))\n";
        for r in &self.impacts {
            s += &format!(
                "  {:<11} {:+4} µm ({} seeds, median peak {:.3} {}, scaled on {}): PID {:>18}  DOB {:>18}  CDOB {:>18}   CDOB vs DOB {}\n",
                r.injection.name(),
                r.offset_um,
                r.seeds,
                r.median_peak,
                r.injection.unit(),
                r.calibrated_on.unwrap_or("none"),
                ms(&r.pid_pp_um),
                ms(&r.dob_pp_um),
                ms(&r.cdob_pp_um),
                reduction(r.cdob_pp_um.map(|m| m.mean), r.dob_pp_um.map(|m| m.mean))
            );
        }
        s += "\nAblation: same impulse per impact over 1.5 / 5 / 10 ms, centre, mean p-p over 3 seeds (the paper gives no pulse shape)\n";
        for r in &self.impacts_pulse_ablation {
            s += &format!(
                "  {:<11} {:>4.1} ms (median peak {:.3} {}): PID {:>10}  DOB {:>10}  CDOB {:>10}\n",
                r.injection.name(),
                r.pulse_ms,
                r.median_peak,
                r.injection.unit(),
                um(r.pid_pp_um),
                um(r.dob_pp_um),
                um(r.cdob_pp_um)
            );
        }
        s
    }

    /// Write the SVG plots of Figs. 11, 12, 13, 15-17 and 18-20 into `dir`; returns the files.
    pub fn write_plots(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>, PlotError> {
        let mut files = Vec::new();
        let mut emit = |name: &str, axes: Axes, series: Vec<Series>| -> Result<(), PlotError> {
            let path = dir.join(name);
            plot(&path, &axes, &series)?;
            files.push(path);
            Ok(())
        };
        let axes = |title: &str, x: &str, y: &str, log_x: bool| Axes {
            title: title.into(),
            x_label: x.into(),
            y_label: y.into(),
            log_x,
        };
        emit(
            "fig11_sensitivity.svg",
            axes(
                "Fig. 11 analogue: |S| of eq. 17, tau = 0.3 ms",
                "frequency [Hz]",
                "|S|",
                true,
            ),
            sensitivity::curves()
                .into_iter()
                .map(|(g, pts)| Series::line(format!("g_ob = {g}"), pts))
                .collect(),
        )?;
        for inj in Injection::ALL {
            for f in tracking::FREQS_HZ {
                let rows: Vec<_> = self
                    .traces
                    .tracking
                    .iter()
                    .filter(|(r, _)| r.injection == inj && r.freq_hz == f)
                    .collect();
                let Some((_, first)) = rows.first() else {
                    continue;
                };
                let mut series = vec![Series::line(
                    "d (V at amplifier input)",
                    first.iter().map(|p| (p.0, p.1)).collect(),
                )];
                for (r, tr) in &rows {
                    series.push(Series::line(
                        format!("d_hat {}", r.setting),
                        tr.iter().map(|p| (p.0, p.2)).collect(),
                    ));
                }
                emit(
                    &format!("fig12_{}_{}hz.svg", inj.name(), f),
                    axes(
                        &format!(
                            "Fig. 12 analogue: tracking at {f} Hz, {} injection",
                            inj.name()
                        ),
                        "t [s]",
                        "V",
                        false,
                    ),
                    series,
                )?;
            }
        }
        for f in &self.fig13 {
            emit(
                &format!("fig13_{}.svg", f.injection.name()),
                axes(
                    &format!(
                        "Fig. 13 analogue: 50 Hz, PID then CDOB at 1.5 s ({} injection)",
                        f.injection.name()
                    ),
                    "t [s]",
                    "z [µm]",
                    false,
                ),
                vec![Series::line("z (measured)", f.trace.clone())],
            )?;
        }
        let methods = ["PID", "DOB", "CDOB"];
        let fig_of = |off: i32| match off {
            0 => (15, 18),
            100 => (16, 20),
            _ => (17, 19),
        };
        for (inj, traces) in &self.traces.impacts {
            for (k, &off) in impacts::OFFSETS_UM.iter().enumerate() {
                let (fa, fb) = fig_of(off);
                let series = (0..3)
                    .map(|m| Series::line(methods[m], traces[k][m].clone()))
                    .collect();
                emit(
                    &format!("fig{fa}_impacts_{}_{off:+}um.svg", inj.name()),
                    axes(
                        &format!(
                            "Fig. {fa} analogue: impacts at {off:+} µm ({} injection), seed 1",
                            inj.name()
                        ),
                        "t [s]",
                        "z [µm]",
                        false,
                    ),
                    series,
                )?;
                let Some(row) = self
                    .impacts
                    .iter()
                    .find(|r| r.injection == *inj && r.offset_um == off)
                else {
                    continue;
                };
                let series = (0..3)
                    .map(|m| {
                        let pts = row.per_seed[m]
                            .iter()
                            .enumerate()
                            .filter_map(|(s, v)| v.map(|v| ((s + 1) as f64, v)))
                            .collect();
                        Series::markers(methods[m], pts)
                    })
                    .collect();
                emit(
                    &format!("fig{fb}_repeats_{}_{off:+}um.svg", inj.name()),
                    axes(
                        &format!(
                            "Fig. {fb} analogue: p-p over seeds at {off:+} µm ({} injection)",
                            inj.name()
                        ),
                        "seed",
                        "p-p [µm]",
                        false,
                    ),
                    series,
                )?;
            }
        }
        Ok(files)
    }
}
