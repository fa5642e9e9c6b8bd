//! A sweep's output folder, and the merge of several shards' folders into one.
//!
//! A folder holds `spec.toml` (the spec as given, byte for byte: what a merge checks the shards
//! against), `runs.csv`, `summary.json`, and, when the spec has two grid axes,
//! `stability.svg` and `pp.svg` (and `stability-<value>.svg`, `pp-<value>.svg` per value of the
//! heatmap's facet axis). Everything but the copy of the spec is computed from the rows,
//! so a merge of shards writes what the whole run would have.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};

use super::heatmap::{self, Quantity};
use super::rows::{self, Row};
use super::spec::Spec;
use super::summary::Summary;

/// The files of an output folder.
pub const SPEC_FILE: &str = "spec.toml";
/// The per-run CSV.
pub const RUNS_FILE: &str = "runs.csv";
/// The JSON summary.
pub const SUMMARY_FILE: &str = "summary.json";
/// The stability-fraction heatmap.
pub const STABILITY_SVG: &str = "stability.svg";
/// The p-p heatmap.
pub const PP_SVG: &str = "pp.svg";

/// Write the outputs of `rows` (index order) of the spec `text` into `dir`; returns the summary
/// and the files written.
pub fn write_outputs(
    dir: &Path,
    text: &str,
    spec: &Spec,
    rows: &[Row],
    shard: Option<String>,
) -> anyhow::Result<(Summary, Vec<PathBuf>)> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    let spec_path = dir.join(SPEC_FILE);
    std::fs::write(&spec_path, text).with_context(|| format!("writing {}", spec_path.display()))?;
    files.push(spec_path);
    let runs = dir.join(RUNS_FILE);
    rows::write(&runs, rows)?;
    files.push(runs);
    let summary = Summary::of(spec, rows, shard);
    let json = dir.join(SUMMARY_FILE);
    let mut body = serde_json::to_string_pretty(&summary)?;
    body.push('\n');
    std::fs::write(&json, body).with_context(|| format!("writing {}", json.display()))?;
    files.push(json);
    for h in &summary.heatmaps {
        for (file, what) in [
            (STABILITY_SVG, Quantity::StableFraction),
            (PP_SVG, Quantity::PeakToPeak),
        ] {
            let path = dir.join(match &h.facet {
                None => file.to_owned(),
                Some((_, value)) => file.replace(".svg", &format!("-{value}.svg")),
            });
            heatmap::write(&path, &spec.name, h, what)?;
            files.push(path);
        }
    }
    Ok((summary, files))
}

/// Read the spec copy of an output folder.
pub fn read_spec(dir: &Path) -> anyhow::Result<(String, Spec)> {
    let path = dir.join(SPEC_FILE);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (is {} a sweep's output folder?)",
            path.display(),
            dir.display()
        )
    })?;
    let spec = Spec::parse(&text).with_context(|| path.display().to_string())?;
    Ok((text, spec))
}

/// Merge the output folders `inputs` (shards of one spec) into `out`. Refuses shards of
/// different specs and a run found twice; runs missing from every shard leave the merge
/// incomplete (`summary.json`'s `complete` is false), which is reported, not refused.
pub fn merge(out: &Path, inputs: &[PathBuf]) -> anyhow::Result<(Summary, Vec<PathBuf>)> {
    let Some(first) = inputs.first() else {
        bail!("nothing to merge: name the shards' output folders");
    };
    let (text, spec) = read_spec(first)?;
    let mut all: Vec<(Row, usize)> = Vec::new();
    for (k, dir) in inputs.iter().enumerate() {
        let (t, _) = read_spec(dir)?;
        if t != text {
            bail!(
                "{} is a sweep of another spec than {} ({} differs): merge shards of one spec",
                dir.display(),
                first.display(),
                SPEC_FILE
            );
        }
        let rows = rows::read(&dir.join(RUNS_FILE))?;
        all.extend(rows.into_iter().map(|r| (r, k)));
    }
    all.sort_by_key(|(r, _)| r.index);
    for w in all.windows(2) {
        if w[0].0.index == w[1].0.index {
            bail!(
                "run {} is in both {} and {}: merge each shard once",
                w[0].0.index,
                inputs[w[0].1].display(),
                inputs[w[1].1].display()
            );
        }
    }
    if let Some((r, k)) = all.iter().find(|(r, _)| r.index >= spec.runs()) {
        bail!(
            "{}: run {} is beyond the spec's {} runs",
            inputs[*k].display(),
            r.index,
            spec.runs()
        );
    }
    let rows: Vec<Row> = all.into_iter().map(|(r, _)| r).collect();
    write_outputs(out, &text, &spec, &rows, None)
}
