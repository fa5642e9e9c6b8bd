//! Columns as drawable traces: runs that stop at missing data, reduced to a min/max envelope,
//! and the value range a panel shows.

/// Points kept per trace: a min/max envelope per bucket of time keeps a long log's SVG small
/// while every excursion stays visible.
const BUCKETS: usize = 1500;

/// One column's points, cut into runs wherever a value is missing or the samples leave a gap
/// (more than 3 times the typical spacing), so that a line never bridges missing data.
pub(super) fn runs(
    times: &[f64],
    values: impl Iterator<Item = Option<f64>>,
) -> Vec<Vec<(f64, f64)>> {
    // The typical spacing among distinct times (repeated timestamps would make it zero).
    let mut steps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|&d| d > 0.0)
        .collect();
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
pub(super) fn envelope(run: &[(f64, f64)], t_end: f64) -> Vec<(f64, f64)> {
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
pub(super) fn value_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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
pub(super) struct Trace {
    /// Legend name.
    pub name: &'static str,
    /// Runs of `(t, value)` points, each drawn as one line.
    pub runs: Vec<Vec<(f64, f64)>>,
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
