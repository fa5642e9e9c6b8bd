//! The bus budget on the node: a write that would make the node's telemetry and heartbeat
//! take more of the bus than `bus_budget_pct` is refused with the load it would give
//! ([`proto::telemetry::BusBudget::check`], the computation host-tool runs too). Checked in
//! `poll` when a setting changes, a handful of integer operations; the control step never
//! sees it.
//!
//! Two streams are held to it: the stored telemetry setting (whether or not it streams now,
//! since `telemetry_at_power_up` may start it) and, while a host session is open, the
//! session's. A write is checked against what it changes: a session's telemetry setting
//! against the session's stream, a stored one against the stored stream, a bus or heartbeat
//! change against both.

use proto::telemetry::BudgetRefusal;
use proto::{ErrorCode, Reply};

use super::Node;
use super::session::Telemetry;
use super::settings::NodeConfig;
use super::storage::Storage;
use crate::capture::RingStore;

/// Why a write was refused: a plain error code, or the bus budget with the load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum WriteError {
    /// Refused with this code.
    Code(ErrorCode),
    /// The result would exceed the bus budget.
    OverBudget(BudgetRefusal),
}

impl From<ErrorCode> for WriteError {
    fn from(code: ErrorCode) -> Self {
        WriteError::Code(code)
    }
}

impl WriteError {
    /// The answer to the refused request.
    pub(crate) fn reply(self) -> Reply<'static> {
        match self {
            WriteError::Code(code) => Reply::Error(code),
            WriteError::OverBudget(r) => Reply::BudgetExceeded(r),
        }
    }
}

/// Whether the budget's inputs other than the streams differ between `a` and `b`.
fn bus_changed(a: &NodeConfig, b: &NodeConfig) -> bool {
    a.heartbeat_ms != b.heartbeat_ms
        || a.bus_bitrate_kbps != b.bus_bitrate_kbps
        || a.bus_budget_pct != b.bus_budget_pct
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// Checks the node's settings after a write, `config`, and the open session's telemetry
    /// after it, `session`, against the budget of `config`, for what the write changes
    /// (nothing changed: nothing to check, so a stored setting from an older firmware does
    /// not block unrelated writes).
    pub(super) fn check_budget(
        &self,
        config: &NodeConfig,
        session: Option<Telemetry>,
    ) -> Result<(), BudgetRefusal> {
        let budget = config.bus_budget();
        let bus = bus_changed(&self.config, config);
        if bus || config.stored_telemetry() != self.config.stored_telemetry() {
            budget.check(config.traffic(config.stored_telemetry()))?;
        }
        if let Some(t) = session
            && (bus || Some(t) != self.session.telemetry())
        {
            budget.check(config.traffic(t))?;
        }
        Ok(())
    }
}

/// The stored settings a node boots with, held to their own budget: a record from a
/// firmware without one (or any record over it) streams the factory telemetry setting
/// instead of loading its bus beyond the budget.
pub(super) fn within_budget_at_boot(mut config: NodeConfig) -> NodeConfig {
    let budget = config.bus_budget();
    if budget
        .check(config.traffic(config.stored_telemetry()))
        .is_err()
    {
        let factory = NodeConfig::default();
        config.telemetry_decimation = factory.telemetry_decimation;
        config.telemetry_channels = factory.telemetry_channels;
        config.heartbeat_ms = factory.heartbeat_ms;
    }
    config
}
