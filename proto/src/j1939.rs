//! J1939 wire definitions the node, host-tool and the tests share: 29-bit identifiers (priority,
//! PGN, source and destination address, J1939-21), the diagnostic messages DM1/DM2 (J1939-73:
//! lamp status and SPN/FMI/occurrence entries), Request and Acknowledgment (J1939-21), and the
//! broadcast transport (BAM: TP.CM_BAM and TP.DT) for messages longer than 8 bytes.
//!
//! Decoders take any bytes and never panic (property-tested); encoders write exactly the
//! bytes the decoders read back.

/// PGN of Request.
pub const PGN_REQUEST: u32 = 59_904;
/// PGN of Acknowledgment (ACK / NACK).
pub const PGN_ACK: u32 = 59_392;
/// PGN of Address Claimed / Cannot Claim Address.
pub const PGN_ADDRESS_CLAIMED: u32 = 60_928;
/// PGN of the transport protocol's connection management (TP.CM).
pub const PGN_TP_CM: u32 = 60_416;
/// PGN of the transport protocol's data transfer (TP.DT).
pub const PGN_TP_DT: u32 = 60_160;
/// PGN of DM1, active diagnostic trouble codes.
pub const PGN_DM1: u32 = 65_226;
/// PGN of DM2, previously active diagnostic trouble codes.
pub const PGN_DM2: u32 = 65_227;
/// PGN of DM11, clear/reset of active diagnostic trouble codes.
pub const PGN_DM11: u32 = 65_235;
/// The global (broadcast) destination address.
pub const GLOBAL_ADDRESS: u8 = 0xFF;
/// The null address (Cannot Claim Address is sent from it).
pub const NULL_ADDRESS: u8 = 0xFE;
/// Priority of DM1/DM2 and acknowledgments.
pub const PRIORITY_DIAGNOSTIC: u8 = 6;
/// Priority of the transport protocol's frames.
pub const PRIORITY_TRANSPORT: u8 = 7;
/// TP.CM control byte of a Broadcast Announce Message.
pub const TP_CM_BAM: u8 = 0x20;
/// Bytes of data in one TP.DT packet.
pub const TP_DT_DATA: usize = 7;
/// J1939-21: a BAM's packets (and the first after its TP.CM) are 50 to 200 ms apart, µs.
pub const BAM_PACKET_INTERVAL_MIN_US: u64 = 50_000;
/// The upper end of the BAM inter-packet time, µs.
pub const BAM_PACKET_INTERVAL_MAX_US: u64 = 200_000;
/// A receiver drops a BAM whose next packet did not come within this time (J1939-21 T1), µs.
pub const BAM_RECEIVE_TIMEOUT_US: u64 = 750_000;
/// Occurrence count value that means "not available".
pub const OCCURRENCE_NOT_AVAILABLE: u8 = 0x7F;

/// The parts of a 29-bit J1939 identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct J1939Id {
    /// Priority, 0 (highest) to 7.
    pub priority: u8,
    /// Parameter group number (for PDU1 formats without the destination address).
    pub pgn: u32,
    /// Destination address: the PDU specific byte of a PDU1 format, global for PDU2.
    pub da: u8,
    /// Source address.
    pub sa: u8,
}

impl J1939Id {
    /// The parts of a 29-bit identifier (bits above 29 are ignored).
    pub const fn parse(raw: u32) -> J1939Id {
        let raw = raw & 0x1FFF_FFFF;
        let pf = (raw >> 16) as u8;
        let ps = (raw >> 8) as u8;
        let dp = (raw >> 24) & 0x3;
        let (pgn, da) = if pf < 0xF0 {
            (dp << 16 | (pf as u32) << 8, ps)
        } else {
            (dp << 16 | (pf as u32) << 8 | ps as u32, GLOBAL_ADDRESS)
        };
        J1939Id {
            priority: (raw >> 26) as u8 & 0x7,
            pgn,
            da,
            sa: raw as u8,
        }
    }

    /// The 29-bit identifier; a PDU2 PGN ignores `da`.
    pub const fn to_raw(self) -> u32 {
        let pf = (self.pgn >> 8) as u8;
        let low = if pf < 0xF0 {
            (self.pgn & 0x3_FF00) | self.da as u32
        } else {
            self.pgn & 0x3_FFFF
        };
        ((self.priority as u32 & 0x7) << 26) | low << 8 | self.sa as u32
    }
}

/// The identifier of a message `pgn` from `sa` to `da` at `priority`.
pub const fn id(priority: u8, pgn: u32, da: u8, sa: u8) -> u32 {
    J1939Id {
        priority,
        pgn,
        da,
        sa,
    }
    .to_raw()
}

/// A lamp's 2-bit status in DM1/DM2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Lamp {
    /// Off.
    #[default]
    Off,
    /// On.
    On,
    /// Error (the value 2).
    Error,
    /// Not available (the value 3).
    NotAvailable,
}

impl Lamp {
    const fn bits(self) -> u8 {
        match self {
            Lamp::Off => 0,
            Lamp::On => 1,
            Lamp::Error => 2,
            Lamp::NotAvailable => 3,
        }
    }

    const fn from_bits(b: u8) -> Lamp {
        match b & 3 {
            0 => Lamp::Off,
            1 => Lamp::On,
            2 => Lamp::Error,
            _ => Lamp::NotAvailable,
        }
    }
}

/// The four lamps of a DM1/DM2, first byte (bits 8-7 MIL, 6-5 red stop, 4-3 amber warning,
/// 2-1 protect).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Lamps {
    /// Malfunction indicator lamp (emissions).
    pub malfunction: Lamp,
    /// Red stop lamp: stop the vehicle/system.
    pub red_stop: Lamp,
    /// Amber warning lamp: a problem that does not need an immediate stop.
    pub amber_warning: Lamp,
    /// Protect lamp: a problem outside the electronic system.
    pub protect: Lamp,
}

impl Lamps {
    /// The lamp status byte.
    pub const fn to_byte(self) -> u8 {
        self.malfunction.bits() << 6
            | self.red_stop.bits() << 4
            | self.amber_warning.bits() << 2
            | self.protect.bits()
    }

    /// The lamps of a lamp status byte.
    pub const fn from_byte(b: u8) -> Lamps {
        Lamps {
            malfunction: Lamp::from_bits(b >> 6),
            red_stop: Lamp::from_bits(b >> 4),
            amber_warning: Lamp::from_bits(b >> 2),
            protect: Lamp::from_bits(b),
        }
    }
}

/// One DTC of a DM1/DM2 (conversion method 0, J1939-73 version 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DmDtc {
    /// Suspect parameter number (19 bits).
    pub spn: u32,
    /// Failure mode identifier (5 bits).
    pub fmi: u8,
    /// Occurrence count (7 bits; [`OCCURRENCE_NOT_AVAILABLE`] when unknown).
    pub occurrence: u8,
}

impl DmDtc {
    /// The 4 bytes: SPN low 16 bits little-endian, SPN bits 18-16 with the FMI, CM bit and
    /// occurrence count.
    pub const fn to_bytes(self) -> [u8; 4] {
        [
            self.spn as u8,
            (self.spn >> 8) as u8,
            ((self.spn >> 11) as u8 & 0xE0) | (self.fmi & 0x1F),
            self.occurrence & 0x7F,
        ]
    }

    /// The DTC of 4 bytes; `None` for the "no DTC" entry (all zero) and for padding (all
    /// `0xFF`).
    pub const fn from_bytes(b: [u8; 4]) -> Option<DmDtc> {
        let raw = u32::from_le_bytes(b);
        if raw == 0 || raw == u32::MAX {
            return None;
        }
        Some(DmDtc {
            spn: b[0] as u32 | (b[1] as u32) << 8 | ((b[2] as u32 & 0xE0) << 11),
            fmi: b[2] & 0x1F,
            occurrence: b[3] & 0x7F,
        })
    }
}

/// Bytes of a DM1/DM2 with `n` DTCs: 8 when it fits one frame (the empty message and one DTC,
/// padded with `0xFF`), else 2 + 4 n (sent by the transport protocol).
pub const fn dm_len(n: usize) -> usize {
    if n <= 1 { 8 } else { 2 + 4 * n }
}

/// Writes a DM1/DM2 (lamps, the flash byte "do not flash" `0xFF`, the DTCs or the empty entry)
/// into `out`; returns its length ([`dm_len`]), or `None` when `out` is too short.
pub fn encode_dm(lamps: Lamps, dtcs: &[DmDtc], out: &mut [u8]) -> Option<usize> {
    let n = dm_len(dtcs.len());
    let out = out.get_mut(..n)?;
    out.fill(0xFF);
    out[0] = lamps.to_byte();
    if dtcs.is_empty() {
        out[2..6].fill(0); // SPN 0, FMI 0, occurrence 0: no active DTC
    }
    for (d, o) in dtcs.iter().zip(out[2..].chunks_exact_mut(4)) {
        o.copy_from_slice(&d.to_bytes());
    }
    Some(n)
}

/// A decoded DM1/DM2: its lamps and the bytes of its DTC entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DiagnosticMessage<'a> {
    /// The lamp status.
    pub lamps: Lamps,
    entries: &'a [u8],
}

impl<'a> DiagnosticMessage<'a> {
    /// Decodes a DM1/DM2's bytes; `None` when shorter than lamps, flash byte and one entry.
    pub fn decode(data: &'a [u8]) -> Option<DiagnosticMessage<'a>> {
        if data.len() < 6 {
            return None;
        }
        Some(DiagnosticMessage {
            lamps: Lamps::from_byte(data[0]),
            entries: &data[2..],
        })
    }

    /// The DTCs (the "no DTC" entry and padding left out).
    pub fn dtcs(&self) -> impl Iterator<Item = DmDtc> + 'a {
        self.entries
            .chunks_exact(4)
            .filter_map(|c| DmDtc::from_bytes([c[0], c[1], c[2], c[3]]))
    }
}

/// The PGN a Request (PGN 59904) asks for: its first 3 bytes, little-endian.
pub fn decode_request(data: &[u8]) -> Option<u32> {
    match data {
        [a, b, c, ..] => Some(u32::from_le_bytes([*a, *b, *c, 0])),
        _ => None,
    }
}

/// A Request's data for `pgn`.
pub const fn encode_request(pgn: u32) -> [u8; 3] {
    [pgn as u8, (pgn >> 8) as u8, (pgn >> 16) as u8]
}

/// The control byte of an Acknowledgment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckControl {
    /// Positive acknowledgment: done.
    Ack,
    /// Negative acknowledgment: not supported, or refused.
    Nack,
    /// Access denied (a security condition).
    AccessDenied,
    /// Cannot respond now (busy).
    CannotRespond,
}

impl AckControl {
    /// The control byte.
    pub const fn byte(self) -> u8 {
        match self {
            AckControl::Ack => 0,
            AckControl::Nack => 1,
            AckControl::AccessDenied => 2,
            AckControl::CannotRespond => 3,
        }
    }

    /// The control of a byte, if it is one.
    pub const fn from_byte(b: u8) -> Option<AckControl> {
        match b {
            0 => Some(AckControl::Ack),
            1 => Some(AckControl::Nack),
            2 => Some(AckControl::AccessDenied),
            3 => Some(AckControl::CannotRespond),
            _ => None,
        }
    }
}

/// An Acknowledgment (PGN 59392, J1939-21): sent to the global address, naming the requester.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ack {
    /// ACK, NACK, access denied or cannot respond.
    pub control: AckControl,
    /// Group function value (`0xFF` when not a group function).
    pub group_function: u8,
    /// The address of the node whose request this answers.
    pub address: u8,
    /// The PGN requested.
    pub pgn: u32,
}

impl Ack {
    /// The 8 data bytes.
    pub const fn to_bytes(self) -> [u8; 8] {
        let p = encode_request(self.pgn);
        [
            self.control.byte(),
            self.group_function,
            0xFF,
            0xFF,
            self.address,
            p[0],
            p[1],
            p[2],
        ]
    }

    /// The Acknowledgment of 8 data bytes, if they are one.
    pub fn decode(data: &[u8]) -> Option<Ack> {
        let [c, g, _, _, a, p0, p1, p2] = <[u8; 8]>::try_from(data).ok()?;
        Some(Ack {
            control: AckControl::from_byte(c)?,
            group_function: g,
            address: a,
            pgn: u32::from_le_bytes([p0, p1, p2, 0]),
        })
    }
}

/// A TP.CM_BAM: the announcement of a broadcast message of `size` bytes in `packets` TP.DT
/// packets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bam {
    /// Bytes of the message (9 to 1785).
    pub size: u16,
    /// TP.DT packets that follow.
    pub packets: u8,
    /// The PGN of the message carried.
    pub pgn: u32,
}

impl Bam {
    /// The announcement of a `size`-byte message of `pgn`.
    pub const fn for_message(pgn: u32, size: usize) -> Bam {
        Bam {
            size: size as u16,
            packets: size.div_ceil(TP_DT_DATA) as u8,
            pgn,
        }
    }

    /// The 8 data bytes of the TP.CM frame.
    pub const fn to_bytes(self) -> [u8; 8] {
        let p = encode_request(self.pgn);
        let s = self.size.to_le_bytes();
        [TP_CM_BAM, s[0], s[1], self.packets, 0xFF, p[0], p[1], p[2]]
    }

    /// The BAM of a TP.CM frame's data, if it is a consistent one.
    pub fn decode(data: &[u8]) -> Option<Bam> {
        let [c, s0, s1, n, _, p0, p1, p2] = <[u8; 8]>::try_from(data).ok()?;
        let size = u16::from_le_bytes([s0, s1]);
        let bam = Bam {
            size,
            packets: n,
            pgn: u32::from_le_bytes([p0, p1, p2, 0]),
        };
        let consistent = c == TP_CM_BAM
            && size > 8
            && size <= 1785
            && usize::from(n) == usize::from(size).div_ceil(TP_DT_DATA);
        consistent.then_some(bam)
    }
}

/// The TP.DT data of packet `seq` (1-based) of `message`: the sequence number and its 7 bytes,
/// the last packet padded with `0xFF`.
pub fn tp_dt(message: &[u8], seq: u8) -> [u8; 8] {
    let mut o = [0xFF; 8];
    o[0] = seq;
    let start = (usize::from(seq).saturating_sub(1)) * TP_DT_DATA;
    if let Some(chunk) = message.get(start..) {
        let n = chunk.len().min(TP_DT_DATA);
        o[1..1 + n].copy_from_slice(&chunk[..n]);
    }
    o
}

/// What a frame did to a [`BamReceiver`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BamEvent<'a> {
    /// Not part of a broadcast transfer, or ignored.
    Ignored,
    /// A transfer started or went on.
    InProgress,
    /// A transfer completed: its PGN and bytes.
    Complete {
        /// The PGN carried.
        pgn: u32,
        /// The message's bytes.
        data: &'a [u8],
    },
    /// A packet out of sequence or late: the transfer was dropped.
    Aborted,
}

/// Reassembles the BAM transfers of one source address into messages of up to `N` bytes
/// (host side and tests; the node only sends).
#[derive(Debug, Clone)]
pub struct BamReceiver<const N: usize> {
    buf: [u8; N],
    bam: Option<Bam>,
    next_seq: u8,
    last_us: u64,
}

impl<const N: usize> Default for BamReceiver<N> {
    fn default() -> Self {
        BamReceiver {
            buf: [0; N],
            bam: None,
            next_seq: 1,
            last_us: 0,
        }
    }
}

impl<const N: usize> BamReceiver<N> {
    /// A receiver with nothing in progress.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds one frame (its J1939 id and data) received at `now_us`. A new TP.CM_BAM replaces a
    /// transfer in progress (J1939-21); one longer than `N` is ignored.
    pub fn on_frame(&mut self, id: J1939Id, data: &[u8], now_us: u64) -> BamEvent<'_> {
        if id.da != GLOBAL_ADDRESS {
            return BamEvent::Ignored;
        }
        match id.pgn {
            PGN_TP_CM => match Bam::decode(data) {
                Some(b) if usize::from(b.size) <= N => {
                    self.bam = Some(b);
                    self.next_seq = 1;
                    self.last_us = now_us;
                    BamEvent::InProgress
                }
                _ => BamEvent::Ignored,
            },
            PGN_TP_DT => {
                let Some(bam) = self.bam else {
                    return BamEvent::Ignored;
                };
                let late = now_us.saturating_sub(self.last_us) > BAM_RECEIVE_TIMEOUT_US;
                if data.len() != 8 || data[0] != self.next_seq || late {
                    self.bam = None;
                    return BamEvent::Aborted;
                }
                let size = usize::from(bam.size);
                let start = usize::from(data[0] - 1) * TP_DT_DATA;
                let n = (size - start).min(TP_DT_DATA);
                self.buf[start..start + n].copy_from_slice(&data[1..1 + n]);
                self.last_us = now_us;
                if data[0] == bam.packets {
                    self.bam = None;
                    return BamEvent::Complete {
                        pgn: bam.pgn,
                        data: &self.buf[..size],
                    };
                }
                self.next_seq += 1;
                BamEvent::InProgress
            }
            _ => BamEvent::Ignored,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_of_the_j1939_messages() {
        assert_eq!(id(6, PGN_DM1, GLOBAL_ADDRESS, 0x80), 0x18FE_CA80);
        assert_eq!(id(7, PGN_TP_CM, GLOBAL_ADDRESS, 0x80), 0x1CEC_FF80);
        assert_eq!(id(7, PGN_TP_DT, GLOBAL_ADDRESS, 0x80), 0x1CEB_FF80);
        assert_eq!(id(6, PGN_ACK, GLOBAL_ADDRESS, 0x80), 0x18E8_FF80);
        let r = J1939Id::parse(0x18EA_80F9);
        assert_eq!(
            (r.priority, r.pgn, r.da, r.sa),
            (6, PGN_REQUEST, 0x80, 0xF9)
        );
        let d = J1939Id::parse(0x18FE_CB42);
        assert_eq!((d.pgn, d.da, d.sa), (PGN_DM2, GLOBAL_ADDRESS, 0x42));
    }

    #[test]
    fn dm1_bytes_as_j1939_73_gives_them() {
        let mut o = [0u8; 16];
        // The empty DM1.
        let n = encode_dm(Lamps::default(), &[], &mut o).unwrap();
        assert_eq!(&o[..n], &[0x00, 0xFF, 0, 0, 0, 0, 0xFF, 0xFF]);
        assert_eq!(
            DiagnosticMessage::decode(&o[..n]).unwrap().dtcs().count(),
            0
        );
        // SPN 520192 (0x7F000) FMI 2, occurrence 3; amber lamp on.
        let lamps = Lamps {
            amber_warning: Lamp::On,
            ..Lamps::default()
        };
        let d = DmDtc {
            spn: 520_192,
            fmi: 2,
            occurrence: 3,
        };
        let n = encode_dm(lamps, &[d], &mut o).unwrap();
        assert_eq!(&o[..n], &[0x04, 0xFF, 0x00, 0xF0, 0xE2, 0x03, 0xFF, 0xFF]);
        let m = DiagnosticMessage::decode(&o[..n]).unwrap();
        assert_eq!(m.lamps, lamps);
        assert_eq!(m.dtcs().collect::<std::vec::Vec<_>>(), [d]);
        // SPN bits 16-18 go to the top of byte 3 (0x40064: bits 13-15 are 0, 16-18 are 4).
        let d = DmDtc {
            spn: 0x4_0064,
            fmi: 31,
            occurrence: 126,
        };
        assert_eq!(d.to_bytes(), [0x64, 0x00, 0x9F, 0x7E]);
        assert_eq!(DmDtc::from_bytes(d.to_bytes()), Some(d));
    }

    #[test]
    fn bam_round_trip_and_a_lost_packet() {
        let msg: std::vec::Vec<u8> = (0..18).collect();
        let bam = Bam::for_message(PGN_DM1, msg.len());
        assert_eq!(bam.to_bytes(), [0x20, 18, 0, 3, 0xFF, 0xCA, 0xFE, 0x00]);
        let cm = J1939Id::parse(0x1CEC_FF80);
        let dt = J1939Id::parse(0x1CEB_FF80);
        let mut rx = BamReceiver::<64>::new();
        assert_eq!(rx.on_frame(cm, &bam.to_bytes(), 0), BamEvent::InProgress);
        assert_eq!(
            rx.on_frame(dt, &tp_dt(&msg, 1), 50_000),
            BamEvent::InProgress
        );
        assert_eq!(
            rx.on_frame(dt, &tp_dt(&msg, 2), 100_000),
            BamEvent::InProgress
        );
        assert_eq!(tp_dt(&msg, 3), [3, 14, 15, 16, 17, 0xFF, 0xFF, 0xFF]);
        match rx.on_frame(dt, &tp_dt(&msg, 3), 150_000) {
            BamEvent::Complete { pgn, data } => assert_eq!((pgn, data), (PGN_DM1, &msg[..])),
            e => panic!("{e:?}"),
        }
        rx.on_frame(cm, &bam.to_bytes(), 0);
        assert_eq!(rx.on_frame(dt, &tp_dt(&msg, 2), 50_000), BamEvent::Aborted);
        rx.on_frame(cm, &bam.to_bytes(), 0);
        assert_eq!(rx.on_frame(dt, &tp_dt(&msg, 1), 800_000), BamEvent::Aborted);
    }

    #[test]
    fn ack_round_trip() {
        let a = Ack {
            control: AckControl::AccessDenied,
            group_function: 0xFF,
            address: 0xF9,
            pgn: PGN_DM11,
        };
        assert_eq!(a.to_bytes(), [2, 0xFF, 0xFF, 0xFF, 0xF9, 0xD3, 0xFE, 0x00]);
        assert_eq!(Ack::decode(&a.to_bytes()), Some(a));
    }
}
