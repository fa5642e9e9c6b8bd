//! The host's side of the demo: host-tool's [`Client`] opens a host session, asks for
//! telemetry inside it (the node streams nothing by itself), keeps the session alive, switches the mode to CDOB over the protocol when the telemetry says the
//! simulated time reached the switch point, reads the mode back and closes the session.

use std::time::{Duration, Instant};

use host_tool::client::{Answer, Client};
use host_tool::transport::Bus;
use proto::catalogue::{by_id, id};
use proto::messages::Op;
use proto::telemetry::{Channel, ChannelMask};
use proto::{ParamId, Raw, U32Le, Value};

use super::tap::Tap;

/// How long the host waits for the next frame before it calls the node silent.
const FRAME_TIMEOUT: Duration = Duration::from_secs(2);

/// What the host does, in sample counters (the controller's step count: the sample of step
/// `k`, taken at `(k - 1) x 100 µs`, carries counter `k`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    /// Send the mode switch once a sample with this counter (or later) arrived.
    pub switch_after: u32,
    /// The last step of the run: the host stops at the last sample the decimation puts at or
    /// before it (one within `decimation` counters of it).
    pub end_at: u32,
    /// Telemetry decimation asked of the node.
    pub decimation: u32,
    /// Keep the session alive every this many counters (the documented 250 ms at the default
    /// comm timeout).
    pub keepalive: u32,
    /// ... and at least this often in wall-clock time (a paced run that falls behind real
    /// time; `None` in virtual time, where it would make the run depend on the machine).
    pub keepalive_wall: Option<Duration>,
}

/// When the next keep-alive request is due.
struct Keepalive {
    counter: u32,
    wall: Option<Instant>,
}

/// The demo's session token: fixed, so a run's printed exchanges are the same every time (a
/// real host draws it at random: `host_tool::session`).
pub const TOKEN: u32 = 0xD3E0_0001;

/// Telemetry the host asks for: displacement and status (mode, faults).
pub const CHANNELS: u32 = (1 << Channel::Displacement as u32) | (1 << Channel::Status as u32);

/// One request and its answer, as printed.
#[derive(Debug, Clone, PartialEq)]
pub struct Exchange {
    /// Newest sample counter the host had seen when it sent the request.
    pub at_counter: Option<u32>,
    /// The request.
    pub request: String,
    /// The answer.
    pub answer: String,
}

/// What the host did.
#[derive(Debug, Clone, PartialEq)]
pub struct HostRun {
    /// Every request with its answer, in order.
    pub exchanges: Vec<Exchange>,
    /// The answer to `SetMode(Cdob)`.
    pub switch_answer: Answer,
    /// Counter the host had seen when it sent the switch.
    pub switch_sent_at: u32,
    /// The mode read back after the switch.
    pub mode_read_back: Option<Value>,
}

/// Runs the host's part of the demo on `client` (whose bus is tapped for telemetry).
pub fn drive<B: Bus>(client: &mut Client<Tap<B>>, plan: &Plan) -> host_tool::Result<HostRun> {
    let mut ex = Vec::new();
    let info = client.info()?;
    ex.push(Exchange {
        at_counter: last(client),
        request: "info".into(),
        answer: format!(
            "protocol {}, schema {:08x} (matches this build), firmware {}.{}.{}",
            info.protocol_version,
            info.schema_hash.0,
            info.firmware[0],
            info.firmware[1],
            info.firmware[2]
        ),
    });
    // Every 10 kHz sample is more than any CAN bus carries: on the virtual buses the demo
    // runs on (in-process, vcan) the node is told it has no bitrate, else it would refuse
    // the stream (docs/protocol.md, "Bus load and the bus budget").
    let factory = proto::telemetry::BusBudget {
        bitrate_kbps: proto::catalogue::defaults::BUS_BITRATE,
        budget_pct: proto::catalogue::defaults::BUS_BUDGET_PCT,
    };
    let stream = proto::telemetry::Traffic {
        decimation: plan.decimation,
        channels: proto::ChannelMask(CHANNELS),
        heartbeat_ms: proto::catalogue::defaults::HEARTBEAT_MS,
    };
    if factory.check(stream).is_err() {
        set(client, &mut ex, id::BUS_BITRATE, Value::U32(0))?;
    }
    let token = U32Le(TOKEN);
    request(
        client,
        &mut ex,
        Op::OpenSession { token },
        &format!("open_session token 0x{TOKEN:08X}"),
    )?;
    set(
        client,
        &mut ex,
        id::TELEMETRY_DECIMATION,
        Value::U32(plan.decimation),
    )?;
    set(
        client,
        &mut ex,
        id::TELEMETRY_CHANNELS,
        Value::U32(CHANNELS),
    )?;
    // The telemetry's short pair counters need one step counter to be placed in time.
    let now = request(
        client,
        &mut ex,
        Op::Get {
            id: id::SAMPLE_COUNTER,
        },
        "get sample_counter",
    )?;
    if let Answer::Value { raw, .. } = now {
        client.bus_mut().log.anchor(raw, plan.decimation);
    }
    let mut next_keepalive = Keepalive {
        counter: plan.keepalive,
        wall: plan.keepalive_wall.map(|d| Instant::now() + d),
    };
    wait_for(
        client,
        plan.switch_after,
        plan,
        &mut next_keepalive,
        &mut ex,
        Until::AnyChannel,
    )?;
    let switch_sent_at = last(client).unwrap_or(0);
    let switch_answer = client.request(Op::SetMode(proto::Mode::Cdob), "mode cdob")?;
    ex.push(Exchange {
        at_counter: Some(switch_sent_at),
        request: "set_mode cdob".into(),
        answer: describe(&switch_answer),
    });
    let back = request(client, &mut ex, Op::Get { id: id::MODE }, "get mode")?;
    let mode_read_back = value_of(&back);
    let last_sample = plan.end_at.saturating_sub(plan.decimation.max(1) - 1);
    // The windows end with the last sample's displacement (it comes with its pair's second).
    wait_for(
        client,
        last_sample,
        plan,
        &mut next_keepalive,
        &mut ex,
        Until::Displacement,
    )?;
    request(client, &mut ex, Op::ReadFaults, "read_faults")?;
    request(client, &mut ex, Op::CloseSession { token }, "close_session")?;
    Ok(HostRun {
        exchanges: ex,
        switch_answer,
        switch_sent_at,
        mode_read_back,
    })
}

fn last<B: Bus>(client: &mut Client<Tap<B>>) -> Option<u32> {
    client.bus_mut().log.last_counter
}

fn request<B: Bus>(
    client: &mut Client<Tap<B>>,
    ex: &mut Vec<Exchange>,
    op: Op,
    what: &str,
) -> host_tool::Result<Answer> {
    let at_counter = last(client);
    let a = client.request(op, what)?;
    ex.push(Exchange {
        at_counter,
        request: what.to_owned(),
        answer: describe(&a),
    });
    Ok(a)
}

fn set<B: Bus>(
    client: &mut Client<Tap<B>>,
    ex: &mut Vec<Exchange>,
    key: ParamId,
    v: Value,
) -> host_tool::Result<Answer> {
    let name = by_id(key).map_or("?", |p| p.name);
    let shown = match (key, v) {
        (id::TELEMETRY_CHANNELS, Value::U32(m)) => format!("0x{m:02X} ({})", channels(m)),
        _ => show(v),
    };
    let op = Op::Set {
        id: key,
        raw: v.to_raw(),
    };
    request(client, ex, op, &format!("set {name} {shown}"))
}

/// Pulls frames (the tap logs them) until a sample with `counter` or later arrived, keeping the
/// session alive every `plan.keepalive` counters on the way.
/// What [`wait_for`] waits to have seen at the counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Until {
    /// Any channel of the sample.
    AnyChannel,
    /// The sample's displacement.
    Displacement,
}

fn wait_for<B: Bus>(
    client: &mut Client<Tap<B>>,
    counter: u32,
    plan: &Plan,
    next_keepalive: &mut Keepalive,
    ex: &mut Vec<Exchange>,
    until: Until,
) -> host_tool::Result<()> {
    loop {
        let seen = match until {
            Until::AnyChannel => last(client),
            Until::Displacement => client.bus_mut().log.last_z_counter,
        };
        if seen.is_some_and(|c| c >= counter) {
            return Ok(());
        }
        let wall_due = next_keepalive.wall.is_some_and(|t| Instant::now() >= t);
        if wall_due || seen.is_some_and(|c| c >= next_keepalive.counter) {
            next_keepalive.counter = seen.unwrap_or(0).saturating_add(plan.keepalive.max(1));
            next_keepalive.wall = plan.keepalive_wall.map(|d| Instant::now() + d);
            let token = U32Le(TOKEN);
            request(client, ex, Op::KeepAlive { token }, "keep_alive")?;
            continue;
        }
        if client
            .bus_mut()
            .recv_until(Instant::now() + FRAME_TIMEOUT)?
            .is_none()
        {
            return Err(host_tool::Error::Silent {
                node: client.node().get(),
                iface: client.bus_mut().iface().to_owned(),
                what: format!("telemetry up to sample {counter}"),
                timeout: FRAME_TIMEOUT,
                attempts: 1,
                last: "no telemetry frame arrived".into(),
            });
        }
    }
}

fn value_of(a: &Answer) -> Option<Value> {
    match *a {
        Answer::Value { id, raw } => {
            by_id(ParamId(id)).and_then(|p| Value::from_raw(p.ty, Raw::from_bits(raw)))
        }
        _ => None,
    }
}

fn show(v: Value) -> String {
    match v {
        Value::F32(x) => format!("{x}"),
        Value::U32(x) => format!("{x}"),
        Value::Bool(b) => format!("{b}"),
        Value::Enum(e) => {
            proto::Mode::from_index(u32::from(e)).map_or(format!("{e}"), |m| m.name().to_owned())
        }
    }
}

fn channels(mask: u32) -> String {
    let m = ChannelMask(mask);
    Channel::ALL
        .iter()
        .filter(|&&c| m.contains(c))
        .map(|c| c.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// An answer as a person reads it.
pub fn describe(a: &Answer) -> String {
    match a {
        Answer::Value { id, .. } => {
            let name = by_id(ParamId(*id)).map_or("?", |p| p.name);
            match value_of(a) {
                Some(v) if ParamId(*id) == id::TELEMETRY_CHANNELS => {
                    format!("{name} = 0x{:02X}", v.to_raw().bits())
                }
                Some(v) => format!("{name} = {}", show(v)),
                None => format!("{name} = (undecodable)"),
            }
        }
        Answer::Done => "done".into(),
        Answer::Faults(f) => format!(
            "faults 0x{:04X}, mode {}, node flags 0x{:02X}",
            f.faults.0,
            f.state.mode().map_or("?", |m| m.name()),
            f.state.0 & 0xFC
        ),
        Answer::Info(_) => "info".into(),
        Answer::Session { timeout_ms } => format!("session open, timeout {timeout_ms} ms"),
        Answer::Capture(s) => format!(
            "capture {:?}, {} of {} steps",
            s.state, s.recorded.0, s.length.0
        ),
        Answer::CaptureChunk { index, codes } => {
            format!("capture steps {index}..{}", *index as usize + codes.len())
        }
        Answer::Descriptor(p) => format!("descriptor {p:?}"),
        Answer::Staged(n) => format!("{n} staged"),
        Answer::Committed(c) => format!("committed, {}", c.outcome.name()),
        Answer::Audit(r) => format!("audit #{} {}", r.number.0, r.outcome.name()),
        Answer::Sysid(s) => format!(
            "sysid {:?} at {:.1} Hz",
            s.phase,
            proto::sysid::SysidStatus::f(s.freq_hz)
        ),
    }
}
