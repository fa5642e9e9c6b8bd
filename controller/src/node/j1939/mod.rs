//! J1939 network management: the node's address claim (SAE J1939-81).
//!
//! The node's source address is its node id, which it claims at power-up with an Address
//! Claimed message (PGN 60928, `0x18EEFF_nn`, its 64-bit NAME little-endian). It answers a
//! Request (PGN 59904) for PGN 60928, global or to its address, with its claim. When another
//! ECU claims the same address, the lower NAME keeps it: with a lower NAME the node claims
//! again; with a higher one it sends Cannot Claim Address (the claim from the null address
//! `0xFE`) and from then on sends nothing from that address (no heartbeat, events,
//! telemetry or responses) until a power-up, while the control loop goes on untouched. The
//! node has a fixed address (not arbitrary-address capable), so it does not look for another.
//!
//! Runs in the poll: one frame in, at most one claim frame out, O(1). The diagnostic
//! messages DM1/DM2/DM11 are [`dm`]'s, sent through the broadcast transport of [`bam`].

pub mod bam;
pub mod dm;

use embedded_can::{Frame, Id};
use proto::RawFrame;

use super::Node;
use super::storage::Storage;
use crate::capture::RingStore;
use crate::link::Background;
pub use proto::j1939::{GLOBAL_ADDRESS, NULL_ADDRESS, PGN_ADDRESS_CLAIMED, PGN_REQUEST};
/// Priority of network-management messages.
pub const PRIORITY: u8 = 6;

/// The node's J1939 NAME, field by field (J1939-81 §4.1.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Name {
    /// Identity number (21 bits): unique among the manufacturer's ECUs of this function.
    pub identity: u32,
    /// Manufacturer code (11 bits).
    pub manufacturer: u16,
    /// ECU instance (3 bits).
    pub ecu_instance: u8,
    /// Function instance (5 bits).
    pub function_instance: u8,
    /// Function (8 bits).
    pub function: u8,
    /// Vehicle system (7 bits).
    pub vehicle_system: u8,
    /// Vehicle system instance (4 bits).
    pub vehicle_system_instance: u8,
    /// Industry group (3 bits).
    pub industry_group: u8,
    /// Arbitrary address capable.
    pub arbitrary_address_capable: bool,
}

impl Name {
    /// The pump's NAME: identity number = the node id (so pumps on one bus differ), the
    /// manufacturer code left at 0 until one is assigned, function 0x82 (in the
    /// manufacturer-defined function range of industry group 0), industry group 0 (global),
    /// fixed address.
    pub const fn pump(node_id: u8) -> Name {
        Name {
            identity: node_id as u32,
            manufacturer: 0,
            ecu_instance: 0,
            function_instance: 0,
            function: 0x82,
            vehicle_system: 0,
            vehicle_system_instance: 0,
            industry_group: 0,
            arbitrary_address_capable: false,
        }
    }

    /// The 64-bit NAME.
    pub const fn to_u64(self) -> u64 {
        (self.identity as u64 & 0x1F_FFFF)
            | (self.manufacturer as u64 & 0x7FF) << 21
            | (self.ecu_instance as u64 & 0x7) << 32
            | (self.function_instance as u64 & 0x1F) << 35
            | (self.function as u64) << 40
            | (self.vehicle_system as u64 & 0x7F) << 49
            | (self.vehicle_system_instance as u64 & 0xF) << 56
            | (self.industry_group as u64 & 0x7) << 60
            | (self.arbitrary_address_capable as u64) << 63
    }
}

/// The address-claim state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claim {
    /// Not claimed yet (before the first poll).
    Unclaimed,
    /// Claimed and held.
    Held,
    /// Lost to a lower NAME: the node sends nothing from its address.
    Lost,
}

/// The J1939 state the node keeps.
#[derive(Debug, Clone, Copy)]
pub struct J1939 {
    name: u64,
    claim: Claim,
    /// A claim (or Cannot Claim) to send at this poll.
    send: bool,
    /// DM1/DM2/DM11.
    dm: dm::DmSchedule,
}

impl J1939 {
    /// For node `node_id` with the pump's [`Name`].
    pub fn new(node_id: u8) -> J1939 {
        J1939 {
            name: Name::pump(node_id).to_u64(),
            claim: Claim::Unclaimed,
            send: false,
            dm: dm::DmSchedule::default(),
        }
    }

    /// The claim state.
    pub fn claim(&self) -> Claim {
        self.claim
    }

    /// The NAME.
    pub fn name(&self) -> u64 {
        self.name
    }

    /// Whether the node may send from its address.
    pub fn may_transmit(&self) -> bool {
        self.claim != Claim::Lost
    }

    /// DM1 messages sent since power-up (wraps).
    pub fn dm1_sent(&self) -> u32 {
        self.dm.dm1_sent
    }
}

const fn pdu1_id(pf: u8, da: u8, sa: u8) -> u32 {
    (PRIORITY as u32) << 26 | (pf as u32) << 16 | (da as u32) << 8 | sa as u32
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// The J1939 state.
    pub fn j1939(&self) -> &J1939 {
        &self.j1939
    }

    /// A J1939 network-management frame (Request or Address Claimed), if `frame` is one;
    /// `true` when it was (consumed).
    pub(super) fn on_j1939_frame(&mut self, frame: &RawFrame) -> bool {
        let Id::Extended(id) = frame.id() else {
            return false;
        };
        let raw = id.as_raw() & 0x03FF_FFFF; // priority ignored
        let (pf, ps, sa) = ((raw >> 16) as u8, (raw >> 8) as u8, raw as u8);
        if raw >> 24 != 0 {
            return false; // data page or extended data page: not these PGNs
        }
        let ours = self.id.get();
        match pf {
            0xEA if ps == ours || ps == GLOBAL_ADDRESS => {
                // Request: 3-byte PGN, little-endian.
                match proto::j1939::decode_request(frame.data()) {
                    _ if frame.is_remote_frame() => {}
                    Some(PGN_ADDRESS_CLAIMED) => self.j1939.send = true,
                    Some(pgn) => {
                        self.j1939.dm.on_request(pgn, sa, ps == ours);
                    }
                    None => {}
                }
                true
            }
            0xEE if sa == ours && !frame.is_remote_frame() => {
                let Ok(theirs) = <[u8; 8]>::try_from(frame.data()) else {
                    return true; // not a NAME: ignored
                };
                let theirs = u64::from_le_bytes(theirs);
                if theirs == self.j1939.name {
                    return true; // our own claim, echoed
                }
                if theirs < self.j1939.name && self.j1939.claim != Claim::Lost {
                    self.j1939.claim = Claim::Lost;
                    self.silence();
                }
                self.j1939.send = true;
                true
            }
            _ => false,
        }
    }

    /// Drops every frame waiting to go out from the lost address and the responses in flight.
    fn silence(&mut self) {
        let overflow = self.tx.overflow;
        self.tx = super::tx::TxQueues::default();
        self.tx.overflow = overflow;
        self.responder.abort();
        self.abort_uds_response();
        self.j1939.dm.silence();
    }

    /// Claims at the first poll, answers requests and contention (at most one claim frame),
    /// then the diagnostic messages ([`dm`]).
    pub(super) fn poll_j1939(&mut self, bg: &mut Background<'_>) {
        if self.j1939.claim == Claim::Unclaimed {
            self.j1939.claim = Claim::Held;
            self.j1939.send = true;
            self.j1939.dm.on_claim(self.now_us);
        }
        if core::mem::take(&mut self.j1939.send) {
            self.send_claim();
        }
        self.poll_dm(bg);
    }

    fn send_claim(&mut self) {
        let sa = match self.j1939.claim {
            Claim::Lost => NULL_ADDRESS,
            _ => self.id.get(),
        };
        let id = pdu1_id(0xEE, GLOBAL_ADDRESS, sa);
        self.push_j1939(id, &self.j1939.name.to_le_bytes());
    }
}
