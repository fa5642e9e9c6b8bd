//! `firmware-check`: regenerates what the Cortex-M4F image takes from the simulator and what
//! `docs/performance.md` takes from the image.

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use firmware_check::{doc, image, repo_root, table, trace};

#[derive(Parser)]
#[command(about, version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Writes the image's plant table (`controller/firmware/core/src/generated.rs`) from the
    /// simulator's linear model and records its determinism trace from the simulator.
    Generate,
    /// Builds the image, runs it in qemu-system-arm, prints its report and, with
    /// `--write-doc`, rewrites the target section of docs/performance.md from it.
    Run {
        /// Rewrite docs/performance.md's generated section.
        #[arg(long)]
        write_doc: bool,
    },
}

fn run() -> Result<()> {
    let root = repo_root();
    match Cli::parse().command {
        Command::Generate => {
            let path = root.join(table::GENERATED_PATH);
            std::fs::write(&path, table::generated_source())
                .with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
            let path = root.join(trace::TRACE_PATH);
            std::fs::write(&path, trace::record())
                .with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
        Command::Run { write_doc } => {
            let run = image::build_and_run()?;
            print!("{}", run.stdout);
            if write_doc {
                let path = root.join(doc::DOC_PATH);
                doc::write(&path, &run)?;
                println!("wrote {}", path.display());
            }
            anyhow::ensure!(run.status_ok, "the image exited with {:?}", run.status);
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("firmware-check: {e:#}");
            ExitCode::FAILURE
        }
    }
}
