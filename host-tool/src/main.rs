//! `host-tool`: configure, monitor and log the AMB controller over SocketCAN.
use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!("host-tool: not implemented yet");
    ExitCode::FAILURE
}
