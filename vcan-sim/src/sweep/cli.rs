//! The `vcan-sim sweep` command line.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context as _, bail};
use clap::{Args, Subcommand};

use super::exec::{Shard, execute, progress_bar};
use super::output::{merge, write_outputs};
use super::spec::Spec;
use super::summary::Summary;

/// `vcan-sim sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    /// `merge`: combine shards' outputs.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// Run the sweep of this spec.
    #[command(flatten)]
    pub run: RunArgs,
}

/// Subcommands of `vcan-sim sweep`.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Merge the output folders of a sweep's shards into one, as if run whole.
    Merge(MergeArgs),
}

/// Running a sweep.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The sweep's TOML spec (docs/sweep.md), e.g. examples/robustness.toml.
    #[arg(value_name = "SPEC")]
    pub spec: Option<PathBuf>,
    /// Output folder [default: out/sweep/SPEC-STEM, and SPEC-STEM/shard-K-of-N for a shard].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads [default: one per core]; the results do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub threads: Option<u16>,
    /// Run only slice K of N (1 <= K <= N) of the runs, for a batch scheduler; combine the
    /// slices' folders with `vcan-sim sweep merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Check the spec and print how many runs it makes, without running them.
    #[arg(long)]
    pub dry_run: bool,
    /// Print summary.json on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `vcan-sim sweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output folder of the merged sweep.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The shards' output folders.
    #[arg(required = true, value_name = "SHARD_DIR")]
    pub shards: Vec<PathBuf>,
    /// Print summary.json on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
}

/// CPU time of this process (every thread), s; 0 where the clock cannot be read.
fn process_cpu_s() -> f64 {
    nix::time::clock_gettime(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID)
        .map_or(0.0, |t| t.tv_sec() as f64 + t.tv_nsec() as f64 * 1e-9)
}

/// The 1, 5 and 15 minute load averages (`/proc/loadavg`): what else ran on the machine.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".to_owned())
}

/// Run `vcan-sim sweep`.
pub fn main(args: &SweepArgs) -> anyhow::Result<()> {
    if let Some(SweepCommand::Merge(m)) = &args.command {
        let (summary, files) = merge(&m.out, &m.shards)?;
        report(&summary, &files, m.json, None)?;
        if !summary.complete {
            eprintln!(
                "vcan-sim: the merge is incomplete: {} of {} runs (a shard missing or interrupted)",
                summary.runs_done, summary.runs_total
            );
        }
        return Ok(());
    }
    let a = &args.run;
    let Some(path) = &a.spec else {
        bail!("name a sweep spec (e.g. `vcan-sim sweep examples/robustness.toml`), or `merge`");
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let spec = Spec::parse(&text).with_context(|| path.display().to_string())?;
    let total = spec.runs();
    let indices = a.shard.map_or(0..total, |s| s.range(total));
    let n = indices.end - indices.start;
    let simulated = n as f64 * spec.duration_s;
    eprintln!(
        "{}: {} cells × {} runs = {total} runs{}; {n} runs here, {simulated:.0} simulated s",
        spec.name,
        spec.cells(),
        spec.runs_per_cell,
        a.shard.map_or(String::new(), |s| format!(", shard {s}")),
    );
    if a.dry_run {
        return Ok(());
    }
    let out = a.out.clone().unwrap_or_else(|| default_out(path, a.shard));

    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            // a second Ctrl-C: leave now
            std::process::exit(130);
        }
        eprintln!("\nstopping: the runs in progress finish, then what is done is written");
    })
    .context("installing the Ctrl-C handler")?;

    let pb = progress_bar(n, spec.duration_s, a.quiet);
    let (load_before, cpu_before) = (load_average(), process_cpu_s());
    let done = execute(&spec, indices, a.threads.map(usize::from), &pb, &stop)?;
    let cpu_s = process_cpu_s() - cpu_before;
    pb.finish_and_clear();
    let (summary, files) = write_outputs(
        &out,
        &text,
        &spec,
        &done.rows,
        a.shard.map(|s| s.to_string()),
    )?;
    let rate = done.simulated_s / done.wall_s.max(1e-9);
    report(
        &summary,
        &files,
        a.json,
        Some(format!(
            "{} runs, {:.0} simulated s in {:.1} s wall, {cpu_s:.1} s CPU: {rate:.0} simulated \
             s/s on {} threads, {:.0} per CPU s; load average {load_before} before, {} after",
            done.rows.len(),
            done.simulated_s,
            done.wall_s,
            a.threads
                .map_or_else(rayon::current_num_threads, usize::from),
            done.simulated_s / cpu_s.max(1e-9),
            load_average(),
        )),
    )?;
    if done.skipped > 0 {
        bail!(
            "interrupted: {} of {n} runs done and written to {} ({} not run)",
            done.rows.len(),
            out.display(),
            done.skipped
        );
    }
    Ok(())
}

fn default_out(spec: &Path, shard: Option<Shard>) -> PathBuf {
    let stem = spec
        .file_stem()
        .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    let dir = PathBuf::from("out").join("sweep").join(stem);
    match shard {
        Some(s) => dir.join(format!("shard-{}-of-{}", s.k, s.n)),
        None => dir,
    }
}

fn report(
    summary: &Summary,
    files: &[PathBuf],
    json: bool,
    speed: Option<String>,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(summary)?);
        return Ok(());
    }
    if let Some(s) = speed {
        println!("{s}");
    }
    if let Some(g) = &summary.overall {
        println!(
            "stable: {} of {} runs ({:.1} %)",
            g.stable,
            g.runs,
            100.0 * g.stable_fraction
        );
        if let Some(q) = g.pp_um {
            println!(
                "p-p of the stable runs: median {:.1} µm, 90 % {:.1} µm, worst {:.1} µm",
                q.p50, q.p90, q.max
            );
        }
    }
    if let Some(w) = &summary.worst {
        let at: Vec<String> = w.at.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        println!(
            "worst run: {} ({}){}",
            w.index,
            at.join(", "),
            if w.metrics.stable {
                format!(": p-p {:.1} µm", w.metrics.pp_um)
            } else {
                format!(
                    ": unstable ({} touchdowns{})",
                    w.metrics.touchdowns,
                    if w.metrics.faults.is_empty() {
                        String::new()
                    } else {
                        format!(", faults {}", w.metrics.faults)
                    }
                )
            }
        );
    }
    for h in &summary.heatmaps {
        let of = h
            .facet
            .as_ref()
            .map_or("all runs".to_owned(), |(a, v)| format!("{a} = {v}"));
        if h.best.is_empty() {
            println!("{of}: no ({}, {}) kept every run stable", h.x, h.y);
        } else {
            let best: Vec<String> = h
                .best
                .iter()
                .map(|b| format!("{} = {}, {} = {}: {:.0} µm", h.x, b.x, h.y, b.y, b.pp_um))
                .collect();
            println!(
                "{of}: every run stable, lowest p-p first: {}",
                best.join("; ")
            );
        }
    }
    if summary.heatmaps.is_empty() && !summary.best_cells.is_empty() {
        println!("cells with every run stable, lowest worst-case p-p first:");
        for c in &summary.best_cells {
            let at: Vec<String> = c.at.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            println!(
                "  {:<40} worst p-p {:.1} µm",
                at.join(", "),
                c.group.pp_um.map_or(f64::NAN, |q| q.max)
            );
        }
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}
