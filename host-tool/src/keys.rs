//! Node key files: generating, storing, finding and reading the AES-128 key of a node.
//!
//! A key file holds the key as 32 hexadecimal digits and a newline. Like ssh with a private
//! key, host-tool refuses a key file that anyone but its owner can read or write (mode bits
//! `0o077`): it says so and what to run (`chmod 600 FILE`).
//!
//! Which key a command uses, first match wins:
//! 1. `--key-file FILE`, or the environment variable `AMB_KEY_FILE`;
//! 2. the development key of the node: `node-NN.key` (NN its id in two hex digits) in the
//!    development key folder, [`dev_key_dir`]: `$AMB_KEY_DIR`, else `$XDG_CONFIG_HOME/amb-pump/keys`,
//!    else `~/.config/amb-pump/keys`. `vcan-sim run` provisions its simulated node with that
//!    key (creating it on first use), so a session with the simulator needs no key option.
//!
//! Without any key, reads work and writes are refused by the node as unauthenticated.

use std::ffi::OsString;
use std::fs;
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use proto::NodeId;
use proto::auth::{KEY_LEN, Key};

/// Environment variable naming the key file (as `--key-file`).
pub const KEY_FILE_ENV: &str = "AMB_KEY_FILE";
/// Environment variable overriding the development key folder.
pub const KEY_DIR_ENV: &str = "AMB_KEY_DIR";

/// Why a key file could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KeyFileError {
    /// The file could not be read or written.
    #[error("key file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// Group or others may read or write the file.
    #[error(
        "key file {path} is accessible by others (mode {mode:03o}): a node key must be private; \
         run `chmod 600 {path}`"
    )]
    Unprotected {
        /// The file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The file's content is no key.
    #[error("key file {path}: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong with the text.
        source: proto::auth::KeyParseError,
    },
    /// `keygen` would overwrite an existing key.
    #[error("key file {0} exists: remove it first to replace the key (a node keeps its key)")]
    Exists(PathBuf),
    /// No operating-system randomness.
    #[error("no random numbers from the operating system: {0}")]
    Random(String),
    /// No folder for development keys: neither `AMB_KEY_DIR`, `XDG_CONFIG_HOME` nor `HOME`.
    #[error("no development key folder: set {KEY_DIR_ENV} or HOME")]
    NoKeyDir,
}

/// A new random key from the operating system's generator.
pub fn generate() -> Result<Key, KeyFileError> {
    let mut bytes = [0u8; KEY_LEN];
    getrandom::fill(&mut bytes).map_err(|e| KeyFileError::Random(e.to_string()))?;
    Ok(Key::from_bytes(bytes))
}

/// Reads a key file, refusing one that others can access.
pub fn read_key_file(path: &Path) -> Result<Key, KeyFileError> {
    let io = |source| KeyFileError::Io {
        path: path.to_owned(),
        source,
    };
    let meta = fs::metadata(path).map_err(io)?;
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(KeyFileError::Unprotected {
            path: path.to_owned(),
            mode,
        });
    }
    let text = fs::read_to_string(path).map_err(io)?;
    Key::from_hex(&text).map_err(|source| KeyFileError::Parse {
        path: path.to_owned(),
        source,
    })
}

/// Writes `key` to a new file readable by its owner only (mode 0600), creating the folder
/// (mode 0700) if needed; never overwrites an existing file. The file appears whole: it is
/// written under a temporary name and linked into place (another process never reads half
/// a key).
pub fn write_key_file(path: &Path, key: &Key) -> Result<(), KeyFileError> {
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let _ = fs::remove_file(&tmp);
    write_new_file(&tmp, key)?;
    let linked = fs::hard_link(&tmp, path);
    let _ = fs::remove_file(&tmp);
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            Err(KeyFileError::Exists(path.to_owned()))
        }
        Err(source) => Err(KeyFileError::Io {
            path: path.to_owned(),
            source,
        }),
    }
}

fn write_new_file(path: &Path, key: &Key) -> Result<(), KeyFileError> {
    let io = |source| KeyFileError::Io {
        path: path.to_owned(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(io)?;
    }
    let mut file = match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            return Err(KeyFileError::Exists(path.to_owned()));
        }
        Err(e) => return Err(io(e)),
    };
    let mut text = [0u8; 2 * KEY_LEN + 1];
    key.to_hex((&mut text[..2 * KEY_LEN]).try_into().expect("32 bytes"));
    text[2 * KEY_LEN] = b'\n';
    file.write_all(&text)
        .and_then(|()| file.sync_all())
        .map_err(io)
}

/// The development key folder from the environment (see the module docs).
pub fn dev_key_dir() -> Result<PathBuf, KeyFileError> {
    dev_key_dir_from(
        std::env::var_os(KEY_DIR_ENV),
        std::env::var_os("XDG_CONFIG_HOME"),
        std::env::var_os("HOME"),
    )
}

/// [`dev_key_dir`] from given values of `AMB_KEY_DIR`, `XDG_CONFIG_HOME` and `HOME`; a
/// relative `XDG_CONFIG_HOME` is ignored, as the XDG base-directory specification says.
pub fn dev_key_dir_from(
    key_dir: Option<OsString>,
    xdg_config: Option<OsString>,
    home: Option<OsString>,
) -> Result<PathBuf, KeyFileError> {
    let set = |v: Option<OsString>| v.filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(dir) = set(key_dir) {
        return Ok(dir);
    }
    if let Some(xdg) = set(xdg_config).filter(|p| p.is_absolute()) {
        return Ok(xdg.join("amb-pump").join("keys"));
    }
    set(home)
        .map(|h| h.join(".config").join("amb-pump").join("keys"))
        .ok_or(KeyFileError::NoKeyDir)
}

/// The development key file of `node` in `dir`: `node-NN.key`.
pub fn dev_key_path(dir: &Path, node: NodeId) -> PathBuf {
    dir.join(format!("node-{:02x}.key", node.get()))
}

/// The key a command uses for `node`: the explicit file (`--key-file`/`AMB_KEY_FILE`) if
/// given, else the node's development key if there is one, else `None`.
pub fn resolve(explicit: Option<&Path>, node: NodeId) -> Result<Option<Key>, KeyFileError> {
    if let Some(path) = explicit {
        return read_key_file(path).map(Some);
    }
    let Ok(dir) = dev_key_dir() else {
        return Ok(None);
    };
    let path = dev_key_path(&dir, node);
    if path.exists() {
        read_key_file(&path).map(Some)
    } else {
        Ok(None)
    }
}

/// The development key of `node` in `dir`, created (randomly, mode 0600) when missing.
/// Returns the key, its file, and whether it was created now.
pub fn dev_key(dir: &Path, node: NodeId) -> Result<(Key, PathBuf, bool), KeyFileError> {
    let path = dev_key_path(dir, node);
    if path.exists() {
        return read_key_file(&path).map(|k| (k, path, false));
    }
    let key = generate()?;
    match write_key_file(&path, &key) {
        Ok(()) => Ok((key, path, true)),
        // Another simulator created it in between: use that one.
        Err(KeyFileError::Exists(_)) => read_key_file(&path).map(|k| (k, path, false)),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("amb-keys-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn write_then_read_and_never_overwrite() {
        let dir = scratch("rw");
        let path = dir.join("k").join("node.key");
        let key = generate().unwrap();
        write_key_file(&path, &key).unwrap();
        let mode = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(read_key_file(&path).unwrap().as_bytes(), key.as_bytes());
        let other = generate().unwrap();
        assert!(matches!(
            write_key_file(&path, &other),
            Err(KeyFileError::Exists(_))
        ));
        assert_eq!(read_key_file(&path).unwrap().as_bytes(), key.as_bytes());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_a_key_file_others_can_read() {
        let dir = scratch("perm");
        let path = dir.join("node.key");
        write_key_file(&path, &generate().unwrap()).unwrap();
        for mode in [0o640, 0o604, 0o660, 0o602] {
            fs::set_permissions(&path, fs::Permissions::from_mode(mode)).unwrap();
            let err = read_key_file(&path).unwrap_err();
            assert!(
                matches!(err, KeyFileError::Unprotected { mode: m, .. } if m == mode),
                "{mode:o}: {err}"
            );
            assert!(err.to_string().contains("chmod 600"), "{err}");
        }
        fs::set_permissions(&path, fs::Permissions::from_mode(0o400)).unwrap();
        assert!(read_key_file(&path).is_ok());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn dev_key_is_created_once_per_node() {
        let dir = scratch("dev");
        let node = NodeId::DEFAULT;
        let (k1, p1, created) = dev_key(&dir, node).unwrap();
        assert!(created);
        assert_eq!(p1, dir.join("node-80.key"));
        let (k2, p2, created) = dev_key(&dir, node).unwrap();
        assert!(!created);
        assert_eq!((k1.as_bytes(), &p1), (k2.as_bytes(), &p2));
        let (k3, p3, _) = dev_key(&dir, NodeId::new(0x81).unwrap()).unwrap();
        assert_eq!(p3, dir.join("node-81.key"));
        assert_ne!(k1.as_bytes(), k3.as_bytes());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn dev_key_dir_order() {
        let s = |v: &str| Some(OsString::from(v));
        assert_eq!(
            dev_key_dir_from(s("/k"), s("/x"), s("/h")).unwrap(),
            PathBuf::from("/k")
        );
        assert_eq!(
            dev_key_dir_from(None, s("/x"), s("/h")).unwrap(),
            PathBuf::from("/x/amb-pump/keys")
        );
        assert_eq!(
            dev_key_dir_from(None, s("rel"), s("/h")).unwrap(),
            PathBuf::from("/h/.config/amb-pump/keys")
        );
        assert!(dev_key_dir_from(None, None, None).is_err());
    }
}
