//! The DBC of a node's broadcast frames, generated from `proto`: identifiers from
//! `proto::ids`, names and units from `proto::telemetry::Channel`, and byte offsets found by
//! encoding marker values with proto's own codec — nothing here repeats a wire constant.

use proto::ids::{self, NodeId};
use proto::messages::{FaultEvent, Heartbeat, Mode, NodeState};
use proto::telemetry::{Channel, TelemetryStatus, TelemetryValue};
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
            NodeState::FLAG_FAULT,
            "fault",
            "the controller reports an active fault",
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

fn telemetry_message(node: NodeId, c: Channel) -> Message {
    let id = ids::telemetry_id(node, c).as_raw();
    let name = format!("AMB{}_telemetry_{}", node.get(), c.name());
    let counter_marker = [0x01, 0x02, 0x03, 0x04];
    let counter = U32Le(u32::from_le_bytes(counter_marker));
    let counter_comment = "controller step counter of the sample (10 kHz); consecutive samples differ by the decimation";
    if c == Channel::Status {
        let bytes = encode(&TelemetryStatus {
            counter,
            state: NodeState(0x0B),
            faults: U16Le(0x0D0C),
        });
        let mut signals = vec![sig(
            "counter",
            offset(&bytes, &counter_marker),
            32,
            SignalKind::Unsigned,
            "",
            counter_comment,
        )];
        signals.extend(state_signals("", offset(&bytes, &[0x0B])));
        signals.push(sig(
            "faults",
            offset(&bytes, &[0x0C, 0x0D]),
            16,
            SignalKind::Unsigned,
            "",
            "controller fault bits",
        ));
        return Message {
            id,
            extended: true,
            name,
            dlc: TelemetryStatus::LEN as u8,
            sender: SENDER.into(),
            comment: "telemetry: mode, node flags and controller faults of one sample".into(),
            signals,
        };
    }
    let value_marker = [0x05, 0x06, 0x07, 0x08];
    let bytes = encode(&TelemetryValue {
        counter,
        value: f32::from_le_bytes(value_marker),
    });
    Message {
        id,
        extended: true,
        name,
        dlc: TelemetryValue::LEN as u8,
        sender: SENDER.into(),
        comment: format!("telemetry channel {} [{}], one sample", c.name(), c.unit()),
        signals: vec![
            sig(
                "counter",
                offset(&bytes, &counter_marker),
                32,
                SignalKind::Unsigned,
                "",
                counter_comment,
            ),
            sig(
                c.name(),
                offset(&bytes, &value_marker),
                32,
                SignalKind::Float32,
                c.unit(),
                &format!("{} in {}", c.name(), c.unit()),
            ),
        ],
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
        id: ids::heartbeat_id(node).as_raw(),
        extended: true,
        name: format!("AMB{}_heartbeat", node.get()),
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
        id: ids::fault_event_id(node).as_raw(),
        extended: true,
        name: format!("AMB{}_fault_event", node.get()),
        dlc: FaultEvent::LEN as u8,
        sender: SENDER.into(),
        comment: "sent when a fault or node flag rises".into(),
        signals,
    }
}

/// The database of `node`'s telemetry, heartbeat and fault-event frames.
pub fn database(node: NodeId) -> Database {
    let mut messages: Vec<Message> = Channel::ALL
        .iter()
        .map(|&c| telemetry_message(node, c))
        .collect();
    messages.push(heartbeat_message(node));
    messages.push(fault_event_message(node));
    Database {
        version: format!(
            "AMB protocol {} node {}",
            proto::PROTOCOL_VERSION,
            node.get()
        ),
        nodes: vec![SENDER.into(), RECEIVER.into()],
        messages,
        comment: format!(
            "AMB controller broadcasts, protocol version {}, schema {:08x}; generated by host-tool {} from the proto crate",
            proto::PROTOCOL_VERSION,
            proto::SCHEMA_HASH,
            env!("CARGO_PKG_VERSION")
        ),
    }
}

/// The DBC text of `node`.
pub fn dbc_text(node: NodeId) -> String {
    crate::dbc::render(&database(node))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dbc::decode_signal;

    fn node() -> NodeId {
        NodeId::new(0x21).unwrap()
    }

    /// The DBC's bit positions decode proto's encoding of real values back to those values.
    #[test]
    fn dbc_decodes_proto_encoding() {
        let db = database(node());
        let z = db
            .messages
            .iter()
            .find(|m| m.id == ids::telemetry_id(node(), Channel::Displacement).as_raw())
            .unwrap();
        let bytes = encode(&TelemetryValue {
            counter: U32Le(123_456),
            value: -1.5e-5,
        });
        assert_eq!(bytes.len(), usize::from(z.dlc));
        assert_eq!(decode_signal(&z.signals[0], &bytes), Some(123_456.0));
        assert_eq!(
            decode_signal(&z.signals[1], &bytes),
            Some(f64::from(-1.5e-5f32))
        );

        let hb = db
            .messages
            .iter()
            .find(|m| m.name.ends_with("heartbeat"))
            .unwrap();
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
        let get = |n: &str| {
            decode_signal(hb.signals.iter().find(|s| s.name == n).unwrap(), &bytes).unwrap()
        };
        assert_eq!(get("protocol_version"), 1.0);
        assert_eq!(get("mode"), Mode::Dob as u8 as f64);
        assert_eq!(get("comm_timeout"), 1.0);
        assert_eq!(get("fallback"), 0.0);
        assert_eq!(get("session"), 1.0, "bit 7");
        assert_eq!(get("fault"), 0.0);
        assert_eq!(get("faults"), f64::from(0x8001u16));
        assert_eq!(get("uptime"), 77.0);
    }

    #[test]
    fn can_dbc_parses_the_generated_file() {
        let text = dbc_text(node());
        let db = can_dbc::Dbc::try_from(text.as_str()).expect("valid DBC");
        assert_eq!(db.messages.len(), Channel::ALL.len() + 2);
        for m in &db.messages {
            let raw = m.id.raw() & 0x1FFF_FFFF;
            assert!(
                proto::ids::classify(socketcan::Id::Extended(
                    socketcan::ExtendedId::new(raw).unwrap()
                ))
                .is_some()
            );
        }
    }
}
