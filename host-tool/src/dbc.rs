//! A writer for the DBC format (Vector's CAN database), so cantools, SavvyCAN or can-dbc decode
//! the node's frames. The message and signal descriptions come from `proto` (see
//! [`crate::schema`]); this module only knows the file syntax.

use std::fmt::Write as _;

/// How a signal's raw bits are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalKind {
    /// Unsigned integer.
    Unsigned,
    /// Two's-complement integer.
    Signed,
    /// IEEE 754 single precision (32 bits, `SIG_VALTYPE_ ... : 1`).
    Float32,
}

/// One signal of a message, little-endian (Intel) byte order.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Signal name (a C identifier).
    pub name: String,
    /// First bit, counted from bit 0 of byte 0.
    pub start_bit: u32,
    /// Length in bits.
    pub bits: u32,
    /// Raw interpretation.
    pub kind: SignalKind,
    /// Physical = raw * factor + offset.
    pub factor: f64,
    /// Physical = raw * factor + offset.
    pub offset: f64,
    /// Lowest physical value (documentation for tools).
    pub min: f64,
    /// Highest physical value.
    pub max: f64,
    /// Unit (SI).
    pub unit: String,
    /// What the signal means.
    pub comment: String,
    /// Named raw values (enumerations): `(raw, name)`.
    pub values: Vec<(u64, String)>,
}

/// One frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// CAN identifier.
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Message name (a C identifier).
    pub name: String,
    /// Payload length in bytes.
    pub dlc: u8,
    /// Sending node name.
    pub sender: String,
    /// What the frame is.
    pub comment: String,
    /// Its signals.
    pub signals: Vec<Signal>,
}

/// A whole database.
#[derive(Debug, Clone, PartialEq)]
pub struct Database {
    /// Version string written in `VERSION`.
    pub version: String,
    /// Node names (`BU_`).
    pub nodes: Vec<String>,
    /// Messages.
    pub messages: Vec<Message>,
    /// Database comment.
    pub comment: String,
    /// Described as SAE J1939: `ProtocolType "J1939"` and every message `VFrameFormat`
    /// `J1939PG`, so tools match messages by PGN whatever the source address.
    pub j1939: bool,
}

/// Vector's `VFrameFormat` values, in enum order; `J1939PG` is index 3.
const FRAME_FORMATS: [&str; 4] = ["StandardCAN", "ExtendedCAN", "reserved", "J1939PG"];
/// Index of `J1939PG` in Vector's `VFrameFormat` enum (`StandardCAN`, `ExtendedCAN`, `reserved`,
/// `J1939PG`).
pub const J1939PG: usize = 3;

impl Message {
    /// The id as written in a DBC: bit 31 marks an extended id.
    pub fn dbc_id(&self) -> u32 {
        if self.extended {
            self.id | 0x8000_0000
        } else {
            self.id
        }
    }
}

fn quote(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "'")
}

/// Renders the database as DBC text.
pub fn render(db: &Database) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "VERSION \"{}\"\n", quote(&db.version));
    s.push_str("NS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n\tSIG_VALTYPE_\n\nBS_:\n\n");
    let _ = writeln!(s, "BU_: {}\n", db.nodes.join(" "));
    for m in &db.messages {
        let receivers: Vec<&str> = db
            .nodes
            .iter()
            .map(String::as_str)
            .filter(|n| *n != m.sender)
            .collect();
        let receivers = if receivers.is_empty() {
            "Vector__XXX".to_owned()
        } else {
            receivers.join(",")
        };
        let _ = writeln!(s, "BO_ {} {}: {} {}", m.dbc_id(), m.name, m.dlc, m.sender);
        for g in &m.signals {
            let sign = if g.kind == SignalKind::Unsigned {
                '+'
            } else {
                '-'
            };
            let _ = writeln!(
                s,
                " SG_ {} : {}|{}@1{} ({},{}) [{}|{}] \"{}\" {}",
                g.name,
                g.start_bit,
                g.bits,
                sign,
                g.factor,
                g.offset,
                g.min,
                g.max,
                quote(&g.unit),
                receivers
            );
        }
        s.push('\n');
    }
    if !db.comment.is_empty() {
        let _ = writeln!(s, "CM_ \"{}\";", quote(&db.comment));
    }
    for m in &db.messages {
        if !m.comment.is_empty() {
            let _ = writeln!(s, "CM_ BO_ {} \"{}\";", m.dbc_id(), quote(&m.comment));
        }
        for g in m.signals.iter().filter(|g| !g.comment.is_empty()) {
            let _ = writeln!(
                s,
                "CM_ SG_ {} {} \"{}\";",
                m.dbc_id(),
                g.name,
                quote(&g.comment)
            );
        }
    }
    if db.j1939 {
        let formats: Vec<String> = FRAME_FORMATS.iter().map(|f| format!("\"{f}\"")).collect();
        s.push_str("BA_DEF_  \"ProtocolType\" STRING ;\n");
        let _ = writeln!(
            s,
            "BA_DEF_ BO_  \"VFrameFormat\" ENUM  {};",
            formats.join(",")
        );
        s.push_str("BA_DEF_DEF_  \"ProtocolType\" \"\";\n");
        let _ = writeln!(
            s,
            "BA_DEF_DEF_  \"VFrameFormat\" \"{}\";",
            FRAME_FORMATS[J1939PG]
        );
        s.push_str("BA_ \"ProtocolType\" \"J1939\";\n");
        for m in &db.messages {
            let _ = writeln!(s, "BA_ \"VFrameFormat\" BO_ {} {J1939PG};", m.dbc_id());
        }
    }
    for m in &db.messages {
        for g in m.signals.iter().filter(|g| g.kind == SignalKind::Float32) {
            let _ = writeln!(s, "SIG_VALTYPE_ {} {} : 1;", m.dbc_id(), g.name);
        }
    }
    for m in &db.messages {
        for g in m.signals.iter().filter(|g| !g.values.is_empty()) {
            let _ = write!(s, "VAL_ {} {}", m.dbc_id(), g.name);
            for (raw, name) in &g.values {
                let _ = write!(s, " {raw} \"{}\"", quote(name));
            }
            s.push_str(" ;\n");
        }
    }
    s
}

/// Decodes one signal from a little-endian payload to its physical value.
///
/// Used by `host-tool` itself only in tests; it reads bits the way the DBC says, independently
/// of `proto`'s codec, so a test can check the DBC against the codec.
pub fn decode_signal(sig: &Signal, data: &[u8]) -> Option<f64> {
    let mut raw: u64 = 0;
    for bit in 0..sig.bits {
        let pos = sig.start_bit + bit;
        let byte = *data.get(usize::try_from(pos / 8).ok()?)?;
        if byte >> (pos % 8) & 1 == 1 {
            raw |= 1 << bit;
        }
    }
    let value = match sig.kind {
        SignalKind::Unsigned => raw as f64,
        SignalKind::Signed => {
            let shift = 64 - sig.bits;
            ((raw << shift) as i64 >> shift) as f64
        }
        SignalKind::Float32 => f64::from(f32::from_bits(u32::try_from(raw).ok()?)),
    };
    Some(value * sig.factor + sig.offset)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Database {
        Database {
            version: "amb 1".into(),
            nodes: vec!["AMB".into(), "HOST".into()],
            comment: "test".into(),
            j1939: false,
            messages: vec![Message {
                id: 0x181,
                extended: false,
                name: "Telem".into(),
                dlc: 8,
                sender: "AMB".into(),
                comment: "a \"quoted\" frame".into(),
                signals: vec![
                    Signal {
                        name: "counter".into(),
                        start_bit: 0,
                        bits: 16,
                        kind: SignalKind::Unsigned,
                        factor: 1.0,
                        offset: 0.0,
                        min: 0.0,
                        max: 65535.0,
                        unit: String::new(),
                        comment: "sample counter".into(),
                        values: vec![],
                    },
                    Signal {
                        name: "mode".into(),
                        start_bit: 16,
                        bits: 8,
                        kind: SignalKind::Unsigned,
                        factor: 1.0,
                        offset: 0.0,
                        min: 0.0,
                        max: 2.0,
                        unit: String::new(),
                        comment: String::new(),
                        values: vec![(0, "pid".into()), (1, "dob".into())],
                    },
                    Signal {
                        name: "z".into(),
                        start_bit: 32,
                        bits: 32,
                        kind: SignalKind::Float32,
                        factor: 1.0,
                        offset: 0.0,
                        min: -3e-4,
                        max: 3e-4,
                        unit: "m".into(),
                        comment: "displacement".into(),
                        values: vec![],
                    },
                ],
            }],
        }
    }

    #[test]
    fn renders_expected_lines() {
        let text = render(&sample());
        assert!(text.contains("BO_ 385 Telem: 8 AMB\n"), "{text}");
        assert!(
            text.contains(" SG_ z : 32|32@1- (1,0) [-0.0003|0.0003] \"m\" HOST\n"),
            "{text}"
        );
        assert!(text.contains("SIG_VALTYPE_ 385 z : 1;"), "{text}");
        assert!(
            text.contains("VAL_ 385 mode 0 \"pid\" 1 \"dob\" ;"),
            "{text}"
        );
        assert!(text.contains("CM_ BO_ 385 \"a 'quoted' frame\";"), "{text}");
    }

    #[test]
    fn decodes_bits_like_a_dbc_reader() {
        let db = sample();
        let m = &db.messages[0];
        let mut data = [0u8; 8];
        data[0..2].copy_from_slice(&0xBEEFu16.to_le_bytes());
        data[2] = 1;
        data[4..8].copy_from_slice(&(-1.25e-4f32).to_le_bytes());
        assert_eq!(
            decode_signal(&m.signals[0], &data),
            Some(f64::from(0xBEEFu16))
        );
        assert_eq!(decode_signal(&m.signals[1], &data), Some(1.0));
        assert_eq!(
            decode_signal(&m.signals[2], &data),
            Some(f64::from(-1.25e-4f32))
        );
        assert_eq!(decode_signal(&m.signals[2], &data[..6]), None);
    }
}

#[cfg(test)]
mod parse_tests {
    use super::*;

    /// The rendered text is read back by an independent DBC parser with the same layout.
    #[test]
    fn can_dbc_reads_it_back() {
        let db = tests_sample();
        let text = render(&db);
        let parsed = can_dbc::Dbc::try_from(text.as_str()).expect("can-dbc parses our DBC");
        assert_eq!(parsed.messages.len(), 1);
        let m = &parsed.messages[0];
        assert_eq!(m.id.raw(), 0x181);
        assert_eq!(m.size, 8);
        let z = m.signals.iter().find(|s| s.name == "z").expect("signal z");
        assert_eq!((z.start_bit, z.size), (32, 32));
        assert_eq!(z.unit, "m");
    }

    fn tests_sample() -> Database {
        Database {
            version: "v".into(),
            nodes: vec!["AMB".into(), "HOST".into()],
            comment: String::new(),
            j1939: false,
            messages: vec![Message {
                id: 0x181,
                extended: false,
                name: "Telem".into(),
                dlc: 8,
                sender: "AMB".into(),
                comment: String::new(),
                signals: vec![Signal {
                    name: "z".into(),
                    start_bit: 32,
                    bits: 32,
                    kind: SignalKind::Float32,
                    factor: 1.0,
                    offset: 0.0,
                    min: -3e-4,
                    max: 3e-4,
                    unit: "m".into(),
                    comment: "displacement".into(),
                    values: vec![],
                }],
            }],
        }
    }
}
