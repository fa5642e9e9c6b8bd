//! Figs. 15-20 and Table 3: water-droplet impacts at the centre and at ±100 µm, PID, DOB and
//! CDOB, repeated over seeds. Each seed draws one impact train; all three methods and all
//! three offsets see the same train (paired comparison), the sensor noise uses the same seed.

use controller::Mode;
use serde::Serialize;

use super::RunOptions;
use super::runner::{progress, run_all};
use super::{MeanStd, SETTLE_S};
use crate::plant::cases::PlantCase;
use crate::sim::disturbance::{Disturbances, ImpactSpec, ImpactTrain, Injection, Signal};
use crate::sim::scenario::{Outcome, Scenario};

/// Offsets of the paper, µm.
pub const OFFSETS_UM: [i32; 3] = [0, -100, 100];
/// Length of the impact period, s.
pub const IMPACT_S: f64 = 2.0;
/// Peak-to-peak window after the impacts start, s.
pub const WINDOW_S: (f64, f64) = (0.2, IMPACT_S);
/// Calibration references, tried in turn until one is stable at the centre: DOB to Table 3's
/// mean (196.0 µm), else PID to Fig. 15 (238 µm), else CDOB to Table 3 (126.7 µm).
pub const CALIBRATION: [(Mode, f64); 3] =
    [(Mode::Dob, 196.0), (Mode::Pid, 238.0), (Mode::Cdob, 126.7)];

/// The unit impact train (median peak 1 N, or 10 mV at the amplifier) before calibration.
pub fn unit_spec(injection: Injection) -> ImpactSpec {
    let median = match injection {
        Injection::RotorForce => 1.0,
        Injection::Amplifier => 0.01,
    };
    ImpactSpec {
        median,
        ..ImpactSpec::default()
    }
}

/// Per-seed peak-to-peak of one method, µm (`None`: that seed went unstable).
pub type PerSeed = Vec<Option<f64>>;

/// One row of the Table 3 analogue.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImpactRow {
    /// Injection point.
    pub injection: Injection,
    /// Axial offset, µm.
    pub offset_um: i32,
    /// Number of seeds.
    pub seeds: usize,
    /// Median impact peak after calibration (N or V).
    pub median_peak: f64,
    /// Method whose centre p-p was scaled to the paper's (null: none stable, unit train used).
    pub calibrated_on: Option<&'static str>,
    /// PID p-p over seeds, µm (null if any seed is unstable).
    pub pid_pp_um: Option<MeanStd>,
    /// DOB p-p over seeds, µm.
    pub dob_pp_um: Option<MeanStd>,
    /// CDOB p-p over seeds, µm.
    pub cdob_pp_um: Option<MeanStd>,
    /// Per-seed values `[pid, dob, cdob]`.
    pub per_seed: [PerSeed; 3],
}

fn scenario(injection: Injection, offset_um: i32, mode: Mode, seed: u64, scale: f64) -> Scenario {
    let case = PlantCase::at_offset_um(offset_um).expect("paper offsets");
    let train = ImpactTrain::generate(unit_spec(injection), SETTLE_S, SETTLE_S + IMPACT_S, seed)
        .scaled(scale);
    Scenario {
        disturbances: Disturbances::single(injection, Signal::Impacts(train)),
        seed,
        ..Scenario::new(case, mode, SETTLE_S + IMPACT_S)
    }
}

fn pp(o: &Outcome) -> Option<f64> {
    o.pp_um(SETTLE_S + WINDOW_S.0, SETTLE_S + WINDOW_S.1)
}

fn stats(v: &[Option<f64>]) -> Option<MeanStd> {
    let x: Option<Vec<f64>> = v.iter().copied().collect();
    x.map(|x| MeanStd::of(&x))
}

/// Scale of the unit train that makes the first reference of [`CALIBRATION`] that can reach
/// its target (stably) average that target at the centre, and that reference's mode.
///
/// Secant steps on the scale (the p-p is nearly proportional to it); a step that makes a seed
/// unstable is halved back toward the last stable scale. After 8 steps the stable scale closest
/// to the target is taken if it reaches 80 % of it (near the paper's amplitudes the coil current
/// reaches the 0.4 A limit and p-p grows steeply with the scale). `None` when no reference
/// gets there; the unit train is used then.
pub fn calibrate(injection: Injection, seeds: &[u64], run: RunOptions) -> (f64, Option<Mode>) {
    let pb = progress(8 * seeds.len() * CALIBRATION.len(), "calibrate", run.quiet);
    for (mode, target) in CALIBRATION {
        let (mut scale, mut stable_scale) = (1.0, None::<f64>);
        let mut best: Option<(f64, f64)> = None; // (scale, mean)
        for _ in 0..8 {
            let s: Vec<Scenario> = seeds
                .iter()
                .map(|&k| scenario(injection, 0, mode, k, scale))
                .collect();
            match stats(&run_all(&s, run.integrator, &pb, |_, o| pp(&o))) {
                Some(m) if m.mean > 0.0 => {
                    if best.is_none_or(|b| (m.mean - target).abs() < (b.1 - target).abs()) {
                        best = Some((scale, m.mean));
                    }
                    if (m.mean / target - 1.0).abs() < 0.02 {
                        break;
                    }
                    stable_scale = Some(scale);
                    scale *= (target / m.mean).clamp(0.25, 4.0);
                }
                _ => match stable_scale {
                    Some(good) => scale = 0.5 * (good + scale),
                    None => break,
                },
            }
        }
        if let Some((scale, mean)) = best
            && mean >= 0.8 * target
        {
            pb.finish_and_clear();
            return (scale, Some(mode));
        }
    }
    pb.finish_and_clear();
    (1.0, None)
}

/// A trace for Figs. 15-17: `(t, z_meas µm)` at 1 kHz, one per method, seed `seeds[0]`.
pub type Trace = Vec<(f64, f64)>;

/// The rows for one injection, and the traces `[offset][method]` of the first seed.
pub fn table(
    injection: Injection,
    seeds: &[u64],
    run: RunOptions,
) -> (Vec<ImpactRow>, Vec<[Trace; 3]>) {
    table_at(injection, seeds, calibrate(injection, seeds, run), run)
}

/// [`table`] at a given calibration `(scale of the unit train, method it was scaled on)`: the
/// same impacts under another integrator (the calibration is a discontinuous function of the
/// runs: it stops within 2 % of its target).
pub fn table_at(
    injection: Injection,
    seeds: &[u64],
    (scale, reference): (f64, Option<Mode>),
    run: RunOptions,
) -> (Vec<ImpactRow>, Vec<[Trace; 3]>) {
    let mut scenarios = Vec::new();
    for &off in &OFFSETS_UM {
        for mode in Mode::ALL {
            for &seed in seeds {
                scenarios.push(scenario(injection, off, mode, seed, scale));
            }
        }
    }
    let pb = progress(scenarios.len(), "impacts", run.quiet);
    let first = seeds[0];
    let out = run_all(&scenarios, run.integrator, &pb, |s, o| {
        let trace = (s.seed == first).then(|| {
            o.recorder
                .records()
                .iter()
                .step_by(10)
                .map(|r| (r.t, r.z_meas * 1e6))
                .collect::<Vec<_>>()
        });
        (pp(&o), trace)
    });
    pb.finish_and_clear();
    let n = seeds.len();
    let mut rows = Vec::new();
    let mut traces = Vec::new();
    let median_peak = unit_spec(injection).median * scale;
    for (ko, &offset_um) in OFFSETS_UM.iter().enumerate() {
        let block = |m: usize| &out[(ko * 3 + m) * n..(ko * 3 + m + 1) * n];
        let per: [PerSeed; 3] = [0, 1, 2].map(|m| block(m).iter().map(|v| v.0).collect());
        traces.push([0, 1, 2].map(|m| block(m)[0].1.clone().unwrap_or_default()));
        rows.push(ImpactRow {
            injection,
            offset_um,
            seeds: n,
            median_peak,
            calibrated_on: reference.map(Mode::name),
            pid_pp_um: stats(&per[0]),
            dob_pp_um: stats(&per[1]),
            cdob_pp_um: stats(&per[2]),
            per_seed: per,
        });
    }
    (rows, traces)
}

/// Pulse durations of the ablation, s.
pub const ABLATION_PULSES_S: [f64; 3] = [1.5e-3, 5e-3, 10e-3];
/// Scale of the unit train in the ablation at 1.5 ms (longer pulses keep the same impulse).
pub const ABLATION_SCALE: f64 = 4.0;
/// Seeds of the ablation.
pub const ABLATION_SEEDS: [u64; 3] = [1, 2, 3];

/// One row of the pulse-duration ablation at the centre: mean p-p over [`ABLATION_SEEDS`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PulseRow {
    /// Injection point.
    pub injection: Injection,
    /// Pulse duration, ms.
    pub pulse_ms: f64,
    /// Median peak (N or V); peak × duration is the same in every row.
    pub median_peak: f64,
    /// PID mean p-p, µm (null if a seed is unstable).
    pub pid_pp_um: Option<f64>,
    /// DOB mean p-p, µm.
    pub dob_pp_um: Option<f64>,
    /// CDOB mean p-p, µm.
    pub cdob_pp_um: Option<f64>,
}

/// Does the ranking of the methods depend on the impacts' frequency content? The same impulse
/// per impact delivered over 1.5, 5 and 10 ms, at the centre, both injections.
pub fn pulse_ablation(run: RunOptions) -> Vec<PulseRow> {
    let mut jobs = Vec::new();
    for injection in Injection::ALL {
        for &pulse in &ABLATION_PULSES_S {
            for mode in Mode::ALL {
                for &seed in &ABLATION_SEEDS {
                    jobs.push((injection, pulse, mode, seed));
                }
            }
        }
    }
    let median =
        |inj: Injection, pulse: f64| unit_spec(inj).median * ABLATION_SCALE * 1.5e-3 / pulse;
    let scenarios: Vec<Scenario> = jobs
        .iter()
        .map(|&(inj, pulse, mode, seed)| {
            let spec = ImpactSpec {
                pulse_s: pulse,
                median: median(inj, pulse),
                ..ImpactSpec::default()
            };
            let train = ImpactTrain::generate(spec, SETTLE_S, SETTLE_S + IMPACT_S, seed);
            Scenario {
                disturbances: Disturbances::single(inj, Signal::Impacts(train)),
                seed,
                ..Scenario::new(PlantCase::Centre, mode, SETTLE_S + IMPACT_S)
            }
        })
        .collect();
    let pb = progress(scenarios.len(), "pulses", run.quiet);
    let pps = run_all(&scenarios, run.integrator, &pb, |_, o| pp(&o));
    pb.finish_and_clear();
    let n = ABLATION_SEEDS.len();
    let mut rows = Vec::new();
    for (k, chunk) in pps.chunks(3 * n).enumerate() {
        let (inj, pulse, _, _) = jobs[k * 3 * n];
        let mean = |m: usize| stats(&chunk[m * n..(m + 1) * n]).map(|s| s.mean);
        rows.push(PulseRow {
            injection: inj,
            pulse_ms: pulse * 1e3,
            median_peak: median(inj, pulse),
            pid_pp_um: mean(0),
            dob_pp_um: mean(1),
            cdob_pp_um: mean(2),
        });
    }
    rows
}
