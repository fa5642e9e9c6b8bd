//! `faults [--clear]`: the controller's fault bits and the node's flags.

use proto::messages::Op;
use serde::Serialize;

use super::info::{flag_names, flags_text, mode_name};
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// The `faults` report.
#[derive(Debug, Serialize)]
pub struct FaultsReport {
    /// Node id.
    pub node: u8,
    /// Controller fault bits.
    pub faults: u16,
    /// Node flags by name.
    pub flags: Vec<&'static str>,
    /// Mode.
    pub mode: String,
    /// Whether they were cleared (the values shown are after clearing).
    pub cleared: bool,
}

impl Report for FaultsReport {
    fn human(&self) -> String {
        format!(
            "node {}{}: controller faults 0x{:04X}{}, flags: {}, mode {}",
            self.node,
            if self.cleared {
                " (after clearing)"
            } else {
                ""
            },
            self.faults,
            if self.faults == 0 { " (none)" } else { "" },
            flags_text(&self.flags, ", "),
            self.mode
        )
    }
}

/// `faults [--clear]`.
pub fn faults<B: Bus>(client: &mut Client<B>, clear: bool) -> Result<FaultsReport> {
    client.info()?;
    let (op, what) = if clear {
        (Op::ClearFaults, "clear faults")
    } else {
        (Op::ReadFaults, "read faults")
    };
    match client.request(op, what)? {
        Answer::Faults(f) => Ok(FaultsReport {
            node: client.node().get(),
            faults: f.faults.0,
            flags: flag_names(f.state),
            mode: mode_name(f.state),
            cleared: clear,
        }),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: what.into(),
            detail: format!("expected faults, got {other:?}"),
        }),
    }
}
