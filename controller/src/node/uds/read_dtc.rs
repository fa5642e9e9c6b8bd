//! `19` ReadDTCInformation (sub-functions 01, 02, 04, 06, 0A) and `14`
//! ClearDiagnosticInformation (group `FF FF FF`).

use proto::Op;
use proto::uds::dtc::{
    AVAILABILITY_MASK, DTCS, EXT_AGING, EXT_OCCURRENCE, FORMAT_ISO14229_1, SNAPSHOT_DIDS,
    SNAPSHOT_FIRST, SNAPSHOT_LATEST,
};
use proto::uds::{MAX_RESPONSE_LEN, Nrc, POSITIVE_OFFSET};

use super::dtc::Entry;
use super::services::{Outcome, Served, exact_len};
use crate::capture::RingStore;
use crate::link::Background;
use crate::node::Node;
use crate::node::storage::Storage;

/// A response being written into the output buffer.
struct Writer<'a> {
    out: &'a mut [u8; MAX_RESPONSE_LEN],
    n: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) -> Result<(), Nrc> {
        let slot = self
            .out
            .get_mut(self.n..self.n + bytes.len())
            .ok_or(Nrc::ResponseTooLong)?;
        slot.copy_from_slice(bytes);
        self.n += bytes.len();
        Ok(())
    }
}

/// The entry of the DTC named by `b[2..5]`.
fn entry_of<'a>(entries: &'a [Entry], b: &[u8]) -> Result<(usize, &'a Entry), Nrc> {
    let code = u32::from_be_bytes([0, b[2], b[3], b[4]]);
    DTCS.iter()
        .position(|d| d.code == code)
        .map(|i| (i, &entries[i]))
        .ok_or(Nrc::RequestOutOfRange)
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// `19`: ReadDTCInformation.
    pub(super) fn read_dtc_information(
        &self,
        b: &[u8],
        out: &mut [u8; MAX_RESPONSE_LEN],
    ) -> Served {
        let sub = *b.get(1).ok_or(Nrc::IncorrectMessageLengthOrInvalidFormat)?;
        let entries = self.uds.dtcs.entries();
        let mut w = Writer { out, n: 0 };
        w.put(&[0x19 + POSITIVE_OFFSET, sub])?;
        match sub {
            // reportNumberOfDTCByStatusMask / reportDTCByStatusMask
            0x01 | 0x02 => {
                exact_len(b, 3)?;
                let mask = b[2];
                let matching = DTCS
                    .iter()
                    .zip(entries)
                    .filter(|(_, e)| e.status & mask != 0);
                if sub == 0x01 {
                    let count = matching.count() as u16;
                    w.put(&[AVAILABILITY_MASK, FORMAT_ISO14229_1])?;
                    w.put(&count.to_be_bytes())?;
                } else {
                    w.put(&[AVAILABILITY_MASK])?;
                    for (d, e) in matching {
                        w.put(&d.bytes())?;
                        w.put(&[e.status])?;
                    }
                }
            }
            // reportDTCSnapshotRecordByDTCNumber
            0x04 => {
                exact_len(b, 6)?;
                let (i, e) = entry_of(entries, b)?;
                let records = match b[5] {
                    SNAPSHOT_FIRST => [Some((SNAPSHOT_FIRST, e.first)), None],
                    SNAPSHOT_LATEST => [Some((SNAPSHOT_LATEST, e.latest)), None],
                    0xFF => [
                        Some((SNAPSHOT_FIRST, e.first)),
                        Some((SNAPSHOT_LATEST, e.latest)),
                    ],
                    _ => return Err(Nrc::RequestOutOfRange),
                };
                w.put(&DTCS[i].bytes())?;
                w.put(&[e.status])?;
                for (number, snap) in records.into_iter().flatten() {
                    let Some(snap) = snap else { continue };
                    w.put(&[number, SNAPSHOT_DIDS.len() as u8])?;
                    let data = snap.encode();
                    let mut at = 0;
                    for did in SNAPSHOT_DIDS {
                        let len = proto::uds::lookup(did).map_or(0, |k| k.encoding().len());
                        w.put(&did.to_be_bytes())?;
                        w.put(&data[at..at + len])?;
                        at += len;
                    }
                }
            }
            // reportDTCExtDataRecordByDTCNumber
            0x06 => {
                exact_len(b, 6)?;
                let (i, e) = entry_of(entries, b)?;
                let records: &[(u8, u8)] = match b[5] {
                    EXT_OCCURRENCE => &[(EXT_OCCURRENCE, e.occurrence)],
                    EXT_AGING => &[(EXT_AGING, e.aging)],
                    0xFF => &[(EXT_OCCURRENCE, e.occurrence), (EXT_AGING, e.aging)],
                    _ => return Err(Nrc::RequestOutOfRange),
                };
                w.put(&DTCS[i].bytes())?;
                w.put(&[e.status])?;
                for (number, value) in records {
                    w.put(&[*number, *value])?;
                }
            }
            // reportSupportedDTC
            0x0A => {
                exact_len(b, 2)?;
                w.put(&[AVAILABILITY_MASK])?;
                for (d, e) in DTCS.iter().zip(entries) {
                    w.put(&d.bytes())?;
                    w.put(&[e.status])?;
                }
            }
            _ => return Err(Nrc::SubFunctionNotSupported),
        }
        Ok(Outcome::Positive(w.n))
    }

    /// `14 FF FF FF`: clears the DTC memory and, as the project protocol's `ClearFaults` (the
    /// same function), the latched faults and node flags behind it: a fault still present
    /// sets its DTC again at the next poll. Extended session (checked by the caller) and
    /// security unlocked.
    pub(super) fn clear_diagnostic_information(
        &mut self,
        b: &[u8],
        bg: &mut Background<'_>,
        out: &mut [u8],
    ) -> Served {
        exact_len(b, 4)?;
        if b[1..4] != [0xFF; 3] {
            return Err(Nrc::RequestOutOfRange);
        }
        if !self.uds.state.unlocked {
            return Err(Nrc::SecurityAccessDenied);
        }
        self.clear_dtcs_and_faults(bg);
        out[0] = 0x14 + POSITIVE_OFFSET;
        Ok(Outcome::Positive(1))
    }

    /// Clears the DTC memory and, through the project protocol's `ClearFaults`, the latched
    /// faults and node flags behind it (`14 FF FF FF` and J1939 DM11 share it).
    pub(in crate::node) fn clear_dtcs_and_faults(&mut self, bg: &mut Background<'_>) {
        let _ = self.serve(Op::ClearFaults, bg);
        self.uds.dtcs.clear();
    }
}
