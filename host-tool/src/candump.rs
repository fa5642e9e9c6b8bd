//! The can-utils log format (`candump -L`), as read by `canplayer` and `log2asc`:
//! `(1700000000.123456) vcan0 123#DEADBEEF`, one frame a line.

use std::io::{self, Write};
use std::time::{Duration, SystemTime};

use socketcan::{CanFrame, EmbeddedFrame, ExtendedId, Id, StandardId};

/// Flag bit of an error frame in the kernel's id word (`CAN_ERR_FLAG`).
const CAN_ERR_FLAG: u32 = 0x2000_0000;

/// One line of a candump log, parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// Seconds since the Unix epoch, microsecond resolution.
    pub time: Duration,
    /// Interface name.
    pub iface: String,
    /// Identifier.
    pub id: Id,
    /// Remote transmission request.
    pub remote: bool,
    /// Payload (empty for a remote frame).
    pub data: Vec<u8>,
}

/// Formats a frame as a candump `-L` line (without the newline).
pub fn format_line(time: SystemTime, iface: &str, frame: &CanFrame) -> String {
    let mut out = Vec::with_capacity(64);
    write_line(&mut out, time, iface, frame);
    String::from_utf8(out).expect("ASCII")
}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

fn push_hex(out: &mut Vec<u8>, value: u32, digits: u32) {
    for i in (0..digits).rev() {
        out.push(HEX[((value >> (4 * i)) & 0xF) as usize]);
    }
}

fn push_decimal(out: &mut Vec<u8>, mut value: u64, min_digits: usize) {
    let mut buf = [0u8; 20];
    let mut n = 0;
    while value > 0 || n < min_digits {
        buf[n] = b'0' + (value % 10) as u8;
        value /= 10;
        n += 1;
    }
    out.extend(buf[..n].iter().rev());
}

/// Appends a candump `-L` line (without the newline) to `out`. Hand-formatted: the logger
/// writes one per received frame, thousands a second.
pub fn write_line(out: &mut Vec<u8>, time: SystemTime, iface: &str, frame: &CanFrame) {
    let since = time
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    out.push(b'(');
    push_decimal(out, since.as_secs(), 1);
    out.push(b'.');
    push_decimal(out, u64::from(since.subsec_micros()), 6);
    out.extend_from_slice(b") ");
    out.extend_from_slice(iface.as_bytes());
    out.push(b' ');
    match (frame, frame.id()) {
        (CanFrame::Error(_), _) => push_hex(out, raw_id(frame.id()) | CAN_ERR_FLAG, 8),
        (_, Id::Standard(id)) => push_hex(out, u32::from(id.as_raw()), 3),
        (_, Id::Extended(id)) => push_hex(out, id.as_raw(), 8),
    }
    out.push(b'#');
    if frame.is_remote_frame() {
        out.push(b'R');
        if frame.dlc() > 0 {
            push_decimal(out, frame.dlc() as u64, 1);
        }
    } else {
        for &b in frame.data() {
            out.push(HEX[usize::from(b >> 4)]);
            out.push(HEX[usize::from(b & 0xF)]);
        }
    }
}

fn raw_id(id: Id) -> u32 {
    match id {
        Id::Standard(id) => u32::from(id.as_raw()),
        Id::Extended(id) => id.as_raw(),
    }
}

/// Parses one candump `-L` line. Returns `None` for a line that is not in that format.
pub fn parse_line(line: &str) -> Option<LogLine> {
    let mut parts = line.split_whitespace();
    let stamp = parts.next()?.strip_prefix('(')?.strip_suffix(')')?;
    let iface = parts.next()?.to_owned();
    let frame = parts.next()?;
    let (secs, micros) = stamp.split_once('.')?;
    let time =
        Duration::from_secs(secs.parse().ok()?) + Duration::from_micros(micros.parse().ok()?);
    let (id_text, payload) = frame.split_once('#')?;
    let raw = u32::from_str_radix(id_text, 16).ok()?;
    let id = if id_text.len() == 3 {
        Id::Standard(StandardId::new(u16::try_from(raw).ok()?)?)
    } else {
        Id::Extended(ExtendedId::new(raw & 0x1FFF_FFFF)?)
    };
    let (remote, data) = if let Some(rest) = payload.strip_prefix('R') {
        let _ = rest;
        (true, Vec::new())
    } else {
        if payload.len() % 2 != 0 || payload.len() > 16 {
            return None;
        }
        let data = (0..payload.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&payload[i..i + 2], 16).ok())
            .collect::<Option<Vec<u8>>>()?;
        (false, data)
    };
    Some(LogLine {
        time,
        iface,
        id,
        remote,
        data,
    })
}

/// Writes candump `-L` lines, flushing on request so a killed logger keeps what it wrote.
#[derive(Debug)]
pub struct CandumpWriter<W: Write> {
    out: W,
    iface: String,
    lines: u64,
    line: Vec<u8>,
}

impl<W: Write> CandumpWriter<W> {
    /// A writer that labels every frame with `iface`.
    pub fn new(out: W, iface: &str) -> Self {
        Self {
            out,
            iface: iface.to_owned(),
            lines: 0,
            line: Vec::with_capacity(64),
        }
    }

    /// Appends one frame.
    pub fn write(&mut self, time: SystemTime, frame: &CanFrame) -> io::Result<()> {
        self.line.clear();
        write_line(&mut self.line, time, &self.iface, frame);
        self.line.push(b'\n');
        self.out.write_all(&self.line)?;
        self.lines += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Pushes buffered lines to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use socketcan::{CanDataFrame, CanRemoteFrame};

    fn at(secs: u64, micros: u64) -> SystemTime {
        SystemTime::UNIX_EPOCH + Duration::from_secs(secs) + Duration::from_micros(micros)
    }

    #[test]
    fn standard_frame_matches_candump() {
        let f = CanFrame::Data(
            CanDataFrame::new(StandardId::new(0x123).unwrap(), &[0xDE, 0xAD, 0xBE, 0xEF]).unwrap(),
        );
        assert_eq!(
            format_line(at(1_700_000_000, 123_456), "vcan0", &f),
            "(1700000000.123456) vcan0 123#DEADBEEF"
        );
    }

    #[test]
    fn extended_empty_and_remote() {
        let f =
            CanFrame::Data(CanDataFrame::new(ExtendedId::new(0x18FF_0001).unwrap(), &[]).unwrap());
        assert_eq!(
            format_line(at(1, 5), "can1", &f),
            "(1.000005) can1 18FF0001#"
        );
        let r = CanFrame::Remote(
            CanRemoteFrame::new_remote(StandardId::new(0x7FF).unwrap(), 0).unwrap(),
        );
        assert_eq!(format_line(at(2, 0), "can1", &r), "(2.000000) can1 7FF#R");
    }

    #[test]
    fn parse_inverts_format() {
        let f = CanFrame::Data(
            CanDataFrame::new(StandardId::new(0x0A5).unwrap(), &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap(),
        );
        let line = format_line(at(1_700_000_123, 999_999), "vcan3", &f);
        let p = parse_line(&line).unwrap();
        assert_eq!(p.iface, "vcan3");
        assert_eq!(p.id, f.id());
        assert_eq!(p.data, f.data());
        assert_eq!(p.time, Duration::new(1_700_000_123, 999_999_000));
        assert!(parse_line("garbage").is_none());
        assert!(parse_line("(1.0) vcan0 123#ABC").is_none());
    }

    #[test]
    fn writer_counts_lines() {
        let mut w = CandumpWriter::new(Vec::new(), "vcan0");
        let f = CanFrame::Data(CanDataFrame::new(StandardId::new(1).unwrap(), &[9]).unwrap());
        w.write(at(0, 0), &f).unwrap();
        w.write(at(0, 1), &f).unwrap();
        assert_eq!(w.lines(), 2);
        assert_eq!(
            String::from_utf8(w.out).unwrap(),
            "(0.000000) vcan0 001#09\n(0.000001) vcan0 001#09\n"
        );
    }
}
