//! The JSON summary (`summary.json`): the whole sweep, each grid cell, the worst run, the best
//! cells, and the heatmaps' data, all computed from the rows alone (so a merge of shards gives
//! the summary of the whole run).

use std::collections::BTreeMap;

use serde::Serialize;

use super::rows::Row;
use super::spec::Spec;

/// Quantiles of a set of values (linear interpolation between order statistics).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantiles {
    /// Smallest.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 90 %.
    pub p90: f64,
    /// Largest.
    pub max: f64,
}

/// The `q`-quantile of `sorted` (ascending, not empty).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = q * (sorted.len() - 1) as f64;
    let (k, frac) = (h.floor() as usize, h - h.floor());
    match sorted.get(k + 1) {
        Some(next) => sorted[k] + frac * (next - sorted[k]),
        None => sorted[k],
    }
}

impl Quantiles {
    /// Of `values` (`None` if empty).
    pub fn of(mut values: Vec<f64>) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        values.sort_by(f64::total_cmp);
        Some(Self {
            min: values[0],
            p50: quantile(&values, 0.5),
            p90: quantile(&values, 0.9),
            max: values[values.len() - 1],
        })
    }
}

/// Runs of a set taken together.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// Runs done.
    pub runs: u64,
    /// Of which stable.
    pub stable: u64,
    /// `stable / runs`.
    pub stable_fraction: f64,
    /// Peak-to-peak displacement of the stable runs, µm.
    pub pp_um: Option<Quantiles>,
    /// RMS displacement of the stable runs, µm.
    pub rms_um: Option<Quantiles>,
    /// Longest saturation of any run, s.
    pub saturation_s_max: f64,
    /// Index of its worst run: the unstable one that touched down first, else the largest p-p.
    pub worst_index: u64,
}

fn worse(a: &Row, b: &Row) -> bool {
    let (ma, mb) = (&a.metrics, &b.metrics);
    match (ma.stable, mb.stable) {
        (false, true) => true,
        (true, false) => false,
        (false, false) => {
            let t = |m: &super::run::Metrics| m.first_touchdown_s.unwrap_or(f64::INFINITY);
            t(ma) < t(mb)
        }
        (true, true) => ma.pp_um > mb.pp_um,
    }
}

impl Group {
    fn of<'a>(rows: impl IntoIterator<Item = &'a Row>) -> Option<Self> {
        let mut runs = 0;
        let mut stable = 0;
        let (mut pp, mut rms) = (Vec::new(), Vec::new());
        let mut sat = 0.0_f64;
        let mut worst: Option<&Row> = None;
        for r in rows {
            runs += 1;
            let m = &r.metrics;
            if m.stable {
                stable += 1;
                pp.push(m.pp_um);
                rms.push(m.rms_um);
            }
            sat = sat.max(m.saturation_s);
            if worst.is_none_or(|w| worse(r, w)) {
                worst = Some(r);
            }
        }
        Some(Self {
            runs,
            stable,
            stable_fraction: stable as f64 / runs as f64,
            pp_um: Quantiles::of(pp),
            rms_um: Quantiles::of(rms),
            saturation_s_max: sat,
            worst_index: worst?.index,
        })
    }
}

/// One grid cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Cell number.
    pub cell: u64,
    /// Its value on each grid axis.
    pub at: BTreeMap<&'static str, String>,
    /// Its runs.
    #[serde(flatten)]
    pub group: Group,
}

/// The worst run of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Worst {
    /// Run index.
    pub index: u64,
    /// Its cell's grid values.
    pub at: BTreeMap<&'static str, String>,
    /// What it gave.
    pub metrics: super::run::Metrics,
}

/// A point of the heatmap where every run was stable.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quiet {
    /// Value across.
    pub x: String,
    /// Value up.
    pub y: String,
    /// The heatmap's p-p there, µm.
    pub pp_um: f64,
}

/// The heatmaps' data: per value of the two axes, the runs of every other axis together
/// (of one value of the facet axis, if any).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeatmapData {
    /// The facet axis and its value these runs have (`None`: all runs).
    pub facet: Option<(&'static str, String)>,
    /// Axis across.
    pub x: &'static str,
    /// Axis up.
    pub y: &'static str,
    /// Labels across.
    pub x_labels: Vec<String>,
    /// Labels up.
    pub y_labels: Vec<String>,
    /// Quantile of the stable runs' p-p shown.
    pub pp_quantile: f64,
    /// `stable_fraction[y][x]` (`None`: no run done there).
    pub stable_fraction: Vec<Vec<Option<f64>>>,
    /// `pp_um[y][x]`, µm (`None`: no stable run).
    pub pp_um: Vec<Vec<Option<f64>>>,
    /// Up to five points where every run was stable, lowest p-p first: the answer to "which
    /// settings keep every pump stable and quiet".
    pub best: Vec<Quiet>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The sweep's name.
    pub name: String,
    /// Runs in the whole sweep.
    pub runs_total: u64,
    /// Runs done here.
    pub runs_done: u64,
    /// Every run of the sweep is here.
    pub complete: bool,
    /// The shard these rows are (`K/N`), `None` for a whole or merged sweep.
    pub shard: Option<String>,
    /// Length of each run, s; the metrics window starts at `settle_s`.
    pub duration_s: f64,
    /// Start of the metrics window, s.
    pub settle_s: f64,
    /// Every run done.
    pub overall: Option<Group>,
    /// The worst run.
    pub worst: Option<Worst>,
    /// Up to five cells where every run was stable, lowest worst-case p-p first.
    pub best_cells: Vec<Cell>,
    /// Every cell with at least one run done, in cell order.
    pub cells: Vec<Cell>,
    /// The heatmaps' data: over all runs, then per facet value.
    pub heatmaps: Vec<HeatmapData>,
}

fn at(spec: &Spec, cell: u64) -> BTreeMap<&'static str, String> {
    spec.axes
        .iter()
        .zip(spec.cell_coordinates(cell))
        .map(|(a, k)| (a.name, a.labels[k].clone()))
        .collect()
}

impl Summary {
    /// The summary of `rows` (sorted by index, no index twice) of `spec`.
    pub fn of(spec: &Spec, rows: &[Row], shard: Option<String>) -> Self {
        let mut by_cell: BTreeMap<u64, Vec<&Row>> = BTreeMap::new();
        for r in rows {
            by_cell.entry(r.cell).or_default().push(r);
        }
        let cells: Vec<Cell> = by_cell
            .iter()
            .filter_map(|(&cell, rs)| {
                Some(Cell {
                    cell,
                    at: at(spec, cell),
                    group: Group::of(rs.iter().copied())?,
                })
            })
            .collect();
        let mut best: Vec<Cell> = cells
            .iter()
            .filter(|c| c.group.stable == c.group.runs)
            .cloned()
            .collect();
        best.sort_by(|a, b| {
            let pp = |c: &Cell| c.group.pp_um.map_or(f64::INFINITY, |q| q.max);
            pp(a).total_cmp(&pp(b)).then(a.cell.cmp(&b.cell))
        });
        best.truncate(5);
        let overall = Group::of(rows);
        let worst = overall.as_ref().and_then(|g| {
            let r = rows.iter().find(|r| r.index == g.worst_index)?;
            Some(Worst {
                index: r.index,
                at: at(spec, r.cell),
                metrics: r.metrics.clone(),
            })
        });
        Self {
            name: spec.name.clone(),
            runs_total: spec.runs(),
            runs_done: rows.len() as u64,
            complete: rows.len() as u64 == spec.runs(),
            shard,
            duration_s: spec.duration_s,
            settle_s: spec.settle_s,
            overall,
            worst,
            best_cells: best,
            cells,
            heatmaps: heatmaps(spec, rows),
        }
    }
}

fn heatmaps(spec: &Spec, rows: &[Row]) -> Vec<HeatmapData> {
    let Some(h) = spec.heatmap.as_ref() else {
        return Vec::new();
    };
    let mut out: Vec<HeatmapData> = heatmap(spec, rows.iter(), None).into_iter().collect();
    if let Some(kf) = h.facet.and_then(|f| spec.axis_index(f)) {
        let axis = &spec.axes[kf];
        for (k, label) in axis.labels.iter().enumerate() {
            let these = rows
                .iter()
                .filter(|r| spec.cell_coordinates(r.cell)[kf] == k);
            out.extend(heatmap(spec, these, Some((axis.name, label.clone()))));
        }
    }
    out
}

fn heatmap<'a>(
    spec: &Spec,
    rows: impl Iterator<Item = &'a Row>,
    facet: Option<(&'static str, String)>,
) -> Option<HeatmapData> {
    let h = spec.heatmap.as_ref()?;
    let (kx, ky) = (spec.axis_index(h.x)?, spec.axis_index(h.y)?);
    let (nx, ny) = (spec.axes[kx].labels.len(), spec.axes[ky].labels.len());
    let mut stable = vec![vec![(0u64, 0u64); nx]; ny];
    let mut pp = vec![vec![Vec::new(); nx]; ny];
    for r in rows {
        let c = spec.cell_coordinates(r.cell);
        let (x, y) = (c[kx], c[ky]);
        stable[y][x].0 += 1;
        if r.metrics.stable {
            stable[y][x].1 += 1;
            pp[y][x].push(r.metrics.pp_um);
        }
    }
    let x_labels = &spec.axes[kx].labels;
    let y_labels = &spec.axes[ky].labels;
    let pp_um: Vec<Vec<Option<f64>>> = pp
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|mut v| {
                    (!v.is_empty()).then(|| {
                        v.sort_by(f64::total_cmp);
                        quantile(&v, h.pp_quantile)
                    })
                })
                .collect()
        })
        .collect();
    let mut best: Vec<Quiet> = Vec::new();
    for (y, row) in stable.iter().enumerate() {
        for (x, &(n, s)) in row.iter().enumerate() {
            if let Some(pp) = pp_um[y][x].filter(|_| n > 0 && s == n) {
                best.push(Quiet {
                    x: x_labels[x].clone(),
                    y: y_labels[y].clone(),
                    pp_um: pp,
                });
            }
        }
    }
    best.sort_by(|a, b| a.pp_um.total_cmp(&b.pp_um));
    best.truncate(5);
    Some(HeatmapData {
        facet,
        x: h.x,
        y: h.y,
        x_labels: x_labels.clone(),
        y_labels: y_labels.clone(),
        pp_quantile: h.pp_quantile,
        stable_fraction: stable
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(n, s)| (n > 0).then(|| s as f64 / n as f64))
                    .collect()
            })
            .collect(),
        pp_um,
        best,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let q = Quantiles::of(vec![4.0, 1.0, 3.0, 2.0, 5.0]).unwrap();
        assert_eq!((q.min, q.p50, q.max), (1.0, 3.0, 5.0));
        assert!((q.p90 - 4.6).abs() < 1e-12, "{}", q.p90);
        assert_eq!(quantile(&[1.0, 2.0], 0.25), 1.25);
        assert_eq!(quantile(&[7.0], 0.9), 7.0);
        assert_eq!(Quantiles::of(Vec::new()), None);
    }
}
