//! The parameter catalogue: the one table both ends of the bus agree on.
//!
//! The node serves it entry by entry (`Describe`), so a host lists a node's parameters without
//! hard-coding them; the host tool may still use this table to parse values before sending.

use crate::messages::{BearingState, Descriptor, ErrorCode, Mode};
use crate::value::{Access, ParamId, ParamType, Raw, Value};

/// One catalogue entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Wire key.
    pub id: ParamId,
    /// Name (snake_case), as typed on the command line.
    pub name: &'static str,
    /// Value type.
    pub ty: ParamType,
    /// SI unit (empty if none).
    pub unit: &'static str,
    /// Smallest valid value (inclusive).
    pub min: Value,
    /// Largest valid value (inclusive).
    pub max: Value,
    /// Factory default.
    pub default: Value,
    /// Read-only or read-write.
    pub access: Access,
    /// Saved to non-volatile storage by `Save`.
    pub persisted: bool,
    /// Names of the choices of an `Enum` parameter (index = raw value).
    pub choices: &'static [&'static str],
    /// What it does.
    pub doc: &'static str,
}

impl ParamSpec {
    /// Validates wire bits against this entry: type, finiteness, range. This is the check the
    /// node applies before anything changes.
    pub fn validate(&self, raw: Raw) -> Result<Value, ErrorCode> {
        let v = Value::from_raw(self.ty, raw).ok_or(ErrorCode::InvalidValue)?;
        self.check(v)
    }

    /// Validates a typed value (its type must be this entry's).
    pub fn check(&self, v: Value) -> Result<Value, ErrorCode> {
        let in_range = match (v, self.min, self.max) {
            (Value::F32(x), Value::F32(lo), Value::F32(hi)) => {
                if !x.is_finite() {
                    return Err(ErrorCode::NotFinite);
                }
                lo <= x && x <= hi
            }
            (Value::U32(x), Value::U32(lo), Value::U32(hi)) => lo <= x && x <= hi,
            (Value::Enum(x), _, _) if self.ty == ParamType::Enum => {
                (x as usize) < self.choices.len()
            }
            (Value::Bool(_), _, _) if self.ty == ParamType::Bool => true,
            _ => return Err(ErrorCode::InvalidValue),
        };
        if in_range {
            Ok(v)
        } else {
            Err(ErrorCode::OutOfRange)
        }
    }

    /// Parses a value typed by a person: a number, `true`/`false`, or a choice name.
    pub fn parse(&self, text: &str) -> Result<Value, ErrorCode> {
        let text = text.trim();
        let v = match self.ty {
            ParamType::F32 => Value::F32(text.parse().map_err(|_| ErrorCode::InvalidValue)?),
            ParamType::U32 => Value::U32(parse_u32(text).ok_or(ErrorCode::InvalidValue)?),
            ParamType::Bool => match text {
                "true" | "1" | "on" => Value::Bool(true),
                "false" | "0" | "off" => Value::Bool(false),
                _ => return Err(ErrorCode::InvalidValue),
            },
            ParamType::Enum => {
                let i = self
                    .choices
                    .iter()
                    .position(|c| c.eq_ignore_ascii_case(text))
                    .or_else(|| text.parse::<usize>().ok())
                    .ok_or(ErrorCode::InvalidValue)?;
                Value::Enum(u8::try_from(i).map_err(|_| ErrorCode::OutOfRange)?)
            }
        };
        self.check(v)
    }

    /// The entry as sent on the wire, with `index` and the current value.
    pub fn descriptor(&self, index: u8, value: Raw) -> Descriptor<'static> {
        Descriptor {
            index,
            id: self.id,
            name: self.name,
            ty: self.ty,
            unit: self.unit,
            access: self.access,
            persisted: self.persisted,
            min: self.min.to_raw(),
            max: self.max.to_raw(),
            default: self.default.to_raw(),
            value,
            choices: CHOICES_JOINED[index as usize],
            doc: self.doc,
        }
    }
}

fn parse_u32(text: &str) -> Option<u32> {
    match text.strip_prefix("0x").or_else(|| text.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16).ok(),
        None => text.parse().ok(),
    }
}

/// Parameter keys.
pub mod id {
    use crate::value::ParamId;

    /// Control mode.
    pub const MODE: ParamId = ParamId(0x01);
    /// Fusion gain.
    pub const G_OB: ParamId = ParamId(0x02);
    /// DOB A filter time constant.
    pub const TAU_A: ParamId = ParamId(0x03);
    /// DOB B filter time constant.
    pub const TAU_B: ParamId = ParamId(0x04);
    /// PID proportional gain.
    pub const KP: ParamId = ParamId(0x05);
    /// PID integral time.
    pub const KI: ParamId = ParamId(0x06);
    /// PID derivative time.
    pub const KD: ParamId = ParamId(0x07);
    /// PID derivative filter time constant.
    pub const KF: ParamId = ParamId(0x08);
    /// Setpoint offset.
    pub const Z_REF: ParamId = ParamId(0x09);
    /// Coil current limit.
    pub const CURRENT_LIMIT: ParamId = ParamId(0x0A);
    /// Telemetry decimation.
    pub const TELEMETRY_DECIMATION: ParamId = ParamId(0x10);
    /// Telemetry channel mask.
    pub const TELEMETRY_CHANNELS: ParamId = ParamId(0x11);
    /// Heartbeat period.
    pub const HEARTBEAT_MS: ParamId = ParamId(0x12);
    /// Comm timeout.
    pub const COMM_TIMEOUT_MS: ParamId = ParamId(0x13);
    /// Fall back to the safe baseline on comm timeout.
    pub const COMM_FALLBACK: ParamId = ParamId(0x14);
    /// Stream the stored telemetry settings from power-up, without a host session.
    pub const TELEMETRY_AT_POWER_UP: ParamId = ParamId(0x15);
    /// Lift off at power-up.
    pub const LEVITATE_AT_POWER_UP: ParamId = ParamId(0x16);
    /// Bus bitrate, kbit/s (for the bus budget).
    pub const BUS_BITRATE: ParamId = ParamId(0x17);
    /// Share of the bus the node's telemetry and heartbeat may take.
    pub const BUS_BUDGET_PCT: ParamId = ParamId(0x18);
    /// The stability guard's limit on eq. 17's sensitivity peak.
    pub const GUARD_PEAK_LIMIT: ParamId = ParamId(0x1C);
    /// The watch's vibration ratio that rolls a commit back.
    pub const WATCH_RATIO: ParamId = ParamId(0x1D);
    /// System identification: settling time before the correlation.
    pub const SYSID_SETTLE_MS: ParamId = ParamId(0x40);
    /// System identification: the largest excitation amplitude the node accepts.
    pub const SYSID_MAX_AMPLITUDE: ParamId = ParamId(0x41);
    /// Nominal model the observers invert: rotor mass.
    pub const MODEL_MASS: ParamId = ParamId(0x42);
    /// Nominal model: displacement stiffness `Kxz`.
    pub const MODEL_KXZ: ParamId = ParamId(0x43);
    /// Nominal model: current stiffness `Kiz`.
    pub const MODEL_KIZ: ParamId = ParamId(0x44);
    /// Nominal model: amplifier DC gain `k_wz`.
    pub const MODEL_K_WZ: ParamId = ParamId(0x45);
    /// Nominal model: amplifier bandwidth `w_pz`.
    pub const MODEL_W_PZ: ParamId = ParamId(0x46);
    /// Protocol version.
    pub const PROTOCOL_VERSION: ParamId = ParamId(0x20);
    /// Schema hash.
    pub const SCHEMA_HASH: ParamId = ParamId(0x21);
    /// Firmware version.
    pub const FIRMWARE_VERSION: ParamId = ParamId(0x22);
    /// Uptime.
    pub const UPTIME_S: ParamId = ParamId(0x23);
    /// Controller step counter.
    pub const SAMPLE_COUNTER: ParamId = ParamId(0x24);
    /// Controller fault bits.
    pub const FAULTS: ParamId = ParamId(0x25);
    /// Landed, lift-off, levitating, landing.
    pub const BEARING_STATE: ParamId = ParamId(0x26);
    /// Levitating and stable: the motor drive's interlock.
    pub const LEVITATING_STABLE: ParamId = ParamId(0x27);
    /// Valid requests served.
    pub const RX_REQUESTS: ParamId = ParamId(0x30);
    /// Malformed frames.
    pub const RX_MALFORMED: ParamId = ParamId(0x31);
    /// Unknown request kinds.
    pub const RX_UNKNOWN: ParamId = ParamId(0x32);
    /// Foreign frames.
    pub const RX_FOREIGN: ParamId = ParamId(0x33);
    /// Transmit queue overflows.
    pub const TX_OVERFLOW: ParamId = ParamId(0x34);
    /// Aborted ISO-TP transfers.
    pub const ISOTP_ABORTS: ParamId = ParamId(0x35);
    /// Comm timeouts.
    pub const COMM_TIMEOUTS: ParamId = ParamId(0x36);
    /// Refused writes.
    pub const REFUSED_WRITES: ParamId = ParamId(0x37);
    /// The highest freshness value the node accepted (docs/security.md).
    pub const AUTH_FRESHNESS: ParamId = ParamId(0x38);
    /// Authentication refusals of every kind.
    pub const AUTH_REFUSED: ParamId = ParamId(0x39);
    /// Requests whose MAC did not verify.
    pub const AUTH_BAD_MAC: ParamId = ParamId(0x3A);
    /// Requests with a stale or reused freshness value.
    pub const AUTH_STALE: ParamId = ParamId(0x3B);
    /// Seconds until the write lockout ends.
    pub const LOCKOUT_S: ParamId = ParamId(0x3C);
}

/// Protocol revision, also a read-only parameter.
pub const PROTOCOL_VERSION: u8 = 6;

const RW: Access = Access::ReadWrite;
const RO: Access = Access::ReadOnly;
const NONE: &[&str] = &[];

const fn f32_rw(
    id: ParamId,
    name: &'static str,
    unit: &'static str,
    min: f32,
    max: f32,
    default: f32,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        id,
        name,
        ty: ParamType::F32,
        unit,
        min: Value::F32(min),
        max: Value::F32(max),
        default: Value::F32(default),
        access: RW,
        persisted: true,
        choices: NONE,
        doc,
    }
}

const fn u32_rw(
    id: ParamId,
    name: &'static str,
    unit: &'static str,
    min: u32,
    max: u32,
    default: u32,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        id,
        name,
        ty: ParamType::U32,
        unit,
        min: Value::U32(min),
        max: Value::U32(max),
        default: Value::U32(default),
        access: RW,
        persisted: true,
        choices: NONE,
        doc,
    }
}

const fn u32_ro(
    id: ParamId,
    name: &'static str,
    unit: &'static str,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        id,
        name,
        ty: ParamType::U32,
        unit,
        min: Value::U32(0),
        max: Value::U32(u32::MAX),
        default: Value::U32(0),
        access: RO,
        persisted: false,
        choices: NONE,
        doc,
    }
}

/// Factory defaults of the control parameters: `controller::Params::default()` must agree
/// (a controller test checks it).
pub mod defaults {
    /// Default mode index (`cdob`).
    pub const MODE: u8 = 2;
    /// Default fusion gain.
    pub const G_OB: f32 = 0.7;
    /// Default DOB A time constant, s.
    pub const TAU_A: f32 = 0.0003;
    /// Default DOB B time constant, s.
    pub const TAU_B: f32 = 0.0003;
    /// Default proportional gain, V/m.
    pub const KP: f32 = 2050.0;
    /// Default integral time, s.
    pub const KI: f32 = 0.05;
    /// Default derivative time, s.
    pub const KD: f32 = 1.3e-3;
    /// Default derivative filter time constant, s.
    pub const KF: f32 = 5e-5;
    /// Default setpoint offset, m.
    pub const Z_REF: f32 = 0.0;
    /// Default current limit, A.
    pub const CURRENT_LIMIT: f32 = 0.4;
    /// Default telemetry decimation (100 Hz).
    pub const TELEMETRY_DECIMATION: u32 = 100;
    /// Default channel mask (all seven).
    pub const TELEMETRY_CHANNELS: u32 = 0x7F;
    /// Default heartbeat period, ms.
    pub const HEARTBEAT_MS: u32 = 100;
    /// Default comm timeout, ms.
    pub const COMM_TIMEOUT_MS: u32 = 1000;
    /// Default: keep the last valid parameters on comm timeout.
    pub const COMM_FALLBACK: bool = false;
    /// Default: a quiet power-up, only the heartbeat until a host opens a session.
    pub const TELEMETRY_AT_POWER_UP: bool = false;
    /// Default: lift off at power-up when no fault is latched (a pump ECU's expectation).
    pub const LEVITATE_AT_POWER_UP: bool = true;
    /// Default bus bitrate, kbit/s: a vehicle's powertrain bus.
    pub const BUS_BITRATE: u32 = 500;
    /// Default bus budget, %: the node's unasked traffic may take 30 % of the bus.
    pub const BUS_BUDGET_PCT: u32 = 30;
    /// Default limit on eq. 17's peak: above the conventional DOB's 1.61 (`g_ob = 0`, equal
    /// `tau`), so the peak alone refuses only a fusion worse than the paper's baseline.
    pub const GUARD_PEAK_LIMIT: f32 = 1.7;
    /// Default watch ratio: a rollback when a window's vibration doubles.
    pub const WATCH_RATIO: f32 = 2.0;
    /// Default settling time of an identification, ms: the closed loop's slowest transient
    /// (the PID's 50 ms integral time) has decayed well before the correlation starts.
    pub const SYSID_SETTLE_MS: u32 = 100;
    /// Default largest excitation amplitude, V: 13 % of the command range at 0.4 A.
    pub const SYSID_MAX_AMPLITUDE: f32 = 0.2;
    /// Default nominal model: the centre plant of section 3.1 (`controller::NominalModel::centre`,
    /// a controller test checks it), rotor mass, kg.
    pub const MODEL_MASS: f32 = 0.086;
    /// Default `Kxz`, N/m (65.58 N/mm; positive: the unstable bearing).
    pub const MODEL_KXZ: f32 = 65_580.0;
    /// Default `Kiz`, N/A.
    pub const MODEL_KIZ: f32 = 73.46;
    /// Default `k_wz = k_amp / (R + k_amp k_is)` = 232/236 A/V.
    pub const MODEL_K_WZ: f32 = 232.0 / 236.0;
    /// Default `w_pz = (R + k_amp k_is) / L` = 236 Ω / 47.32 mH, rad/s.
    pub const MODEL_W_PZ: f32 = 236.0 / 47.32e-3;
}

/// The catalogue, in `Describe` index order.
pub const CATALOGUE: &[ParamSpec] = &[
    ParamSpec {
        id: id::MODE,
        name: "mode",
        ty: ParamType::Enum,
        unit: "",
        min: Value::Enum(0),
        max: Value::Enum(2),
        default: Value::Enum(defaults::MODE),
        access: RW,
        persisted: true,
        choices: &Mode::NAMES,
        doc: "Control mode: pid (eq. 5 only), dob (conventional DOB, g_ob = 0), cdob (cascade DOB, eq. 8). Switching is bumpless.",
    },
    f32_rw(
        id::G_OB,
        "g_ob",
        "",
        0.0,
        1.0,
        defaults::G_OB,
        "Fusion gain of eq. 8: d = g_ob d1 + (1 - g_ob) d2 (d1 current channel, d2 displacement channel).",
    ),
    f32_rw(
        id::TAU_A,
        "tau_a",
        "s",
        1.0e-4,
        1.0e-2,
        defaults::TAU_A,
        "Time constant of DOB A's low-pass G_LA (2nd order, eq. 16).",
    ),
    f32_rw(
        id::TAU_B,
        "tau_b",
        "s",
        1.0e-4,
        1.0e-2,
        defaults::TAU_B,
        "Time constant of DOB B's low-pass G_LB (4th order, eq. 16).",
    ),
    f32_rw(
        id::KP,
        "kp",
        "V/m",
        1.0,
        1.0e5,
        defaults::KP,
        "PID proportional gain (eq. 5): amplifier reference volts per metre of displacement error.",
    ),
    f32_rw(
        id::KI,
        "ki",
        "s",
        1.0e-3,
        10.0,
        defaults::KI,
        "PID integral time (eq. 5: kp (1 + 1/(ki s) + ...)).",
    ),
    f32_rw(
        id::KD,
        "kd",
        "s",
        0.0,
        0.1,
        defaults::KD,
        "PID derivative time (eq. 5: kd s / (kf s + 1)).",
    ),
    f32_rw(
        id::KF,
        "kf",
        "s",
        5.0e-5,
        0.1,
        defaults::KF,
        "PID derivative filter time constant (eq. 5).",
    ),
    f32_rw(
        id::Z_REF,
        "z_ref",
        "m",
        -2.0e-4,
        2.0e-4,
        defaults::Z_REF,
        "Setpoint offset of the rotor from the bearing centre (the paper tests +-100 um).",
    ),
    f32_rw(
        id::CURRENT_LIMIT,
        "current_limit",
        "A",
        0.05,
        1.5,
        defaults::CURRENT_LIMIT,
        "Coil current limit (saturation with anti-windup); the current sensor spans +-1.5 A.",
    ),
    u32_rw(
        id::TELEMETRY_DECIMATION,
        "telemetry_decimation",
        "steps",
        1,
        10_000,
        defaults::TELEMETRY_DECIMATION,
        "One telemetry sample every N control steps (10 kHz / N). In a host session the session's own (ends with it); outside, the stored setting. Refused with the load when it would put the bus over bus_budget_pct.",
    ),
    u32_rw(
        id::TELEMETRY_CHANNELS,
        "telemetry_channels",
        "",
        0,
        0x7F,
        defaults::TELEMETRY_CHANNELS,
        "Channel mask: bit0 z, bit1 i, bit2 u, bit3 d1, bit4 d2, bit5 d_hat, bit6 status; 0 stops telemetry. In a host session the session's own (ends with it); outside, the stored setting.",
    ),
    u32_rw(
        id::HEARTBEAT_MS,
        "heartbeat_ms",
        "ms",
        10,
        10_000,
        defaults::HEARTBEAT_MS,
        "Heartbeat period.",
    ),
    u32_rw(
        id::COMM_TIMEOUT_MS,
        "comm_timeout_ms",
        "ms",
        100,
        600_000,
        defaults::COMM_TIMEOUT_MS,
        "A host session ends this long after its last keep-alive, raising the comm-timeout flag (and the fallback, when on). Outside a session nothing times out.",
    ),
    ParamSpec {
        id: id::COMM_FALLBACK,
        name: "comm_fallback",
        ty: ParamType::Bool,
        unit: "",
        min: Value::Bool(false),
        max: Value::Bool(true),
        default: Value::Bool(defaults::COMM_FALLBACK),
        access: RW,
        persisted: true,
        choices: NONE,
        doc: "On comm timeout, switch to the safe baseline (PID with default gains) instead of keeping the last valid parameters. Never switches the current off.",
    },
    ParamSpec {
        id: id::TELEMETRY_AT_POWER_UP,
        name: "telemetry_at_power_up",
        ty: ParamType::Bool,
        unit: "",
        min: Value::Bool(false),
        max: Value::Bool(true),
        default: Value::Bool(defaults::TELEMETRY_AT_POWER_UP),
        access: RW,
        persisted: true,
        choices: NONE,
        doc: "Stream the stored telemetry settings from power-up and whenever no host session is open. Off (default): only the heartbeat until a host opens a session.",
    },
    ParamSpec {
        id: id::LEVITATE_AT_POWER_UP,
        name: "levitate_at_power_up",
        ty: ParamType::Bool,
        unit: "",
        min: Value::Bool(false),
        max: Value::Bool(true),
        default: Value::Bool(defaults::LEVITATE_AT_POWER_UP),
        access: RW,
        persisted: true,
        choices: NONE,
        doc: "Lift off at power-up when no fault is latched (saved with Save); false: stay landed until an Enable request.",
    },
    u32_rw(
        id::BUS_BITRATE,
        "bus_bitrate",
        "kbit/s",
        0,
        1000,
        defaults::BUS_BITRATE,
        "Bitrate of the node's CAN bus, for the bus budget (it does not set the controller's bit timing); 0: a virtual bus without one (vcan, the simulator's in-process bus), nothing budgeted. A change that puts the telemetry over bus_budget_pct is refused.",
    ),
    u32_rw(
        id::BUS_BUDGET_PCT,
        "bus_budget_pct",
        "%",
        1,
        100,
        defaults::BUS_BUDGET_PCT,
        "Share of the bus the node's telemetry and heartbeat may take, worst case with bit stuffing: a telemetry_decimation, telemetry_channels, heartbeat_ms, bus_bitrate or budget beyond it is refused with the load (BudgetExceeded).",
    ),
    f32_rw(
        id::GUARD_PEAK_LIMIT,
        "guard_peak_limit",
        "",
        1.0,
        10.0,
        defaults::GUARD_PEAK_LIMIT,
        "The stability guard refuses a change whose eq. 17 sensitivity peak |S| (nominal model) is above this (docs/tuning.md).",
    ),
    f32_rw(
        id::WATCH_RATIO,
        "watch_ratio",
        "",
        1.1,
        100.0,
        defaults::WATCH_RATIO,
        "A commit's watch rolls back when a 10 ms window's z peak-to-peak or saturated-sample count exceeds this many times the level before (docs/tuning.md).",
    ),
    u32_rw(
        id::SYSID_SETTLE_MS,
        "sysid_settle_ms",
        "ms",
        1,
        10_000,
        defaults::SYSID_SETTLE_MS,
        "System identification: time the excitation runs before the node starts correlating (docs/sysid.md).",
    ),
    f32_rw(
        id::SYSID_MAX_AMPLITUDE,
        "sysid_max_amplitude",
        "V",
        1.0e-3,
        0.5,
        defaults::SYSID_MAX_AMPLITUDE,
        "System identification: the largest excitation amplitude SysidStart may ask for (docs/sysid.md).",
    ),
    f32_rw(
        id::MODEL_MASS,
        "model_mass",
        "kg",
        0.01,
        10.0,
        defaults::MODEL_MASS,
        "Nominal model the observers invert (eq. 1-4, docs/sysid.md): rotor mass m. Set the five model_* together with host-tool set-model (one staged commit, guarded).",
    ),
    f32_rw(
        id::MODEL_KXZ,
        "model_kxz",
        "N/m",
        1.0e3,
        1.0e6,
        defaults::MODEL_KXZ,
        "Nominal model: displacement stiffness Kxz of m z'' = Kxz z + Kiz i, positive (the open-loop unstable bearing; the paper prints it negative).",
    ),
    f32_rw(
        id::MODEL_KIZ,
        "model_kiz",
        "N/A",
        1.0,
        1.0e3,
        defaults::MODEL_KIZ,
        "Nominal model: current stiffness Kiz, positive.",
    ),
    f32_rw(
        id::MODEL_K_WZ,
        "model_k_wz",
        "A/V",
        0.01,
        10.0,
        defaults::MODEL_K_WZ,
        "Nominal model: amplifier DC gain k_wz of G_w = k_wz w_pz / (s + w_pz) (eq. 3), positive.",
    ),
    f32_rw(
        id::MODEL_W_PZ,
        "model_w_pz",
        "rad/s",
        100.0,
        3.0e4,
        defaults::MODEL_W_PZ,
        "Nominal model: amplifier bandwidth w_pz (eq. 3), clamped rotor; below the 10 kHz loop's Nyquist frequency (31416 rad/s).",
    ),
    u32_ro(
        id::PROTOCOL_VERSION,
        "protocol_version",
        "",
        "Protocol revision; a host refuses a node whose version differs.",
    ),
    u32_ro(
        id::SCHEMA_HASH,
        "schema_hash",
        "",
        "Hash of the message schema and this catalogue.",
    ),
    u32_ro(
        id::FIRMWARE_VERSION,
        "firmware_version",
        "",
        "Firmware version: major << 16 | minor << 8 | patch.",
    ),
    u32_ro(id::UPTIME_S, "uptime_s", "s", "Seconds since start."),
    u32_ro(
        id::SAMPLE_COUNTER,
        "sample_counter",
        "steps",
        "Controller step counter (the telemetry sample counter).",
    ),
    u32_ro(id::FAULTS, "faults", "", "Controller fault bits."),
    ParamSpec {
        id: id::BEARING_STATE,
        name: "bearing_state",
        ty: ParamType::Enum,
        unit: "",
        min: Value::Enum(0),
        max: Value::Enum(3),
        default: Value::Enum(BearingState::Landed as u8),
        access: RO,
        persisted: false,
        choices: &BearingState::NAMES,
        doc: "Landed (coil off), lift_off, levitating, landing; changed by the Enable and Land requests.",
    },
    ParamSpec {
        id: id::LEVITATING_STABLE,
        name: "levitating_stable",
        ty: ParamType::Bool,
        unit: "",
        min: Value::Bool(false),
        max: Value::Bool(true),
        default: Value::Bool(false),
        access: RO,
        persisted: false,
        choices: NONE,
        doc: "The motor drive's interlock: levitating, no fault latched, |z - z_ref| <= 20 um on each of the last 0.1 s of steps.",
    },
    u32_ro(id::RX_REQUESTS, "rx_requests", "", "Valid requests served."),
    u32_ro(
        id::RX_MALFORMED,
        "rx_malformed",
        "",
        "Frames to this node that did not decode (bad ISO-TP or postcard).",
    ),
    u32_ro(
        id::RX_UNKNOWN,
        "rx_unknown",
        "",
        "Requests of an unknown kind.",
    ),
    u32_ro(
        id::RX_FOREIGN,
        "rx_foreign",
        "",
        "Frames of this protocol's PGNs not addressed to this node from the host.",
    ),
    u32_ro(
        id::TX_OVERFLOW,
        "tx_overflow",
        "",
        "Frames dropped because the transmit queue was full.",
    ),
    u32_ro(
        id::ISOTP_ABORTS,
        "isotp_aborts",
        "",
        "Multi-frame responses aborted (flow-control timeout or overflow).",
    ),
    u32_ro(
        id::COMM_TIMEOUTS,
        "comm_timeouts",
        "",
        "Comm timeouts since start.",
    ),
    u32_ro(
        id::REFUSED_WRITES,
        "refused_writes",
        "",
        "Refused set/mode/load requests.",
    ),
    u32_ro(
        id::AUTH_FRESHNESS,
        "auth_freshness",
        "",
        "Highest freshness value accepted (after a restart: the stored high-water mark); a host signs with a larger one.",
    ),
    u32_ro(
        id::AUTH_REFUSED,
        "auth_refused",
        "",
        "Writes refused by authentication since start (unauthenticated, wrong node, locked out, stale, bad MAC).",
    ),
    u32_ro(
        id::AUTH_BAD_MAC,
        "auth_bad_mac",
        "",
        "Writes whose MAC did not verify, since start.",
    ),
    u32_ro(
        id::AUTH_STALE,
        "auth_stale",
        "",
        "Writes with a stale or reused freshness value (replays), since start.",
    ),
    u32_ro(
        id::LOCKOUT_S,
        "lockout_s",
        "s",
        "Seconds until writes are accepted again after repeated authentication failures (0: open).",
    ),
];

/// The `|`-joined choices of each entry, by index (Descriptor carries one string).
const CHOICES_JOINED: [&str; CATALOGUE.len()] = {
    let mut out = [""; CATALOGUE.len()];
    out[0] = "pid|dob|cdob";
    out[BEARING_STATE_INDEX] = "landed|lift_off|levitating|landing";
    out
};

/// Catalogue index of `bearing_state`.
const BEARING_STATE_INDEX: usize = {
    let mut i = 0;
    while CATALOGUE[i].id.0 != id::BEARING_STATE.0 {
        i += 1;
    }
    i
};

const _: () = {
    // The joined choices above must match the entry they belong to.
    assert!(CATALOGUE[0].id.0 == id::MODE.0 && CATALOGUE[0].choices.len() == 3);
    assert!(CATALOGUE[BEARING_STATE_INDEX].choices.len() == 4);
    assert!(CATALOGUE.len() < 256);
};

/// The entry with key `id`.
pub fn by_id(id: ParamId) -> Option<&'static ParamSpec> {
    spec(id)
}

/// The entry with key `id`, usable in constants (what [`by_id`] does, as a `const fn`).
pub const fn spec(id: ParamId) -> Option<&'static ParamSpec> {
    let mut i = 0;
    while i < CATALOGUE.len() {
        if CATALOGUE[i].id.0 == id.0 {
            return Some(&CATALOGUE[i]);
        }
        i += 1;
    }
    None
}

/// The entry named `name`.
pub fn by_name(name: &str) -> Option<&'static ParamSpec> {
    CATALOGUE.iter().find(|p| p.name == name)
}

/// The catalogue index of `id`.
pub fn index_of(id: ParamId) -> Option<u8> {
    CATALOGUE.iter().position(|p| p.id == id).map(|i| i as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn ids_and_names_unique() {
        let ids: HashSet<_> = CATALOGUE.iter().map(|p| p.id).collect();
        let names: HashSet<_> = CATALOGUE.iter().map(|p| p.name).collect();
        assert_eq!(ids.len(), CATALOGUE.len());
        assert_eq!(names.len(), CATALOGUE.len());
    }

    #[test]
    fn defaults_are_valid_and_typed() {
        for p in CATALOGUE {
            assert_eq!(p.default.ty(), p.ty, "{}", p.name);
            assert_eq!(p.validate(p.default.to_raw()), Ok(p.default), "{}", p.name);
            assert_eq!(p.access == Access::ReadWrite, p.persisted, "{}", p.name);
            let joined = CHOICES_JOINED[index_of(p.id).unwrap() as usize];
            assert_eq!(
                joined.split('|').filter(|s| !s.is_empty()).count(),
                p.choices.len()
            );
        }
    }

    #[test]
    fn required_parameters_exist() {
        for n in [
            "g_ob",
            "tau_a",
            "tau_b",
            "kp",
            "ki",
            "kd",
            "kf",
            "mode",
            "z_ref",
            "current_limit",
            "telemetry_decimation",
            "telemetry_channels",
            "heartbeat_ms",
            "comm_timeout_ms",
            "telemetry_at_power_up",
            "protocol_version",
            "uptime_s",
        ] {
            assert!(by_name(n).is_some(), "{n}");
        }
    }

    #[test]
    fn validation() {
        let g = by_id(id::G_OB).unwrap();
        assert_eq!(g.validate(Value::F32(0.7).to_raw()), Ok(Value::F32(0.7)));
        assert_eq!(
            g.validate(Value::F32(1.5).to_raw()),
            Err(ErrorCode::OutOfRange)
        );
        assert_eq!(
            g.validate(Value::F32(f32::NAN).to_raw()),
            Err(ErrorCode::NotFinite)
        );
        assert_eq!(
            g.validate(Value::F32(f32::INFINITY).to_raw()),
            Err(ErrorCode::NotFinite)
        );
        assert_eq!(g.parse("nan"), Err(ErrorCode::NotFinite));
        assert_eq!(g.parse("x"), Err(ErrorCode::InvalidValue));
        let m = by_id(id::MODE).unwrap();
        assert_eq!(m.parse("PID"), Ok(Value::Enum(0)));
        assert_eq!(m.validate(Raw::from_bits(3)), Err(ErrorCode::OutOfRange));
        assert_eq!(
            m.validate(Raw::from_bits(256)),
            Err(ErrorCode::InvalidValue)
        );
        let b = by_id(id::COMM_FALLBACK).unwrap();
        assert_eq!(b.validate(Raw::from_bits(2)), Err(ErrorCode::InvalidValue));
        assert_eq!(b.check(Value::F32(1.0)), Err(ErrorCode::InvalidValue));
        let d = by_id(id::TELEMETRY_DECIMATION).unwrap();
        assert_eq!(d.parse("0"), Err(ErrorCode::OutOfRange));
        assert_eq!(d.parse("0x10"), Ok(Value::U32(16)));
    }
}
