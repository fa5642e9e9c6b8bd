//! Runs many scenarios on the available cores, with a progress bar on stderr.

use indicatif::{ProgressBar, ProgressStyle};

use crate::plant::integrator::Integrator;
use crate::sim::scenario::{Outcome, Scenario};

/// A progress bar for `n` runs (hidden when stderr is not a terminal or `quiet`).
pub fn progress(n: usize, label: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(n as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_prefix(label.to_owned());
    pb
}

/// Run every scenario with the plant integrated by `integrator` and map its outcome with `f`,
/// in parallel; results in input order. A scenario whose settings the controller refuses is a
/// bug in the experiment: it panics.
pub fn run_all<T: Send>(
    scenarios: &[Scenario],
    integrator: Integrator,
    pb: &ProgressBar,
    f: impl Fn(&Scenario, Outcome) -> T + Sync,
) -> Vec<T> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(scenarios.len().max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<T>> = (0..scenarios.len()).map(|_| None).collect();
    let results = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(sc) = scenarios.get(k) else { break };
                    let outcome = Scenario {
                        integrator,
                        ..sc.clone()
                    }
                    .run()
                    .unwrap_or_else(|e| panic!("scenario {k} refused by the controller: {e}"));
                    let v = f(sc, outcome);
                    results.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(v);
                    pb.inc(1);
                }
            });
        }
    });
    out.into_iter()
        .map(|v| v.expect("every scenario ran"))
        .collect()
}
