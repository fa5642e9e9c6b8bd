//! A CAN frame as plain values, convertible to and from socketcan's frames and the text form
//! that can-utils read and write (`cansend` arguments, `candump -L` lines).

use std::fmt;

use socketcan::id::FdFlags;

use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFrame, CanRemoteFrame, EmbeddedFrame, ExtendedId, Id,
    StandardId,
};

/// What kind of frame a [`PlainFrame`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// Classic CAN data frame, 0..=8 bytes.
    Data,
    /// Classic CAN remote frame carrying a DLC but no data.
    Remote {
        /// Requested data length code, 0..=8.
        dlc: u8,
    },
    /// CAN FD frame, 0..=64 bytes (a valid FD length).
    Fd {
        /// Bit rate switch flag.
        brs: bool,
        /// Error state indicator flag.
        esi: bool,
    },
}

/// A CAN frame as plain, comparable values: two frames are equal when identifier, format,
/// kind, flags, length and every data byte are equal.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlainFrame {
    /// Identifier without flag bits (11 or 29 bits).
    pub id: u32,
    /// 29-bit (extended) identifier.
    pub extended: bool,
    /// Data, remote or FD, with FD flags.
    pub kind: FrameKind,
    /// Payload; empty for remote frames.
    pub data: Vec<u8>,
}

/// Why a text frame or log line could not be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextError {
    /// The text that was refused.
    pub text: String,
    /// What was wrong with it.
    pub reason: &'static str,
}

impl fmt::Display for TextError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "cannot read CAN frame text {:?}: {}",
            self.text, self.reason
        )
    }
}

impl std::error::Error for TextError {}

/// One line of `candump -L` output (also the format `canplayer` replays and `log2asc` reads).
#[derive(Clone, Debug, PartialEq)]
pub struct LogLine {
    /// Timestamp in seconds, as printed.
    pub timestamp: f64,
    /// Interface name.
    pub iface: String,
    /// The frame.
    pub frame: PlainFrame,
}

impl PlainFrame {
    /// Classic data frame with an 11-bit identifier.
    pub fn standard(id: u16, data: &[u8]) -> Self {
        Self::new(u32::from(id), false, FrameKind::Data, data)
    }

    /// Classic data frame with a 29-bit identifier.
    pub fn extended(id: u32, data: &[u8]) -> Self {
        Self::new(id, true, FrameKind::Data, data)
    }

    /// CAN FD frame.
    pub fn fd(id: u32, extended: bool, data: &[u8], brs: bool, esi: bool) -> Self {
        Self::new(id, extended, FrameKind::Fd { brs, esi }, data)
    }

    /// Classic remote frame.
    pub fn remote(id: u32, extended: bool, dlc: u8) -> Self {
        Self::new(id, extended, FrameKind::Remote { dlc }, &[])
    }

    fn new(id: u32, extended: bool, kind: FrameKind, data: &[u8]) -> Self {
        Self {
            id,
            extended,
            kind,
            data: data.to_vec(),
        }
    }

    fn hal_id(&self) -> Id {
        if self.extended {
            Id::Extended(ExtendedId::new(self.id).expect("identifier above 29 bits"))
        } else {
            let raw = u16::try_from(self.id).expect("identifier above 11 bits");
            Id::Standard(StandardId::new(raw).expect("identifier above 11 bits"))
        }
    }

    /// The frame as socketcan builds it; panics on a frame SocketCAN cannot carry (identifier
    /// too wide, too much data, an invalid FD length).
    pub fn to_socketcan(&self) -> CanAnyFrame {
        let id = self.hal_id();
        match self.kind {
            FrameKind::Data => CanDataFrame::new(id, &self.data)
                .expect("classic data frame of at most 8 bytes")
                .into(),
            FrameKind::Remote { dlc } => CanRemoteFrame::new_remote(id, usize::from(dlc))
                .expect("remote frame with DLC at most 8")
                .into(),
            FrameKind::Fd { brs, esi } => {
                assert!(
                    CanFdFrame::is_valid_data_len(self.data.len()),
                    "{} bytes is not a CAN FD length",
                    self.data.len()
                );
                let mut flags = FdFlags::empty();
                flags.set(FdFlags::BRS, brs);
                flags.set(FdFlags::ESI, esi);
                CanFdFrame::with_flags(id, &self.data, flags)
                    .expect("CAN FD frame of at most 64 bytes")
                    .into()
            }
        }
    }

    /// The frame for a classic socket ([`socketcan::CanSocket`]); panics on an FD frame.
    pub fn to_classic(&self) -> CanFrame {
        match self.to_socketcan() {
            CanAnyFrame::Normal(f) => f.into(),
            CanAnyFrame::Remote(f) => f.into(),
            _ => panic!(
                "{} is a CAN FD frame: a classic socket cannot send it",
                self.to_text()
            ),
        }
    }

    /// Reads back a frame received from a socket; `None` for an error frame.
    pub fn from_socketcan(frame: &CanAnyFrame) -> Option<Self> {
        let (id, extended) = match frame.id() {
            Id::Standard(id) => (u32::from(id.as_raw()), false),
            Id::Extended(id) => (id.as_raw(), true),
        };
        let kind = match frame {
            CanAnyFrame::Normal(_) => FrameKind::Data,
            CanAnyFrame::Remote(f) => FrameKind::Remote {
                dlc: u8::try_from(f.dlc()).expect("classic DLC fits u8"),
            },
            CanAnyFrame::Fd(f) => FrameKind::Fd {
                brs: f.is_brs(),
                esi: f.is_esi(),
            },
            CanAnyFrame::Error(_) => return None,
        };
        let data = match kind {
            FrameKind::Remote { .. } => Vec::new(),
            _ => frame.data().to_vec(),
        };
        Some(Self::new(id, extended, kind, &data))
    }

    /// The can-utils text form: `123#DEADBEEF`, `1F334455#11`, `123#R3`, `123##1AABB` (FD,
    /// flags nibble then data). `cansend` takes it; `candump -L` prints it.
    pub fn to_text(&self) -> String {
        let mut s = if self.extended {
            format!("{:08X}", self.id)
        } else {
            format!("{:03X}", self.id)
        };
        match self.kind {
            FrameKind::Data => s.push('#'),
            FrameKind::Remote { dlc } => {
                s.push_str("#R");
                s.push_str(&dlc.to_string());
                return s;
            }
            FrameKind::Fd { brs, esi } => {
                let flags = u8::from(brs) | (u8::from(esi) << 1);
                s.push_str(&format!("##{flags:X}"));
            }
        }
        for b in &self.data {
            s.push_str(&format!("{b:02X}"));
        }
        s
    }

    /// Parses the can-utils text form (see [`to_text`](Self::to_text)). A 3-digit identifier is
    /// standard, an 8-digit one extended, as can-utils decide. The FD flags nibble's FDF bit
    /// (0x4), which newer can-utils print, is accepted and ignored.
    pub fn parse_text(text: &str) -> Result<Self, TextError> {
        let err = |reason| TextError {
            text: text.to_owned(),
            reason,
        };
        let (id_text, rest) = text.split_once('#').ok_or_else(|| err("no '#'"))?;
        let extended = match id_text.len() {
            3 => false,
            8 => true,
            _ => return Err(err("identifier must have 3 or 8 hex digits")),
        };
        let id = u32::from_str_radix(id_text, 16).map_err(|_| err("identifier is not hex"))?;
        if (extended && id > 0x1FFF_FFFF) || (!extended && id > 0x7FF) {
            return Err(err("identifier too large"));
        }
        let (kind, data_text) = if let Some(fd) = rest.strip_prefix('#') {
            let mut chars = fd.chars();
            let nibble = chars
                .next()
                .and_then(|c| c.to_digit(16))
                .ok_or_else(|| err("FD frame without flags nibble"))?;
            let kind = FrameKind::Fd {
                brs: nibble & 1 != 0,
                esi: nibble & 2 != 0,
            };
            (kind, chars.as_str())
        } else if let Some(dlc) = rest.strip_prefix('R') {
            let dlc = if dlc.is_empty() {
                0
            } else {
                dlc.parse::<u8>()
                    .map_err(|_| err("remote DLC is not a number"))?
            };
            if dlc > 8 {
                return Err(err("remote DLC above 8"));
            }
            return Ok(Self::remote(id, extended, dlc));
        } else {
            (FrameKind::Data, rest)
        };
        let data =
            parse_hex(data_text).ok_or_else(|| err("data is not an even number of hex digits"))?;
        let max = if matches!(kind, FrameKind::Fd { .. }) {
            64
        } else {
            8
        };
        if data.len() > max {
            return Err(err("too much data"));
        }
        Ok(Self::new(id, extended, kind, &data))
    }
}

fn parse_hex(text: &str) -> Option<Vec<u8>> {
    // can-utils allow '.' between bytes for readability.
    let digits: String = text.chars().filter(|&c| c != '.').collect();
    if !digits.len().is_multiple_of(2) {
        return None;
    }
    (0..digits.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(digits.get(i..i + 2)?, 16).ok())
        .collect()
}

impl LogLine {
    /// Parses one `candump -L` line: `(1700000000.123456) vcan0 123#DEADBEEF`.
    pub fn parse(line: &str) -> Result<Self, TextError> {
        let err = |reason| TextError {
            text: line.to_owned(),
            reason,
        };
        let mut parts = line.split_whitespace();
        let timestamp = parts
            .next()
            .and_then(|t| t.strip_prefix('(')?.strip_suffix(')')?.parse::<f64>().ok())
            .ok_or_else(|| err("no (timestamp)"))?;
        let iface = parts.next().ok_or_else(|| err("no interface"))?.to_owned();
        let frame = PlainFrame::parse_text(parts.next().ok_or_else(|| err("no frame"))?)?;
        Ok(Self {
            timestamp,
            iface,
            frame,
        })
    }

    /// Parses every non-empty line of a `candump -L` output.
    pub fn parse_all(text: &str) -> Result<Vec<Self>, TextError> {
        text.lines()
            .filter(|l| !l.trim().is_empty())
            .map(Self::parse)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_every_kind() {
        let frames = [
            PlainFrame::standard(0x123, &[0xDE, 0xAD, 0xBE, 0xEF]),
            PlainFrame::standard(0x7FF, &[]),
            PlainFrame::extended(0x1F33_4455, &[1, 2, 3, 4, 5, 6, 7, 8]),
            PlainFrame::remote(0x456, false, 3),
            PlainFrame::fd(0x123, false, &[0xAA; 12], true, false),
            PlainFrame::fd(0x1ABC_DEF0, true, &[0x55; 64], false, true),
        ];
        let texts = [
            "123#DEADBEEF",
            "7FF#",
            "1F334455#0102030405060708",
            "456#R3",
            "123##1AAAAAAAAAAAAAAAAAAAAAAAA",
            &format!("1ABCDEF0##2{}", "55".repeat(64)),
        ];
        for (frame, text) in frames.iter().zip(texts) {
            assert_eq!(frame.to_text(), text);
            assert_eq!(&PlainFrame::parse_text(text).unwrap(), frame);
        }
    }

    #[test]
    fn fdf_bit_in_flags_nibble_is_ignored() {
        let f = PlainFrame::parse_text("123##5AB").unwrap();
        assert_eq!(f, PlainFrame::fd(0x123, false, &[0xAB], true, false));
    }

    #[test]
    fn bad_text_is_refused() {
        for bad in [
            "123DEAD",
            "12#00",
            "800#00",
            "123#ABC",
            "123#001122334455667788",
            "123#R9",
            "XYZ#00",
        ] {
            assert!(PlainFrame::parse_text(bad).is_err(), "{bad} was accepted");
        }
    }

    #[test]
    fn candump_log_line_is_read() {
        let line = LogLine::parse("(1700000000.250000) amb-x 00000123#11.22").unwrap();
        assert_eq!(line.iface, "amb-x");
        assert!((line.timestamp - 1_700_000_000.25).abs() < 1e-6);
        assert_eq!(line.frame, PlainFrame::extended(0x123, &[0x11, 0x22]));
        assert!(LogLine::parse("amb-x 123#11").is_err());
    }

    #[test]
    fn socketcan_round_trip_keeps_every_field() {
        for frame in [
            PlainFrame::standard(0x001, &[9]),
            PlainFrame::extended(0x1000_0001, &[]),
            PlainFrame::remote(0x1234_5678, true, 8),
            PlainFrame::fd(0x7FF, false, &[7; 48], true, true),
        ] {
            assert_eq!(
                PlainFrame::from_socketcan(&frame.to_socketcan()),
                Some(frame)
            );
        }
    }
}
