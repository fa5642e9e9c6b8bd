//! `host-tool`: configure, monitor and log the AMB controller over SocketCAN.
use std::process::ExitCode;

use clap::Parser;
use host_tool::cli::Cli;

fn main() -> ExitCode {
    let _cli = Cli::parse();
    eprintln!("host-tool: commands not wired yet");
    ExitCode::FAILURE
}
