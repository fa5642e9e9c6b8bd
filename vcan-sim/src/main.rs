//! `vcan-sim`: the plant simulator with the real controller in the loop.
use std::process::ExitCode;

fn main() -> ExitCode {
    // `vcan-sim run ...`: the plant and controller with the CAN node on SocketCAN.
    if std::env::args().nth(1).as_deref() == Some("run") {
        return vcan_sim::run::cli_main(std::env::args_os().skip(1));
    }
    println!(
        "vcan-sim: demo placeholder (controller sample rate {} Hz)",
        controller::SAMPLE_RATE_HZ
    );
    ExitCode::SUCCESS
}
