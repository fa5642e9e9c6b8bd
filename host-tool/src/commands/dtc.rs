//! `dtc`: the node's diagnostic trouble codes over UDS: the DTCs that failed since the last
//! clear (`19 02 AF`; `--all`: every supported DTC, `19 0A`) with their status bits decoded,
//! and for each that failed its snapshots (`19 04 .. FF`: first and latest failure) and
//! extended data (`19 06 .. FF`: occurrence and aging counters). `--clear` then clears them
//! all (`14 FF FF FF`, in the extended session after SecurityAccess with the node's key).

use serde::Serialize;

use proto::uds::dtc::{self as d, DTCS, STATUS_BITS};

use super::did::{DidValue, decode};
use super::uds::{Tester, hex};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// Status bits that say a DTC failed (testFailed, this cycle, pending, confirmed, since
/// clear, warning indicator): `19 02`'s mask by default.
pub const FAILED_MASK: u8 = 0xAF;

/// One snapshot record.
#[derive(Debug, Serialize)]
pub struct SnapshotRecord {
    /// Record number (1: first failure, 2: most recent).
    pub record: u8,
    /// The DIDs' values.
    pub values: Vec<DidValue>,
}

/// One DTC.
#[derive(Debug, Serialize)]
pub struct DtcEntry {
    /// SAE J2012 text, e.g. `P1A11-00`.
    pub dtc: String,
    /// The 3-byte number.
    pub code: u32,
    /// Meaning (empty for a DTC this build does not know).
    pub name: String,
    /// J1939 SPN and FMI.
    pub spn: Option<u32>,
    /// J1939 FMI.
    pub fmi: Option<u8>,
    /// ISO 14229-1 status byte.
    pub status: u8,
    /// The names of its set bits.
    pub status_bits: Vec<&'static str>,
    /// Occurrence counter (failing cycles), when read.
    pub occurrence: Option<u8>,
    /// Aging counter (passing cycles since the last failure), when read.
    pub aging: Option<u8>,
    /// Snapshots, when read.
    pub snapshots: Vec<SnapshotRecord>,
}

/// What `dtc` found (and did).
#[derive(Debug, Serialize)]
pub struct DtcReport {
    /// Node id.
    pub node: u8,
    /// The status mask asked with (`19 02`), or `None` for every supported DTC (`19 0A`).
    pub mask: Option<u8>,
    /// Status availability mask of the node.
    pub availability: u8,
    /// The DTCs.
    pub dtcs: Vec<DtcEntry>,
    /// Whether they were cleared afterwards (`--clear`).
    pub cleared: bool,
}

impl Report for DtcReport {
    fn human(&self) -> String {
        let mut s = String::new();
        if self.dtcs.is_empty() {
            s.push_str(&format!(
                "node {}: no DTC has failed since the last clear\n",
                self.node
            ));
        }
        for e in &self.dtcs {
            s.push_str(&format!(
                "{} {} (SPN {} FMI {}) status {:02X}: {}\n",
                e.dtc,
                e.name,
                e.spn.map_or("-".into(), |v| v.to_string()),
                e.fmi.map_or("-".into(), |v| v.to_string()),
                e.status,
                e.status_bits.join(", ")
            ));
            if let (Some(o), Some(a)) = (e.occurrence, e.aging) {
                s.push_str(&format!("  occurrence {o}, aging {a}\n"));
            }
            for r in &e.snapshots {
                let which = if r.record == d::SNAPSHOT_FIRST {
                    "first"
                } else {
                    "latest"
                };
                let vals: Vec<String> = r
                    .values
                    .iter()
                    .map(|v| {
                        let unit = if v.unit.is_empty() {
                            String::new()
                        } else {
                            format!(" {}", v.unit)
                        };
                        format!("{} = {}{unit}", v.name, v.value)
                    })
                    .collect();
                s.push_str(&format!(
                    "  snapshot {} ({which}): {}\n",
                    r.record,
                    vals.join(", ")
                ));
            }
        }
        if self.cleared {
            s.push_str("cleared (14 FF FF FF)\n");
        }
        s
    }
}

fn bad(node: u8, what: &str, detail: String) -> Error {
    Error::BadAnswer {
        node,
        what: what.into(),
        detail,
    }
}

/// `(DTC, status)` pairs of a `19 02`/`19 0A` answer after its sub-function and mask bytes.
fn dtc_list(node: u8, data: &[u8]) -> Result<(u8, Vec<(u32, u8)>)> {
    let (&avail, rest) = data
        .get(1..)
        .and_then(<[u8]>::split_first)
        .ok_or_else(|| bad(node, "ReadDTCInformation (19)", hex(data)))?;
    if rest.len() % 4 != 0 {
        return Err(bad(node, "ReadDTCInformation (19)", hex(data)));
    }
    let list = rest
        .chunks_exact(4)
        .map(|c| (u32::from_be_bytes([0, c[0], c[1], c[2]]), c[3]))
        .collect();
    Ok((avail, list))
}

/// The snapshot records of a `19 04` answer (after `04 DTC status`).
fn snapshots(node: u8, data: &[u8]) -> Result<Vec<SnapshotRecord>> {
    let what = "ReadDTCInformation snapshots (19 04)";
    let mut rest = data.get(5..).ok_or_else(|| bad(node, what, hex(data)))?;
    let mut out = Vec::new();
    while let [record, count, tail @ ..] = rest {
        let mut values = Vec::new();
        let mut t = tail;
        for _ in 0..*count {
            let [hi, lo, after @ ..] = t else {
                return Err(bad(node, what, hex(data)));
            };
            let did = u16::from_be_bytes([*hi, *lo]);
            let len = proto::uds::lookup(did)
                .map(|k| k.encoding().len())
                .ok_or_else(|| bad(node, what, format!("unknown DID {did:04X}")))?;
            let rec = after.get(..len).ok_or_else(|| bad(node, what, hex(data)))?;
            values.push(decode(did, rec).ok_or_else(|| bad(node, what, hex(rec)))?);
            t = &after[len..];
        }
        out.push(SnapshotRecord {
            record: *record,
            values,
        });
        rest = t;
    }
    Ok(out)
}

/// Reads the DTCs (module docs) and clears them when `clear`.
pub fn dtc<B: Bus>(t: &mut Tester<B>, all: bool, clear: bool) -> Result<DtcReport> {
    let node = t.node().get();
    let (mask, data) = if all {
        (None, t.read(&[0x19, 0x0A], "ReadDTCInformation (19 0A)")?)
    } else {
        let data = t.read(&[0x19, 0x02, FAILED_MASK], "ReadDTCInformation (19 02)")?;
        (Some(FAILED_MASK), data)
    };
    let (availability, list) = dtc_list(node, &data)?;
    let mut dtcs = Vec::new();
    for (code, status) in list {
        let spec = DTCS.iter().find(|s| s.code == code);
        let [a, b, c] = [(code >> 16) as u8, (code >> 8) as u8, code as u8];
        let mut entry = DtcEntry {
            dtc: spec.map_or_else(|| format!("{code:06X}"), |s| s.display().to_string()),
            code,
            name: spec.map_or(String::new(), |s| s.name.to_owned()),
            spn: spec.map(|s| s.spn),
            fmi: spec.map(|s| s.fmi),
            status,
            status_bits: (0..8)
                .filter(|b| status & (1 << b) != 0)
                .map(|b| STATUS_BITS[b])
                .collect(),
            occurrence: None,
            aging: None,
            snapshots: Vec::new(),
        };
        if status & FAILED_MASK != 0 {
            let snap = t.read(&[0x19, 0x04, a, b, c, 0xFF], "ReadDTCInformation (19 04)")?;
            entry.snapshots = snapshots(node, &snap)?;
            let ext = t.read(&[0x19, 0x06, a, b, c, 0xFF], "ReadDTCInformation (19 06)")?;
            for pair in ext.get(5..).unwrap_or_default().chunks_exact(2) {
                match pair[0] {
                    d::EXT_OCCURRENCE => entry.occurrence = Some(pair[1]),
                    d::EXT_AGING => entry.aging = Some(pair[1]),
                    _ => {}
                }
            }
        }
        dtcs.push(entry);
    }
    if clear {
        t.unlock()?;
        t.once(
            &[0x14, 0xFF, 0xFF, 0xFF],
            "ClearDiagnosticInformation (14 FF FF FF)",
        )?;
    }
    Ok(DtcReport {
        node,
        mask,
        availability,
        dtcs,
        cleared: clear,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_and_snapshot_parsing() {
        let (avail, list) = dtc_list(0x80, &[0x02, 0xFF, 0x1A, 0x11, 0x00, 0x27]).unwrap();
        assert_eq!((avail, list), (0xFF, vec![(0x1A_11_00, 0x27)]));
        assert!(dtc_list(0x80, &[0x02, 0xFF, 0x1A]).is_err());
        // 19 04: DTC, status, record 1 with one DID (uptime 7 s).
        let data = [
            0x04, 0x1A, 0x11, 0x00, 0x27, 0x01, 0x01, 0x41, 0x05, 0, 0, 0, 7,
        ];
        let s = snapshots(0x80, &data).unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].record, 1);
        assert_eq!(s[0].values[0].value, serde_json::Value::from(7));
        assert!(snapshots(0x80, &data[..11]).is_err(), "cut short");
    }
}
