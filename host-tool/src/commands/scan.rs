//! `scan`: which pumps are on the bus. Listens for the nodes' heartbeats and telemetry for a
//! while and lists every node heard, so an integrator can find the ids of several pumps sharing
//! one bus before addressing one with `--node`. It also lists the J1939 address claims and each
//! source's latest DM1 (active DTCs): to hear the claims, which ECUs send at power-up, it sends
//! one global J1939 Request for Address Claimed (PGN 60928) from the null address `0xFE` at the
//! start (J1939-81 allows it from an ECU without an address) and nothing else.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use proto::ids::{self, Kind};
use serde::Serialize;
use socketcan::{CanFrame, EmbeddedFrame, ExtendedId};

use super::info::{flag_names, flags_text, mode_name};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::telemetry::{Broadcast, decode};
use crate::transport::Bus;

/// One node heard during the scan.
#[derive(Debug, Clone, Serialize)]
pub struct NodeSeen {
    /// Node id (J1939 source address).
    pub node: u8,
    /// Protocol version in its last heartbeat (`None`: telemetry heard, no heartbeat yet).
    pub protocol_version: Option<u8>,
    /// Whether that version is this host-tool's (the version only: `info` also compares the
    /// schema hash before a conversation).
    pub compatible: Option<bool>,
    /// Mode in its last heartbeat.
    pub mode: Option<String>,
    /// Node flags in its last heartbeat.
    pub flags: Vec<&'static str>,
    /// Controller fault bits in its last heartbeat.
    pub faults: Option<u16>,
    /// Uptime in its last heartbeat, s.
    pub uptime_s: Option<u32>,
    /// Heartbeats heard.
    pub heartbeats: u64,
    /// Telemetry frames heard.
    pub telemetry_frames: u64,
    /// Fault events heard.
    pub fault_events: u64,
    /// Frames of its ids that did not decode (e.g. another protocol's layout).
    pub undecodable_frames: u64,
    /// Responses it sent to some host during the scan.
    pub responses: u64,
}

impl NodeSeen {
    fn new(node: u8) -> Self {
        Self {
            node,
            protocol_version: None,
            compatible: None,
            mode: None,
            flags: Vec::new(),
            faults: None,
            uptime_s: None,
            heartbeats: 0,
            telemetry_frames: 0,
            fault_events: 0,
            undecodable_frames: 0,
            responses: 0,
        }
    }
}

/// The `scan` report.
#[derive(Debug, Serialize)]
pub struct ScanReport {
    /// Interface listened on.
    pub iface: String,
    /// How long, s.
    pub seconds: f64,
    /// Nodes heard, by id.
    pub nodes: Vec<NodeSeen>,
    /// J1939 address claims heard (any ECU), by address.
    pub j1939_claims: Vec<super::j1939_watch::ClaimSeen>,
    /// The latest J1939 DM1 of each source address heard.
    pub dm1: Vec<super::j1939_watch::Dm1Seen>,
}

impl Report for ScanReport {
    fn human(&self) -> String {
        let mut s = format!(
            "{} node(s) heard on {} in {:.1} s\n",
            self.nodes.len(),
            self.iface,
            self.seconds
        );
        for n in &self.nodes {
            let state = match (n.protocol_version, n.compatible) {
                (Some(v), Some(true)) => format!(
                    "protocol {v}, mode {}, flags: {}, faults 0x{:04X}, uptime {} s",
                    n.mode.as_deref().unwrap_or("?"),
                    flags_text(&n.flags, ","),
                    n.faults.unwrap_or(0),
                    n.uptime_s.unwrap_or(0)
                ),
                (Some(v), _) => format!(
                    "protocol {v}: not compatible with this host-tool (protocol {})",
                    proto::PROTOCOL_VERSION
                ),
                (None, _) => "no heartbeat heard (state unknown)".to_owned(),
            };
            s.push_str(&format!(
                "  node {:>3} (0x{:02X}): {state}; heard {} heartbeats, {} telemetry frames, {} fault events, {} responses, {} undecodable\n",
                n.node,
                n.node,
                n.heartbeats,
                n.telemetry_frames,
                n.fault_events,
                n.responses,
                n.undecodable_frames
            ));
        }
        if !self.j1939_claims.is_empty() {
            s.push_str("J1939 address claims:\n");
            s.push_str(&super::j1939_watch::claims_text(&self.j1939_claims));
        }
        for d in &self.dm1 {
            s.push_str(&format!("  {}\n", d.text()));
        }
        s
    }
}

/// The global Request (priority 6) from the null address.
fn request_for_claims_id() -> u32 {
    use proto::j1939::{GLOBAL_ADDRESS, NULL_ADDRESS, PGN_REQUEST, id};
    id(6, PGN_REQUEST, GLOBAL_ADDRESS, NULL_ADDRESS)
}

/// `scan`: listens on `bus` for `duration`; fails as [`Error::NoNodes`] when nothing is heard.
pub fn scan<B: Bus>(bus: &mut B, duration: Duration) -> Result<ScanReport> {
    let start = Instant::now();
    let deadline = start + duration;
    let mut nodes: BTreeMap<u8, NodeSeen> = BTreeMap::new();
    let mut j1939 = super::j1939_watch::J1939Watch::default();
    let request = CanFrame::new(
        ExtendedId::new(request_for_claims_id()).expect("a 29-bit id"),
        &proto::j1939::encode_request(proto::j1939::PGN_ADDRESS_CLAIMED),
    )
    .expect("3 data bytes");
    bus.send(&request, duration.min(Duration::from_millis(100)))?;
    while let Some(rx) = bus.recv_until(deadline)? {
        j1939.on_frame(&rx.frame);
        let Some(addr) = ids::classify(rx.frame.id()) else {
            continue; // other traffic on the bus
        };
        if addr.kind == Kind::Request {
            continue; // a host's request: says nothing about whether the node is there
        }
        let seen = nodes
            .entry(addr.node.get())
            .or_insert_with(|| NodeSeen::new(addr.node.get()));
        if addr.kind == Kind::Response {
            seen.responses += 1;
            continue;
        }
        match decode(addr.node, &rx.frame) {
            Ok(Broadcast::Heartbeat(h)) => {
                seen.heartbeats += 1;
                seen.protocol_version = Some(h.protocol_version);
                seen.compatible = Some(h.protocol_version == proto::PROTOCOL_VERSION);
                seen.mode = Some(mode_name(h.state));
                seen.flags = flag_names(h.state);
                seen.faults = Some(u16::from(h.faults));
                seen.uptime_s = Some(h.uptime_s.0);
            }
            Ok(Broadcast::Measured(_) | Broadcast::Estimates(_)) => seen.telemetry_frames += 1,
            Ok(Broadcast::FaultEvent(_)) => seen.fault_events += 1,
            Err(_) => seen.undecodable_frames += 1,
        }
    }
    if nodes.is_empty() {
        return Err(Error::NoNodes {
            iface: bus.iface().to_owned(),
            seconds: duration.as_secs_f64(),
        });
    }
    Ok(ScanReport {
        iface: bus.iface().to_owned(),
        seconds: start.elapsed().as_secs_f64(),
        nodes: nodes.into_values().collect(),
        j1939_claims: j1939.claims(),
        dm1: j1939.dm1(),
    })
}

#[cfg(test)]
mod tests {
    use std::collections::VecDeque;
    use std::time::SystemTime;

    use proto::codec::Broadcast as Wire;
    use proto::messages::{Heartbeat, NodeState};
    use proto::{Measured, NodeId, TelemetryFrame, U32Le};
    use socketcan::{CanFrame, ExtendedId, StandardId};

    use super::*;
    use crate::transport::{Received, TransportError};

    /// A bus that plays back frames, then stays silent.
    struct Script(VecDeque<CanFrame>);

    impl Bus for Script {
        fn iface(&self) -> &str {
            "script"
        }
        fn send(&mut self, f: &CanFrame, _: Duration) -> Result<(), TransportError> {
            // Only the Request for Address Claimed, global, from the null address.
            assert_eq!(
                f.id(),
                socketcan::Id::Extended(ExtendedId::new(0x18EA_FFFE).unwrap())
            );
            assert_eq!(f.data(), [0x00, 0xEE, 0x00]);
            Ok(())
        }
        fn recv_until(&mut self, _: Instant) -> Result<Option<Received>, TransportError> {
            Ok(self.0.pop_front().map(|frame| Received {
                frame,
                time: SystemTime::now(),
            }))
        }
    }

    fn frame(id: ExtendedId, wire: &Wire) -> CanFrame {
        let mut data = [0u8; 8];
        let n = wire.encode(&mut data).unwrap();
        CanFrame::new(id, &data[..n]).unwrap()
    }

    fn heartbeat(node: u8, version: u8, uptime: u32) -> CanFrame {
        let node = NodeId::new(node).unwrap();
        frame(
            ids::heartbeat_id(node),
            &Wire::Heartbeat(Heartbeat {
                protocol_version: version,
                state: NodeState(2), // cdob, no flags
                faults: 0,
                auth_refused: 0,
                uptime_s: U32Le(uptime),
            }),
        )
    }

    fn telemetry(node: u8) -> CanFrame {
        let node = NodeId::new(node).unwrap();
        frame(
            ids::telemetry_id(node, TelemetryFrame::Measured),
            &Wire::Measured(Measured {
                counter: 4,
                z: [6, 7],
                i: [0, 0],
                faults: [0, 0],
            }),
        )
    }

    #[test]
    fn lists_every_node_heard_and_flags_another_protocol() {
        let v = proto::PROTOCOL_VERSION;
        let frames = [
            heartbeat(0x81, v, 7),
            telemetry(0x80),
            CanFrame::new(StandardId::new(0x123).unwrap(), &[1, 2]).unwrap(), // other traffic
            CanFrame::new(ids::request_id(NodeId::new(0x90).unwrap()), &[2, 1, 0]).unwrap(),
            heartbeat(0x81, v, 8),
            heartbeat(0x82, v.wrapping_add(1), 3),
            telemetry(0x80),
            // Node 0x83 speaks some other layout: heard, though nothing decodes.
            CanFrame::new(ids::heartbeat_id(NodeId::new(0x83).unwrap()), &[1, 2, 3]).unwrap(),
        ];
        let mut bus = Script(frames.into());
        let report = scan(&mut bus, Duration::from_millis(10)).unwrap();
        let ids: Vec<u8> = report.nodes.iter().map(|n| n.node).collect();
        assert_eq!(
            ids,
            [0x80, 0x81, 0x82, 0x83],
            "a request to 0x90 is not a node heard"
        );
        let [a, b, c, d] = &report.nodes[..] else {
            unreachable!()
        };
        assert_eq!((d.undecodable_frames, d.heartbeats), (1, 0));
        assert_eq!(
            (a.telemetry_frames, a.heartbeats, a.protocol_version),
            (2, 0, None)
        );
        assert_eq!(
            (b.heartbeats, b.uptime_s, b.compatible),
            (2, Some(8), Some(true))
        );
        assert_eq!(b.mode.as_deref(), Some("cdob"));
        assert_eq!(c.compatible, Some(false));
        let text = report.human();
        assert!(text.contains("4 node(s)"), "{text}");
        assert!(text.contains("not compatible"), "{text}");
        assert!(text.contains("no heartbeat heard"), "{text}");
    }

    #[test]
    fn a_silent_bus_is_an_error_naming_the_interface() {
        let err = scan(&mut Script(VecDeque::new()), Duration::from_millis(10)).unwrap_err();
        assert!(matches!(err, Error::NoNodes { .. }), "{err}");
        assert!(err.to_string().contains("no node heard on script"), "{err}");
        assert_eq!(err.exit(), crate::exit::Exit::Silent);
    }
}
