//! Which catalogue a node serves, at the cost of as few frames as possible.
//!
//! `Info` carries the node's schema hash. Equal to this build's ([`proto::SCHEMA_HASH`]), the
//! node serves [`Catalogue::built_in`] and nothing more is asked. Otherwise the catalogue comes
//! from the [`CatalogueCache`] when a trusted file for that hash is there, and is read with
//! `Describe` (one multi-frame answer per entry) only when it is not; a catalogue read is
//! accepted only if it hashes to the node's schema hash, and is then cached.

use std::path::PathBuf;
use std::sync::Arc;

use proto::messages::{InfoReply, Op};

use crate::catalogue::Catalogue;
use crate::catalogue_cache::{CatalogueCache, check_indices};
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::transport::Bus;

/// Where a node's catalogue came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CatalogueSource {
    /// The node's schema is this build's: the compiled-in catalogue, no request.
    BuiltIn,
    /// A trusted cache file.
    Cached(PathBuf),
    /// Read from the node with `Describe` (and cached in the file, if one was written).
    Read {
        /// The cache file written.
        cached_to: Option<PathBuf>,
    },
}

/// A node's catalogue and where it came from.
#[derive(Debug, Clone)]
pub struct NodeCatalogue {
    /// The node's schema hash.
    pub schema_hash: u32,
    /// The entries (definitions; values are read with `Get`).
    pub catalogue: Arc<Catalogue>,
    /// Where it came from.
    pub source: CatalogueSource,
    /// Cache problems met on the way (each also printed on stderr).
    pub warnings: Vec<String>,
}

/// The catalogue of the node that answered `info`, as the module docs say.
pub fn resolve<B: Bus>(
    client: &mut Client<B>,
    info: &InfoReply,
    cache: &CatalogueCache,
) -> Result<NodeCatalogue> {
    let schema_hash = info.schema_hash.0;
    if schema_hash == proto::SCHEMA_HASH {
        return Ok(NodeCatalogue {
            schema_hash,
            catalogue: Arc::new(Catalogue::built_in()),
            source: CatalogueSource::BuiltIn,
            warnings: Vec::new(),
        });
    }
    let mut warnings = Vec::new();
    let mut warn = |w: String| {
        eprintln!("host-tool: warning: {w}");
        warnings.push(w);
    };
    match cache.load(schema_hash) {
        Ok(Some(catalogue)) if catalogue.params.len() == usize::from(info.param_count) => {
            let path = cache.path(schema_hash).expect("a loaded cache has a path");
            return Ok(NodeCatalogue {
                schema_hash,
                catalogue: Arc::new(catalogue),
                source: CatalogueSource::Cached(path),
                warnings,
            });
        }
        Ok(Some(catalogue)) => warn(format!(
            "ignoring the cached catalogue of schema {schema_hash:08x}: it has {} entries, the node {}; reading it from the node again",
            catalogue.params.len(),
            info.param_count
        )),
        Ok(None) => {}
        Err(w) => warn(w),
    }
    let catalogue = read(client, info)?;
    let cached_to = match cache.store(schema_hash, &catalogue) {
        Ok(path) => path,
        Err(w) => {
            warn(w);
            None
        }
    };
    Ok(NodeCatalogue {
        schema_hash,
        catalogue: Arc::new(catalogue),
        source: CatalogueSource::Read { cached_to },
        warnings,
    })
}

/// Reads the node's catalogue with `Describe` 0..count and checks it against its schema hash.
fn read<B: Bus>(client: &mut Client<B>, info: &InfoReply) -> Result<Catalogue> {
    let node = client.node().get();
    let mut params = Vec::with_capacity(usize::from(info.param_count));
    for index in 0..info.param_count {
        match client.request(Op::Describe { index }, &format!("describe {index}"))? {
            Answer::Descriptor(p) => params.push(*p),
            other => {
                return Err(Error::BadAnswer {
                    node,
                    what: format!("describe {index}"),
                    detail: format!("unexpected answer {other:?}"),
                });
            }
        }
    }
    let catalogue = Catalogue { params };
    check_indices(&catalogue).map_err(|detail| Error::BadAnswer {
        node,
        what: "describe".into(),
        detail,
    })?;
    if catalogue.schema_hash() != info.schema_hash.0 {
        // The entries do not explain the node's hash: its messages differ from this build's
        // under the same protocol version, and nothing it sends can be trusted to decode.
        return Err(Error::ProtocolMismatch {
            node,
            host_version: proto::PROTOCOL_VERSION,
            node_version: info.protocol_version,
            host_schema: proto::SCHEMA_HASH,
            node_schema: info.schema_hash.0,
        });
    }
    Ok(catalogue)
}
