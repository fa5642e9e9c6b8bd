//! The node's side of authenticated writes (docs/security.md): multi-frame requests, the
//! write guard, its persisted state.
//!
//! Everything here runs in [`Node::poll`] (the background context): a request's MAC is
//! checked when its last frame arrives, at most
//! [`MAX_VERIFY_PER_POLL`](crate::security::guard::MAX_VERIFY_PER_POLL) times per poll, and
//! only then does the request join the inbox. The 10 kHz step never sees any of it.
//!
//! Every state-changing request ([`needs_auth`]) needs a valid trailer under the node's key
//! ([`Node::set_security_key`]); one without is refused with a typed error. A node that holds
//! no key yet serves no write at all ([`ErrorCode::NotProvisioned`]): an unprovisioned pump on
//! a vehicle bus must not be the open door.

use embedded_can::Frame;
use proto::auth::{self, AuthTrailer, Key};
use proto::frame::{PADDED_LEN, pad};
use proto::ids;
use proto::isotp::{self, FlowControl, RxEvent};
use proto::{ErrorCode, NodeId, Op, RawFrame};

use super::Node;
use super::storage::{self, RecordKind, Storage};
use super::tx::Lane;
use crate::capture::RingStore;
use crate::security::guard::{AuthCounters, AuthError, Guard, GuardState};

pub use proto::auth::{MAX_AUTH_REQUEST_LEN, needs_auth};

/// The guard, the reassembly of multi-frame requests, and whether the guard is enforced.
pub(super) struct Auth {
    guard: Guard,
    rx: isotp::Receiver<MAX_AUTH_REQUEST_LEN>,
    /// The stored security record was unreadable or corrupt (the node starts locked).
    pub(super) record_lost: bool,
}

impl Auth {
    /// Restores the guard's state from the security record of `storage` (no key yet).
    pub(super) fn load<S: Storage>(node: NodeId, storage: &mut S) -> Self {
        let mut buf = [0u8; GuardState::LEN];
        let (state, lost) = match storage::load_record(storage, RecordKind::Security, &mut buf) {
            Ok(0) => (GuardState::default(), false),
            Ok(n) => match GuardState::from_bytes(&buf[..n]) {
                Some(s) => (s, false),
                None => (lost_state(), true),
            },
            Err(_) => (lost_state(), true),
        };
        Auth {
            guard: Guard::new(node, None, state, 0),
            rx: isotp::Receiver::new(),
            record_lost: lost,
        }
    }
}

/// The state assumed when the security record is lost: freshness values are unknown, so the
/// node cannot tell a replay; it starts at the longest lockout (writes open after it, with
/// whatever freshness the host uses — the host reads `auth_freshness` and goes above it).
fn lost_state() -> GuardState {
    GuardState {
        reserved: 0,
        level: crate::security::guard::MAX_LOCKOUT_LEVEL,
        locked: true,
    }
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// The write guard's key (set with the UDS key by [`Node::set_security_key`], the one
    /// provisioning call).
    pub(super) fn set_write_key(&mut self, key: Option<Key>) {
        let state = self.auth.guard.state();
        self.auth.guard = Guard::new(self.id, key, state, self.now_us);
    }

    /// Whether the node holds a key (without one it serves no write).
    pub fn has_key(&self) -> bool {
        self.auth.guard.has_key()
    }

    /// Authentication refusals by kind.
    pub fn auth_counters(&self) -> AuthCounters {
        self.auth.guard.counters()
    }

    /// The highest freshness value accepted (hosts sign with a larger one).
    pub fn auth_freshness(&self) -> u32 {
        self.auth.guard.last_freshness()
    }

    /// Seconds until the write lockout ends; 0 when writes are open.
    pub fn lockout_s(&self) -> u32 {
        self.auth.guard.lockout_remaining_s(self.now_us)
    }

    pub(super) fn auth_start_poll(&mut self) {
        self.auth.guard.start_poll();
    }

    /// Whether `op`, encoded as `request` with `trailer`, may be served; the typed refusal
    /// otherwise. Reads always may; writes need a key on the node and a valid trailer.
    pub(super) fn authorize(
        &mut self,
        op: &Op,
        request: &[u8],
        trailer: Option<&AuthTrailer>,
    ) -> Result<(), ErrorCode> {
        if !needs_auth(op) {
            return Ok(());
        }
        let storage = &mut self.storage;
        let persist = |s: &GuardState| {
            storage::save_record(storage, RecordKind::Security, &s.to_bytes()).is_ok()
        };
        self.auth
            .guard
            .check(request, trailer, self.now_us, persist)
            .map_err(|e| match e {
                AuthError::NotProvisioned => ErrorCode::NotProvisioned,
                AuthError::Unauthenticated => ErrorCode::Unauthenticated,
                AuthError::WrongNode => ErrorCode::WrongNode,
                AuthError::LockedOut { .. } => ErrorCode::LockedOut,
                AuthError::StaleFreshness => ErrorCode::StaleFreshness,
                AuthError::BadMac => ErrorCode::BadMac,
                AuthError::Busy => ErrorCode::Busy,
                _ => ErrorCode::StorageFailed,
            })
    }

    /// A first or consecutive frame of a multi-frame request: reassembled by proto's ISO-TP
    /// receiver; a complete request is served like a single-frame one.
    pub(super) fn on_request_segment(&mut self, data: &[u8]) {
        let mut done = [0u8; MAX_AUTH_REQUEST_LEN];
        let n = match self.auth.rx.on_frame(data, self.now_us) {
            Ok(RxEvent::SendFlowControl(fc)) => {
                self.send_flow_control(fc);
                return;
            }
            Ok(RxEvent::InProgress) => return,
            Ok(RxEvent::Complete(payload)) => {
                done[..payload.len()].copy_from_slice(payload);
                payload.len()
            }
            Err(isotp::IsoTpError::TooLong) => {
                self.count_malformed();
                self.send_flow_control(FlowControl::OVERFLOW);
                return;
            }
            Err(_) => {
                self.count_malformed();
                return;
            }
        };
        self.on_request(&done[..n]);
    }

    fn send_flow_control(&mut self, fc: FlowControl) {
        let mut out = [0u8; PADDED_LEN];
        let n = fc.encode(&mut out);
        if let Some(f) = RawFrame::new(ids::response_id(self.id), pad(&mut out, n)) {
            self.tx.push(f, Lane::Response);
        }
    }
}

/// Splits a request payload into the request and its trailer (a payload that does not split
/// is given whole to the request decoder, which refuses it).
pub(super) fn split(payload: &[u8]) -> (&[u8], Option<AuthTrailer>) {
    auth::split_payload(payload).unwrap_or((payload, None))
}
