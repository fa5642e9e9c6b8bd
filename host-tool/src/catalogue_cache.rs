//! The on-disk cache of catalogues read from nodes whose schema differs from this build's, one
//! JSON file per schema hash: `$XDG_CACHE_HOME/amb-host-tool/<hash>.json` (else
//! `$HOME/.cache/amb-host-tool/`; `--catalogue-cache DIR` or `AMB_CATALOGUE_CACHE` choose
//! another folder).
//!
//! A file is trusted only if it parses, names the hash it is filed under and the protocol
//! version of this build, and its entries hash (with this build's messages,
//! [`proto::schema::schema_hash_of`]) to that schema hash. Anything else — truncated, edited,
//! another version — is ignored with a warning and replaced by a fresh read from the node.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use proto::messages::Descriptor;
use proto::value::{Access, ParamId, ParamType, Raw};
use serde::{Deserialize, Serialize};

use crate::catalogue::{Catalogue, Param};

/// Folder name under the user's cache directory.
const APP_DIR: &str = "amb-host-tool";
/// Version of the file layout below.
const FORMAT: u32 = 1;

/// Where catalogues are cached; `None` caches nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CatalogueCache {
    dir: Option<PathBuf>,
}

impl CatalogueCache {
    /// No cache: a node with another schema has its catalogue read every time.
    pub fn disabled() -> Self {
        Self { dir: None }
    }

    /// A cache in `dir` (created when first written).
    pub fn at(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: Some(dir.into()),
        }
    }

    /// The documented default: `$XDG_CACHE_HOME/amb-host-tool`, else
    /// `$HOME/.cache/amb-host-tool`, else none.
    pub fn user_default() -> Self {
        Self::from_env(std::env::var_os("XDG_CACHE_HOME"), std::env::var_os("HOME"))
    }

    /// [`CatalogueCache::user_default`] from the two variables' values. A relative
    /// `XDG_CACHE_HOME` is ignored, as the XDG base-directory specification says.
    fn from_env(xdg_cache_home: Option<OsString>, home: Option<OsString>) -> Self {
        let base = xdg_cache_home
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
            .or_else(|| {
                home.filter(|v| !v.is_empty())
                    .map(|home| PathBuf::from(home).join(".cache"))
            });
        Self {
            dir: base.map(|b| b.join(APP_DIR)),
        }
    }

    /// The folder, if caching.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The file for `schema_hash`.
    pub fn path(&self, schema_hash: u32) -> Option<PathBuf> {
        self.dir
            .as_ref()
            .map(|d| d.join(format!("{schema_hash:08x}.json")))
    }

    /// The cached catalogue of `schema_hash`: `Ok(None)` when there is none, `Err(warning)` when
    /// a file is there but cannot be trusted.
    pub fn load(&self, schema_hash: u32) -> Result<Option<Catalogue>, String> {
        let Some(path) = self.path(schema_hash) else {
            return Ok(None);
        };
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("cannot read {}: {e}", path.display())),
        };
        let ignored = |why: String| {
            format!(
                "ignoring the cached catalogue {}: {why}; reading it from the node again",
                path.display()
            )
        };
        let file: CacheFile = serde_json::from_str(&text).map_err(|e| ignored(e.to_string()))?;
        file.into_catalogue(schema_hash).map(Some).map_err(ignored)
    }

    /// Writes `catalogue` as the entry of `schema_hash` (atomically: a temporary file renamed
    /// into place, so a concurrent reader never sees half a file). Returns the file written.
    pub fn store(
        &self,
        schema_hash: u32,
        catalogue: &Catalogue,
    ) -> Result<Option<PathBuf>, String> {
        let (Some(dir), Some(path)) = (self.dir.as_ref(), self.path(schema_hash)) else {
            return Ok(None);
        };
        let fail = |what: &str, e: std::io::Error| {
            format!(
                "could not cache the node's catalogue ({what} {}: {e}); it will be read again next time",
                dir.display()
            )
        };
        std::fs::create_dir_all(dir).map_err(|e| fail("creating", e))?;
        let text = serde_json::to_string_pretty(&CacheFile::of(schema_hash, catalogue))
            .map_err(|e| fail("encoding for", std::io::Error::other(e)))?;
        let tmp = dir.join(format!(".{schema_hash:08x}.{}.tmp", std::process::id()));
        std::fs::write(&tmp, text).map_err(|e| fail("writing into", e))?;
        std::fs::rename(&tmp, &path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            fail("renaming into", e)
        })?;
        Ok(Some(path))
    }
}

/// The file: what it is, and the entries in their wire form (raw bits, so nothing is lost to
/// a decimal round trip).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CacheFile {
    format: u32,
    protocol_version: u8,
    schema_hash: String,
    params: Vec<Entry>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    index: u8,
    id: u8,
    name: String,
    #[serde(rename = "type")]
    ty: ParamType,
    unit: String,
    access: Access,
    persisted: bool,
    min_bits: u32,
    max_bits: u32,
    default_bits: u32,
    choices: String,
    doc: String,
}

impl CacheFile {
    fn of(schema_hash: u32, catalogue: &Catalogue) -> Self {
        let params = catalogue
            .params
            .iter()
            .map(|p| {
                let d = p.descriptor(0);
                Entry {
                    index: d.index,
                    id: d.id.0,
                    name: d.name.to_owned(),
                    ty: d.ty,
                    unit: d.unit.to_owned(),
                    access: d.access,
                    persisted: d.persisted,
                    min_bits: d.min.bits(),
                    max_bits: d.max.bits(),
                    default_bits: d.default.bits(),
                    choices: d.choices.to_owned(),
                    doc: d.doc.to_owned(),
                }
            })
            .collect();
        Self {
            format: FORMAT,
            protocol_version: proto::PROTOCOL_VERSION,
            schema_hash: format!("{schema_hash:08x}"),
            params,
        }
    }

    fn into_catalogue(self, schema_hash: u32) -> Result<Catalogue, String> {
        if self.format != FORMAT {
            return Err(format!("file format {}, expected {FORMAT}", self.format));
        }
        if self.protocol_version != proto::PROTOCOL_VERSION {
            return Err(format!(
                "protocol version {}, this host-tool speaks {}",
                self.protocol_version,
                proto::PROTOCOL_VERSION
            ));
        }
        if self.schema_hash != format!("{schema_hash:08x}") {
            return Err(format!(
                "it names schema {}, not {schema_hash:08x}",
                self.schema_hash
            ));
        }
        let params: Vec<Param> = self
            .params
            .iter()
            .map(|e| {
                Param::from_descriptor(&Descriptor {
                    index: e.index,
                    id: ParamId(e.id),
                    name: &e.name,
                    ty: e.ty,
                    unit: &e.unit,
                    access: e.access,
                    persisted: e.persisted,
                    min: Raw::from_bits(e.min_bits),
                    max: Raw::from_bits(e.max_bits),
                    default: Raw::from_bits(e.default_bits),
                    value: Raw::from_bits(e.default_bits),
                    choices: &e.choices,
                    doc: &e.doc,
                })
            })
            .collect();
        let catalogue = Catalogue { params };
        check_indices(&catalogue)?;
        let hash = catalogue.schema_hash();
        if hash != schema_hash {
            return Err(format!(
                "its entries hash to {hash:08x}, not {schema_hash:08x} (edited or damaged)"
            ));
        }
        Ok(catalogue)
    }
}

/// Entries must be indexed `0..n` in order, as `Describe` serves them.
pub(crate) fn check_indices(catalogue: &Catalogue) -> Result<(), String> {
    for (i, p) in catalogue.params.iter().enumerate() {
        if usize::from(p.index) != i {
            return Err(format!("entry {i} carries index {}", p.index));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("host-tool-cache-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn stores_and_loads_a_catalogue_by_hash() {
        let dir = scratch("roundtrip");
        let cache = CatalogueCache::at(&dir);
        let cat = Catalogue::built_in();
        let hash = cat.schema_hash();
        assert_eq!(cache.load(hash), Ok(None), "nothing cached yet");
        let path = cache.store(hash, &cat).unwrap().unwrap();
        assert_eq!(path, dir.join(format!("{hash:08x}.json")));
        assert_eq!(cache.load(hash), Ok(Some(cat)));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_damaged_or_edited_file_is_not_trusted() {
        let dir = scratch("damaged");
        let cache = CatalogueCache::at(&dir);
        let cat = Catalogue::built_in();
        let hash = cat.schema_hash();
        let path = cache.store(hash, &cat).unwrap().unwrap();
        let good = std::fs::read_to_string(&path).unwrap();

        let kp_max = 100000.0f32.to_bits();
        let cases = [
            ("EOF", good[..good.len() / 2].to_owned()),
            ("expected value", "garbage".to_owned()),
            // A widened range in valid JSON: only the hash can tell.
            (
                "hash to",
                good.replacen(
                    &format!("\"max_bits\": {kp_max}"),
                    &format!("\"max_bits\": {}", 1.0e9f32.to_bits()),
                    1,
                ),
            ),
            (
                "names schema",
                good.replacen(&format!("{hash:08x}"), "00000000", 1),
            ),
            (
                "protocol version",
                good.replacen(
                    &format!("\"protocol_version\": {}", proto::PROTOCOL_VERSION),
                    "\"protocol_version\": 250",
                    1,
                ),
            ),
        ];
        for (why, text) in cases {
            assert_ne!(text, good, "{why}: the edit changed nothing");
            std::fs::write(&path, &text).unwrap();
            let warning = cache.load(hash).unwrap_err();
            assert!(
                warning.contains("ignoring the cached catalogue") && warning.contains(why),
                "{why}: {warning}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn default_location_follows_xdg() {
        let at = |xdg: Option<&str>, home: Option<&str>| {
            CatalogueCache::from_env(xdg.map(Into::into), home.map(Into::into))
                .dir()
                .map(Path::to_path_buf)
        };
        let p = |s: &str| Some(PathBuf::from(s));
        assert_eq!(
            at(Some("/x/cache"), Some("/home/u")),
            p("/x/cache/amb-host-tool")
        );
        assert_eq!(at(None, Some("/home/u")), p("/home/u/.cache/amb-host-tool"));
        assert_eq!(
            at(Some("rel"), Some("/home/u")),
            p("/home/u/.cache/amb-host-tool")
        );
        assert_eq!(at(Some(""), None), None);
        assert_eq!(CatalogueCache::disabled().path(1), None);
        assert_eq!(
            CatalogueCache::at("/c").path(0xC259_17E3),
            p("/c/c25917e3.json")
        );
    }
}
