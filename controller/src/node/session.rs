//! The host session: who holds it, when it expires, and the telemetry settings it owns.
//!
//! States: no session, or one session named by the host's token. `OpenSession` with a new
//! token opens it (refused with `SessionBusy` while another token's is open; the same token
//! again refreshes it, so a host may retry an open whose answer it lost); `KeepAlive` with
//! the token refreshes it; `CloseSession` with the token, or `comm_timeout_ms` without a
//! keep-alive, ends it. Nothing else touches the session: the CAN id cannot tell hosts apart,
//! so only the token proves which host is talking. A later authentication step (a host
//! proving its key) becomes part of opening this session, with the same states.
//!
//! The session owns the telemetry settings written while it is open ([`Telemetry`]): they
//! start as what streamed before it opened and end with it, so a host's stream never outlives
//! the host. All of it runs in `poll`'s context; the control step never sees it.

use proto::ChannelMask;
use proto::ErrorCode;

/// What the node streams: one sample every `decimation` steps on the `channels`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Telemetry {
    /// One sample every this many control steps (at least 1).
    pub decimation: u32,
    /// The channels streamed; empty streams nothing.
    pub channels: ChannelMask,
}

/// The open session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Open {
    token: u32,
    last_keepalive_us: u64,
    telemetry: Telemetry,
}

/// The node's session state: none or one open session.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Session {
    open: Option<Open>,
}

impl Session {
    /// Whether a session is open.
    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// Opens the session `token` at `now_us`, its telemetry starting as `telemetry`; the
    /// same token again only refreshes it (its telemetry stays). Another token's open
    /// session refuses it with `SessionBusy`.
    pub fn open(&mut self, token: u32, now_us: u64, telemetry: Telemetry) -> Result<(), ErrorCode> {
        match &mut self.open {
            Some(s) if s.token == token => s.last_keepalive_us = now_us,
            Some(_) => return Err(ErrorCode::SessionBusy),
            None => {
                self.open = Some(Open {
                    token,
                    last_keepalive_us: now_us,
                    telemetry,
                })
            }
        }
        Ok(())
    }

    /// Refreshes the session `token` at `now_us`; `NoSession` if it is not the open one.
    pub fn keep_alive(&mut self, token: u32, now_us: u64) -> Result<(), ErrorCode> {
        match &mut self.open {
            Some(s) if s.token == token => {
                s.last_keepalive_us = now_us;
                Ok(())
            }
            _ => Err(ErrorCode::NoSession),
        }
    }

    /// Closes the session `token`; `NoSession` if it is not the open one.
    pub fn close(&mut self, token: u32) -> Result<(), ErrorCode> {
        match self.open {
            Some(s) if s.token == token => {
                self.open = None;
                Ok(())
            }
            _ => Err(ErrorCode::NoSession),
        }
    }

    /// Whether a session is open and its last keep-alive is more than `timeout_us` before
    /// `now_us` (the node then ends it with [`Session::end`]).
    pub fn is_expired(&self, now_us: u64, timeout_us: u64) -> bool {
        self.open
            .is_some_and(|s| now_us.saturating_sub(s.last_keepalive_us) > timeout_us)
    }

    /// Ends the open session, if any (its telemetry with it).
    pub fn end(&mut self) {
        self.open = None;
    }

    /// The session's telemetry settings; `None` without a session.
    pub fn telemetry(&self) -> Option<Telemetry> {
        self.open.map(|s| s.telemetry)
    }

    /// The session's telemetry settings to change; `None` without a session.
    pub fn telemetry_mut(&mut self) -> Option<&mut Telemetry> {
        self.open.as_mut().map(|s| &mut s.telemetry)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Telemetry = Telemetry {
        decimation: 100,
        channels: ChannelMask(0),
    };

    #[test]
    fn one_session_at_a_time() {
        let mut s = Session::default();
        assert_eq!(s.keep_alive(1, 0), Err(ErrorCode::NoSession));
        assert_eq!(s.close(1), Err(ErrorCode::NoSession));
        s.open(1, 0, T).unwrap();
        assert_eq!(s.open(2, 10, T), Err(ErrorCode::SessionBusy));
        assert_eq!(s.keep_alive(2, 10), Err(ErrorCode::NoSession));
        assert_eq!(s.close(2), Err(ErrorCode::NoSession));
        assert!(s.is_open(), "another token changes nothing");
        // The same token again refreshes without resetting the session's telemetry.
        s.telemetry_mut().unwrap().decimation = 7;
        s.open(1, 20, T).unwrap();
        assert_eq!(s.telemetry().unwrap().decimation, 7);
        s.close(1).unwrap();
        assert!(!s.is_open());
        s.open(2, 30, T).unwrap();
    }

    #[test]
    fn expired_after_the_timeout_since_the_last_keepalive() {
        let mut s = Session::default();
        s.open(9, 1_000, T).unwrap();
        s.keep_alive(9, 5_000).unwrap();
        assert!(
            !s.is_expired(5_000 + 1_000, 1_000),
            "exactly the timeout: still open"
        );
        assert!(s.is_expired(5_000 + 1_001, 1_000));
        assert!(s.is_open(), "the node ends it, not the check");
        s.end();
        assert!(!s.is_open());
        assert!(
            !s.is_expired(1_000_000, 1_000),
            "ended: nothing left to expire"
        );
        assert_eq!(s.keep_alive(9, 7_000), Err(ErrorCode::NoSession));
    }
}
