//! The library's error type: every variant says what went wrong and what to do, and maps to an
//! exit code.

use std::path::PathBuf;
use std::time::Duration;

use crate::exit::Exit;
use crate::transport::TransportError;

/// Everything a command can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The CAN transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// No (whole) answer within the timeout, on every attempt.
    #[error(
        "node {node} on {iface} did not answer {what} within {:.3} s, {attempts} time(s) asked (last: {last}): \
         check that it is powered and on this bus, that --node is its id, and try a longer --timeout \
         or more --retries (`candump {iface}` shows the bus traffic)",
        timeout.as_secs_f64()
    )]
    Silent {
        /// Node id asked.
        node: u8,
        /// Interface.
        iface: String,
        /// What was asked.
        what: String,
        /// How long each attempt waited.
        timeout: Duration,
        /// How many times the request was sent.
        attempts: u32,
        /// How the last attempt ended (nothing arrived, or a frame of the answer was lost).
        last: String,
    },
    /// `scan` heard no node at all.
    #[error(
        "no node heard on {iface} in {seconds:.1} s: check that the pumps are powered and on this bus \
         (`candump {iface}` shows the bus traffic), or scan longer with --duration"
    )]
    NoNodes {
        /// Interface.
        iface: String,
        /// How long it listened, s.
        seconds: f64,
    },
    /// The node runs another protocol.
    #[error(
        "node {node} speaks protocol version {node_version} (schema {node_schema:08x}), this host-tool speaks \
         version {host_version} (schema {host_schema:08x}): use a host-tool built for the node's firmware"
    )]
    ProtocolMismatch {
        /// Node id.
        node: u8,
        /// The host's protocol version.
        host_version: u8,
        /// The node's protocol version.
        node_version: u8,
        /// The host's schema hash.
        host_schema: u32,
        /// The node's schema hash.
        node_schema: u32,
    },
    /// The node answered with frames that do not decode or do not fit the request.
    #[error("node {node} answered {what} with something this host-tool cannot decode: {detail}")]
    BadAnswer {
        /// Node id.
        node: u8,
        /// What was asked.
        what: String,
        /// What was wrong.
        detail: String,
    },
    /// A value outside the parameter's range (or not finite).
    #[error("{0}")]
    OutOfRange(Box<RangeRefusal>),
    /// The node refused a request.
    #[error("node {node} refused {what}: {reason}")]
    Refused {
        /// Node id.
        node: u8,
        /// The request.
        what: String,
        /// The node's reason.
        reason: String,
    },
    /// The stability guard refused a change: the plant it fails on and by what margin (the
    /// node's guard, or host-tool's fuller check before sending).
    #[error(
        "{by} refused {what}: {finding}; nothing changed (host-tool tune --force or mode --force \
         applies it under a mandatory watch window, docs/tuning.md)"
    )]
    Unstable {
        /// `node 128's guard` or `host-tool's check`.
        by: String,
        /// The change.
        what: String,
        /// Which plant fails which check, by how much.
        finding: String,
    },
    /// A telemetry or bus setting that would put the node's telemetry and heartbeat over its
    /// bus budget (`bus_budget_pct` of `bus_bitrate`): refused by the node, or by host-tool's
    /// check with the node's values before sending; nothing changed.
    #[error(
        "{by} refused {what}: {refusal}; lower the rate or the channels, or raise bus_budget_pct"
    )]
    OverBudget {
        /// `node 128` or `host-tool's check`.
        by: String,
        /// The write.
        what: String,
        /// The load it would give, the budget and the bitrate.
        refusal: proto::telemetry::BudgetRefusal,
    },
    /// A watched change that the node took back by itself.
    #[error(
        "node {node} rolled back {what} after {after_ms} ms: {reason}; the parameters before are in force again"
    )]
    RolledBack {
        /// Node id.
        node: u8,
        /// The change.
        what: String,
        /// How long it was in force, ms.
        after_ms: u32,
        /// Why (vibration ratio or faults).
        reason: String,
    },
    /// A parameter name that the node's catalogue does not have.
    #[error("node has no parameter `{name}`; it has: {known}")]
    UnknownParameter {
        /// Name given.
        name: String,
        /// The names the node lists, comma-separated.
        known: String,
    },
    /// A read-only parameter.
    #[error("parameter `{name}` is read-only")]
    ReadOnly {
        /// Name.
        name: String,
    },
    /// A value that does not parse as the parameter's type.
    #[error("`{value}` is not a valid value for {name} ({expected})")]
    BadValue {
        /// Parameter.
        name: String,
        /// Text given.
        value: String,
        /// What would be accepted.
        expected: String,
    },
    /// A backup file that is malformed or does not fit the node's catalogue.
    #[error("{}: {message}; nothing was written to the node", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// Every problem found, one per line.
        message: String,
    },
    /// A telemetry log (`log`'s CSV) that cannot be read as one; nothing was drawn.
    #[error("{}: {message}", path.display())]
    BadLog {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the row and column where there is one.
        message: String,
    },
    /// A local file could not be read or written.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Frames were lost while logging (the log itself was written).
    #[error("{0}")]
    Lost(String),
    /// Of several writes, one failed: those before it are in force, it and the rest are not.
    #[error(
        "{source}\n  in force before it failed: {}\n  not applied: {}",
        if applied.is_empty() { "none".to_owned() } else { applied.join(", ") },
        not_applied.join(", ")
    )]
    PartlyApplied {
        /// The writes in force, as `name = value unit`.
        applied: Vec<String>,
        /// The parameters not written (the failed one first).
        not_applied: Vec<String>,
        /// Why the first of `not_applied` failed.
        source: Box<Error>,
    },
    /// A node key file could not be used (missing, readable by others, not a key).
    #[error(transparent)]
    Key(#[from] crate::keys::KeyFileError),
    /// A capture was armed but not complete within the wait (it stays armed on the node).
    #[error(
        "node {node}'s capture was still {state} after {seconds:.1} s: the trigger did not fire; wait \
         longer with --wait, lower the level, or use --trigger manual"
    )]
    NotTriggered {
        /// Node id.
        node: u8,
        /// How long it waited, s.
        seconds: f64,
        /// The capture's state then.
        state: String,
    },
    /// An identification that could not finish or be fitted (the excitation is off).
    #[error("system identification: {0}")]
    Sysid(String),
    /// An output file exists and `--force` was not given; nothing was sent.
    #[error("{} exists: pass --force to overwrite it, or choose another file", path.display())]
    WouldOverwrite {
        /// The file.
        path: PathBuf,
    },
}

impl Error {
    /// The exit status for this error.
    pub fn exit(&self) -> Exit {
        match self {
            Error::Transport(_) => Exit::Transport,
            Error::Silent { .. } | Error::NoNodes { .. } => Exit::Silent,
            Error::ProtocolMismatch { .. } | Error::BadAnswer { .. } => Exit::Protocol,
            Error::OutOfRange { .. }
            | Error::Refused { .. }
            | Error::UnknownParameter { .. }
            | Error::ReadOnly { .. }
            | Error::Unstable { .. }
            | Error::OverBudget { .. } => Exit::Refused,
            Error::RolledBack { .. } => Exit::RolledBack,
            Error::BadValue { .. } | Error::BadFile { .. } | Error::BadLog { .. } => Exit::Usage,
            Error::File { .. } => Exit::Failure,
            Error::Lost(_) => Exit::Lost,
            Error::PartlyApplied { source, .. } => source.exit(),
            Error::WouldOverwrite { .. } => Exit::Usage,
            Error::NotTriggered { .. } => Exit::Failure,
            Error::Sysid(_) => Exit::Failure,
            Error::Key(_) => Exit::Failure,
        }
    }

    /// A short machine-readable name of the error class, for `--json`.
    pub fn kind(&self) -> &'static str {
        match self {
            Error::Transport(_) => "transport",
            Error::Silent { .. } => "silent",
            Error::NoNodes { .. } => "no_nodes",
            Error::ProtocolMismatch { .. } => "protocol_mismatch",
            Error::BadAnswer { .. } => "bad_answer",
            Error::OutOfRange(_) => "out_of_range",
            Error::Refused { .. } => "refused",
            Error::Unstable { .. } => "refused_by_guard",
            Error::OverBudget { .. } => "over_bus_budget",
            Error::RolledBack { .. } => "rolled_back",
            Error::UnknownParameter { .. } => "unknown_parameter",
            Error::ReadOnly { .. } => "read_only",
            Error::BadValue { .. } => "bad_value",
            Error::BadFile { .. } => "bad_file",
            Error::BadLog { .. } => "bad_log",
            Error::File { .. } => "file",
            Error::Lost(_) => "lost_frames",
            Error::PartlyApplied { source, .. } => source.kind(),
            Error::WouldOverwrite { .. } => "would_overwrite",
            Error::NotTriggered { .. } => "not_triggered",
            Error::Sysid(_) => "sysid",
            Error::Key(_) => "key_file",
        }
    }
}

/// A value refused because it lies outside the parameter's range (or is not finite).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} = {value} refused: allowed range is {min} ..= {max} {unit}{note}")]
pub struct RangeRefusal {
    /// Parameter.
    pub name: String,
    /// The value given.
    pub value: String,
    /// Lowest allowed.
    pub min: String,
    /// Highest allowed.
    pub max: String,
    /// Unit of the range.
    pub unit: String,
    /// Extra explanation (e.g. why NaN is refused), starting with a separator.
    pub note: String,
}

/// Shorthand for this crate's results.
pub type Result<T, E = Error> = std::result::Result<T, E>;
