//! Helpers for the vcan integration tests: interfaces by name, the project's binaries,
//! can-utils as an independent peer, frames compared byte for byte, and timeouts.
//!
//! The tests in `tests/tests/*.rs` run over real SocketCAN. `tools/vcan-run` runs them either
//! on this machine (path `host`) or inside a throw-away VM with a stock Debian kernel
//! (path `vm`); the code is the same on both.
//!
//! # Rules for a vcan test
//! - Use your own interface name (at most 15 characters), e.g. `vcan("amb-frames")`: tests of
//!   one executable run in parallel threads, so a shared name would let them disturb each other.
//!   Pass [`Iface::name`] to tools, never the name you asked for (see `VCAN_IFACES` below).
//! - Bound every wait: use [`DEFAULT_TIMEOUT`], [`wait_until`], [`run`] or [`Background`], never a
//!   blocking read without a timeout. The VM runs under TCG emulation: allow seconds, not
//!   milliseconds, for things that must happen.
//! - Before sending to a peer process (`candump`, `vcan-sim`), wait until it listens:
//!   [`wait_for_receivers`].
//!
//! # Environment
//! | variable | set by | meaning |
//! | --- | --- | --- |
//! | `AMB_BIN_DIR` | `tools/vcan-run` | folder with the workspace's binaries (`vcan-sim`, `host-tool`); see [`bin_path`] |
//! | `AMB_VM_CLOCK` | `tools/vm-init` | the VM's clock, `icount` or `realtime`; see [`TestClock`] |
//! | `VCAN_IFACES` | the user (host path) | comma-separated existing vcan interfaces to use instead of creating them (no root needed); each [`Iface::get`] takes the next one |
//!
//! In the VM the tests run as root, so they create their interfaces themselves (netlink);
//! `PATH` there holds busybox, iproute2's `ip`, can-utils and the workspace's binaries.
#![deny(missing_docs)]

mod candump;
mod clock;
mod frame;
mod iface;
mod process;

use std::time::{Duration, Instant};

pub use candump::candump_log;
pub use clock::{SKIP_MARKER, TestClock};
pub use frame::{FrameKind, LogLine, PlainFrame, TextError};
pub use iface::{Iface, IfaceKind, receivers, vcan, vcan_fd, wait_for_receivers};
pub use process::{Background, bin_path, can_util, is_executable, run, run_ok};

/// How long a test waits for something that must happen (a frame, a tool's exit) before it
/// fails. Generous because the VM emulates the CPU.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(20);

/// Polls `cond` every 10 ms until it is true; panics naming `what` after `timeout`.
pub fn wait_until(what: &str, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(
            start.elapsed() < timeout,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}
