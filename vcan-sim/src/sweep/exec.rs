//! Running a slice of a sweep on all cores (rayon), with a progress bar showing the rate in
//! simulated seconds per second, and a stop flag (Ctrl-C) that lets the runs in progress finish
//! (at most one per thread), starts no new one, and keeps everything done.
//!
//! Each run is a pure function of the spec and its index ([`super::run`]), so the rows are the
//! same whatever the thread count, and a shard `K/N` is one contiguous slice of the indices.

use std::ops::Range;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use rayon::prelude::*;

use super::rows::Row;
use super::run::{Point, run};
use super::spec::Spec;

/// One of `n` equal slices of a sweep, `k` in `1..=n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which slice, from 1.
    pub k: u64,
    /// How many slices.
    pub n: u64,
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("shard `{s}`: write K/N with 1 <= K <= N, e.g. 2/8");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    /// Its run indices among `total`: slice `k` of `n` as equal as integer division allows.
    pub fn range(self, total: u64) -> Range<u64> {
        let edge = |j: u64| (u128::from(total) * u128::from(j) / u128::from(self.n)) as u64;
        edge(self.k - 1)..edge(self.k)
    }
}

/// A run the controller refused: the spec let through a setting it should not have.
#[derive(Debug, thiserror::Error)]
#[error("run {index}: the controller refused its settings: {source}")]
pub struct RunError {
    /// Run index.
    pub index: u64,
    /// Why.
    pub source: controller::ParamError,
}

/// What [`execute`] did.
#[derive(Debug, Clone)]
pub struct Executed {
    /// The runs done, in index order.
    pub rows: Vec<Row>,
    /// Runs of the slice not done (stopped early).
    pub skipped: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Simulated closed-loop time of the runs done, s.
    pub simulated_s: f64,
}

/// A progress bar for `runs` runs of `duration_s` each, with the rate in simulated s per s.
pub fn progress_bar(runs: u64, duration_s: f64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(runs);
    let style = ProgressStyle::with_template(
        "{prefix} [{bar:30}] {pos}/{len} runs, {sim_rate} simulated s/s, {elapsed} (eta {eta})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .with_key(
        "sim_rate",
        move |s: &ProgressState, w: &mut dyn std::fmt::Write| {
            let wall = s.elapsed().as_secs_f64();
            let rate = if wall > 0.0 {
                s.pos() as f64 * duration_s / wall
            } else {
                0.0
            };
            let _ = write!(w, "{rate:.0}");
        },
    );
    pb.set_style(style);
    pb.set_prefix("sweep");
    pb
}

/// Run `indices` of `spec` on `threads` threads (`None`: one per core), stopping early when
/// `stop` is set.
pub fn execute(
    spec: &Spec,
    indices: Range<u64>,
    threads: Option<usize>,
    pb: &ProgressBar,
    stop: &AtomicBool,
) -> Result<Executed, RunError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .expect("a thread pool");
    let started = Instant::now();
    let len = indices.end - indices.start;
    let first = indices.start;
    let results: Vec<Option<Result<Row, RunError>>> = pool.install(|| {
        (0..len as usize)
            .into_par_iter()
            .map(|k| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let index = first + k as u64;
                let point = Point::of(spec, index);
                let row = run(spec, &point)
                    .map(|m| Row::new(&point, m))
                    .map_err(|source| RunError { index, source });
                pb.inc(1);
                Some(row)
            })
            .collect()
    });
    let mut rows = Vec::with_capacity(results.len());
    let mut skipped = 0;
    for r in results {
        match r {
            Some(row) => rows.push(row?),
            None => skipped += 1,
        }
    }
    Ok(Executed {
        simulated_s: rows.len() as f64 * spec.duration_s,
        rows,
        skipped,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_every_index_once() {
        for total in [0, 1, 7, 12, 1001] {
            for n in 1..=5 {
                let mut next = 0;
                for k in 1..=n {
                    let r = Shard { k, n }.range(total);
                    assert_eq!(r.start, next, "{total} {k}/{n}");
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
        assert_eq!("2/8".parse(), Ok(Shard { k: 2, n: 8 }));
        for bad in ["0/2", "3/2", "2", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
