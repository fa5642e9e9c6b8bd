//! The CAN protocol of the axial magnetic bearing controller.
//!
//! `no_std`, no `alloc`: the single source of truth for the wire format shared by the
//! controller's CAN node, `host-tool`, the DBC export and the written spec.
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(missing_docs)]

/// Protocol version carried in the heartbeat; a host refuses a node whose version differs.
pub const PROTOCOL_VERSION: u8 = 1;
