//! The DBC of the node's broadcast frames, generated from `proto`: identifiers from
//! `proto::ids`, names, units and scales from `proto::telemetry`, and byte offsets found by
//! encoding marker values with proto's own codec — nothing here repeats a wire constant.
//!
//! The database is described as J1939 (`ProtocolType "J1939"`, every message
//! `VFrameFormat J1939PG`): a J1939 tool matches a message by its PGN and takes the source
//! address from the frame, so one DBC decodes every pump on the bus. No node id is in the
//! names, and the ids carry the null address `0xFE` as their source address.

use proto::ids::{self, NodeId};
use proto::messages::{FaultEvent, Heartbeat, Mode, NodeState};
use proto::telemetry::{Channel, Estimates, Measured, TelemetryFrame};
use proto::wire::{I16Le, U16Le, U32Le};
use serde::Serialize;

use crate::dbc::{Database, Message, Signal, SignalKind};

/// Name of the node in the DBC.
const SENDER: &str = "AMB";
/// Name of the host in the DBC.
const RECEIVER: &str = "HOST";

fn encode<T: Serialize>(v: &T) -> Vec<u8> {
    postcard::to_allocvec(v).expect("a fixed-layout message encodes")
}

/// Byte offset of `marker` (a little-endian field of `marker.len()` bytes) in `bytes`.
fn offset(bytes: &[u8], marker: &[u8]) -> u32 {
    let at = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("every field's marker appears in the encoded message");
    u32::try_from(at).expect("offset fits") * 8
}

fn sig(
    name: &str,
    start_bit: u32,
    bits: u32,
    kind: SignalKind,
    unit: &str,
    comment: &str,
) -> Signal {
    let max = match kind {
        SignalKind::Float32 => 0.0, // [0|0]: no declared range
        _ => ((1u64 << bits) - 1) as f64,
    };
    Signal {
        name: name.to_owned(),
        start_bit,
        bits,
        kind,
        factor: 1.0,
        offset: 0.0,
        min: 0.0,
        max,
        unit: unit.to_owned(),
        comment: comment.to_owned(),
        values: Vec::new(),
    }
}

/// Signals of a node-state byte at byte offset `at_bit / 8`: the mode and one bit per flag.
fn state_signals(prefix: &str, at_bit: u32) -> Vec<Signal> {
    let mut mode = sig(
        &format!("{prefix}mode"),
        at_bit,
        2,
        SignalKind::Unsigned,
        "",
        "control mode",
    );
    mode.values = Mode::ALL
        .iter()
        .map(|m| (*m as u64, m.name().to_owned()))
        .collect();
    mode.max = (Mode::ALL.len() - 1) as f64;
    let mut v = vec![mode];
    for (flag, name, what) in [
        (
            NodeState::FLAG_COMM_TIMEOUT,
            "comm_timeout",
            "a host session expired: no keep-alive within the comm timeout",
        ),
        (
            NodeState::FLAG_FALLBACK,
            "fallback",
            "safe baseline parameters in force after a comm timeout",
        ),
        (
            NodeState::FLAG_STORE_DEFAULTED,
            "store_defaulted",
            "non-volatile store empty or corrupt at start",
        ),
        (
            NodeState::FLAG_TX_OVERFLOW,
            "tx_overflow",
            "a frame was dropped from the transmit queue",
        ),
        (
            NodeState::FLAG_LEVITATING_STABLE,
            "levitating_stable",
            "drive interlock: levitating, no fault, within the band about the setpoint",
        ),
        (
            NodeState::FLAG_SESSION,
            "session",
            "a host session is open (the comm timeout is armed)",
        ),
    ] {
        v.push(sig(
            &format!("{prefix}{name}"),
            at_bit + flag.trailing_zeros(),
            1,
            SignalKind::Unsigned,
            "",
            what,
        ));
    }
    v
}

/// J1939's null address: the source address written in the DBC's ids. J1939 tools ignore it
/// (they match the PGN); any node id would do for building the id.
pub const ANY_SOURCE: u8 = 0xFE;

/// The id of a broadcast as the DBC writes it: the PGN and priority of `id`, source `0xFE`.
fn j1939_id(id: socketcan::ExtendedId) -> u32 {
    (id.as_raw() & !0xFF) | u32::from(ANY_SOURCE)
}

/// A 16-bit value field of channel `c` at bit `start`, scaled as proto scales it.
fn value_signal(c: Channel, start: u32) -> Signal {
    let factor = c.per_lsb_f64();
    let lim = f64::from(i16::MAX) * factor;
    let what = match c {
        Channel::Displacement | Channel::CoilCurrent => "the ADC code minus mid-scale",
        _ => "saturating",
    };
    Signal {
        name: c.name().to_owned(),
        start_bit: start,
        bits: 16,
        kind: SignalKind::Signed,
        factor,
        offset: 0.0,
        min: -lim,
        max: lim,
        unit: c.unit().to_owned(),
        comment: format!(
            "{} in {} ({what}); raw -32768 = not available",
            c.name(),
            c.unit()
        ),
        values: Vec::new(),
    }
}

fn seq_signal(start: u32) -> Signal {
    sig(
        "seq",
        start,
        8,
        SignalKind::Unsigned,
        "",
        "sample number (+1 per sample, wraps at 256); the same in both frames of a sample",
    )
}

fn telemetry_message(node: NodeId, f: TelemetryFrame) -> Message {
    let id = j1939_id(ids::telemetry_id(node, f));
    let name = format!("AMB_telemetry_{}", f.name());
    let (bytes, values, comment) = match f {
        TelemetryFrame::Measured => (
            encode(&Measured {
                seq: 0x01,
                z: I16Le(0x0302),
                i: I16Le(0x0504),
                u: I16Le(0x0706),
                state: NodeState(0x08),
            }),
            [
                Channel::Displacement,
                Channel::CoilCurrent,
                Channel::Command,
            ],
            "telemetry sample, first frame: displacement, current, command and node state",
        ),
        TelemetryFrame::Estimates => (
            encode(&Estimates {
                seq: 0x01,
                d1: I16Le(0x0302),
                d2: I16Le(0x0504),
                d_hat: I16Le(0x0706),
                faults: 0x08,
            }),
            [Channel::D1, Channel::D2, Channel::DHat],
            "telemetry sample, second frame: disturbance estimates (eq. 8) and fault bits 0-7",
        ),
    };
    let mut signals = vec![seq_signal(offset(&bytes, &[0x01]))];
    for (k, c) in values.into_iter().enumerate() {
        let lo = 2 + 2 * k as u8;
        signals.push(value_signal(c, offset(&bytes, &[lo, lo + 1])));
    }
    match f {
        TelemetryFrame::Measured => signals.extend(state_signals("", offset(&bytes, &[0x08]))),
        TelemetryFrame::Estimates => signals.push(sig(
            "faults",
            offset(&bytes, &[0x08]),
            8,
            SignalKind::Unsigned,
            "",
            "controller fault bits 0-7 (0xFF: status channel not selected)",
        )),
    }
    Message {
        id,
        extended: true,
        name,
        dlc: f.payload_len() as u8,
        sender: SENDER.into(),
        comment: comment.into(),
        signals,
    }
}

fn heartbeat_message(node: NodeId) -> Message {
    let bytes = encode(&Heartbeat {
        protocol_version: 0x11,
        state: NodeState(0x12),
        faults: U16Le(0x1413),
        uptime_s: U32Le(0x1817_1615),
    });
    let mut signals = vec![sig(
        "protocol_version",
        offset(&bytes, &[0x11]),
        8,
        SignalKind::Unsigned,
        "",
        "protocol version of the node",
    )];
    signals.extend(state_signals("", offset(&bytes, &[0x12])));
    signals.push(sig(
        "faults",
        offset(&bytes, &[0x13, 0x14]),
        16,
        SignalKind::Unsigned,
        "",
        "controller fault bits",
    ));
    signals.push(sig(
        "uptime",
        offset(&bytes, &[0x15, 0x16, 0x17, 0x18]),
        32,
        SignalKind::Unsigned,
        "s",
        "seconds since start; a decrease means the node rebooted",
    ));
    Message {
        id: j1939_id(ids::heartbeat_id(node)),
        extended: true,
        name: "AMB_heartbeat".into(),
        dlc: Heartbeat::LEN as u8,
        sender: SENDER.into(),
        comment: "periodic heartbeat: protocol version, state, faults, uptime".into(),
        signals,
    }
}

fn fault_event_message(node: NodeId) -> Message {
    let bytes = encode(&FaultEvent {
        raised: U16Le(0x0201),
        active: U16Le(0x0403),
        state: NodeState(0x05),
    });
    let mut signals = vec![
        sig(
            "raised",
            offset(&bytes, &[0x01, 0x02]),
            16,
            SignalKind::Unsigned,
            "",
            "fault bits that rose",
        ),
        sig(
            "active",
            offset(&bytes, &[0x03, 0x04]),
            16,
            SignalKind::Unsigned,
            "",
            "fault bits now active",
        ),
    ];
    signals.extend(state_signals("", offset(&bytes, &[0x05])));
    Message {
        id: j1939_id(ids::fault_event_id(node)),
        extended: true,
        name: "AMB_fault_event".into(),
        // Sent padded to 8 bytes; the layout is 5 (a DBC's DLC is the frame's).
        dlc: 8,
        sender: SENDER.into(),
        comment: "sent when a fault or node flag rises".into(),
        signals,
    }
}

/// The database of the node's telemetry, heartbeat and fault-event frames, for any node id.
pub fn database() -> Database {
    // Any node builds the same ids: the source address is replaced by `ANY_SOURCE`.
    let node = NodeId::DEFAULT;
    let mut messages: Vec<Message> = TelemetryFrame::ALL
        .iter()
        .map(|&f| telemetry_message(node, f))
        .collect();
    messages.push(heartbeat_message(node));
    messages.push(fault_event_message(node));
    Database {
        version: format!("AMB protocol {}", proto::PROTOCOL_VERSION),
        nodes: vec![SENDER.into(), RECEIVER.into()],
        messages,
        comment: format!(
            "AMB controller broadcasts, protocol version {}, schema {:08x}; J1939 PGNs, any source address (node id); frames padded to 8 bytes with 0x{:02X}; generated by host-tool {} from the proto crate",
            proto::PROTOCOL_VERSION,
            proto::SCHEMA_HASH,
            proto::frame::PADDING,
            env!("CARGO_PKG_VERSION")
        ),
        j1939: true,
    }
}

/// The DBC text.
pub fn dbc_text() -> String {
    crate::dbc::render(&database())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dbc::decode_signal;

    fn message(db: &Database, name: &str) -> Message {
        db.messages.iter().find(|m| m.name == name).unwrap().clone()
    }

    fn get(m: &Message, name: &str, bytes: &[u8]) -> f64 {
        decode_signal(m.signals.iter().find(|s| s.name == name).unwrap(), bytes).unwrap()
    }

    /// The DBC's bit positions and factors decode proto's encoding of real values back to
    /// those values.
    #[test]
    fn dbc_decodes_proto_encoding() {
        let db = database();
        let z_si = 100.0 * proto::telemetry::METRE_PER_LSB_F64;
        let m = message(&db, "AMB_telemetry_measured");
        let bytes = encode(&Measured {
            seq: 200,
            z: Channel::Displacement.encode(z_si as f32),
            i: I16Le(-2048),
            u: Channel::Command.encode(-1.2345),
            state: NodeState::new(Mode::Dob, NodeState::FLAG_LEVITATING_STABLE),
        });
        assert_eq!(bytes.len(), usize::from(m.dlc));
        assert_eq!(get(&m, "seq", &bytes), 200.0);
        assert!(
            (get(&m, "z", &bytes) - z_si).abs() < 1e-15,
            "{}",
            get(&m, "z", &bytes)
        );
        assert!(
            (get(&m, "i", &bytes) + 1.5).abs() < 1e-9,
            "{}",
            get(&m, "i", &bytes)
        );
        assert!((get(&m, "u", &bytes) + 1.2345).abs() < 1e-9);
        assert_eq!(get(&m, "mode", &bytes), Mode::Dob as u8 as f64);
        assert_eq!(get(&m, "levitating_stable", &bytes), 1.0);
        let e = message(&db, "AMB_telemetry_estimates");
        let bytes = encode(&Estimates {
            seq: 7,
            d1: Channel::D1.encode(0.25),
            d2: Channel::D2.encode(-0.0001),
            d_hat: Channel::DHat.encode(3.0),
            faults: 0x12,
        });
        assert_eq!(get(&e, "seq", &bytes), 7.0);
        assert!((get(&e, "d1", &bytes) - 0.25).abs() < 1e-9);
        assert!((get(&e, "d2", &bytes) + 0.0001).abs() < 1e-9);
        assert!((get(&e, "d_hat", &bytes) - 3.0).abs() < 1e-9);
        assert_eq!(get(&e, "faults", &bytes), 18.0);

        let hb = message(&db, "AMB_heartbeat");
        let state = NodeState::new(
            Mode::Dob,
            NodeState::FLAG_COMM_TIMEOUT | NodeState::FLAG_SESSION,
        );
        let bytes = encode(&Heartbeat {
            protocol_version: 1,
            state,
            faults: U16Le(0x8001),
            uptime_s: U32Le(77),
        });
        assert_eq!(get(&hb, "protocol_version", &bytes), 1.0);
        assert_eq!(get(&hb, "mode", &bytes), Mode::Dob as u8 as f64);
        assert_eq!(get(&hb, "comm_timeout", &bytes), 1.0);
        assert_eq!(get(&hb, "fallback", &bytes), 0.0);
        assert_eq!(get(&hb, "faults", &bytes), f64::from(0x8001u16));
        assert_eq!(get(&hb, "uptime", &bytes), 77.0);
        assert_eq!(get(&hb, "session", &bytes), 1.0, "bit 7");
        assert_eq!(get(&hb, "levitating_stable", &bytes), 0.0);
    }

    /// The file parses, says J1939 for the database and every message, and its ids match the
    /// frames of every node id by PGN: no node id in names or source addresses.
    #[test]
    fn can_dbc_parses_the_generated_file_as_j1939() {
        use can_dbc::AttributeValue;
        let text = dbc_text();
        let db = can_dbc::Dbc::try_from(text.as_str()).expect("valid DBC");
        assert_eq!(db.messages.len(), TelemetryFrame::ALL.len() + 2);
        let protocol = db
            .attribute_values_database
            .iter()
            .find(|a| a.name == "ProtocolType")
            .map(|a| a.value.clone());
        assert_eq!(protocol, Some(AttributeValue::String("J1939".into())));
        let pgn = |raw: u32| (raw >> 8) & 0x3FFFF;
        for m in &db.messages {
            let raw = m.id.raw() & 0x1FFF_FFFF;
            assert_eq!(raw & 0xFF, u32::from(ANY_SOURCE), "{}", m.name);
            assert!(!m.name.chars().any(|c| c.is_ascii_digit()), "{}", m.name);
            let format = db
                .attribute_values_message
                .iter()
                .filter(|a| a.name == "VFrameFormat" && a.message_id == m.id)
                .find_map(|a| match a.value {
                    AttributeValue::Uint(v) => Some(v),
                    AttributeValue::Int(v) => u64::try_from(v).ok(),
                    _ => None,
                });
            assert_eq!(format, Some(crate::dbc::J1939PG as u64), "{}", m.name);
            // The PGN is the node's frame's PGN for every node id.
            for n in [0u8, 0x21, 0x80, NodeId::MAX] {
                let n = NodeId::new(n).unwrap();
                let mut ours = vec![ids::heartbeat_id(n), ids::fault_event_id(n)];
                ours.extend(TelemetryFrame::ALL.map(|f| ids::telemetry_id(n, f)));
                assert!(
                    ours.iter().any(|id| pgn(id.as_raw()) == pgn(raw)
                        && id.as_raw() & 0xFF == u32::from(n.get())),
                    "{} for node {n}",
                    m.name
                );
            }
        }
    }
}
