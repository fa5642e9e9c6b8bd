//! `vcan-sim`: the plant simulator with the real controller in the loop.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use vcan_sim::experiments::report::{PaperOptions, compute};
use vcan_sim::plant::integrator::{Integrator, IntegratorChoice};

#[derive(Parser)]
#[command(
    version,
    about = "Axial AMB plant simulator (SI, back-EMF, 12-bit ADC) with the real CDOB controller in the loop"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The Fig. 13 scenario through the real stack: 50 Hz disturbance under PID, the host
    /// switches to CDOB at 1.5 s over the CAN protocol (in-process bus, or --iface SocketCAN).
    Demo(vcan_sim::demo::DemoArgs),
    /// Every result of the paper, recomputed, beside the paper's figure.
    Paper(PaperArgs),
    /// The plant and the real controller at 10 kHz with its CAN node on SocketCAN.
    Run(vcan_sim::can::run::RunArgs),
    /// The design tables of `docs/control.md` (margins, eq. 17, eq. 13-14, tracking,
    /// rejection), from `controller::analysis`.
    ControlTables(ControlTablesArgs),
    /// Monte-Carlo and grid sweeps of the closed loop from a TOML spec (docs/sweep.md):
    /// runs.csv, summary.json, heatmaps; `--shard K/N` and `sweep merge` to spread it.
    Sweep(vcan_sim::sweep::cli::SweepArgs),
}

#[derive(Args)]
struct ControlTablesArgs {
    /// Rewrite the generated blocks of this Markdown file (e.g. `docs/control.md`) instead of
    /// printing the tables.
    #[arg(long, value_name = "FILE")]
    update_doc: Option<PathBuf>,
}

#[derive(Args)]
struct PaperArgs {
    /// Print one JSON object instead of the table.
    #[arg(long, conflicts_with = "markdown")]
    json: bool,
    /// Print the Markdown tables of `docs/paper-results.md` instead of the table.
    #[arg(long)]
    markdown: bool,
    /// Rewrite the generated block (between its markers) of this Markdown file, e.g.
    /// `docs/paper-results.md`.
    #[arg(long, value_name = "FILE")]
    update_doc: Option<PathBuf>,
    /// Write SVG plots of Figs. 11, 12, 13, 15-20 into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Impact repetitions per offset and method (at least 3).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(3..=50))]
    seeds: u16,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
    /// How the plant is integrated (the exponential integrator agrees with the RK4 reference
    /// within the tolerances of docs/plant.md).
    #[arg(long, value_enum, default_value_t = IntegratorChoice::Exponential)]
    integrator: IntegratorChoice,
    /// RK4 substeps per 100 µs period with `--integrator rk4` (the reference is 10).
    #[arg(long, default_value_t = vcan_sim::plant::integrator::DEFAULT_SUBSTEPS, value_parser = clap::value_parser!(u32).range(1..=100))]
    substeps: u32,
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Sweep(a) => vcan_sim::sweep::cli::main(&a)?,
        Command::Run(a) => {
            vcan_sim::can::run::main(&a)?;
        }
        Command::ControlTables(a) => match a.update_doc {
            Some(path) => {
                let doc = std::fs::read_to_string(&path)
                    .with_context(|| format!("reading {}", path.display()))?;
                let new = vcan_sim::experiments::control_doc::update(&doc)
                    .map_err(anyhow::Error::msg)
                    .with_context(|| path.display().to_string())?;
                std::fs::write(&path, new)
                    .with_context(|| format!("writing {}", path.display()))?;
                eprintln!("updated {}", path.display());
            }
            None => {
                for name in vcan_sim::experiments::control_doc::BLOCKS {
                    let tables =
                        vcan_sim::experiments::control_doc::block(name).unwrap_or_default();
                    println!(
                        "{}\n{tables}",
                        vcan_sim::experiments::control_doc::begin_marker(name)
                    );
                }
            }
        },
        Command::Demo(a) => {
            vcan_sim::demo::run(&a, &mut std::io::stdout().lock())?;
        }
        Command::Paper(a) => {
            let report = compute(PaperOptions {
                seeds: a.seeds.into(),
                quiet: a.quiet,
                integrator: match a.integrator {
                    IntegratorChoice::Rk4 => Integrator::Rk4 {
                        substeps: a.substeps,
                    },
                    IntegratorChoice::Exponential => Integrator::Exponential,
                },
            });
            if a.json {
                println!("{}", serde_json::to_string(&report)?);
            } else if a.markdown {
                print!("{}", report.markdown());
            } else {
                print!("{}", report.text());
            }
            if let Some(path) = a.update_doc {
                let doc = std::fs::read_to_string(&path)
                    .with_context(|| format!("reading {}", path.display()))?;
                let new = vcan_sim::experiments::markdown::splice(&doc, &report.markdown())
                    .with_context(|| {
                        format!(
                            "{} has no generated block: add the lines {} and {}",
                            path.display(),
                            vcan_sim::experiments::markdown::BEGIN_MARKER,
                            vcan_sim::experiments::markdown::END_MARKER
                        )
                    })?;
                std::fs::write(&path, new)
                    .with_context(|| format!("writing {}", path.display()))?;
                eprintln!("updated {}", path.display());
            }
            if let Some(dir) = a.out {
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                let files = report.write_plots(&dir)?;
                eprintln!("wrote {} plots to {}", files.len(), dir.display());
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vcan-sim: {}", describe(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, each cause once: many errors already print their source in
/// their own message (`key file F: <reason>`), which `{:#}` would then repeat.
fn describe(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
    }
    text
}
