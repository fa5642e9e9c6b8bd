//! Decoding the node's broadcast frames and assembling telemetry samples (two per pair of
//! frames, all channels side by side, at their control step) for the CSV log and the demo.

use std::time::SystemTime;

pub use proto::codec::Broadcast;
use proto::codec::{self, DecodeError};
use proto::ids::Kind;
use proto::ids::NodeId;
use proto::telemetry::{Channel, ChannelMask, Slot, TelemetryFrame};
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

/// Puts telemetry samples at their control step from their frames' pair counters. The node
/// numbers samples `n = step / decimation` and sends samples `2p` and `2p + 1` as pair `p`,
/// each frame carrying `p`'s low bits (8 in the estimates frames, 4 in `measured`): from an
/// anchor (a step counter the node reported recently, its `sample_counter`), each frame's
/// pair is the one with those low bits nearest the last pair placed, and its samples are at
/// steps `(2p + slot) decimation`. Exact across losses of fewer than 128 pairs in a row (8
/// when only `measured` frames arrive). Without an anchor (listen-only) it counts samples
/// instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepClock {
    decimation: u32,
    last_pair: Option<u32>,
    anchored: bool,
}

impl StepClock {
    /// A clock for a node sampling every `decimation` steps that was at step `anchor`
    /// recently.
    pub fn anchored(anchor: u32, decimation: u32) -> Self {
        let decimation = decimation.max(1);
        Self {
            decimation,
            last_pair: Some(anchor / decimation / 2),
            anchored: true,
        }
    }

    /// A clock that counts samples from the first pair seen.
    pub fn counting() -> Self {
        Self {
            decimation: 1,
            last_pair: None,
            anchored: false,
        }
    }

    /// Whether steps are control steps (anchored), not sample numbers.
    pub fn is_anchored(&self) -> bool {
        self.anchored
    }

    /// The pair whose low `bits` bits are `counter`, nearest the last pair placed (the first
    /// one, unanchored, is `counter` itself).
    pub fn pair_of(&mut self, counter: u8, bits: u32) -> u32 {
        let modulus = 1i64 << bits.clamp(1, 8);
        let counter = i64::from(counter) % modulus;
        let pair = match self.last_pair {
            None => counter,
            Some(last) => {
                let last = i64::from(last);
                // The step from `last` to `counter` mod 2^bits, in -2^(bits-1)..2^(bits-1).
                let mut delta = (counter - last).rem_euclid(modulus);
                if delta >= modulus / 2 {
                    delta -= modulus;
                }
                (last + delta).max(0)
            }
        };
        let pair = pair.min(i64::from(u32::MAX)) as u32;
        self.last_pair = Some(pair);
        pair
    }

    /// The step (or sample number) of the sample in `slot` of pair `pair`.
    pub fn step_of(&self, pair: u32, slot: Slot) -> u32 {
        let n = u64::from(pair) * 2 + slot as u64;
        (n * u64::from(self.decimation)).min(u64::from(u32::MAX)) as u32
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

/// The pair being assembled: its samples and which of its frames arrived.
#[derive(Debug, Clone, Copy)]
struct OpenPair {
    number: u32,
    frames: u8,
    samples: [Option<Sample>; 2],
}

impl OpenPair {
    fn into_samples(self) -> impl Iterator<Item = Sample> {
        self.samples.into_iter().flatten()
    }
}

/// Collects frames into samples: a pair's samples are complete when every frame the channel
/// mask sends arrived, or when a frame of another pair starts the next one (a lost frame
/// leaves its fields empty).
#[derive(Debug)]
pub struct Assembler {
    expected: Option<u32>,
    clock: StepClock,
    open: Option<OpenPair>,
}

impl Assembler {
    /// An assembler expecting the channels of `mask` (or, when `None`, emitting a pair only
    /// when the next one starts), placing samples with `clock`.
    pub fn new(expected: Option<u32>, clock: StepClock) -> Self {
        Self {
            expected,
            clock,
            open: None,
        }
    }

    /// Adds a telemetry frame; returns the samples it completed (up to four: the last pair's
    /// and this one's).
    pub fn push(&mut self, b: &Broadcast, time: SystemTime) -> Vec<Sample> {
        let (Some((counter, bits)), Kind::Telemetry(frame)) = (b.pair_counter(), b.kind()) else {
            return Vec::new();
        };
        let number = self.clock.pair_of(counter, bits);
        let mut done = Vec::new();
        if let Some(open) = self.open.take_if(|p| p.number != number) {
            done.extend(open.into_samples());
        }
        let clock = self.clock;
        let open = self.open.get_or_insert(OpenPair {
            number,
            frames: 0,
            samples: [None; 2],
        });
        open.frames |= 1 << frame as u8;
        for part in b.parts().into_iter().flatten() {
            let s = open.samples[part.slot as usize].get_or_insert_with(|| Sample {
                anchored: clock.is_anchored(),
                ..Sample::new(clock.step_of(number, part.slot), time)
            });
            for (k, v) in part.values.iter().enumerate() {
                if v.is_some() {
                    s.values[k] = *v;
                }
            }
            if let Some(st) = part.state {
                s.state = Some(st.0);
            }
            if let Some(f) = part.faults {
                s.faults = Some(u16::from(f));
            }
        }
        let frames = open.frames;
        let all_sent = self.expected.filter(|&m| m != 0).is_some_and(|m| {
            TelemetryFrame::ALL
                .iter()
                .filter(|f| f.is_sent(ChannelMask(m)))
                .all(|&f| frames & (1 << f as u8) != 0)
        });
        if all_sent {
            done.extend(self.finish());
        }
        done
    }

    /// The incomplete samples at the end of a log.
    pub fn finish(&mut self) -> Vec<Sample> {
        self.open
            .take()
            .into_iter()
            .flat_map(OpenPair::into_samples)
            .collect()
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
mod tests;
