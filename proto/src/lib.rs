//! The CAN protocol of the axial magnetic bearing (AMB) controller.
//!
//! `no_std`, no `alloc`: the single source of truth for the wire format shared by the
//! controller's CAN node, `host-tool`, the DBC export and the written spec
//! (`docs/protocol.md`, checked against this crate by its tests).
//!
//! - [`ids`]: 29-bit identifiers in J1939's proprietary PGN ranges, [`NodeId`].
//! - [`messages`]: requests/responses (ISO-TP payloads, postcard), heartbeat, fault events.
//! - [`telemetry`]: channels, the packed frames (two samples in three) and the bus-load
//!   calculator.
//! - [`catalogue`]: the parameter table; [`value`]: keys, types, values.
//! - [`codec`]: messages to and from `embedded_can::Frame`s; [`isotp`]: ISO 15765-2.
//! - [`capture`]: the full-rate capture's signals, codes, trigger and status.
//! - [`auth`]: the node key, AES-128-CMAC and the authentication trailer of writes.
//! - [`session`]: the host session's timing (keep-alive period);
//! - [`sysid`]: system identification (stepped sine, on-board correlation);
//! - [`schema`]: the compile-time schema hash; [`frame`]: [`RawFrame`], a plain frame value.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

pub mod auth;
pub mod capture;
pub mod catalogue;
pub mod codec;
pub mod frame;
pub mod ids;
pub mod isotp;
pub mod j1939;
pub mod messages;
pub mod schema;
pub mod session;
pub mod sysid;
pub mod telemetry;
pub mod tune;
pub mod uds;
pub mod value;
pub mod wire;

pub use catalogue::{CATALOGUE, PROTOCOL_VERSION, ParamSpec};
pub use codec::{Broadcast, DecodeError, EncodeError};
pub use frame::RawFrame;
pub use ids::NodeId;
pub use messages::{
    BearingState, Descriptor, ErrorCode, FaultEvent, FaultsReply, Heartbeat, InfoReply, Mode,
    NodeState, Op, Reply, Request, Response, SessionReply,
};
pub use schema::SCHEMA_HASH;
pub use telemetry::{Channel, ChannelMask, Estimates, Measured, SamplePart, Slot, TelemetryFrame};
pub use value::{Access, ParamId, ParamType, Raw, Value};
pub use wire::{I16Le, U16Le, U32Le};
