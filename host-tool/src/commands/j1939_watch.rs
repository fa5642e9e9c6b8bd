//! What `scan` and `monitor` hear of J1939 (`docs/diagnostics.md`): the address claims (PGN
//! 60928, Cannot Claim from `0xFE` included) and each source's latest DM1 (PGN 65226), single
//! frame or reassembled from its BAM transfer, with the lamps and every DTC as SPN/FMI/
//! occurrence (and the pump's DTC number and meaning when the SPN is one of `proto`'s). Listens
//! only; the decoding is `proto::j1939`'s.

use std::collections::BTreeMap;
use std::time::Instant;

use proto::j1939::{
    BamEvent, BamReceiver, DiagnosticMessage, J1939Id, Lamp, NULL_ADDRESS, PGN_ADDRESS_CLAIMED,
    PGN_DM1, PGN_TP_CM, PGN_TP_DT,
};
use proto::uds::dtc::DTCS;
use serde::Serialize;
use socketcan::{CanFrame, EmbeddedFrame, Id};

/// A J1939 address claim heard.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ClaimSeen {
    /// The address claimed (`0xFE`: Cannot Claim Address).
    pub address: u8,
    /// The claimant's 64-bit NAME, hex.
    pub name: String,
}

/// One DTC of a DM1.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DmDtcSeen {
    /// SPN.
    pub spn: u32,
    /// FMI.
    pub fmi: u8,
    /// Occurrence count.
    pub occurrence: u8,
    /// The pump's DTC (SAE J2012 text) with this SPN and FMI, if any.
    pub dtc: Option<String>,
    /// Its meaning.
    pub name: Option<&'static str>,
}

/// The latest DM1 of one source address.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Dm1Seen {
    /// Source address.
    pub address: u8,
    /// Lamps that are on (`malfunction`, `red_stop`, `amber_warning`, `protect`).
    pub lamps_on: Vec<&'static str>,
    /// The active DTCs (empty: the empty DM1).
    pub dtcs: Vec<DmDtcSeen>,
    /// DM1 messages heard from it.
    pub count: u64,
}

impl Dm1Seen {
    /// One line of text.
    pub fn text(&self) -> String {
        let lamps = if self.lamps_on.is_empty() {
            "lamps off".to_owned()
        } else {
            format!("{} on", self.lamps_on.join(", "))
        };
        let dtcs = if self.dtcs.is_empty() {
            "no active DTC".to_owned()
        } else {
            self.dtcs
                .iter()
                .map(|d| {
                    let ours = match (&d.dtc, d.name) {
                        (Some(c), Some(n)) => format!(" {c} {n}"),
                        _ => String::new(),
                    };
                    format!("SPN {} FMI {} x{}{ours}", d.spn, d.fmi, d.occurrence)
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        format!("DM1 from 0x{:02X}: {lamps}, {dtcs}", self.address)
    }
}

/// Collects claims and DM1s from the frames heard.
#[derive(Default)]
pub struct J1939Watch {
    start: Option<Instant>,
    claims: BTreeMap<(u8, u64), ()>,
    dm1: BTreeMap<u8, Dm1Seen>,
    bam: BTreeMap<u8, BamReceiver<1785>>,
}

impl J1939Watch {
    /// Feeds one frame heard.
    pub fn on_frame(&mut self, frame: &CanFrame) {
        let Id::Extended(e) = frame.id() else {
            return;
        };
        if frame.is_remote_frame() {
            return;
        }
        let id = J1939Id::parse(e.as_raw());
        let data = frame.data();
        let now_us = self
            .start
            .get_or_insert_with(Instant::now)
            .elapsed()
            .as_micros() as u64;
        match id.pgn {
            PGN_ADDRESS_CLAIMED => {
                if let Ok(name) = <[u8; 8]>::try_from(data) {
                    self.claims.insert((id.sa, u64::from_le_bytes(name)), ());
                }
            }
            PGN_DM1 => self.on_dm1(id.sa, data),
            PGN_TP_CM | PGN_TP_DT => {
                let rx = self.bam.entry(id.sa).or_default();
                if let BamEvent::Complete { pgn: PGN_DM1, data } = rx.on_frame(id, data, now_us) {
                    let data = data.to_vec();
                    self.on_dm1(id.sa, &data);
                }
            }
            _ => {}
        }
    }

    fn on_dm1(&mut self, sa: u8, data: &[u8]) {
        let Some(m) = DiagnosticMessage::decode(data) else {
            return;
        };
        let l = m.lamps;
        let lamps_on = [
            ("malfunction", l.malfunction),
            ("red_stop", l.red_stop),
            ("amber_warning", l.amber_warning),
            ("protect", l.protect),
        ]
        .into_iter()
        .filter(|(_, lamp)| *lamp == Lamp::On)
        .map(|(n, _)| n)
        .collect();
        let dtcs = m
            .dtcs()
            .map(|d| {
                let ours = DTCS.iter().find(|s| s.spn == d.spn && s.fmi == d.fmi);
                DmDtcSeen {
                    spn: d.spn,
                    fmi: d.fmi,
                    occurrence: d.occurrence,
                    dtc: ours.map(|s| s.display().to_string()),
                    name: ours.map(|s| s.name),
                }
            })
            .collect();
        let count = self.dm1.get(&sa).map_or(0, |s| s.count) + 1;
        self.dm1.insert(
            sa,
            Dm1Seen {
                address: sa,
                lamps_on,
                dtcs,
                count,
            },
        );
    }

    /// The claims heard, by address (Cannot Claim, `0xFE`, last).
    pub fn claims(&self) -> Vec<ClaimSeen> {
        self.claims
            .keys()
            .map(|&(address, name)| ClaimSeen {
                address,
                name: format!("{name:016X}"),
            })
            .collect()
    }

    /// The latest DM1 of each source, by address.
    pub fn dm1(&self) -> Vec<Dm1Seen> {
        self.dm1.values().cloned().collect()
    }

    /// The latest DM1 from `address`.
    pub fn dm1_of(&self, address: u8) -> Option<&Dm1Seen> {
        self.dm1.get(&address)
    }
}

/// One line per claim.
pub fn claims_text(claims: &[ClaimSeen]) -> String {
    claims
        .iter()
        .map(|c| {
            if c.address == NULL_ADDRESS {
                format!("  Cannot Claim Address by NAME {}\n", c.name)
            } else {
                format!("  address 0x{:02X} claimed by NAME {}\n", c.address, c.name)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use socketcan::ExtendedId;

    fn f(id: u32, data: &[u8]) -> CanFrame {
        CanFrame::new(ExtendedId::new(id).unwrap(), data).unwrap()
    }

    #[test]
    fn claims_and_dm1_single_and_through_bam() {
        let mut w = J1939Watch::default();
        w.on_frame(&f(0x18EE_FF80, &[0x80, 0, 0, 0, 0, 0x82, 0, 0]));
        w.on_frame(&f(0x18FE_CA80, &[0x00, 0xFF, 0, 0, 0, 0, 0xFF, 0xFF]));
        assert_eq!(
            w.claims(),
            [ClaimSeen {
                address: 0x80,
                name: "0000820000000080".into()
            }]
        );
        assert!(w.dm1_of(0x80).unwrap().dtcs.is_empty());
        // The BAM of docs/diagnostics.md: the touchdown and the comm timeout.
        w.on_frame(&f(
            0x1CEC_FF80,
            &[0x20, 0x0A, 0x00, 0x02, 0xFF, 0xCA, 0xFE, 0x00],
        ));
        w.on_frame(&f(
            0x1CEB_FF80,
            &[0x01, 0x04, 0xFF, 0x01, 0xF0, 0xE0, 0x01, 0x06],
        ));
        w.on_frame(&f(
            0x1CEB_FF80,
            &[0x02, 0xF0, 0xE9, 0x01, 0xFF, 0xFF, 0xFF, 0xFF],
        ));
        let d = w.dm1_of(0x80).unwrap();
        assert_eq!(d.count, 2);
        assert_eq!(d.lamps_on, ["amber_warning"]);
        let got: Vec<_> = d
            .dtcs
            .iter()
            .map(|x| (x.spn, x.fmi, x.dtc.clone()))
            .collect();
        assert_eq!(
            got,
            [
                (520_193, 0, Some("P1A11-00".into())),
                (520_198, 9, Some("U1100-87".into()))
            ]
        );
        assert!(
            d.text().contains("SPN 520193 FMI 0 x1 P1A11-00"),
            "{}",
            d.text()
        );
    }
}
