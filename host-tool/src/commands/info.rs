//! `info`: identity, versions, state, and the bus load of the node's telemetry configuration.

use proto::catalogue::id as pid;
use proto::messages::{NodeState, Op};
use proto::telemetry::{BudgetRefusal, BusBudget, ChannelMask, Traffic, bus_load};
use proto::value::ParamId;
use serde::Serialize;

use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// Bus rates the load is shown for, bit/s (and the node's own, when it is another).
pub const BITRATES: [u32; 2] = [500_000, 1_000_000];

/// The inputs of the node's bus budget, as the node has them: what it sends unasked and the
/// bus it sends it on (`proto::telemetry::budget`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct NodeBus {
    /// Telemetry decimation (control steps per sample).
    pub decimation: u32,
    /// Channel mask.
    pub channels: u32,
    /// Heartbeat period, ms.
    pub heartbeat_ms: u32,
    /// The node's bus bitrate, kbit/s (`bus_bitrate`).
    pub bitrate_kbps: u32,
    /// The node's budget, % of the bus (`bus_budget_pct`).
    pub budget_pct: u32,
}

impl Default for NodeBus {
    /// The factory settings.
    fn default() -> Self {
        use proto::catalogue::defaults;
        Self {
            decimation: defaults::TELEMETRY_DECIMATION,
            channels: defaults::TELEMETRY_CHANNELS,
            heartbeat_ms: defaults::HEARTBEAT_MS,
            bitrate_kbps: defaults::BUS_BITRATE,
            budget_pct: defaults::BUS_BUDGET_PCT,
        }
    }
}

impl NodeBus {
    /// The parameters that are inputs of the budget.
    pub const PARAMS: [ParamId; 5] = [
        pid::TELEMETRY_DECIMATION,
        pid::TELEMETRY_CHANNELS,
        pid::HEARTBEAT_MS,
        pid::BUS_BITRATE,
        pid::BUS_BUDGET_PCT,
    ];

    /// These settings with parameter `id` set to `raw` (unchanged for any other parameter).
    pub fn with(mut self, id: ParamId, raw: u32) -> Self {
        match id {
            pid::TELEMETRY_DECIMATION => self.decimation = raw,
            pid::TELEMETRY_CHANNELS => self.channels = raw,
            pid::HEARTBEAT_MS => self.heartbeat_ms = raw,
            pid::BUS_BITRATE => self.bitrate_kbps = raw,
            pid::BUS_BUDGET_PCT => self.budget_pct = raw,
            _ => {}
        }
        self
    }

    /// The node's check (the same function): the worst-case load in per-mille, or the
    /// refusal the node would answer.
    pub fn check(&self) -> std::result::Result<u32, BudgetRefusal> {
        BusBudget {
            bitrate_kbps: self.bitrate_kbps,
            budget_pct: self.budget_pct,
        }
        .check(Traffic {
            decimation: self.decimation,
            channels: ChannelMask(self.channels),
            heartbeat_ms: self.heartbeat_ms,
        })
    }
}

/// The expected bus traffic of a telemetry configuration.
#[derive(Debug, Clone, Serialize)]
pub struct BusLoadReport {
    /// Telemetry decimation (control steps per sample).
    pub decimation: u32,
    /// Channel mask.
    pub channels: u32,
    /// Heartbeat period, ms.
    pub heartbeat_ms: u32,
    /// Samples per second per channel.
    pub sample_rate_hz: f32,
    /// Frames per second (telemetry and heartbeat).
    pub frames_per_s: f32,
    /// `(bitrate, nominal load, worst-case load with stuff bits)` as fractions.
    pub load: Vec<(u32, f32, f32)>,
    /// The node's bus bitrate, kbit/s.
    pub bus_bitrate_kbps: u32,
    /// The node's budget, % of its bus.
    pub bus_budget_pct: u32,
    /// Worst-case load on the node's bus, per-mille, rounded up (the node's check).
    pub load_permille: u32,
    /// Whether the node's check accepts this configuration.
    pub within_budget: bool,
}

/// Bus load from proto's calculator, and the node's budget check of it.
pub fn bus_load_report(bus: NodeBus) -> BusLoadReport {
    let b = bus_load(bus.decimation, ChannelMask(bus.channels), bus.heartbeat_ms);
    let mut rates = BITRATES.to_vec();
    let own = bus.bitrate_kbps.saturating_mul(1000);
    if own > 0 && !rates.contains(&own) {
        rates.insert(0, own);
    }
    let checked = bus.check();
    BusLoadReport {
        decimation: bus.decimation,
        channels: bus.channels,
        heartbeat_ms: bus.heartbeat_ms,
        sample_rate_hz: b.sample_rate_hz,
        frames_per_s: b.frames_per_s,
        load: rates
            .iter()
            .map(|&r| (r, b.load(r).0, b.load(r).1))
            .collect(),
        bus_bitrate_kbps: bus.bitrate_kbps,
        bus_budget_pct: bus.budget_pct,
        load_permille: match checked {
            Ok(p) => p,
            Err(r) => u32::from(r.load_permille.0),
        },
        within_budget: checked.is_ok(),
    }
}

impl BusLoadReport {
    /// Text lines.
    pub fn human(&self) -> String {
        let mut s = format!(
            "telemetry: {} Hz per channel (decimation {}), channels 0x{:02X}, heartbeat {} ms: {:.0} frames/s\n",
            self.sample_rate_hz,
            self.decimation,
            self.channels,
            self.heartbeat_ms,
            self.frames_per_s
        );
        for (rate, nominal, worst) in &self.load {
            let warn = if *worst > 1.0 {
                "  DOES NOT FIT"
            } else if *worst > 0.7 {
                "  (high)"
            } else {
                ""
            };
            s.push_str(&format!(
                "  bus load at {:>4} kbit/s: {:5.1} % nominal, {:5.1} % worst case with stuffing{warn}\n",
                rate / 1000,
                nominal * 100.0,
                worst * 100.0
            ));
        }
        if self.bus_bitrate_kbps == 0 {
            s.push_str("  node's bus: virtual (bus_bitrate 0), no budget\n");
            return s;
        }
        s.push_str(&format!(
            "  node's bus {} kbit/s, budget {} %: {}.{} % worst case, {}\n",
            self.bus_bitrate_kbps,
            self.bus_budget_pct,
            self.load_permille / 10,
            self.load_permille % 10,
            if self.within_budget {
                "within the budget"
            } else {
                "OVER THE BUDGET (the node refuses such a setting now)"
            }
        ));
        s
    }
}

/// The `info` report.
#[derive(Debug, Serialize)]
pub struct InfoReport {
    /// Node id.
    pub node: u8,
    /// Interface.
    pub iface: String,
    /// Protocol version (equal to the host's, else `info` fails).
    pub protocol_version: u8,
    /// Schema hash.
    pub schema_hash: String,
    /// Firmware version.
    pub firmware: String,
    /// host-tool version.
    pub host_tool: &'static str,
    /// Uptime, s.
    pub uptime_s: u32,
    /// Control mode.
    pub mode: String,
    /// Node flags by name.
    pub flags: Vec<&'static str>,
    /// Catalogue size.
    pub param_count: u8,
    /// Writes the node refused by authentication since it started.
    pub auth_refused: u32,
    /// Expected bus traffic.
    pub bus: BusLoadReport,
}

impl Report for InfoReport {
    fn human(&self) -> String {
        format!(
            "node {} on {}\n  protocol version {}, schema {}\n  firmware {}, host-tool {}\n  uptime {} s, mode {}, flags: {}\n  {} parameters, {} writes refused by authentication\n{}",
            self.node,
            self.iface,
            self.protocol_version,
            self.schema_hash,
            self.firmware,
            self.host_tool,
            self.uptime_s,
            self.mode,
            flags_text(&self.flags, ", "),
            self.param_count,
            self.auth_refused,
            self.bus.human()
        )
    }
}

/// Names of the set flags of a node state.
pub fn flag_names(state: NodeState) -> Vec<&'static str> {
    [
        (NodeState::FLAG_COMM_TIMEOUT, "comm_timeout"),
        (NodeState::FLAG_FALLBACK, "fallback"),
        (NodeState::FLAG_STORE_DEFAULTED, "store_defaulted"),
        (NodeState::FLAG_TX_OVERFLOW, "tx_overflow"),
        (NodeState::FLAG_LEVITATING_STABLE, "levitating_stable"),
        (NodeState::FLAG_SESSION, "session"),
    ]
    .into_iter()
    .filter(|&(bit, _)| state.has(bit))
    .map(|(_, name)| name)
    .collect()
}

/// Flag names joined by `sep`, or `none`.
pub fn flags_text(flags: &[&str], sep: &str) -> String {
    if flags.is_empty() {
        "none".to_owned()
    } else {
        flags.join(sep)
    }
}

/// Mode name of a node state.
pub fn mode_name(state: NodeState) -> String {
    state.mode().map_or_else(
        || format!("invalid({})", state.0 & 3),
        |m| m.name().to_owned(),
    )
}

/// Reads one parameter's raw bits by key.
pub fn get_raw<B: Bus>(client: &mut Client<B>, id: ParamId, what: &str) -> Result<u32> {
    match client.request(Op::Get { id }, what)? {
        Answer::Value { id: got, raw } if got == id.0 => Ok(raw),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: what.into(),
            detail: format!("expected the value of parameter {}, got {other:?}", id.0),
        }),
    }
}

/// The node's telemetry settings: `(decimation, channel mask)`.
pub fn telemetry_settings<B: Bus>(client: &mut Client<B>) -> Result<(u32, u32)> {
    let decimation = get_raw(
        client,
        pid::TELEMETRY_DECIMATION,
        "get telemetry_decimation",
    )?;
    let channels = get_raw(client, pid::TELEMETRY_CHANNELS, "get telemetry_channels")?;
    Ok((decimation, channels))
}

/// The inputs of the node's bus budget, read from the node (five `Get`s).
pub fn node_bus<B: Bus>(client: &mut Client<B>) -> Result<NodeBus> {
    let mut bus = NodeBus::default();
    for id in NodeBus::PARAMS {
        let name = proto::catalogue::by_id(id).map_or("?", |p| p.name);
        let raw = get_raw(client, id, &format!("get {name}"))?;
        bus = bus.with(id, raw);
    }
    Ok(bus)
}

/// The node's telemetry configuration as a bus-load report.
pub fn node_bus_load<B: Bus>(client: &mut Client<B>) -> Result<BusLoadReport> {
    Ok(bus_load_report(node_bus(client)?))
}

/// `info`: identity, versions, state and bus load; refuses a node of another protocol.
pub fn info<B: Bus>(client: &mut Client<B>) -> Result<InfoReport> {
    let info = client.info()?;
    let bus = node_bus_load(client)?;
    let [a, b, c] = info.firmware;
    Ok(InfoReport {
        node: info.node_id,
        iface: client.bus_mut().iface().to_owned(),
        protocol_version: info.protocol_version,
        schema_hash: format!("{:08x}", info.schema_hash.0),
        firmware: format!("{a}.{b}.{c}"),
        host_tool: env!("CARGO_PKG_VERSION"),
        uptime_s: info.uptime_s.0,
        mode: mode_name(info.state),
        flags: flag_names(info.state),
        param_count: info.param_count,
        auth_refused: info.auth_refused.0,
        bus,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_telemetry_fits_both_buses_and_the_budget() {
        let r = bus_load_report(NodeBus::default());
        assert_eq!(r.sample_rate_hz, 100.0);
        // Three frames per pair of samples (150/s) and the heartbeat (10/s).
        assert!((r.frames_per_s - 160.0).abs() < 1e-3);
        assert!(r.load.iter().all(|&(_, n, w)| n < w && w < 1.0));
        assert!(r.human().contains("500 kbit/s"));
        assert_eq!((r.load_permille, r.within_budget), (52, true));
        assert!(r.human().contains("5.2 % worst case, within the budget"));
    }

    #[test]
    fn the_node_s_own_bitrate_is_shown_and_checked() {
        let bus = NodeBus::default()
            .with(pid::BUS_BITRATE, 250)
            .with(pid::TELEMETRY_DECIMATION, 10);
        let r = bus_load_report(bus);
        assert_eq!(r.load[0].0, 250_000);
        assert_eq!((r.load_permille, r.within_budget), (967, false));
        assert!(r.human().contains("OVER THE BUDGET"), "{}", r.human());
        assert!(bus.with(pid::TELEMETRY_DECIMATION, 1).check().is_err());
        assert_eq!(bus.with(pid::KP, 1), bus, "not a budget input");
    }
}
