//! `vcan-sim`: the plant simulator with the real controller in the loop.
use std::process::ExitCode;

fn main() -> ExitCode {
    println!(
        "vcan-sim: demo placeholder (controller sample rate {} Hz)",
        controller::SAMPLE_RATE_HZ
    );
    ExitCode::SUCCESS
}
