//! Decoding the node's broadcast frames and assembling telemetry samples (one per sample
//! counter, all channels side by side) for the CSV log and the monitor.

use std::time::SystemTime;

use proto::ids::{self, Kind, NodeId};
use proto::messages::{FaultEvent, Heartbeat};
use proto::telemetry::{Channel, TelemetryStatus, TelemetryValue};
use socketcan::{CanFrame, EmbeddedFrame};

use crate::transport::is_data;

/// Number of value channels (all but status).
pub const VALUE_CHANNELS: usize = Channel::Status as usize;

/// A decoded broadcast frame of one node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Broadcast {
    /// A value channel's sample.
    Value(Channel, TelemetryValue),
    /// The status channel's sample.
    Status(TelemetryStatus),
    /// Heartbeat.
    Heartbeat(Heartbeat),
    /// Fault event.
    Fault(FaultEvent),
}

impl Broadcast {
    /// The sample counter of a telemetry frame.
    pub fn counter(&self) -> Option<u32> {
        match self {
            Broadcast::Value(_, v) => Some(v.counter.0),
            Broadcast::Status(s) => Some(s.counter.0),
            _ => None,
        }
    }
}

/// Why a frame of the node's id range was not decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// Not a broadcast of this node.
    NotOurs,
    /// Ours, but the payload does not decode (wrong length or bytes).
    Undecodable,
}

/// Decodes a frame if it is a broadcast of `node`.
pub fn decode(node: NodeId, frame: &CanFrame) -> Result<Broadcast, Skip> {
    if !is_data(frame) {
        return Err(Skip::NotOurs);
    }
    let Some(addr) = ids::classify(frame.id()) else {
        return Err(Skip::NotOurs);
    };
    if addr.node != node {
        return Err(Skip::NotOurs);
    }
    let data = frame.data();
    let exact = |len: usize| {
        if data.len() == len {
            Ok(())
        } else {
            Err(Skip::Undecodable)
        }
    };
    match addr.kind {
        Kind::Telemetry(Channel::Status) => {
            exact(TelemetryStatus::LEN)?;
            postcard::from_bytes(data)
                .map(Broadcast::Status)
                .map_err(|_| Skip::Undecodable)
        }
        Kind::Telemetry(c) => {
            exact(TelemetryValue::LEN)?;
            postcard::from_bytes(data)
                .map(|v| Broadcast::Value(c, v))
                .map_err(|_| Skip::Undecodable)
        }
        Kind::Heartbeat => {
            exact(Heartbeat::LEN)?;
            postcard::from_bytes(data)
                .map(Broadcast::Heartbeat)
                .map_err(|_| Skip::Undecodable)
        }
        Kind::FaultEvent => {
            exact(FaultEvent::LEN)?;
            postcard::from_bytes(data)
                .map(Broadcast::Fault)
                .map_err(|_| Skip::Undecodable)
        }
        Kind::Request | Kind::Response => Err(Skip::NotOurs),
    }
}

/// All channels of one sample counter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The controller step counter.
    pub counter: u32,
    /// Receive time of the first frame of the sample.
    pub time: SystemTime,
    /// Values of the value channels in channel order (SI units), `None` when not received.
    pub values: [Option<f32>; VALUE_CHANNELS],
    /// Node state byte of the status channel.
    pub state: Option<u8>,
    /// Fault bits of the status channel.
    pub faults: Option<u16>,
}

impl Sample {
    fn new(counter: u32, time: SystemTime) -> Self {
        Self {
            counter,
            time,
            values: [None; VALUE_CHANNELS],
            state: None,
            faults: None,
        }
    }

    /// The channels received, as a mask.
    pub fn mask(&self) -> u32 {
        let mut m = 0;
        for (i, v) in self.values.iter().enumerate() {
            if v.is_some() {
                m |= 1 << i;
            }
        }
        if self.state.is_some() {
            m |= 1 << Channel::Status as u32;
        }
        m
    }
}

/// Collects frames into samples: a sample is complete when every expected channel arrived or a
/// frame of another counter starts the next one.
#[derive(Debug, Default)]
pub struct Assembler {
    expected: Option<u32>,
    current: Option<Sample>,
}

impl Assembler {
    /// An assembler expecting the channels of `mask` (or, when `None`, emitting a sample only
    /// when the next one starts).
    pub fn new(expected: Option<u32>) -> Self {
        Self {
            expected,
            current: None,
        }
    }

    /// Adds a telemetry frame; returns the samples it completed (zero, one or two).
    pub fn push(&mut self, b: &Broadcast, time: SystemTime) -> Vec<Sample> {
        let Some(counter) = b.counter() else {
            return Vec::new();
        };
        let mut done = Vec::new();
        if self.current.is_some_and(|s| s.counter != counter) {
            done.extend(self.current.take());
        }
        let s = self
            .current
            .get_or_insert_with(|| Sample::new(counter, time));
        match b {
            Broadcast::Value(c, v) => s.values[*c as usize] = Some(v.value),
            Broadcast::Status(st) => {
                s.state = Some(st.state.0);
                s.faults = Some(st.faults.0);
            }
            _ => {}
        }
        if self.expected.is_some_and(|m| m != 0 && s.mask() & m == m) {
            done.extend(self.current.take());
        }
        done
    }

    /// The incomplete sample at the end of a log.
    pub fn finish(&mut self) -> Option<Sample> {
        self.current.take()
    }
}

/// CSV header, generated from proto's channel names and units.
pub fn csv_header() -> Vec<String> {
    let mut h = vec![
        "host_time_s".to_owned(),
        "counter".to_owned(),
        "node_time_s".to_owned(),
    ];
    for c in Channel::ALL.iter().filter(|&&c| c != Channel::Status) {
        h.push(format!("{}_{}", c.name(), c.unit()));
    }
    h.extend(["mode".to_owned(), "state".to_owned(), "faults".to_owned()]);
    h
}

/// One CSV record of a sample (empty fields for channels not received).
pub fn csv_record(s: &Sample) -> Vec<String> {
    let t = s
        .time
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    let mut r = vec![
        format!("{}.{:06}", t.as_secs(), t.subsec_micros()),
        s.counter.to_string(),
        format!(
            "{:.4}",
            f64::from(s.counter) / f64::from(proto::telemetry::LOOP_RATE_HZ)
        ),
    ];
    // `{:e}`-free shortest round-trip text: the CSV reads back to the exact f32.
    r.extend(
        s.values
            .iter()
            .map(|v| v.map(|x| x.to_string()).unwrap_or_default()),
    );
    let state = s.state.map(proto::messages::NodeState);
    r.push(
        state
            .and_then(|st| st.mode())
            .map(|m| m.name().to_owned())
            .unwrap_or_default(),
    );
    r.push(s.state.map(|b| format!("0x{b:02X}")).unwrap_or_default());
    r.push(s.faults.map(|f| format!("0x{f:04X}")).unwrap_or_default());
    r
}
