//! Decoding the node's broadcast frames and assembling telemetry samples (one per sample
//! counter, all channels side by side) for the CSV log and the monitor.

use std::time::SystemTime;

pub use proto::codec::Broadcast;
use proto::codec::{self, DecodeError};
use proto::ids::NodeId;
use proto::telemetry::Channel;
use socketcan::{CanFrame, EmbeddedFrame};

use crate::transport::is_data;

/// Number of value channels (all but status).
pub const VALUE_CHANNELS: usize = Channel::VALUES.len();

/// Why a frame of the node's id range was not decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// Not a broadcast of this node.
    NotOurs,
    /// Ours, but the payload does not decode (too short or bad bytes).
    Undecodable,
}

/// Decodes a frame if it is a broadcast of `node`, with proto's decoder (padded frames
/// accepted).
pub fn decode(node: NodeId, frame: &CanFrame) -> Result<Broadcast, Skip> {
    if !is_data(frame) {
        return Err(Skip::NotOurs);
    }
    match codec::decode_broadcast(frame) {
        Ok((n, b)) if n == node => Ok(b),
        Ok(_) | Err(DecodeError::ForeignId | DecodeError::WrongKind) => Err(Skip::NotOurs),
        Err(_) => match proto::ids::classify(EmbeddedFrame::id(frame)) {
            Some(a) if a.node == node => Err(Skip::Undecodable),
            _ => Err(Skip::NotOurs),
        },
    }
}

/// Puts telemetry samples at their control step from their one-byte `seq`, which the node
/// sets to `(step / decimation) mod 256`: from an anchor (a step counter the node reported
/// recently, its `sample_counter`), each sample is the step whose `seq` it is nearest to the
/// previous sample. Without an anchor (listen-only) it counts samples instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepClock {
    decimation: u32,
    last: Option<u32>,
    anchored: bool,
}

impl StepClock {
    /// A clock for a node sampling every `decimation` steps that was at step `anchor`
    /// recently.
    pub fn anchored(anchor: u32, decimation: u32) -> Self {
        Self {
            decimation: decimation.max(1),
            last: Some(anchor),
            anchored: true,
        }
    }

    /// A clock that counts samples from the first `seq` seen.
    pub fn counting() -> Self {
        Self {
            decimation: 1,
            last: None,
            anchored: false,
        }
    }

    /// Whether steps are control steps (anchored), not sample numbers.
    pub fn is_anchored(&self) -> bool {
        self.anchored
    }

    /// The step (or sample number) of the sample numbered `seq`.
    pub fn step_of(&mut self, seq: u8) -> u32 {
        let d = i64::from(self.decimation);
        let step = match self.last {
            None => i64::from(seq) * d,
            Some(last) => {
                let last = i64::from(last) / d;
                // The sample number with these low 8 bits nearest to the last one.
                let delta = i64::from(seq.wrapping_sub(last as u8) as i8);
                (last + delta).max(0) * d
            }
        };
        let step = step.min(i64::from(u32::MAX)) as u32;
        self.last = Some(step);
        step
    }
}

/// All channels of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The control step of the sample (the node's step counter) when the [`StepClock`] is
    /// anchored; otherwise the sample number counted from the first one seen.
    pub counter: u32,
    /// Whether `counter` is the node's step counter.
    pub anchored: bool,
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
            anchored: false,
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

/// Collects frames into samples: a sample is complete when every expected frame arrived or a
/// frame of another `seq` starts the next one.
#[derive(Debug, Default)]
pub struct Assembler {
    expected: Option<u32>,
    clock: Option<StepClock>,
    current: Option<Sample>,
}

impl Assembler {
    /// An assembler expecting the channels of `mask` (or, when `None`, emitting a sample only
    /// when the next one starts), placing samples with `clock`.
    pub fn new(expected: Option<u32>, clock: StepClock) -> Self {
        Self {
            expected,
            clock: Some(clock),
            current: None,
        }
    }

    /// Adds a telemetry frame; returns the samples it completed (zero, one or two).
    pub fn push(&mut self, b: &Broadcast, time: SystemTime) -> Vec<Sample> {
        let Some(seq) = b.seq() else {
            return Vec::new();
        };
        let clock = self.clock.get_or_insert_with(StepClock::counting);
        let anchored = clock.is_anchored();
        let counter = clock.step_of(seq);
        let mut done = Vec::new();
        if self.current.is_some_and(|s| s.counter != counter) {
            done.extend(self.current.take());
        }
        let s = self.current.get_or_insert_with(|| Sample {
            anchored,
            ..Sample::new(counter, time)
        });
        for (k, c) in Channel::VALUES.into_iter().enumerate() {
            let v = b.value(c);
            if v.is_some() {
                s.values[k] = v;
            }
        }
        match b {
            Broadcast::Measured(m) if m.state.0 != proto::telemetry::STATUS_NOT_AVAILABLE => {
                s.state = Some(m.state.0);
            }
            Broadcast::Estimates(e) if e.faults != proto::telemetry::STATUS_NOT_AVAILABLE => {
                s.faults = Some(u16::from(e.faults));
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
    for c in Channel::VALUES {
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
        if s.anchored {
            format!(
                "{:.4}",
                f64::from(s.counter) / f64::from(proto::telemetry::LOOP_RATE_HZ)
            )
        } else {
            String::new()
        },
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

#[cfg(test)]
mod tests {
    use super::*;

    /// From an anchor a little behind or ahead, every sample lands on its step, across the
    /// wrap of `seq` and over losses of fewer than 128 samples in a row.
    #[test]
    fn step_clock_places_samples_across_wraps_and_losses() {
        let d = 7;
        let steps: Vec<u32> = (1000..3000u32)
            .map(|k| k * d)
            .filter(|k| k % 11 != 3)
            .collect();
        for anchor in [steps[0] - 50 * d, steps[0], steps[0] + 60 * d] {
            let mut clock = StepClock::anchored(anchor, d);
            let mut skip = 0;
            for &k in &steps {
                skip += 1;
                if (300..400).contains(&skip) {
                    continue; // 100 frames lost in a row (110 sample numbers with the others)
                }
                assert_eq!(clock.step_of((k / d) as u8), k, "anchor {anchor}");
            }
        }
        let mut counting = StepClock::counting();
        assert!(!counting.is_anchored());
        assert_eq!(counting.step_of(250), 250);
        assert_eq!(counting.step_of(3), 259);
    }
}
