//! The CAN node's non-volatile parameter storage, backed by a file: the simulator's stand-in
//! for the pump's flash page. Writes go to a temporary file that is renamed over the old one,
//! so a crash mid-write leaves the previous record, as a flash page with a spare would.

use std::fs;
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};

use controller::node::{Storage, StorageError};

/// A parameter record stored in one file.
#[derive(Debug, Clone)]
pub struct FileStorage {
    path: PathBuf,
    writes: u64,
}

impl FileStorage {
    /// Storage in `path` (created by the first `save`; a missing file reads as empty).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            writes: 0,
        }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records written since start.
    pub fn writes(&self) -> u64 {
        self.writes
    }
}

impl Storage for FileStorage {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, StorageError> {
        match fs::read(&self.path) {
            Ok(bytes) => {
                let out = buf.get_mut(..bytes.len()).ok_or(StorageError::TooLarge)?;
                out.copy_from_slice(&bytes);
                Ok(bytes.len())
            }
            Err(e) if e.kind() == ErrorKind::NotFound => Ok(0),
            Err(_) => Err(StorageError::Io),
        }
    }

    fn write(&mut self, record: &[u8]) -> Result<(), StorageError> {
        let tmp = self.path.with_extension("tmp");
        let result = (|| {
            let mut f = fs::File::create(&tmp)?;
            f.write_all(record)?;
            f.sync_all()?;
            fs::rename(&tmp, &self.path)
        })();
        result.map_err(|_| StorageError::Io)?;
        self.writes += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_file_is_empty_then_roundtrips() {
        let dir = std::env::temp_dir().join(format!("vcan-sim-store-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("params.bin");
        let _ = fs::remove_file(&path);
        let mut s = FileStorage::new(&path);
        let mut buf = [0u8; 64];
        assert_eq!(s.read(&mut buf), Ok(0));
        s.write(b"AMBP-record").unwrap();
        assert_eq!(s.read(&mut buf), Ok(11));
        assert_eq!(&buf[..11], b"AMBP-record");
        // A second handle (a restarted simulator) reads the same record.
        let mut again = FileStorage::new(&path);
        assert_eq!(again.read(&mut buf), Ok(11));
        let mut small = [0u8; 4];
        assert_eq!(again.read(&mut small), Err(StorageError::TooLarge));
        fs::remove_dir_all(&dir).unwrap();
    }
}
