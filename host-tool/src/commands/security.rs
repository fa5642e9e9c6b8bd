//! `security unlock`: UDS SecurityAccess level 1 (`10 03`, `27 01`, `27 02` with the
//! AES-128-CMAC of the seed under the node's key, as `did write` and `dtc --clear` do on their
//! own). Checks the key: a wrong one is exit 3 with NRC 0x35 (the third in a row locks the
//! node's SecurityAccess for 10 s). The unlock lasts while the session does: S3 (5 s) after
//! this command ends the node is locked again.

use serde::Serialize;

use super::uds::Tester;
use crate::error::Result;
use crate::output::Report;
use crate::transport::Bus;

/// The outcome of an unlock.
#[derive(Debug, Serialize)]
pub struct Unlocked {
    /// Node id.
    pub node: u8,
    /// Security level.
    pub level: u8,
    /// Whether the node was already unlocked (it sent the all-zero seed).
    pub already: bool,
}

impl Report for Unlocked {
    fn human(&self) -> String {
        format!(
            "node {}: SecurityAccess level {} unlocked{} (relocks 5 s after the last request)",
            self.node,
            self.level,
            if self.already { " (already)" } else { "" }
        )
    }
}

/// Unlocks level 1.
pub fn unlock<B: Bus>(t: &mut Tester<B>) -> Result<Unlocked> {
    let already = t.unlock()?;
    Ok(Unlocked {
        node: t.node().get(),
        level: 1,
        already,
    })
}
