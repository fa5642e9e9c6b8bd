//! The DBC of the node's broadcast frames, generated from `proto`: identifiers from
//! `proto::ids`, names, units, scales and the telemetry's bit positions from
//! `proto::telemetry` (its field tables), and the heartbeat's and fault event's byte offsets
//! found by encoding marker values with proto's own codec — nothing here repeats a wire
//! constant.
//!
//! The database is described as J1939 (`ProtocolType "J1939"`, every message
//! `VFrameFormat J1939PG`): a J1939 tool matches a message by its PGN and takes the source
//! address from the frame, so one DBC decodes every pump on the bus. No node id is in the
//! names, and the ids carry the null address `0xFE` as their source address.

use proto::ids::{self, NodeId};
use proto::messages::{FaultEvent, Heartbeat, Mode, NodeState};
use proto::telemetry::{
    CODE_MAX, Channel, FAULTS_NOT_AVAILABLE, Field, FieldKind, NOT_AVAILABLE, STATE_NOT_AVAILABLE,
    TelemetryFrame,
};
use proto::wire::{U16Le, U32Le};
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

/// Signals of a node-state byte at byte offset `at_bit / 8`: the mode and one bit per flag,
/// named with `suffix`.
fn state_signals(suffix: &str, at_bit: u32) -> Vec<Signal> {
    let mut mode = sig(
        &format!("mode{suffix}"),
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
            &format!("{name}{suffix}"),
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

/// A value field of channel `c`, scaled as proto scales it.
fn value_signal(c: Channel, name: String, f: &Field) -> Signal {
    let factor = c.per_lsb_f64();
    let lim = f64::from(CODE_MAX) * factor;
    let what = match c {
        Channel::Displacement | Channel::CoilCurrent => "the ADC code minus mid-scale",
        _ => "saturating: raw +-2047 means at least that much",
    };
    Signal {
        name,
        start_bit: u32::from(f.start),
        bits: u32::from(f.bits),
        kind: SignalKind::Signed,
        factor,
        offset: 0.0,
        min: -lim,
        max: lim,
        unit: c.unit().to_owned(),
        comment: format!(
            "{} in {} ({what}); raw {NOT_AVAILABLE} = not available",
            c.name(),
            c.unit()
        ),
        values: Vec::new(),
    }
}

fn telemetry_message(node: NodeId, frame: TelemetryFrame) -> Message {
    let mut signals = Vec::new();
    for f in frame.fields() {
        let name = match f.slot(frame) {
            Some(slot) => format!("{}_{}", f.name, slot as u8),
            None => f.name.to_owned(),
        };
        let suffix = f
            .slot(frame)
            .map_or(String::new(), |s| format!("_{}", s as u8));
        let (start, bits) = (u32::from(f.start), u32::from(f.bits));
        match f.kind {
            FieldKind::Counter => signals.push(sig(
                &name,
                start,
                bits,
                SignalKind::Unsigned,
                "",
                "pair number (+1 per two samples, wraps), the same in the three frames of a pair",
            )),
            FieldKind::Value(c, _) => signals.push(value_signal(c, name, f)),
            FieldKind::State => {
                let mut state = state_signals(&suffix, start);
                state[0].comment = format!(
                    "control mode (state byte 0x{STATE_NOT_AVAILABLE:02X}: status channel not selected)"
                );
                signals.extend(state);
            }
            FieldKind::Faults(_) => {
                let mut faults = sig(
                    &name,
                    start,
                    bits,
                    SignalKind::Unsigned,
                    "",
                    "controller fault bits 0-5",
                );
                faults.values = vec![(u64::from(FAULTS_NOT_AVAILABLE), "not_available".into())];
                signals.push(faults);
            }
        }
    }
    let comment = match frame {
        TelemetryFrame::Measured => {
            "telemetry pair: displacement, current and fault bits of both samples (_0 the first, _1 the second), sent with the second"
        }
        TelemetryFrame::First => {
            "telemetry pair: command, disturbance estimates (eq. 8) and node state of the first sample, sent with it"
        }
        TelemetryFrame::Second => {
            "telemetry pair: command, disturbance estimates (eq. 8) and node state of the second sample, sent with it"
        }
    };
    Message {
        id: j1939_id(ids::telemetry_id(node, frame)),
        extended: true,
        name: format!("AMB_telemetry_{}", frame.name()),
        dlc: frame.payload_len() as u8,
        sender: SENDER.into(),
        comment: comment.into(),
        signals,
    }
}

fn heartbeat_message(node: NodeId) -> Message {
    let bytes = encode(&Heartbeat {
        protocol_version: 0x11,
        state: NodeState(0x12),
        faults: 0x13,
        auth_refused: 0x14,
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
        offset(&bytes, &[0x13]),
        8,
        SignalKind::Unsigned,
        "",
        "controller fault bits",
    ));
    signals.push(sig(
        "auth_refused",
        offset(&bytes, &[0x14]),
        8,
        SignalKind::Unsigned,
        "",
        "writes refused by authentication since start, mod 256",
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
        comment:
            "periodic heartbeat: protocol version, state, faults, authentication refusals, uptime"
                .into(),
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
    use proto::telemetry::{Estimates, Measured, Slot};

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
        let bytes = Measured {
            counter: 13,
            z: [Channel::Displacement.encode(z_si as f32), NOT_AVAILABLE],
            i: [-CODE_MAX, 2047],
            faults: [0x12, FAULTS_NOT_AVAILABLE],
        }
        .encode();
        assert_eq!(bytes.len(), usize::from(m.dlc));
        assert_eq!(get(&m, "counter", &bytes), 13.0);
        let z = get(&m, "z_0", &bytes);
        assert!((z - z_si).abs() < 1e-15, "{z}");
        assert_eq!(
            get(&m, "z_1", &bytes),
            f64::from(NOT_AVAILABLE) * Channel::Displacement.per_lsb_f64()
        );
        let i = get(&m, "i_0", &bytes);
        assert!((i + 2047.0 * 7.324_218_75e-4).abs() < 1e-9, "{i}");
        assert!((get(&m, "i_1", &bytes) - 2047.0 * 7.324_218_75e-4).abs() < 1e-9);
        assert_eq!(get(&m, "faults_0", &bytes), 18.0);
        assert_eq!(get(&m, "faults_1", &bytes), 63.0);
        for (name, slot) in [
            ("AMB_telemetry_estimates_first", Slot::First),
            ("AMB_telemetry_estimates_second", Slot::Second),
        ] {
            let e = message(&db, name);
            let k = slot as u8;
            let bytes = Estimates {
                slot,
                counter: 200,
                u: Channel::Command.encode(-1.2345),
                d1: Channel::D1.encode(0.25),
                d2: Channel::D2.encode(-0.001),
                d_hat: Channel::DHat.encode(3.0), // saturates at 2.047 V
                state: NodeState::new(Mode::Dob, NodeState::FLAG_LEVITATING_STABLE),
            }
            .encode();
            assert_eq!(get(&e, "counter", &bytes), 200.0);
            assert!(
                (get(&e, &format!("u_{k}"), &bytes) + 1.235).abs() < 1e-9,
                "{name}"
            );
            assert!((get(&e, &format!("d1_{k}"), &bytes) - 0.25).abs() < 1e-9);
            assert!((get(&e, &format!("d2_{k}"), &bytes) + 0.001).abs() < 1e-9);
            assert!((get(&e, &format!("d_hat_{k}"), &bytes) - 2.047).abs() < 1e-9);
            assert_eq!(
                get(&e, &format!("mode_{k}"), &bytes),
                Mode::Dob as u8 as f64
            );
            assert_eq!(get(&e, &format!("levitating_stable_{k}"), &bytes), 1.0);
            assert_eq!(get(&e, &format!("session_{k}"), &bytes), 0.0);
        }

        let hb = message(&db, "AMB_heartbeat");
        let state = NodeState::new(
            Mode::Dob,
            NodeState::FLAG_COMM_TIMEOUT | NodeState::FLAG_SESSION,
        );
        let bytes = encode(&Heartbeat {
            protocol_version: 1,
            state,
            faults: 0x81,
            auth_refused: 0xFE,
            uptime_s: U32Le(77),
        });
        assert_eq!(get(&hb, "protocol_version", &bytes), 1.0);
        assert_eq!(get(&hb, "mode", &bytes), Mode::Dob as u8 as f64);
        assert_eq!(get(&hb, "comm_timeout", &bytes), 1.0);
        assert_eq!(get(&hb, "fallback", &bytes), 0.0);
        assert_eq!(get(&hb, "faults", &bytes), f64::from(0x81u8));
        assert_eq!(get(&hb, "auth_refused", &bytes), 254.0);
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
