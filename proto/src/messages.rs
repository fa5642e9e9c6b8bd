//! Request, response and broadcast messages (serde + postcard).
//!
//! Requests and responses travel as ISO-TP payloads on the request/response ids; every
//! request fits one ISO-TP single frame (at most 7 bytes), every response except `Info`,
//! `Descriptor`, `Capture` and `CaptureChunk` does too. Broadcasts (heartbeat, fault events,
//! telemetry) are raw single frames of fixed layout.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::value::{Access, ParamId, ParamType, Raw};
use crate::wire::{U16Le, U32Le};

/// The control law of the bearing: the one `Mode` of the workspace (the controller, the
/// host tool and the wire all use this type). `Default` is the factory mode
/// ([`crate::catalogue::defaults::MODE`], checked at compile time).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
#[repr(u8)]
pub enum Mode {
    /// PID of eq. 5 alone (the observers keep running, unused).
    Pid = 0,
    /// Conventional DOB: PID + displacement observer (DOB B) only; CDOB with `g_ob = 0`.
    Dob = 1,
    /// Cascade DOB: PID + `g_ob d1 + (1 - g_ob) d2` (eq. 8).
    #[default]
    Cdob = 2,
}

const _: () = assert!(Mode::Cdob as u8 == crate::catalogue::defaults::MODE);

impl Mode {
    /// Every mode, in wire order.
    pub const ALL: [Mode; 3] = [Mode::Pid, Mode::Dob, Mode::Cdob];
    /// Names of the modes, in wire order (the catalogue's choices for `mode`).
    pub const NAMES: [&'static str; 3] = ["pid", "dob", "cdob"];

    /// The mode with wire index `i`.
    pub const fn from_index(i: u32) -> Option<Mode> {
        match i {
            0 => Some(Mode::Pid),
            1 => Some(Mode::Dob),
            2 => Some(Mode::Cdob),
            _ => None,
        }
    }

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The mode named `name` (as in [`Mode::NAMES`], any case).
    pub fn from_name(name: &str) -> Option<Mode> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(name))
    }
}

/// Operating state of the bearing (`controller::supervisor`): the one `BearingState` of the
/// workspace; its index is the value of the `bearing_state` parameter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
#[repr(u8)]
pub enum BearingState {
    /// Coil off, the rotor resting on the protective bearing (power-up).
    #[default]
    Landed = 0,
    /// Lifting from the protective bearing to the setpoint.
    LiftOff = 1,
    /// Held at the setpoint by the requested law.
    Levitating = 2,
    /// Controlled set-down onto the protective bearing.
    Landing = 3,
}

impl BearingState {
    /// Every state, in wire order.
    pub const ALL: [BearingState; 4] = [
        BearingState::Landed,
        BearingState::LiftOff,
        BearingState::Levitating,
        BearingState::Landing,
    ];
    /// Names, in wire order (the catalogue's choices for `bearing_state`).
    pub const NAMES: [&'static str; 4] = ["landed", "lift_off", "levitating", "landing"];

    /// The state with wire index `i`.
    pub const fn from_index(i: u32) -> Option<BearingState> {
        match i {
            0 => Some(BearingState::Landed),
            1 => Some(BearingState::LiftOff),
            2 => Some(BearingState::Levitating),
            3 => Some(BearingState::Landing),
            _ => None,
        }
    }

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// Mode and node flags in one byte: bits 0-1 the [`Mode`], bits 2-7 the `FLAG_*` bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, Schema)]
pub struct NodeState(pub u8);

impl NodeState {
    /// A host session expired: no keep-alive for `comm_timeout_ms` while it was open.
    pub const FLAG_COMM_TIMEOUT: u8 = 1 << 2;
    /// The safe baseline (PID, default gains) replaced the parameters after a comm-timeout.
    pub const FLAG_FALLBACK: u8 = 1 << 3;
    /// The non-volatile store was corrupt or unreadable at start-up: factory defaults run.
    pub const FLAG_STORE_DEFAULTED: u8 = 1 << 4;
    /// A frame was dropped from the transmit queue since the last heartbeat.
    pub const FLAG_TX_OVERFLOW: u8 = 1 << 5;
    /// The drive interlock: levitating and stable (`Controller::levitating_stable`: the
    /// bearing levitates, no fault is latched and the rotor has held its band about the
    /// setpoint for the dwell time; docs/control.md). A motor drive runs only while it is set;
    /// the node sends a fault event in the step it falls, so a drive need not wait for the next
    /// heartbeat. (Whether a fault is active is the fault bits beside it in every frame.)
    pub const FLAG_LEVITATING_STABLE: u8 = 1 << 6;
    /// A host session is open (`OpenSession` … `CloseSession`): the comm timeout is armed.
    pub const FLAG_SESSION: u8 = 1 << 7;

    /// Packs a mode and flags (mode bits of `flags` are ignored).
    pub const fn new(mode: Mode, flags: u8) -> NodeState {
        NodeState((flags & !0b11) | mode as u8)
    }

    /// The mode; `None` for the unused code 3.
    pub const fn mode(self) -> Option<Mode> {
        Mode::from_index((self.0 & 0b11) as u32)
    }

    /// Whether all bits of `flag` are set.
    pub const fn has(self, flag: u8) -> bool {
        self.0 & flag == flag
    }
}

/// Why a request was refused. Every refused request changes nothing on the node.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum ErrorCode {
    /// The request did not decode (truncated, trailing bytes, bad encoding).
    Malformed,
    /// The request kind is not known to this node.
    UnknownRequest,
    /// No parameter with this id.
    UnknownParam,
    /// The parameter is read-only.
    ReadOnly,
    /// Value outside the catalogue's `min..=max` (the host knows the range from the catalogue).
    OutOfRange,
    /// NaN or infinite.
    NotFinite,
    /// Bits that are no value of the parameter's type (bool other than 0/1).
    InvalidValue,
    /// The controller refused the resulting parameter set as a whole.
    Rejected,
    /// The non-volatile store failed to read or write.
    StorageFailed,
    /// The store holds no saved parameters.
    StorageEmpty,
    /// The store's record failed its checksum or version check.
    StorageCorrupt,
    /// The node's queue of requests waiting to be served is full (a poll rebuilds the
    /// coefficients at most once, so control writes faster than that queue up); nothing
    /// changed: retry. A new request still supersedes a multi-frame response in flight.
    Busy,
    /// Catalogue index past the last entry.
    IndexOutOfRange,
    /// `OpenSession` while another host's session is open: one session per node. It ends
    /// with that host's `CloseSession` or `comm_timeout_ms` after its last keep-alive.
    SessionBusy,
    /// `KeepAlive` or `CloseSession` with a token of no open session: it expired, was
    /// closed, the node restarted, or it is another host's.
    NoSession,
    /// `Enable` refused: a controller fault is latched (read and clear the faults first).
    FaultLatched,
    /// The request is not possible in the bearing's state (`Enable` while landing).
    StateConflict,
    /// A write without an authentication trailer (docs/security.md).
    Unauthenticated,
    /// The authentication trailer names another node.
    WrongNode,
    /// Writes are locked after repeated authentication failures; `lockout_s` says how long.
    LockedOut,
    /// The freshness value is not above the last one accepted (`auth_freshness`): a replay.
    StaleFreshness,
    /// The MAC does not verify under the node's key.
    BadMac,
    /// `Commit` or `Discard` with nothing staged.
    NothingStaged,
    /// `Stage` of more than [`crate::tune::MAX_STAGED`] parameters, or of one that is no
    /// control parameter.
    StageRefused,
    /// A control write while a commit's watch window runs: wait for its outcome
    /// (`ReadAudit`).
    WatchActive,
    /// A forced `Commit` without a watch window (or one above [`crate::tune::MAX_WATCH_MS`]).
    WatchRequired,
    /// The node holds no key yet, so it serves no write (a target is provisioned at end of
    /// line; the simulator provisions a development key): docs/security.md.
    NotProvisioned,
    /// `SysidStart` with an amplitude of 0 or above the node's `sysid_max_amplitude`.
    AmplitudeOutOfRange,
    /// `SysidStart` with a frequency above [`crate::sysid::MAX_FREQ_HZ`] (0.45 of the
    /// sampling rate) or below [`crate::sysid::MIN_FREQ_HZ`].
    BeyondNyquist,
    /// The request needs a levitating rotor (`SysidStart` while landed, lifting or landing).
    NotLevitating,
    /// `SysidStart` while an identification runs: stop it or wait for it.
    SysidRunning,
}

impl ErrorCode {
    /// Every code, in wire order (the postcard variant index is the position here).
    pub const ALL: [ErrorCode; 31] = [
        ErrorCode::Malformed,
        ErrorCode::UnknownRequest,
        ErrorCode::UnknownParam,
        ErrorCode::ReadOnly,
        ErrorCode::OutOfRange,
        ErrorCode::NotFinite,
        ErrorCode::InvalidValue,
        ErrorCode::Rejected,
        ErrorCode::StorageFailed,
        ErrorCode::StorageEmpty,
        ErrorCode::StorageCorrupt,
        ErrorCode::Busy,
        ErrorCode::IndexOutOfRange,
        ErrorCode::SessionBusy,
        ErrorCode::NoSession,
        ErrorCode::FaultLatched,
        ErrorCode::StateConflict,
        ErrorCode::Unauthenticated,
        ErrorCode::WrongNode,
        ErrorCode::LockedOut,
        ErrorCode::StaleFreshness,
        ErrorCode::BadMac,
        ErrorCode::NothingStaged,
        ErrorCode::StageRefused,
        ErrorCode::WatchActive,
        ErrorCode::WatchRequired,
        ErrorCode::NotProvisioned,
        ErrorCode::AmplitudeOutOfRange,
        ErrorCode::BeyondNyquist,
        ErrorCode::NotLevitating,
        ErrorCode::SysidRunning,
    ];
}

impl core::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ErrorCode::Malformed => "malformed request",
            ErrorCode::UnknownRequest => "unknown request",
            ErrorCode::UnknownParam => "unknown parameter",
            ErrorCode::ReadOnly => "parameter is read-only",
            ErrorCode::OutOfRange => "value out of range",
            ErrorCode::NotFinite => "value is not finite",
            ErrorCode::InvalidValue => "invalid value for the parameter's type",
            ErrorCode::Rejected => "controller rejected the parameter set",
            ErrorCode::StorageFailed => "non-volatile storage failed",
            ErrorCode::StorageEmpty => "non-volatile storage is empty",
            ErrorCode::StorageCorrupt => "non-volatile storage is corrupt",
            ErrorCode::Busy => "request queue full, nothing changed: retry",
            ErrorCode::IndexOutOfRange => "catalogue index out of range",
            ErrorCode::SessionBusy => "another host holds the node's session",
            ErrorCode::NoSession => "no open session with this token",
            ErrorCode::FaultLatched => "a controller fault is latched: clear the faults first",
            ErrorCode::StateConflict => "not possible in the bearing's current state",
            ErrorCode::Unauthenticated => "write not authenticated (no MAC)",
            ErrorCode::WrongNode => "authenticated for another node",
            ErrorCode::LockedOut => "writes locked after repeated authentication failures",
            ErrorCode::StaleFreshness => "stale or reused freshness value (a replay?)",
            ErrorCode::BadMac => "MAC does not verify under the node's key",
            ErrorCode::NothingStaged => "nothing staged: stage parameters first",
            ErrorCode::StageRefused => {
                "cannot stage this parameter (not a control parameter, or too many)"
            }
            ErrorCode::WatchActive => "a watch window runs: wait for its outcome",
            ErrorCode::WatchRequired => "a forced commit needs a watch window (1..=60000 ms)",
            ErrorCode::NotProvisioned => "the node has no key provisioned: it serves no write",
            ErrorCode::AmplitudeOutOfRange => {
                "excitation amplitude is 0 or above the node's sysid_max_amplitude"
            }
            ErrorCode::BeyondNyquist => {
                "excitation frequency outside 1 Hz ..= 0.45 of the sampling rate (4500 Hz)"
            }
            ErrorCode::NotLevitating => "the rotor must levitate first (enable)",
            ErrorCode::SysidRunning => "an identification runs: stop it or wait for it",
        })
    }
}

impl core::error::Error for ErrorCode {}

/// What a request asks for.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub enum Op {
    /// Versions, schema hash, uptime, catalogue size. Reply: [`Reply::Info`].
    Info,
    /// Read a parameter. Reply: [`Reply::Value`].
    Get {
        /// Parameter key.
        id: ParamId,
    },
    /// Write a parameter (validated, then applied atomically). Reply: [`Reply::Value`] with
    /// the value now in force.
    Set {
        /// Parameter key.
        id: ParamId,
        /// Value bits, typed by the catalogue entry of `id`.
        raw: Raw,
    },
    /// Describe the catalogue entry at `index` (0..count). Reply: [`Reply::Descriptor`].
    Describe {
        /// Catalogue index.
        index: u8,
    },
    /// Save the persisted parameters to non-volatile storage. Reply: [`Reply::Done`].
    Save,
    /// Load and apply the saved parameters, checked by the stability guard like a `Commit` of
    /// them. Reply: [`Reply::Done`] or [`Reply::GuardRefused`].
    Load,
    /// Apply factory defaults (not saved until `Save`), checked like `Load`. Reply:
    /// [`Reply::Done`] or [`Reply::GuardRefused`].
    Defaults,
    /// Switch mode (bumpless). Reply: [`Reply::Value`] of the `mode` parameter.
    SetMode(Mode),
    /// Read faults. Reply: [`Reply::Faults`].
    ReadFaults,
    /// Clear latched faults and the comm-timeout flag. Reply: [`Reply::Faults`] after clearing.
    ClearFaults,
    /// Open the host session (like UDS DiagnosticSessionControl): arms the comm timeout and
    /// gives the host its own telemetry settings. `token` is the host's random name for the
    /// session; the same token again refreshes it. Refused with
    /// [`ErrorCode::SessionBusy`] while another token's session is open.
    /// Reply: [`Reply::Session`].
    OpenSession {
        /// The session's token, chosen by the host at random.
        token: U32Le,
    },
    /// Keep the session alive (like UDS TesterPresent), every
    /// [`crate::session::keepalive_period_ms`]. Refused with [`ErrorCode::NoSession`] when
    /// no session with `token` is open. Reply: [`Reply::Session`].
    KeepAlive {
        /// The session's token.
        token: U32Le,
    },
    /// Close the session: disarms the comm timeout and ends the session's telemetry.
    /// Refused with [`ErrorCode::NoSession`] when no session with `token` is open.
    /// Reply: [`Reply::Done`].
    CloseSession {
        /// The session's token.
        token: U32Le,
    },
    /// Lift off (when landed; a no-op when lifting or levitating). Refused with
    /// [`ErrorCode::FaultLatched`] while a fault is latched, [`ErrorCode::StateConflict`] while
    /// landing. Reply: [`Reply::Value`] of the `bearing_state` parameter after the request.
    Enable,
    /// Land: a controlled set-down on the protective bearing (a no-op when landed or landing;
    /// never refused). Reply: [`Reply::Value`] of the `bearing_state` parameter.
    Land,
    /// Arm a full-rate capture (`crate::capture`): drops the last capture's data, records
    /// every step into the node's ring and, once `pre_percent` of the ring holds pre-trigger
    /// steps, waits for `trigger`; then fills the rest. Refused with
    /// [`ErrorCode::OutOfRange`] when `pre_percent` is above 100 or a level is 0.
    /// Reply: [`Reply::Capture`].
    CaptureArm {
        /// What ends the pre-trigger part.
        trigger: crate::capture::Trigger,
        /// The share of the ring recorded before the trigger, %.
        pre_percent: u8,
    },
    /// Trigger the armed capture now (whatever its trigger; with fewer pre-trigger steps if
    /// they have not filled yet). Refused with [`ErrorCode::StateConflict`] unless armed.
    /// Reply: [`Reply::Capture`].
    CaptureTrigger,
    /// Read the capture's state. Reply: [`Reply::Capture`].
    CaptureStatus,
    /// Read up to [`crate::capture::CHUNK_SAMPLES`] steps of the finished capture from step
    /// `index` (fewer where the node's ring or the capture ends).
    /// Refused with [`ErrorCode::StateConflict`] until the capture is done,
    /// [`ErrorCode::IndexOutOfRange`] at or past its length. Reply: [`Reply::CaptureChunk`].
    CaptureRead {
        /// Index of the first step (0 = oldest).
        index: U16Le,
    },
    /// Stage a control parameter for the next `Commit` (validated against the catalogue now,
    /// applied with the others at the commit). Reply: [`Reply::Staged`].
    Stage {
        /// Parameter key.
        id: ParamId,
        /// Value bits, typed by the catalogue entry of `id`.
        raw: Raw,
    },
    /// Check the staged set with the stability guard and put it in force at one period
    /// boundary; with `watch_ms > 0` the node watches the vibration and restores the previous
    /// set by itself when it grows or a fault trips. `force` applies a set the guard refuses,
    /// only under a watch. Reply: [`Reply::Committed`] or [`Reply::GuardRefused`].
    Commit {
        /// Watch window, ms (0: none; at most [`crate::tune::MAX_WATCH_MS`]).
        watch_ms: U16Le,
        /// Apply even if the guard refuses (needs a watch window).
        force: bool,
    },
    /// Drop the staged parameters. Reply: [`Reply::Done`].
    Discard,
    /// Read the audit log, newest first: `back` = 0 is the latest record.
    /// Reply: [`Reply::Audit`], or [`ErrorCode::IndexOutOfRange`] past the oldest.
    ReadAudit {
        /// Records back from the newest.
        back: u8,
    },
    /// Start a system identification at one frequency (`crate::sysid`): a sine of `amplitude`
    /// added to the amplifier input, `sysid_settle_ms` to settle, then the node correlates the
    /// coil current, the displacement and the amplifier input with it over `periods` whole
    /// periods. Needs a levitating rotor and an open host session (its comm timeout stops the
    /// excitation). Refused with [`ErrorCode::BeyondNyquist`], [`ErrorCode::AmplitudeOutOfRange`],
    /// [`ErrorCode::OutOfRange`] (0 periods, or longer than
    /// [`crate::sysid::MAX_MEASURE_STEPS`]), [`ErrorCode::NotLevitating`],
    /// [`ErrorCode::NoSession`], [`ErrorCode::SysidRunning`]. Reply: [`Reply::Sysid`].
    SysidStart {
        /// Frequency, units of [`crate::sysid::FREQ_LSB_HZ`] (0.1 Hz).
        freq: U16Le,
        /// Amplitude, units of [`crate::sysid::AMPLITUDE_LSB_V`] (100 µV).
        amplitude: U16Le,
        /// Whole periods to correlate over (at least 1).
        periods: u8,
    },
    /// Read the identification's state and, once done, its phasors. Reply: [`Reply::Sysid`].
    SysidStatus,
    /// Stop the identification now (excitation off at the next step; a no-op when none
    /// runs). Reply: [`Reply::Sysid`].
    SysidStop,
}

impl Op {
    /// Number of request kinds this build knows (the variants of `Op`, counted from its
    /// postcard schema): a request whose op tag is at or above it is an unknown request.
    pub const COUNT: u8 = match <Op as Schema>::SCHEMA.ty {
        postcard_schema::schema::DataModelType::Enum(variants) => variants.len() as u8,
        _ => panic!("Op is an enum"),
    };
}

/// A request from the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Request {
    /// Sequence number, echoed by the response.
    pub seq: u8,
    /// What is asked.
    pub op: Op,
}

/// Node identity and versions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct InfoReply {
    /// [`crate::PROTOCOL_VERSION`] of the node.
    pub protocol_version: u8,
    /// [`crate::SCHEMA_HASH`] of the node.
    pub schema_hash: U32Le,
    /// Firmware version (major, minor, patch).
    pub firmware: [u8; 3],
    /// The node's id.
    pub node_id: u8,
    /// Number of catalogue entries (describe indices `0..param_count`).
    pub param_count: u8,
    /// Seconds since start.
    pub uptime_s: U32Le,
    /// Mode and flags.
    pub state: NodeState,
    /// Writes refused by authentication since start (unauthenticated, wrong node, locked
    /// out, stale, bad MAC: the `auth_refused` parameter); wraps at 2^32.
    pub auth_refused: U32Le,
}

/// A catalogue entry with the parameter's current value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Descriptor<'a> {
    /// Catalogue index.
    pub index: u8,
    /// Parameter key.
    pub id: ParamId,
    /// Name (snake_case).
    pub name: &'a str,
    /// Type of the value.
    pub ty: ParamType,
    /// SI unit (empty if none).
    pub unit: &'a str,
    /// Read-only or read-write.
    pub access: Access,
    /// Saved by `Save`.
    pub persisted: bool,
    /// Smallest valid value.
    pub min: Raw,
    /// Largest valid value.
    pub max: Raw,
    /// Factory default.
    pub default: Raw,
    /// Current value.
    pub value: Raw,
    /// Names of enum choices separated by `|` (empty unless the type is `Enum`).
    pub choices: &'a str,
    /// What the parameter does.
    pub doc: &'a str,
}

/// Controller faults and node state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct FaultsReply {
    /// Controller fault bits.
    pub faults: U16Le,
    /// Mode and node flags.
    pub state: NodeState,
}

/// The open session's terms (answer to `OpenSession` and `KeepAlive`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct SessionReply {
    /// The session ends (and the comm timeout fires) this long after the last keep-alive,
    /// ms: the node's `comm_timeout_ms` now. The host keeps it alive every
    /// [`crate::session::keepalive_period_ms`] of it.
    pub timeout_ms: U32Le,
}

/// The answer to a request.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub enum Reply<'a> {
    /// Refused: nothing changed.
    Error(ErrorCode),
    /// Answer to `Info`.
    Info(InfoReply),
    /// A parameter's value (answer to `Get`, `Set`, `SetMode`).
    Value {
        /// Parameter key.
        id: ParamId,
        /// Value bits, typed by the catalogue.
        raw: Raw,
    },
    /// Answer to `Describe`.
    Descriptor(#[serde(borrow)] Descriptor<'a>),
    /// Success without data (`Save`, `Load`, `Defaults`, `CloseSession`).
    Done,
    /// Answer to `ReadFaults` and `ClearFaults`.
    Faults(FaultsReply),
    /// Answer to `OpenSession` and `KeepAlive`: the session is open.
    Session(SessionReply),
    /// Answer to `CaptureArm`, `CaptureTrigger` and `CaptureStatus`.
    Capture(crate::capture::CaptureStatus),
    /// Answer to `CaptureRead`.
    CaptureChunk(#[serde(borrow)] crate::capture::CaptureChunk<'a>),
    /// Answer to `Stage`: how many parameters are staged now.
    Staged(u8),
    /// Answer to `Commit`: in force.
    Committed(crate::tune::CommitReply),
    /// The stability guard refused the change (a `Set` of a guarded parameter, a `SetMode`,
    /// a `Commit`, a `Load` or `Defaults`):
    /// nothing changed; the verdict names the failing plant and check.
    GuardRefused(crate::tune::GuardVerdict),
    /// Answer to `ReadAudit`.
    Audit(crate::tune::AuditRecord),
    /// Answer to `SysidStart`, `SysidStatus` and `SysidStop`.
    Sysid(crate::sysid::SysidStatus),
    /// A telemetry or bus setting refused because the node's telemetry and heartbeat would
    /// exceed `bus_budget_pct` of the bus (`crate::telemetry::budget`): nothing changed; it
    /// carries the load the setting would give.
    BudgetExceeded(crate::telemetry::BudgetRefusal),
}

/// A response from a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Response<'a> {
    /// The request's sequence number.
    pub seq: u8,
    /// The answer.
    #[serde(borrow)]
    pub reply: Reply<'a>,
}

/// Periodic node heartbeat: 8 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Heartbeat {
    /// [`crate::PROTOCOL_VERSION`] (byte 0).
    pub protocol_version: u8,
    /// Mode and flags (byte 1).
    pub state: NodeState,
    /// Controller fault bits 0-7 (byte 2; every fault of this firmware fits, checked by the
    /// controller at compile time; fault events carry 16 bits).
    pub faults: u8,
    /// Writes refused by authentication since start, mod 256 (byte 3): the low byte of
    /// [`InfoReply::auth_refused`]. A listener counts refusals from its steps between
    /// heartbeats (fewer than 256 a heartbeat) and sees an attack without a request.
    pub auth_refused: u8,
    /// Seconds since start (bytes 4-7, LE): a decrease means the node rebooted.
    pub uptime_s: U32Le,
}

impl Heartbeat {
    /// Encoded length, bytes.
    pub const LEN: usize = 8;
}

/// Sent when a fault or node flag rises: 5 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct FaultEvent {
    /// Controller fault bits that rose since the last event (bytes 0-1, LE).
    pub raised: U16Le,
    /// Controller fault bits now active (bytes 2-3, LE).
    pub active: U16Le,
    /// Mode and flags (byte 4).
    pub state: NodeState,
}

impl FaultEvent {
    /// Encoded length, bytes.
    pub const LEN: usize = 5;
}

#[cfg(test)]
mod error_code_tests {
    use super::{ErrorCode, Op, Request};

    /// `Op::COUNT` is the first tag that is no request kind: the tag below it starts a
    /// request (followed by enough bytes for any op's fields), the tag itself does not.
    #[test]
    fn op_count_is_the_first_unknown_tag() {
        let known = [1, Op::COUNT - 1, 0, 0, 0, 0, 0];
        assert!(postcard::take_from_bytes::<Request>(&known).is_ok());
        let unknown = [1, Op::COUNT, 0, 0, 0, 0, 0];
        assert!(postcard::take_from_bytes::<Request>(&unknown).is_err());
    }

    /// `ALL` is in wire order and complete: code `i` encodes as the single byte `i`, and the
    /// byte after the last decodes to no code.
    #[test]
    fn all_lists_every_code_in_wire_order() {
        for (i, code) in ErrorCode::ALL.iter().enumerate() {
            let mut buf = [0u8; 2];
            let bytes = postcard::to_slice(code, &mut buf).expect("encodes");
            assert_eq!(bytes, &[i as u8], "{code:?}");
        }
        let past = [ErrorCode::ALL.len() as u8];
        assert!(postcard::from_bytes::<ErrorCode>(&past).is_err());
    }
}
