//! `host-tool`: configure, monitor and log the AMB controller over SocketCAN.
use std::process::ExitCode;

use clap::Parser;
use host_tool::cli::Cli;
use host_tool::output::ErrorReport;

fn main() -> ExitCode {
    // clap exits with status 2 on usage errors and 0 for --help/--version.
    let cli = Cli::parse();
    match host_tool::commands::run(&cli) {
        Ok(exit) => exit.into(),
        Err(e) => {
            if cli.global.json
                && let Ok(text) = serde_json::to_string(&ErrorReport::of(&e))
            {
                println!("{text}");
            }
            let code = e.exit();
            eprintln!("host-tool: error: {}", host_tool::output::describe(&e));
            code.into()
        }
    }
}
