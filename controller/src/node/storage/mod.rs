//! Non-volatile storage with the semantics of real flash, and the power-fail-safe records on it.
//!
//! - [`Storage`]: what a target's flash driver (or the simulator's file) offers: pages that
//!   are erased whole (to `0xFF`) and programmed in aligned units, only where erased.
//!   [`MemStorage`] is the in-memory one; [`PowerCut`] wraps any store and loses power after
//!   a given number of byte operations (tests, fault injection).
//! - [`slots`]: every record kind lives in two pages (A/B) with a generation counter and a
//!   CRC; a save programs the page not in use, and the newest valid page wins at start. A cut
//!   at any point of a save leaves the old or the new record, never a mix.
//! - [`record`]: the parameter record (the payload of [`RecordKind::Params`]).
//!
//! Page map ([`RecordKind::pages`]): parameters in pages 0-1, the security state
//! (freshness high-water mark, lockout) in 2-3, the DTC memory of the diagnostics in 4-5.

pub mod record;
pub mod slots;

pub use record::{RECORD_MAX, RecordError, crc32, decode_record, encode_record, persisted_count};
pub use slots::{RecordKind, load_record, save_record};

/// A failure of the storage medium.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StorageError {
    /// Read, erase or program failed (or the power went).
    Io,
    /// The record does not fit a page.
    TooLarge,
    /// Address or length outside the medium, or not aligned to the program unit.
    Alignment,
    /// Programming bytes that are not erased (flash clears bits; it cannot set them).
    NotErased,
    /// A record was written but no copy of it is valid (bad CRC, cut, foreign layout).
    Corrupt,
}

impl core::fmt::Display for StorageError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            StorageError::Io => "storage read/erase/program failed",
            StorageError::TooLarge => "record does not fit a storage page",
            StorageError::Alignment => "storage access outside the medium or misaligned",
            StorageError::NotErased => "programming storage that is not erased",
            StorageError::Corrupt => "stored record is corrupt and has no valid copy",
        })
    }
}

impl core::error::Error for StorageError {}

/// The shape of a flash medium.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Geometry {
    /// Bytes per erase page.
    pub page_size: usize,
    /// Number of pages.
    pub pages: usize,
    /// Program unit: addresses and lengths of [`Storage::program`] are multiples of it.
    pub program_unit: usize,
}

impl Geometry {
    /// The geometry of [`MemStorage`] and the simulator's file: six 256-byte pages (the three
    /// A/B record pairs), programmed in 8-byte double words as on STM32G4/L4 parts.
    pub const DEFAULT: Geometry = Geometry {
        page_size: 256,
        pages: 6,
        program_unit: 8,
    };

    /// Total bytes.
    pub const fn size(&self) -> usize {
        self.page_size * self.pages
    }

    /// Whether a program of `len` bytes at `addr` is aligned and inside the medium.
    pub fn check_program(&self, addr: usize, len: usize) -> Result<(), StorageError> {
        let u = self.program_unit;
        let inside = addr.checked_add(len).is_some_and(|end| end <= self.size());
        if inside && addr.is_multiple_of(u) && len.is_multiple_of(u) {
            Ok(())
        } else {
            Err(StorageError::Alignment)
        }
    }
}

/// Non-volatile memory with flash semantics: a target implements it over its flash driver,
/// the simulator over a file.
pub trait Storage {
    /// The medium's pages and program unit.
    fn geometry(&self) -> Geometry;
    /// Reads `buf.len()` bytes at `addr` (erased bytes read `0xFF`).
    fn read(&mut self, addr: usize, buf: &mut [u8]) -> Result<(), StorageError>;
    /// Erases page `page`: every byte becomes `0xFF`.
    fn erase(&mut self, page: usize) -> Result<(), StorageError>;
    /// Programs `data` at `addr`; both aligned to the program unit, every target byte erased
    /// ([`StorageError::NotErased`] otherwise, and nothing is written).
    fn program(&mut self, addr: usize, data: &[u8]) -> Result<(), StorageError>;
}

const MEM_SIZE: usize = Geometry::DEFAULT.size();

/// Flash in RAM with [`Geometry::DEFAULT`] (tests, or a target without non-volatile memory).
#[derive(Debug, Clone)]
pub struct MemStorage {
    /// The medium's bytes (tests may corrupt them).
    pub data: [u8; MEM_SIZE],
    /// When set, every operation fails with [`StorageError::Io`].
    pub fail: bool,
    /// Erases done (wear).
    pub erases: u32,
}

impl Default for MemStorage {
    /// Erased flash.
    fn default() -> Self {
        MemStorage {
            data: [0xFF; MEM_SIZE],
            fail: false,
            erases: 0,
        }
    }
}

impl Storage for MemStorage {
    fn geometry(&self) -> Geometry {
        Geometry::DEFAULT
    }

    fn read(&mut self, addr: usize, buf: &mut [u8]) -> Result<(), StorageError> {
        if self.fail {
            return Err(StorageError::Io);
        }
        let end = addr.checked_add(buf.len()).ok_or(StorageError::Alignment)?;
        let src = self.data.get(addr..end).ok_or(StorageError::Alignment)?;
        buf.copy_from_slice(src);
        Ok(())
    }

    fn erase(&mut self, page: usize) -> Result<(), StorageError> {
        if self.fail {
            return Err(StorageError::Io);
        }
        let g = self.geometry();
        let bytes = self
            .data
            .get_mut(page * g.page_size..(page + 1) * g.page_size)
            .ok_or(StorageError::Alignment)?;
        bytes.fill(0xFF);
        self.erases = self.erases.wrapping_add(1);
        Ok(())
    }

    fn program(&mut self, addr: usize, data: &[u8]) -> Result<(), StorageError> {
        if self.fail {
            return Err(StorageError::Io);
        }
        self.geometry().check_program(addr, data.len())?;
        let dst = &mut self.data[addr..addr + data.len()];
        if dst.iter().any(|&b| b != 0xFF) {
            return Err(StorageError::NotErased);
        }
        dst.copy_from_slice(data);
        Ok(())
    }
}

/// A store that loses power after `budget` byte operations: programming a byte costs one,
/// erasing a page costs one per byte (erased from its start, so a cut leaves it part erased,
/// part old). Once the budget is spent every operation fails with [`StorageError::Io`] and
/// changes nothing more. Tests cut a save at every point with it; the simulator injects
/// storage write failures with it.
#[derive(Debug, Clone)]
pub struct PowerCut<S> {
    /// The medium.
    pub inner: S,
    /// Byte operations left before the cut.
    pub budget: usize,
}

impl<S: Storage> PowerCut<S> {
    fn spend(&mut self, n: usize) -> usize {
        let done = n.min(self.budget);
        self.budget -= done;
        done
    }
}

impl<S: Storage> Storage for PowerCut<S> {
    fn geometry(&self) -> Geometry {
        self.inner.geometry()
    }

    fn read(&mut self, addr: usize, buf: &mut [u8]) -> Result<(), StorageError> {
        self.inner.read(addr, buf)
    }

    fn erase(&mut self, page: usize) -> Result<(), StorageError> {
        let g = self.inner.geometry();
        let done = self.spend(g.page_size);
        if done == g.page_size {
            return self.inner.erase(page);
        }
        // Part of the page erased: re-program what survives over a full erase.
        let mut old = [0u8; 512];
        let page_bytes = old.get_mut(..g.page_size).ok_or(StorageError::TooLarge)?;
        self.inner.read(page * g.page_size, page_bytes)?;
        self.inner.erase(page)?;
        page_bytes[..done].fill(0xFF);
        self.inner.program(page * g.page_size, page_bytes)?;
        Err(StorageError::Io)
    }

    fn program(&mut self, addr: usize, data: &[u8]) -> Result<(), StorageError> {
        self.inner.geometry().check_program(addr, data.len())?;
        let done = self.spend(data.len());
        if done == data.len() {
            return self.inner.program(addr, data);
        }
        // The first `done` bytes made it; the rest stays erased.
        let mut part = [0xFFu8; 512];
        let part = part.get_mut(..data.len()).ok_or(StorageError::TooLarge)?;
        part[..done].copy_from_slice(&data[..done]);
        self.inner.program(addr, part)?;
        Err(StorageError::Io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flash_semantics() {
        let mut m = MemStorage::default();
        let mut buf = [0u8; 8];
        m.read(0, &mut buf).unwrap();
        assert_eq!(buf, [0xFF; 8], "erased reads 0xFF");
        m.program(8, &[1; 8]).unwrap();
        assert_eq!(m.program(8, &[0; 8]), Err(StorageError::NotErased));
        assert_eq!(m.program(4, &[0; 8]), Err(StorageError::Alignment));
        assert_eq!(m.program(16, &[0; 4]), Err(StorageError::Alignment));
        assert_eq!(
            m.program(MEM_SIZE - 8, &[0; 16]),
            Err(StorageError::Alignment)
        );
        m.read(8, &mut buf).unwrap();
        assert_eq!(buf, [1; 8], "a refused program wrote nothing");
        m.erase(0).unwrap();
        m.read(8, &mut buf).unwrap();
        assert_eq!(buf, [0xFF; 8]);
        assert_eq!(
            m.erase(Geometry::DEFAULT.pages),
            Err(StorageError::Alignment)
        );
    }

    #[test]
    fn power_cut_stops_mid_operation() {
        let mut c = PowerCut {
            inner: MemStorage::default(),
            budget: 3,
        };
        assert_eq!(c.program(0, &[7; 8]), Err(StorageError::Io));
        assert_eq!(&c.inner.data[..8], &[7, 7, 7, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]);
        assert_eq!(c.program(8, &[7; 8]), Err(StorageError::Io));
        assert_eq!(&c.inner.data[8..16], &[0xFF; 8]);
        // An erase cut after 4 bytes: those are erased, the rest is old.
        c.inner.program(256, &[1; 16]).unwrap();
        c.budget = 4;
        assert_eq!(c.erase(1), Err(StorageError::Io));
        assert_eq!(&c.inner.data[256..260], &[0xFF; 4]);
        assert_eq!(&c.inner.data[260..272], &[1; 12]);
    }
}
