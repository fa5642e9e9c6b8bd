//! The CAN node's non-volatile storage, backed by a file: the simulator's stand-in for the
//! pump's flash. The file is an image of [`Geometry::DEFAULT`] (six 256-byte pages) with real
//! flash semantics: a page is erased whole to `0xFF`, programmed in aligned 8-byte units and
//! only where erased; every erase and program is written through and synced. A missing file
//! reads as erased flash. Power-fail safety comes from the node's A/B record slots
//! (`controller::node::storage::slots`), not from the file system.

use std::fs::{self, File, OpenOptions};
use std::io::ErrorKind;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use controller::node::storage::Geometry;
use controller::node::{Storage, StorageError};

/// A flash image in one file.
#[derive(Debug, Clone)]
pub struct FileStorage {
    path: PathBuf,
    writes: u64,
}

impl FileStorage {
    /// Storage in `path` (created by the first erase; a missing file reads as erased).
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

    /// Erases and programs done since start.
    pub fn writes(&self) -> u64 {
        self.writes
    }

    /// The whole image (erased where the file is missing or short).
    fn image(&self) -> Result<Vec<u8>, StorageError> {
        let size = Geometry::DEFAULT.size();
        let mut img = match fs::read(&self.path) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == ErrorKind::NotFound => Vec::new(),
            Err(_) => return Err(StorageError::Io),
        };
        if img.len() > size {
            // Not a flash image of this geometry (an older single-record file, say).
            return Err(StorageError::Corrupt);
        }
        img.resize(size, 0xFF);
        Ok(img)
    }

    fn write_at(&mut self, addr: usize, bytes: &[u8]) -> Result<(), StorageError> {
        let io = |_| StorageError::Io;
        let exists = self.path.exists();
        let f: File = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&self.path)
            .map_err(io)?;
        if !exists || f.metadata().map_err(io)?.len() < Geometry::DEFAULT.size() as u64 {
            // A new or short file: fill it out as erased flash first.
            let img = self.image()?;
            f.write_all_at(&img, 0).map_err(io)?;
        }
        f.write_all_at(bytes, addr as u64).map_err(io)?;
        f.sync_data().map_err(io)?;
        self.writes += 1;
        Ok(())
    }
}

impl Storage for FileStorage {
    fn geometry(&self) -> Geometry {
        Geometry::DEFAULT
    }

    fn read(&mut self, addr: usize, buf: &mut [u8]) -> Result<(), StorageError> {
        let img = self.image()?;
        let end = addr.checked_add(buf.len()).ok_or(StorageError::Alignment)?;
        buf.copy_from_slice(img.get(addr..end).ok_or(StorageError::Alignment)?);
        Ok(())
    }

    fn erase(&mut self, page: usize) -> Result<(), StorageError> {
        let g = self.geometry();
        if page >= g.pages {
            return Err(StorageError::Alignment);
        }
        self.write_at(page * g.page_size, &vec![0xFF; g.page_size])
    }

    fn program(&mut self, addr: usize, data: &[u8]) -> Result<(), StorageError> {
        self.geometry().check_program(addr, data.len())?;
        let img = self.image()?;
        if img[addr..addr + data.len()].iter().any(|&b| b != 0xFF) {
            return Err(StorageError::NotErased);
        }
        self.write_at(addr, data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::node::storage::{RecordKind, load_record, save_record};

    #[test]
    fn missing_file_is_erased_then_records_roundtrip() {
        let dir = std::env::temp_dir().join(format!("vcan-sim-store-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flash.bin");
        let _ = fs::remove_file(&path);
        let mut s = FileStorage::new(&path);
        let mut buf = [0u8; 64];
        assert_eq!(load_record(&mut s, RecordKind::Params, &mut buf), Ok(0));
        s.read(0, &mut buf[..8]).unwrap();
        assert_eq!(buf[..8], [0xFF; 8]);
        save_record(&mut s, RecordKind::Params, b"AMBP-record").unwrap();
        save_record(&mut s, RecordKind::Params, b"AMBP-second").unwrap();
        assert_eq!(fs::metadata(&path).unwrap().len(), 1536);
        // Flash semantics: no programming over programmed bytes, aligned units only.
        assert_eq!(s.program(0, &[0; 8]), Err(StorageError::NotErased));
        assert_eq!(s.program(1000, &[0; 3]), Err(StorageError::Alignment));
        // A second handle (a restarted simulator) reads the newest record.
        let mut again = FileStorage::new(&path);
        assert_eq!(
            load_record(&mut again, RecordKind::Params, &mut buf),
            Ok(11)
        );
        assert_eq!(&buf[..11], b"AMBP-second");
        // A file of another format is no flash image.
        fs::write(&path, vec![0u8; 4000]).unwrap();
        assert_eq!(
            load_record(&mut again, RecordKind::Params, &mut buf),
            Err(StorageError::Corrupt)
        );
        fs::remove_dir_all(&dir).unwrap();
    }
}
