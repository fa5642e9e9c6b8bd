//! The diagnostic session and what hangs on it: the S3 timer, security access, communication
//! control and DTC setting. Volatile: power-up and every return to the default session bring
//! back the defaults (locked, communication on, DTC setting on).

use proto::uds::{S3_SERVER_MS, Session};

/// What `28` (CommunicationControl) switched off. The control loop is never affected; UDS
/// itself always receives and answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommControl {
    /// The project protocol's requests are read.
    pub rx: bool,
    /// The node's broadcasts (heartbeat, fault events, telemetry) and the project protocol's
    /// responses go out.
    pub tx: bool,
}

impl Default for CommControl {
    fn default() -> Self {
        CommControl { rx: true, tx: true }
    }
}

/// An accepted ECU reset (`11`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResetKind {
    /// `11 01`: as a power cycle.
    Hard,
    /// `11 03`: the application restarts.
    Soft,
}

/// The session and its dependents.
#[derive(Debug, Clone, Copy)]
pub(super) struct DiagState {
    pub session: Session,
    /// Time of the last request in a non-default session (S3 runs from it), µs.
    pub last_request_us: u64,
    /// SecurityAccess level 1 unlocked.
    pub unlocked: bool,
    pub comm: CommControl,
    pub dtc_setting_on: bool,
}

impl DiagState {
    /// Power-up state.
    pub fn new() -> Self {
        DiagState {
            session: Session::Default,
            last_request_us: 0,
            unlocked: false,
            comm: CommControl::default(),
            dtc_setting_on: true,
        }
    }

    /// Any request restarts S3 (ISO 14229-1: every request, TesterPresent included).
    pub fn touch(&mut self, now_us: u64) {
        self.last_request_us = now_us;
    }

    /// Enters `session`; leaving a non-default session (or entering any other) relocks and
    /// restores the defaults, as ISO 14229-1 requires for a session transition.
    pub fn enter(&mut self, session: Session, now_us: u64) {
        *self = DiagState {
            session,
            last_request_us: now_us,
            ..DiagState::new()
        };
    }

    /// S3: a non-default session without a request for `S3_SERVER_MS` returns to default.
    pub fn expire(&mut self, now_us: u64) {
        if self.session != Session::Default
            && now_us.saturating_sub(self.last_request_us) > S3_SERVER_MS as u64 * 1000
        {
            self.enter(Session::Default, now_us);
        }
    }
}
