//! `vcan-sim sweep` on a small sweep: the same rows whatever the thread count, two shards
//! merged equal one whole run, an interrupted sweep keeps what it did, the metrics agree with
//! a recorded run, and the shipped example parses.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use indicatif::ProgressBar;
use vcan_sim::sweep::output::{PP_SVG, RUNS_FILE, STABILITY_SVG, SUMMARY_FILE};
use vcan_sim::sweep::param::Param;
use vcan_sim::sweep::rows;
use vcan_sim::sweep::run::{Point, run};
use vcan_sim::sweep::{Shard, Spec, execute, merge, write_outputs};

/// 2 × 2 cells × 2 pumps, 0.4 s each, impacts and a sine, the plant drawn.
const SMALL: &str = r#"
name = "small"
[run]
duration_s = 0.4
settle_s = 0.2
runs_per_cell = 2
seed = 7
[plant]
kxz = { uniform = [0.9, 1.1] }
inductance = { normal = [1.0, 0.03] }
[controller]
g_ob = [0.0, 0.7]
tau_ms = [0.3, 0.6]
[disturbance]
injection = "rotor_force"
impact_rate_hz = 40.0
impact_median = 2.0
sine_amplitude = 0.5
sine_freq_hz = 50.0
"#;

fn whole(spec: &Spec, threads: usize) -> Vec<rows::Row> {
    let stop = AtomicBool::new(false);
    let done = execute(
        spec,
        0..spec.runs(),
        Some(threads),
        &ProgressBar::hidden(),
        &stop,
    )
    .unwrap();
    assert_eq!(done.skipped, 0);
    done.rows
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vcan-sim-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap()
}

#[test]
fn the_same_seeds_give_the_same_csv_on_one_and_two_threads() {
    let spec = Spec::parse(SMALL).unwrap();
    assert_eq!(spec.runs(), 8);
    let one = rows::to_string(&whole(&spec, 1)).unwrap();
    let two = rows::to_string(&whole(&spec, 2)).unwrap();
    assert_eq!(one, two);
    // and the rows are real runs: one per index, each pump drawn, p-p measured
    let rows = whole(&spec, 2);
    let idx: Vec<u64> = rows.iter().map(|r| r.index).collect();
    assert_eq!(idx, (0..8).collect::<Vec<_>>());
    assert!(rows.iter().all(|r| r.metrics.pp_um > 1.0), "{one}");
    let kxz = |r: &rows::Row| Point::of(&spec, r.index).get(Param::Kxz);
    assert_ne!(kxz(&rows[0]), kxz(&rows[1]), "two pumps per cell");
    // common random numbers: pump 0 is the same pump in every cell, the runs differ
    assert_eq!(kxz(&rows[0]), kxz(&rows[6]));
    assert_ne!(rows[0].metrics.pp_um, rows[6].metrics.pp_um);
}

#[test]
fn two_shards_merged_equal_one_whole_run() {
    let spec = Spec::parse(SMALL).unwrap();
    let stop = AtomicBool::new(false);
    let whole_dir = scratch("whole");
    write_outputs(&whole_dir, SMALL, &spec, &whole(&spec, 2), None).unwrap();
    let mut shard_dirs = Vec::new();
    for k in 1..=2 {
        let shard = Shard { k, n: 2 };
        let done = execute(
            &spec,
            shard.range(spec.runs()),
            Some(1),
            &ProgressBar::hidden(),
            &stop,
        )
        .unwrap();
        assert_eq!(done.rows.len(), 4);
        let dir = scratch(&format!("shard{k}"));
        write_outputs(&dir, SMALL, &spec, &done.rows, Some(shard.to_string())).unwrap();
        shard_dirs.push(dir);
    }
    // a shard alone is incomplete
    assert!(read(&shard_dirs[0], SUMMARY_FILE).contains("\"complete\": false"));
    let merged_dir = scratch("merged");
    // the order the shards are named in does not matter
    let (summary, _) = merge(&merged_dir, &[shard_dirs[1].clone(), shard_dirs[0].clone()]).unwrap();
    assert!(summary.complete);
    for file in [RUNS_FILE, SUMMARY_FILE, STABILITY_SVG, PP_SVG] {
        assert_eq!(
            read(&merged_dir, file),
            read(&whole_dir, file),
            "{file} of the merge differs from the whole run's"
        );
    }
    // a shard given twice, or shards of another spec, are refused
    let e = merge(
        &scratch("twice"),
        &[shard_dirs[0].clone(), shard_dirs[0].clone()],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("is in both"), "{e}");
    let other = SMALL.replace("seed = 7", "seed = 8");
    let other_dir = scratch("other");
    write_outputs(&other_dir, &other, &Spec::parse(&other).unwrap(), &[], None).unwrap();
    let e = merge(
        &scratch("mixed"),
        &[shard_dirs[0].clone(), other_dir.clone()],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("another spec"), "{e}");
    for d in shard_dirs
        .iter()
        .chain([&whole_dir, &merged_dir, &other_dir])
    {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_stopped_sweep_keeps_what_it_did() {
    let spec = Spec::parse(SMALL).unwrap();
    let stop = AtomicBool::new(true);
    let done = execute(
        &spec,
        0..spec.runs(),
        Some(2),
        &ProgressBar::hidden(),
        &stop,
    )
    .unwrap();
    assert_eq!((done.rows.len(), done.skipped), (0, 8));
    // what a stop leaves (some rows) is written as an incomplete sweep
    let some: Vec<_> = whole(&spec, 2).into_iter().step_by(3).collect();
    let dir = scratch("stopped");
    let (summary, _) = write_outputs(&dir, SMALL, &spec, &some, None).unwrap();
    assert_eq!((summary.runs_done, summary.complete), (3, false));
    assert_eq!(rows::read(&dir.join(RUNS_FILE)).unwrap(), some);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_metrics_agree_with_a_recorded_run() {
    let spec = Spec::parse(SMALL).unwrap();
    let point = Point::of(&spec, 5);
    let m = run(&spec, &point).unwrap();
    let mut scenario = point.scenario(&spec);
    scenario.record_every = 1;
    let outcome = scenario.run().unwrap();
    let z: Vec<f64> = outcome
        .recorder
        .window(spec.settle_s - 1e-9, spec.duration_s)
        .iter()
        .map(|r| r.z)
        .collect();
    // the recorder holds the state at the start of each step, the sweep the state at its end:
    // the same samples but the first and the last
    let inner = &z[1..];
    let pp = inner.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - inner.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(m.stable && outcome.stable());
    assert!(
        (m.pp_um - pp * 1e6).abs() < 0.05 * m.pp_um,
        "{} vs {}",
        m.pp_um,
        pp * 1e6
    );
    let mean = inner.iter().sum::<f64>() / inner.len() as f64;
    let rms = (inner.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / inner.len() as f64).sqrt();
    assert!(
        (m.rms_um - rms * 1e6).abs() < 0.05 * m.rms_um,
        "{} vs {}",
        m.rms_um,
        rms * 1e6
    );
    assert!(m.rms_um < m.pp_um / 2.0);
}

#[test]
fn the_shipped_example_parses_and_answers_the_issue() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/robustness.toml");
    let spec = Spec::parse(&std::fs::read_to_string(path).unwrap()).unwrap();
    let axes: Vec<(&str, usize)> = spec.axes.iter().map(|a| (a.name, a.labels.len())).collect();
    assert_eq!(axes, [("case", 3), ("g_ob", 11), ("tau_ms", 10)]);
    let h = spec.heatmap.unwrap();
    assert_eq!((h.x, h.y), ("g_ob", "tau_ms"));
}

#[test]
fn docs_sweep_md_names_every_key() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/sweep.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let keys = Param::ALL.iter().map(|i| i.key).chain([
        "case",
        "mode",
        "injection",
        "tau_ms",
        "back_emf",
        "duration_s",
        "settle_s",
        "runs_per_cell",
        "seed",
        "sensor_noise",
        "integrator",
        "facet",
        "pp_quantile",
    ]);
    for key in keys {
        assert!(
            doc.contains(&format!("`{key}`")),
            "docs/sweep.md does not name `{key}`"
        );
    }
    for column in rows::header() {
        assert!(
            doc.contains(column),
            "docs/sweep.md does not name the column {column}"
        );
    }
}
