//! The simulated node's key: what a production line's provisioning step does for a target
//! (docs/security.md), done at start-up. A node without a key serves no write, so the
//! simulator always provisions one: `--key-file`'s, else the per-user development key of the
//! node's id, created when missing, where host-tool looks for it.

use std::path::{Path, PathBuf};

use host_tool::keys::{self, KeyFileError};
use proto::NodeId;
use proto::auth::Key;

/// Where a node's key came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeySource {
    /// The file given with `--key-file`.
    File(PathBuf),
    /// The development key in the per-user folder; `created` when this start made it.
    Development {
        /// Its file, `node-NN.key` in the development key folder.
        path: PathBuf,
        /// Whether it was created now.
        created: bool,
    },
}

impl core::fmt::Display for KeySource {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            KeySource::File(p) => write!(f, "the key in {}", p.display()),
            KeySource::Development { path, created } => write!(
                f,
                "the development key in {} ({}; host-tool finds it there by node id)",
                path.display(),
                if *created { "created now" } else { "existing" }
            ),
        }
    }
}

/// The key of `node`: read from `key_file` if given, else the development key (created in
/// [`keys::dev_key_dir`] when missing).
pub fn node_key(key_file: Option<&Path>, node: NodeId) -> Result<(Key, KeySource), KeyFileError> {
    if let Some(path) = key_file {
        return Ok((keys::read_key_file(path)?, KeySource::File(path.to_owned())));
    }
    let (key, path, created) = keys::dev_key(&keys::dev_key_dir()?, node)?;
    Ok((key, KeySource::Development { path, created }))
}
