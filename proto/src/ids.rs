//! The CAN identifier plan.
//!
//! All frames are 29-bit extended frames laid out like SAE J1939 identifiers
//! (`priority:3 | EDP:1 | DP:1 | PF:8 | PS:8 | SA:8`) and use only the two PGN ranges J1939
//! reserves for manufacturer-specific messages:
//!
//! | traffic | PGN | id | direction |
//! | --- | --- | --- | --- |
//! | request (ISO-TP) | Proprietary A `0xEF00` | `0x18EF_nn_F9` | host `0xF9` -> node `nn` |
//! | response (ISO-TP) | Proprietary A `0xEF00` | `0x18EF_F9_nn` | node `nn` -> host `0xF9` |
//! | heartbeat | Proprietary B `0xFFA0` | `0x18FF_A0_nn` | node broadcast |
//! | fault event | Proprietary B `0xFFA1` | `0x14FF_A1_nn` | node broadcast |
//! | telemetry frame `f` of a sample pair | Proprietary B `0xFFB0 + f` | `0x1CFF_Bf_nn` | node broadcast |
//!
//! Standard (11-bit) traffic — CANopen COB-ids, OBD-II `0x7DF`/`0x7E0..=0x7EF`, 11-bit UDS —
//! can never equal an extended frame. On 29-bit buses, standardised J1939 PGNs and ISO 15765-4
//! diagnostics (`0x18DA_xx_xx`, `0x18DB_33_F1`) use other PDU formats. Proprietary PGNs of
//! other manufacturers are told apart by the source address, which J1939 address claiming keeps
//! unique per ECU. `docs/protocol.md` gives the full reasoning.
//!
//! As in J1939, the priority field is not part of a message's identity: decoding ignores it.

use embedded_can::{ExtendedId, Id};

use crate::telemetry::TelemetryFrame;

/// J1939 source address of the host tool: "off-board diagnostic-service tool #1".
pub const HOST_ADDRESS: u8 = 0xF9;

/// PDU format of J1939 Proprietary A (peer to peer, PS = destination address).
pub const PF_PROPRIETARY_A: u8 = 0xEF;
/// PDU format of J1939 Proprietary B (broadcast, PS = group extension).
pub const PF_PROPRIETARY_B: u8 = 0xFF;
/// Group extension of the heartbeat.
pub const GE_HEARTBEAT: u8 = 0xA0;
/// Group extension of fault events.
pub const GE_FAULT_EVENT: u8 = 0xA1;
/// Group extension of the first telemetry frame; frame `f` uses `GE_TELEMETRY_BASE + f`.
pub const GE_TELEMETRY_BASE: u8 = 0xB0;

/// J1939 priority (0 highest .. 7 lowest) of requests and responses.
pub const PRIORITY_REQUEST: u8 = 6;
/// Priority of the heartbeat.
pub const PRIORITY_HEARTBEAT: u8 = 6;
/// Priority of fault events: above the rest of this protocol's traffic.
pub const PRIORITY_FAULT: u8 = 5;
/// Priority of telemetry: lowest, so it never delays anything else.
pub const PRIORITY_TELEMETRY: u8 = 7;

/// Address of one pump's node on the bus (its J1939 source address).
///
/// Valid ids are `0..=247`; `248..=255` are left to tools (the host is `0xF9`) and to J1939's
/// null (`0xFE`) and global (`0xFF`) addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(u8);

impl NodeId {
    /// The largest valid node id.
    pub const MAX: u8 = 0xF7;
    /// Factory node id: the first J1939 address of the self-configurable range.
    pub const DEFAULT: NodeId = NodeId(0x80);

    /// The node id `raw`, if it is valid (`0..=247`).
    pub const fn new(raw: u8) -> Option<NodeId> {
        if raw <= Self::MAX {
            Some(NodeId(raw))
        } else {
            None
        }
    }

    /// The raw address.
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl core::fmt::Display for NodeId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// What a frame of this protocol is, from its identifier alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// ISO-TP frame from the host to a node.
    Request,
    /// ISO-TP frame from a node to the host.
    Response,
    /// Heartbeat broadcast.
    Heartbeat,
    /// Fault event broadcast.
    FaultEvent,
    /// One frame of a telemetry sample.
    Telemetry(TelemetryFrame),
}

/// A decoded identifier: the kind and the pump it belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Address {
    /// The kind of frame.
    pub kind: Kind,
    /// The pump's node (destination of a request, source of everything else).
    pub node: NodeId,
}

const fn j1939(priority: u8, pf: u8, ps: u8, sa: u8) -> u32 {
    ((priority as u32 & 0x7) << 26) | ((pf as u32) << 16) | ((ps as u32) << 8) | sa as u32
}

const fn ext(raw: u32) -> ExtendedId {
    match ExtendedId::new(raw) {
        Some(id) => id,
        None => panic!("29-bit id out of range"), // unreachable: j1939() stays below 2^29
    }
}

/// Identifier of requests from the host to `node`.
pub const fn request_id(node: NodeId) -> ExtendedId {
    ext(j1939(
        PRIORITY_REQUEST,
        PF_PROPRIETARY_A,
        node.0,
        HOST_ADDRESS,
    ))
}

/// Identifier of responses from `node` to the host.
pub const fn response_id(node: NodeId) -> ExtendedId {
    ext(j1939(
        PRIORITY_REQUEST,
        PF_PROPRIETARY_A,
        HOST_ADDRESS,
        node.0,
    ))
}

/// Identifier of `node`'s heartbeat.
pub const fn heartbeat_id(node: NodeId) -> ExtendedId {
    ext(j1939(
        PRIORITY_HEARTBEAT,
        PF_PROPRIETARY_B,
        GE_HEARTBEAT,
        node.0,
    ))
}

/// Identifier of `node`'s fault events.
pub const fn fault_event_id(node: NodeId) -> ExtendedId {
    ext(j1939(
        PRIORITY_FAULT,
        PF_PROPRIETARY_B,
        GE_FAULT_EVENT,
        node.0,
    ))
}

/// Identifier of `node`'s telemetry frame `frame`.
pub const fn telemetry_id(node: NodeId, frame: TelemetryFrame) -> ExtendedId {
    ext(j1939(
        PRIORITY_TELEMETRY,
        PF_PROPRIETARY_B,
        GE_TELEMETRY_BASE + frame as u8,
        node.0,
    ))
}

/// Identifier of a frame of `kind` for `node`.
pub const fn id_for(kind: Kind, node: NodeId) -> ExtendedId {
    match kind {
        Kind::Request => request_id(node),
        Kind::Response => response_id(node),
        Kind::Heartbeat => heartbeat_id(node),
        Kind::FaultEvent => fault_event_id(node),
        Kind::Telemetry(c) => telemetry_id(node, c),
    }
}

/// Whether `id` is a Proprietary A frame (data page 0) addressed to `node`, from any source:
/// what a request to the node looks like, also when it does not come from the host.
pub fn is_proprietary_a_to(id: Id, node: NodeId) -> bool {
    let Id::Extended(id) = id else { return false };
    let raw = id.as_raw();
    raw & (0b11 << 24) == 0
        && (raw >> 16) as u8 == PF_PROPRIETARY_A
        && (raw >> 8) as u8 == node.get()
}

/// Classifies an identifier; `None` for anything outside this protocol's plan (standard
/// frames, other PGNs, requests from other sources than the host).
pub fn classify(id: Id) -> Option<Address> {
    let Id::Extended(id) = id else { return None };
    let raw = id.as_raw();
    if raw & (0b11 << 24) != 0 {
        return None; // EDP/DP set: not a PGN of data page 0
    }
    let pf = (raw >> 16) as u8;
    let ps = (raw >> 8) as u8;
    let sa = raw as u8;
    match pf {
        PF_PROPRIETARY_A if sa == HOST_ADDRESS => NodeId::new(ps).map(|node| Address {
            kind: Kind::Request,
            node,
        }),
        PF_PROPRIETARY_A if ps == HOST_ADDRESS => NodeId::new(sa).map(|node| Address {
            kind: Kind::Response,
            node,
        }),
        PF_PROPRIETARY_B => {
            let node = NodeId::new(sa)?;
            let kind = match ps {
                GE_HEARTBEAT => Kind::Heartbeat,
                GE_FAULT_EVENT => Kind::FaultEvent,
                ge => Kind::Telemetry(TelemetryFrame::from_index(
                    ge.checked_sub(GE_TELEMETRY_BASE)?,
                )?),
            };
            Some(Address { kind, node })
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(n: u8) -> NodeId {
        NodeId::new(n).unwrap()
    }

    #[test]
    fn node_id_range() {
        assert_eq!(NodeId::new(0).map(NodeId::get), Some(0));
        assert_eq!(NodeId::new(247).map(NodeId::get), Some(247));
        assert_eq!(NodeId::new(248), None);
        assert_eq!(NodeId::new(HOST_ADDRESS), None);
        assert_eq!(NodeId::new(255), None);
    }

    #[test]
    fn exact_ids() {
        assert_eq!(request_id(node(0x80)).as_raw(), 0x18EF_80F9);
        assert_eq!(response_id(node(0x80)).as_raw(), 0x18EF_F980);
        assert_eq!(heartbeat_id(node(0x80)).as_raw(), 0x18FF_A080);
        assert_eq!(fault_event_id(node(0x80)).as_raw(), 0x14FF_A180);
        assert_eq!(
            telemetry_id(node(0x80), TelemetryFrame::Measured).as_raw(),
            0x1CFF_B080
        );
        assert_eq!(
            telemetry_id(node(0x80), TelemetryFrame::First).as_raw(),
            0x1CFF_B180
        );
        assert_eq!(
            telemetry_id(node(0x80), TelemetryFrame::Second).as_raw(),
            0x1CFF_B280
        );
    }

    #[test]
    fn classify_roundtrip_every_kind_and_node() {
        for n in 0..=NodeId::MAX {
            let nd = node(n);
            let mut kinds = [
                Kind::Request,
                Kind::Response,
                Kind::Heartbeat,
                Kind::FaultEvent,
            ]
            .to_vec();
            kinds.extend(TelemetryFrame::ALL.iter().map(|&f| Kind::Telemetry(f)));
            for kind in kinds {
                let id = id_for(kind, nd);
                assert_eq!(classify(Id::Extended(id)), Some(Address { kind, node: nd }));
            }
        }
    }

    #[test]
    fn foreign_traffic_is_not_ours() {
        let std = |raw| Id::Standard(embedded_can::StandardId::new(raw).unwrap());
        let ext = |raw| Id::Extended(ExtendedId::new(raw).unwrap());
        for raw in [0x000, 0x080, 0x181, 0x7DF, 0x7E0, 0x7E8, 0x7FF] {
            assert_eq!(classify(std(raw)), None, "standard {raw:#x}");
        }
        // UDS/OBD on 29 bits, J1939 engine traffic, request from a non-host source.
        for raw in [
            0x18DA_80F1,
            0x18DB_33F1,
            0x0CF0_0400,
            0x18FE_F100,
            0x18EF_80F1,
            0x18EA_80F9,
        ] {
            assert_eq!(classify(ext(raw)), None, "extended {raw:#x}");
        }
        // Node addresses outside 0..=247 are refused.
        assert_eq!(classify(ext(0x18FF_A0FE)), None);
        // Group extensions past the last telemetry frame (version 1's channel ids) are not ours.
        assert_eq!(classify(ext(0x1CFF_B380)), None);
    }
}
