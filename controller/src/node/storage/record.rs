//! The parameter record: the payload of the [`RecordKind::Params`](super::RecordKind) slot.
//!
//! Record (little-endian): `"AMBP"`, format version (1 byte), entry count `n` (1 byte),
//! `n` x (parameter key, 4 value bytes), CRC-32 (IEEE) of everything before it. Entries are
//! keyed, so a firmware with more or fewer parameters still reads an older record: unknown keys
//! are skipped, missing ones keep their factory default.

use proto::catalogue::{self, CATALOGUE};
use proto::{Access, ParamId, Raw, Value};

/// Largest record this node writes or reads.
pub const RECORD_MAX: usize = 160;
const MAGIC: &[u8; 4] = b"AMBP";
const FORMAT_VERSION: u8 = 1;

/// Why a stored record was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordError {
    /// Nothing stored.
    Empty,
    /// Bad magic, version, length, checksum, or a value that fails the catalogue.
    Corrupt,
}

/// CRC-32 (IEEE 802.3, reflected, as zlib's `crc32`).
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Writes a record of `entries` into `buf`; returns its length.
pub fn encode_record(
    entries: impl Iterator<Item = (ParamId, Raw)>,
    buf: &mut [u8; RECORD_MAX],
) -> usize {
    buf[..4].copy_from_slice(MAGIC);
    buf[4] = FORMAT_VERSION;
    let mut n = 0u8;
    let mut pos = 6;
    for (id, raw) in entries {
        if pos + 5 + 4 > RECORD_MAX {
            break; // cannot happen with the catalogue's size; checked by a test
        }
        buf[pos] = id.0;
        buf[pos + 1..pos + 5].copy_from_slice(&raw.bits().to_le_bytes());
        pos += 5;
        n += 1;
    }
    buf[5] = n;
    let crc = crc32(&buf[..pos]);
    buf[pos..pos + 4].copy_from_slice(&crc.to_le_bytes());
    pos + 4
}

/// Checks a record and calls `each` with every entry whose key is a persisted catalogue
/// parameter, after validating it. Any check failing makes the whole record corrupt and
/// `each` is not called at all.
pub fn decode_record(rec: &[u8], mut each: impl FnMut(ParamId, Value)) -> Result<(), RecordError> {
    if rec.is_empty() {
        return Err(RecordError::Empty);
    }
    if rec.len() < 10 || &rec[..4] != MAGIC || rec[4] != FORMAT_VERSION {
        return Err(RecordError::Corrupt);
    }
    let n = rec[5] as usize;
    let body = 6 + 5 * n;
    if rec.len() != body + 4 {
        return Err(RecordError::Corrupt);
    }
    let crc = u32::from_le_bytes([rec[body], rec[body + 1], rec[body + 2], rec[body + 3]]);
    if crc != crc32(&rec[..body]) {
        return Err(RecordError::Corrupt);
    }
    let entries = rec[6..body].chunks_exact(5).map(|c| {
        (
            ParamId(c[0]),
            Raw::from_bits(u32::from_le_bytes([c[1], c[2], c[3], c[4]])),
        )
    });
    // Validate everything first, so a bad record changes nothing.
    for (id, raw) in entries.clone() {
        if let Some(spec) = catalogue::by_id(id)
            && (spec.access != Access::ReadWrite || !spec.persisted || spec.validate(raw).is_err())
        {
            return Err(RecordError::Corrupt);
        }
    }
    for (id, raw) in entries {
        if let Some(v) = catalogue::by_id(id).and_then(|s| s.validate(raw).ok()) {
            each(id, v);
        }
    }
    Ok(())
}

/// Number of persisted catalogue entries (the record's usual entry count).
pub fn persisted_count() -> usize {
    CATALOGUE.iter().filter(|p| p.persisted).count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::catalogue::id;

    #[test]
    fn crc_matches_zlib() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn record_roundtrip_and_corruption() {
        let mut buf = [0u8; RECORD_MAX];
        let entries = [
            (id::G_OB, Value::F32(0.3).to_raw()),
            (id::HEARTBEAT_MS, Value::U32(250).to_raw()),
        ];
        let n = encode_record(entries.into_iter(), &mut buf);
        assert_eq!(n, 6 + 10 + 4);
        let mut got = std::vec::Vec::new();
        decode_record(&buf[..n], |i, v| got.push((i, v))).unwrap();
        assert_eq!(
            got,
            [
                (id::G_OB, Value::F32(0.3)),
                (id::HEARTBEAT_MS, Value::U32(250))
            ]
        );
        for i in 0..n {
            let mut bad = buf;
            bad[i] ^= 0x01;
            assert_eq!(
                decode_record(&bad[..n], |_, _| panic!("used a corrupt record")),
                Err(RecordError::Corrupt),
                "byte {i}"
            );
        }
        assert_eq!(
            decode_record(&buf[..n - 1], |_, _| ()),
            Err(RecordError::Corrupt)
        );
        assert_eq!(decode_record(&[], |_, _| ()), Err(RecordError::Empty));
    }

    #[test]
    fn out_of_range_value_with_valid_crc_is_corrupt() {
        let mut buf = [0u8; RECORD_MAX];
        let n = encode_record([(id::G_OB, Value::F32(2.0).to_raw())].into_iter(), &mut buf);
        assert_eq!(
            decode_record(&buf[..n], |_, _| ()),
            Err(RecordError::Corrupt)
        );
        let n = encode_record(
            [(id::UPTIME_S, Value::U32(1).to_raw())].into_iter(),
            &mut buf,
        );
        assert_eq!(
            decode_record(&buf[..n], |_, _| ()),
            Err(RecordError::Corrupt)
        );
    }

    #[test]
    fn all_persisted_fit() {
        assert!(6 + 5 * persisted_count() + 4 <= RECORD_MAX);
    }
}
