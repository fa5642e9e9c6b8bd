//! Power-fail-safe records: two pages (A/B) per record kind, a generation counter and a CRC.
//!
//! A slot is one page:
//!
//! ```text
//! "AMBS" | kind (1) | layout version (1) | payload length (u16 LE) | generation (u32 LE)
//!        | payload | CRC-32 of everything before it (u32 LE) | 0xFF up to the program unit
//! ```
//!
//! [`save_record`] finds the newest valid slot of the kind, erases the *other* page and
//! programs the new slot there with the next generation, in one program operation. Until the
//! last CRC byte is programmed the new page is invalid (part erased, part old or part
//! programmed: its CRC fails), and the old page is untouched. So a power cut anywhere in a
//! save leaves the old record or the new one, never a mix; [`load_record`] takes the valid
//! slot with the newest generation (serial-number arithmetic, so the counter may wrap).
//! A save erases one page: the flash wears at one erase per save and page.

use super::{Storage, StorageError, crc32};

const MAGIC: &[u8; 4] = b"AMBS";
const LAYOUT_VERSION: u8 = 1;
const HEADER: usize = 12;
/// The largest page this module handles.
const PAGE_MAX: usize = 512;

/// What a pair of pages holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RecordKind {
    /// The saved parameter set ([`super::record`]).
    Params = 0,
    /// The write guard's state: freshness high-water mark and lockout
    /// ([`crate::security::GuardState`]).
    Security = 1,
    /// The diagnostics' DTC memory.
    Dtc = 2,
}

impl RecordKind {
    /// Pages A and B of this kind.
    pub const fn pages(self) -> [usize; 2] {
        let a = 2 * self as usize;
        [a, a + 1]
    }
}

/// A valid slot's generation and payload length.
struct Slot {
    generation: u32,
    len: usize,
}

fn newer(a: u32, b: u32) -> bool {
    (a.wrapping_sub(b) as i32) > 0
}

/// Reads the slot in `page` into `page_buf` (the whole page); `None` unless it is valid.
fn read_slot<S: Storage>(
    s: &mut S,
    kind: RecordKind,
    page: usize,
    page_buf: &mut [u8],
) -> Result<Option<Slot>, StorageError> {
    let g = s.geometry();
    s.read(page * g.page_size, page_buf)?;
    let h = &page_buf[..HEADER];
    if &h[..4] != MAGIC || h[4] != kind as u8 || h[5] != LAYOUT_VERSION {
        return Ok(None);
    }
    let len = u16::from_le_bytes([h[6], h[7]]) as usize;
    let generation = u32::from_le_bytes([h[8], h[9], h[10], h[11]]);
    let end = HEADER + len;
    let Some(crc) = page_buf.get(end..end + 4) else {
        return Ok(None);
    };
    let crc = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    Ok((crc == crc32(&page_buf[..end])).then_some(Slot { generation, len }))
}

/// The newest valid slot of `kind`: its page and slot.
fn newest<S: Storage>(
    s: &mut S,
    kind: RecordKind,
    page_buf: &mut [u8],
) -> Result<Option<(usize, Slot)>, StorageError> {
    let mut best: Option<(usize, Slot)> = None;
    for page in kind.pages() {
        if let Some(slot) = read_slot(s, kind, page, page_buf)?
            && best
                .as_ref()
                .is_none_or(|(_, b)| newer(slot.generation, b.generation))
        {
            best = Some((page, slot));
        }
    }
    Ok(best)
}

/// The medium's page size, if this module handles it.
fn page_size<S: Storage>(s: &S) -> Result<usize, StorageError> {
    let n = s.geometry().page_size;
    if !(HEADER + 4..=PAGE_MAX).contains(&n) {
        return Err(StorageError::TooLarge);
    }
    Ok(n)
}

/// Copies the newest valid record of `kind` into `out` and returns its length; `Ok(0)` when
/// both pages are erased, [`StorageError::Corrupt`] when neither holds a valid record but
/// one is not erased (a damaged record, or the first save cut short).
pub fn load_record<S: Storage>(
    s: &mut S,
    kind: RecordKind,
    out: &mut [u8],
) -> Result<usize, StorageError> {
    let mut buf = [0u8; PAGE_MAX];
    let n = page_size(s)?;
    let Some((page, slot)) = newest(s, kind, &mut buf[..n])? else {
        for page in kind.pages() {
            s.read(page * n, &mut buf[..n])?;
            if buf[..n].iter().any(|&b| b != 0xFF) {
                return Err(StorageError::Corrupt);
            }
        }
        return Ok(0);
    };
    // `newest` read the other page last: read the winner again.
    read_slot(s, kind, page, &mut buf[..n])?;
    let dst = out.get_mut(..slot.len).ok_or(StorageError::TooLarge)?;
    dst.copy_from_slice(&buf[HEADER..HEADER + slot.len]);
    Ok(slot.len)
}

/// Saves `payload` as the new record of `kind` in the page not holding the newest valid one
/// (see the module docs). On an error the previous record is still the one loaded.
pub fn save_record<S: Storage>(
    s: &mut S,
    kind: RecordKind,
    payload: &[u8],
) -> Result<(), StorageError> {
    let mut buf = [0u8; PAGE_MAX];
    let n = page_size(s)?;
    let unit = s.geometry().program_unit.max(1);
    let used = HEADER + payload.len() + 4;
    let image_len = used.div_ceil(unit) * unit;
    if image_len > n {
        return Err(StorageError::TooLarge);
    }
    let [a, b] = kind.pages();
    let (target, generation) = match newest(s, kind, &mut buf[..n])? {
        Some((page, slot)) => (
            if page == a { b } else { a },
            slot.generation.wrapping_add(1),
        ),
        None => (a, 1),
    };
    let img = &mut buf[..image_len];
    img.fill(0xFF);
    img[..4].copy_from_slice(MAGIC);
    img[4] = kind as u8;
    img[5] = LAYOUT_VERSION;
    img[6..8].copy_from_slice(&(payload.len() as u16).to_le_bytes());
    img[8..12].copy_from_slice(&generation.to_le_bytes());
    img[HEADER..HEADER + payload.len()].copy_from_slice(payload);
    let end = HEADER + payload.len();
    let crc = crc32(&img[..end]);
    img[end..end + 4].copy_from_slice(&crc.to_le_bytes());
    s.erase(target)?;
    s.program(target * n, img)
}

#[cfg(test)]
mod tests {
    use super::super::{MemStorage, PowerCut};
    use super::*;
    use std::vec::Vec;

    /// The loaded record; a corrupt store (no valid copy) reads as empty here, which the
    /// callers treat as "not the old record".
    fn load(s: &mut impl Storage, kind: RecordKind) -> Vec<u8> {
        let mut out = [0u8; 256];
        let n = load_record(s, kind, &mut out).unwrap_or(0);
        out[..n].to_vec()
    }

    #[test]
    fn alternates_pages_and_newest_wins() {
        let mut m = MemStorage::default();
        assert_eq!(load(&mut m, RecordKind::Params), b"");
        save_record(&mut m, RecordKind::Params, b"one").unwrap();
        save_record(&mut m, RecordKind::Params, b"two").unwrap();
        save_record(&mut m, RecordKind::Params, b"three").unwrap();
        assert_eq!(load(&mut m, RecordKind::Params), b"three");
        assert_eq!(m.erases, 3, "one erase per save");
        // The kinds are apart.
        save_record(&mut m, RecordKind::Security, b"sec").unwrap();
        assert_eq!(load(&mut m, RecordKind::Params), b"three");
        assert_eq!(load(&mut m, RecordKind::Security), b"sec");
        assert_eq!(load(&mut m, RecordKind::Dtc), b"");
        // A corrupt newest slot: the older one is loaded.
        let newest_page = 0; // saves went to 0, 1, 0
        m.data[newest_page * 256 + HEADER] ^= 1;
        assert_eq!(load(&mut m, RecordKind::Params), b"two");
        m.data[256 + HEADER] ^= 1;
        let mut out = [0u8; 16];
        assert_eq!(
            load_record(&mut m, RecordKind::Params, &mut out),
            Err(StorageError::Corrupt)
        );
        assert!(matches!(
            save_record(&mut m, RecordKind::Params, &[0; 250]),
            Err(StorageError::TooLarge)
        ));
    }

    #[test]
    fn generation_wraps() {
        assert!(newer(0, u32::MAX));
        assert!(newer(5, 4));
        assert!(!newer(4, 5));
    }

    /// The number of byte operations a save takes (its erase and its program).
    fn ops_of_save(before: &MemStorage, payload: &[u8]) -> usize {
        let mut probe = PowerCut {
            inner: before.clone(),
            budget: usize::MAX,
        };
        save_record(&mut probe, RecordKind::Params, payload).unwrap();
        usize::MAX - probe.budget
    }

    /// A cut at every byte of the erase and of the program of a save, with zero, one or two
    /// valid slots before it: afterwards the old record or the new one, never anything else.
    #[test]
    fn a_cut_anywhere_leaves_old_or_new() {
        let mut histories: Vec<(MemStorage, Vec<u8>)> = Vec::new();
        let mut m = MemStorage::default();
        histories.push((m.clone(), Vec::new()));
        save_record(&mut m, RecordKind::Params, b"old set, generation 1").unwrap();
        histories.push((m.clone(), b"old set, generation 1".to_vec()));
        save_record(&mut m, RecordKind::Params, b"old set, generation 2!").unwrap();
        histories.push((m.clone(), b"old set, generation 2!".to_vec()));
        let new = b"the new set, a little longer than the old ones";
        for (before, old) in histories {
            let ops = ops_of_save(&before, new);
            assert!(ops > 256, "an erase and a program: {ops}");
            let (mut saw_old, mut saw_new) = (false, false);
            for cut in 0..=ops {
                let mut c = PowerCut {
                    inner: before.clone(),
                    budget: cut,
                };
                let r = save_record(&mut c, RecordKind::Params, new);
                assert_eq!(r.is_ok(), cut == ops, "cut {cut}");
                let mut after = c.inner;
                let got = load(&mut after, RecordKind::Params);
                if got == new {
                    saw_new = true;
                } else {
                    assert_eq!(got, old, "cut after {cut} of {ops} byte operations");
                    saw_old = true;
                }
            }
            assert!(saw_old && saw_new);
        }
    }
}
