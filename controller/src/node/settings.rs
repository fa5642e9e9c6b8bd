//! The mapping between catalogue keys and the settings they address: the controller's
//! [`Params`] and the node's own [`NodeConfig`].

use proto::catalogue::{defaults, id};
use proto::telemetry::{BusBudget, Traffic};
use proto::{ChannelMask, ParamId, Value};

use super::session::Telemetry;
use crate::{Mode, NominalModel, Params};

/// The node's own settings (communication, not control).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeConfig {
    /// One telemetry sample every this many steps.
    pub telemetry_decimation: u32,
    /// Channels streamed.
    pub telemetry_channels: ChannelMask,
    /// Heartbeat period, ms.
    pub heartbeat_ms: u32,
    /// Comm timeout, ms (0 = off).
    pub comm_timeout_ms: u32,
    /// Switch to the safe baseline on comm timeout.
    pub comm_fallback: bool,
    /// Stream the stored telemetry settings while no host session is open (from power-up).
    pub telemetry_at_power_up: bool,
    /// Lift off at power-up (when no fault is latched).
    pub levitate_at_power_up: bool,
    /// The stability guard's limit on eq. 17's peak (`crate::guard`).
    pub guard_peak_limit: f32,
    /// The watch's rollback ratio (`crate::guard`).
    pub watch_ratio: f32,
    /// An identification's settling time, ms (`crate::sysid`).
    pub sysid_settle_ms: u32,
    /// The largest excitation amplitude accepted, V (`crate::sysid`).
    pub sysid_max_amplitude: f32,
    /// Bitrate of the node's bus, kbit/s (for the bus budget only).
    pub bus_bitrate_kbps: u32,
    /// Share of the bus the node's telemetry and heartbeat may take, %.
    pub bus_budget_pct: u32,
}

impl NodeConfig {
    /// What streams while no host session is open: the stored telemetry settings when
    /// `telemetry_at_power_up` is set, else nothing (a quiet bus: the heartbeat only).
    pub fn sessionless_telemetry(&self) -> Telemetry {
        Telemetry {
            decimation: self.telemetry_decimation,
            channels: if self.telemetry_at_power_up {
                self.telemetry_channels
            } else {
                ChannelMask(0)
            },
        }
    }

    /// The stored telemetry settings, whether or not they stream now (the bus budget holds
    /// them to it: `telemetry_at_power_up` may start them at any time).
    pub fn stored_telemetry(&self) -> Telemetry {
        Telemetry {
            decimation: self.telemetry_decimation,
            channels: self.telemetry_channels,
        }
    }

    /// The bus and the share of it the node may fill.
    pub fn bus_budget(&self) -> BusBudget {
        BusBudget {
            bitrate_kbps: self.bus_bitrate_kbps,
            budget_pct: self.bus_budget_pct,
        }
    }

    /// What the node sends unasked while `stream` streams: it and the heartbeat.
    pub fn traffic(&self, stream: Telemetry) -> Traffic {
        Traffic {
            decimation: stream.decimation,
            channels: stream.channels,
            heartbeat_ms: self.heartbeat_ms,
        }
    }
}

impl Default for NodeConfig {
    fn default() -> Self {
        NodeConfig {
            telemetry_decimation: defaults::TELEMETRY_DECIMATION,
            telemetry_channels: ChannelMask(defaults::TELEMETRY_CHANNELS),
            heartbeat_ms: defaults::HEARTBEAT_MS,
            comm_timeout_ms: defaults::COMM_TIMEOUT_MS,
            comm_fallback: defaults::COMM_FALLBACK,
            telemetry_at_power_up: defaults::TELEMETRY_AT_POWER_UP,
            levitate_at_power_up: defaults::LEVITATE_AT_POWER_UP,
            guard_peak_limit: defaults::GUARD_PEAK_LIMIT,
            watch_ratio: defaults::WATCH_RATIO,
            sysid_settle_ms: defaults::SYSID_SETTLE_MS,
            sysid_max_amplitude: defaults::SYSID_MAX_AMPLITUDE,
            bus_bitrate_kbps: defaults::BUS_BITRATE,
            bus_budget_pct: defaults::BUS_BUDGET_PCT,
        }
    }
}

/// Everything a `Set` can change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Control parameters.
    pub params: Params,
    /// The nominal model the observers invert (`model_*`).
    pub model: NominalModel,
    /// Node settings.
    pub config: NodeConfig,
}

impl Settings {
    /// Factory settings: the shipped parameters, the centre model, the default node settings.
    pub fn factory() -> Self {
        Settings {
            params: Params::default(),
            model: NominalModel::centre(),
            config: NodeConfig::default(),
        }
    }
}

/// Whether `id` is a telemetry setting that, while a host session is open, belongs to the
/// session rather than to the stored settings.
pub(crate) fn is_session_scoped(id: ParamId) -> bool {
    id == id::TELEMETRY_DECIMATION || id == id::TELEMETRY_CHANNELS
}

/// Whether `id` addresses the controller's [`Params`] or its nominal model (a write rebuilds
/// the coefficients and goes to the loop as a new [`crate::Tuning`]).
pub(crate) fn is_control(id: ParamId) -> bool {
    (id::MODE.0..=id::CURRENT_LIMIT.0).contains(&id.0) || is_model(id)
}

/// Whether `id` is one of the nominal model's parameters (`model_*`).
pub(crate) fn is_model(id: ParamId) -> bool {
    (id::MODEL_MASS.0..=id::MODEL_W_PZ.0).contains(&id.0)
}

/// `x` as the model's f64 value: `now` itself when `x` is `now` rounded to f32 (the wire's
/// value of it), so writing back what was read changes nothing.
fn model_value(now: f64, x: f32) -> f64 {
    if now as f32 == x { now } else { f64::from(x) }
}

impl Settings {
    /// The value of a read-write parameter; `None` for read-only and unknown keys.
    pub fn get(&self, key: ParamId) -> Option<Value> {
        let p = &self.params;
        let c = &self.config;
        let m = &self.model;
        Some(match key {
            id::MODE => Value::Enum(p.mode as u8),
            id::G_OB => Value::F32(p.g_ob),
            id::TAU_A => Value::F32(p.tau_a),
            id::TAU_B => Value::F32(p.tau_b),
            id::KP => Value::F32(p.kp),
            id::KI => Value::F32(p.ki),
            id::KD => Value::F32(p.kd),
            id::KF => Value::F32(p.kf),
            id::Z_REF => Value::F32(p.z_ref),
            id::CURRENT_LIMIT => Value::F32(p.current_limit),
            id::TELEMETRY_DECIMATION => Value::U32(c.telemetry_decimation),
            id::TELEMETRY_CHANNELS => Value::U32(c.telemetry_channels.0),
            id::HEARTBEAT_MS => Value::U32(c.heartbeat_ms),
            id::COMM_TIMEOUT_MS => Value::U32(c.comm_timeout_ms),
            id::COMM_FALLBACK => Value::Bool(c.comm_fallback),
            id::TELEMETRY_AT_POWER_UP => Value::Bool(c.telemetry_at_power_up),
            id::LEVITATE_AT_POWER_UP => Value::Bool(c.levitate_at_power_up),
            id::GUARD_PEAK_LIMIT => Value::F32(c.guard_peak_limit),
            id::WATCH_RATIO => Value::F32(c.watch_ratio),
            id::SYSID_SETTLE_MS => Value::U32(c.sysid_settle_ms),
            id::SYSID_MAX_AMPLITUDE => Value::F32(c.sysid_max_amplitude),
            id::BUS_BITRATE => Value::U32(c.bus_bitrate_kbps),
            id::BUS_BUDGET_PCT => Value::U32(c.bus_budget_pct),
            id::MODEL_MASS => Value::F32(m.mass as f32),
            id::MODEL_KXZ => Value::F32(m.kxz as f32),
            id::MODEL_KIZ => Value::F32(m.kiz as f32),
            id::MODEL_K_WZ => Value::F32(m.k_wz as f32),
            id::MODEL_W_PZ => Value::F32(m.w_pz as f32),
            _ => return None,
        })
    }

    /// Stores an already validated value; returns `false` (and changes nothing) if the key is
    /// not a read-write parameter or the value's type is not the key's.
    pub fn set(&mut self, key: ParamId, v: Value) -> bool {
        let p = &mut self.params;
        let c = &mut self.config;
        let m = &mut self.model;
        match (key, v) {
            (id::MODE, Value::Enum(m)) => match Mode::from_index(m as u32) {
                Some(m) => p.mode = m,
                None => return false,
            },
            (id::G_OB, Value::F32(x)) => p.g_ob = x,
            (id::TAU_A, Value::F32(x)) => p.tau_a = x,
            (id::TAU_B, Value::F32(x)) => p.tau_b = x,
            (id::KP, Value::F32(x)) => p.kp = x,
            (id::KI, Value::F32(x)) => p.ki = x,
            (id::KD, Value::F32(x)) => p.kd = x,
            (id::KF, Value::F32(x)) => p.kf = x,
            (id::Z_REF, Value::F32(x)) => p.z_ref = x,
            (id::CURRENT_LIMIT, Value::F32(x)) => p.current_limit = x,
            (id::TELEMETRY_DECIMATION, Value::U32(x)) => c.telemetry_decimation = x,
            (id::TELEMETRY_CHANNELS, Value::U32(x)) => c.telemetry_channels = ChannelMask(x),
            (id::HEARTBEAT_MS, Value::U32(x)) => c.heartbeat_ms = x,
            (id::COMM_TIMEOUT_MS, Value::U32(x)) => c.comm_timeout_ms = x,
            (id::COMM_FALLBACK, Value::Bool(x)) => c.comm_fallback = x,
            (id::TELEMETRY_AT_POWER_UP, Value::Bool(x)) => c.telemetry_at_power_up = x,
            (id::LEVITATE_AT_POWER_UP, Value::Bool(x)) => c.levitate_at_power_up = x,
            (id::GUARD_PEAK_LIMIT, Value::F32(x)) => c.guard_peak_limit = x,
            (id::WATCH_RATIO, Value::F32(x)) => c.watch_ratio = x,
            (id::SYSID_SETTLE_MS, Value::U32(x)) => c.sysid_settle_ms = x,
            (id::SYSID_MAX_AMPLITUDE, Value::F32(x)) => c.sysid_max_amplitude = x,
            (id::BUS_BITRATE, Value::U32(x)) => c.bus_bitrate_kbps = x,
            (id::BUS_BUDGET_PCT, Value::U32(x)) => c.bus_budget_pct = x,
            (id::MODEL_MASS, Value::F32(x)) => m.mass = model_value(m.mass, x),
            (id::MODEL_KXZ, Value::F32(x)) => m.kxz = model_value(m.kxz, x),
            (id::MODEL_KIZ, Value::F32(x)) => m.kiz = model_value(m.kiz, x),
            (id::MODEL_K_WZ, Value::F32(x)) => m.k_wz = model_value(m.k_wz, x),
            (id::MODEL_W_PZ, Value::F32(x)) => m.w_pz = model_value(m.w_pz, x),
            _ => return false,
        }
        true
    }
}

/// The safe baseline after a comm timeout: PID with the default gains, keeping the setpoint
/// so the rotor does not jump. The current is never switched off.
pub fn safe_baseline(current: &Params) -> Params {
    Params {
        mode: Mode::Pid,
        z_ref: current.z_ref,
        ..Params::default()
    }
}
