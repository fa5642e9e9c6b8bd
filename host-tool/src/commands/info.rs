//! `info`: identity, versions, state, and the bus load of the node's telemetry configuration.

use proto::catalogue::id as pid;
use proto::messages::{NodeState, Op};
use proto::telemetry::{ChannelMask, bus_load};
use proto::value::ParamId;
use serde::Serialize;

use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// Bus rates the load is shown for, bit/s.
pub const BITRATES: [u32; 2] = [500_000, 1_000_000];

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
}

/// Bus load from proto's calculator.
pub fn bus_load_report(decimation: u32, channels: u32, heartbeat_ms: u32) -> BusLoadReport {
    let b = bus_load(decimation, ChannelMask(channels), heartbeat_ms);
    BusLoadReport {
        decimation,
        channels,
        heartbeat_ms,
        sample_rate_hz: b.sample_rate_hz,
        frames_per_s: b.frames_per_s,
        load: BITRATES
            .iter()
            .map(|&r| (r, b.load(r).0, b.load(r).1))
            .collect(),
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
    /// Expected bus traffic.
    pub bus: BusLoadReport,
}

impl Report for InfoReport {
    fn human(&self) -> String {
        format!(
            "node {} on {}\n  protocol version {}, schema {}\n  firmware {}, host-tool {}\n  uptime {} s, mode {}, flags: {}\n  {} parameters\n{}",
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

/// The node's telemetry configuration as a bus-load report.
pub fn node_bus_load<B: Bus>(client: &mut Client<B>) -> Result<BusLoadReport> {
    let (decimation, channels) = telemetry_settings(client)?;
    let heartbeat = get_raw(client, pid::HEARTBEAT_MS, "get heartbeat_ms")?;
    Ok(bus_load_report(decimation, channels, heartbeat))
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
        bus,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_telemetry_fits_both_buses() {
        let r = bus_load_report(100, 0x7F, 100);
        assert_eq!(r.sample_rate_hz, 100.0);
        // Three frames per pair of samples (150/s) and the heartbeat (10/s).
        assert!((r.frames_per_s - 160.0).abs() < 1e-3);
        assert!(r.load.iter().all(|&(_, n, w)| n < w && w < 1.0));
        assert!(r.human().contains("500 kbit/s"));
    }
}
