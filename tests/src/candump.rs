//! can-utils' `candump` as an independent listener.

use std::process::Command;

use crate::{Background, DEFAULT_TIMEOUT, can_util, receivers, wait_for_receivers};

/// Starts `candump -L` on `iface` and returns once its socket is registered, so a frame sent
/// after this call is in the log. `count`: stop after that many frames (`-n`), else run until
/// stopped. `filters`: `id:mask` pairs in candump's syntax (none: every frame). The kernel
/// holds one receiver entry per filter; those already on `iface` are counted first.
pub fn candump_log(iface: &str, count: Option<usize>, filters: &[&str]) -> Background {
    let before = receivers(iface);
    let mut target = iface.to_owned();
    for f in filters {
        target.push(',');
        target.push_str(f);
    }
    let mut cmd = Command::new(can_util("candump"));
    cmd.arg("-L");
    if let Some(n) = count {
        cmd.args(["-n", &n.to_string()]);
    }
    let dump = Background::spawn(cmd.arg(&target));
    wait_for_receivers(iface, before + filters.len().max(1), DEFAULT_TIMEOUT);
    dump
}
