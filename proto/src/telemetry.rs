//! Telemetry channels, their fixed frame layouts, and the bus-load budget.
//!
//! Each channel is its own CAN id (see [`crate::ids::telemetry_id`]) carrying one sample:
//! a 32-bit sample counter (the controller's step counter, so channels of one step share it)
//! and the value. Layouts are fixed: f32 and little-endian fixed-width integers.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::messages::NodeState;
use crate::wire::{U16Le, U32Le};

/// Control loop rate the telemetry is decimated from, Hz.
pub const LOOP_RATE_HZ: u32 = 10_000;

/// One telemetry channel. The discriminant is the channel's bit in [`ChannelMask`] and its
/// offset from [`crate::ids::GE_TELEMETRY_BASE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
#[repr(u8)]
pub enum Channel {
    /// Rotor displacement `z`, metres.
    Displacement = 0,
    /// Coil current `i`, amperes.
    CoilCurrent = 1,
    /// Control command `u` (amplifier reference), volts.
    Command = 2,
    /// DOB A (current channel) disturbance estimate `d1`, volts at the amplifier input.
    D1 = 3,
    /// DOB B (displacement channel) disturbance estimate `d2`, volts.
    D2 = 4,
    /// Fused disturbance estimate `d_hat = g_ob d1 + (1 - g_ob) d2`, volts.
    DHat = 5,
    /// Mode, node state and controller faults.
    Status = 6,
}

impl Channel {
    /// Every channel, in index order.
    pub const ALL: [Channel; 7] = [
        Channel::Displacement,
        Channel::CoilCurrent,
        Channel::Command,
        Channel::D1,
        Channel::D2,
        Channel::DHat,
        Channel::Status,
    ];

    /// The channel with index `i`.
    pub const fn from_index(i: u8) -> Option<Channel> {
        if (i as usize) < Self::ALL.len() {
            Some(Self::ALL[i as usize])
        } else {
            None
        }
    }

    /// Short name (used in CSV headers and the DBC).
    pub const fn name(self) -> &'static str {
        match self {
            Channel::Displacement => "z",
            Channel::CoilCurrent => "i",
            Channel::Command => "u",
            Channel::D1 => "d1",
            Channel::D2 => "d2",
            Channel::DHat => "d_hat",
            Channel::Status => "status",
        }
    }

    /// SI unit of the value (empty for the status channel).
    pub const fn unit(self) -> &'static str {
        match self {
            Channel::Displacement => "m",
            Channel::CoilCurrent => "A",
            Channel::Command | Channel::D1 | Channel::D2 | Channel::DHat => "V",
            Channel::Status => "",
        }
    }

    /// Payload length of this channel's frame, bytes.
    pub const fn payload_len(self) -> usize {
        match self {
            Channel::Status => TelemetryStatus::LEN,
            _ => TelemetryValue::LEN,
        }
    }
}

/// A set of telemetry channels (bit `c` = [`Channel`] `c`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ChannelMask(pub u32);

impl ChannelMask {
    /// Every channel.
    pub const ALL: ChannelMask = ChannelMask((1 << Channel::ALL.len()) - 1);

    /// Whether `c` is selected.
    pub const fn contains(self, c: Channel) -> bool {
        self.0 & (1 << c as u32) != 0
    }

    /// The selected channels, in index order.
    pub fn iter(self) -> impl Iterator<Item = Channel> {
        Channel::ALL.into_iter().filter(move |&c| self.contains(c))
    }

    /// Number of selected channels.
    pub const fn count(self) -> u32 {
        (self.0 & Self::ALL.0).count_ones()
    }
}

/// Frame of a value channel (everything but [`Channel::Status`]): 8 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Schema)]
pub struct TelemetryValue {
    /// Controller step counter of the sample (bytes 0-3, LE).
    pub counter: U32Le,
    /// Value in the channel's SI unit (bytes 4-7, IEEE 754 binary32 LE).
    pub value: f32,
}

impl TelemetryValue {
    /// Encoded length, bytes.
    pub const LEN: usize = 8;
}

/// Frame of the status channel: 7 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct TelemetryStatus {
    /// Controller step counter of the sample (bytes 0-3, LE).
    pub counter: U32Le,
    /// Mode and node flags (byte 4).
    pub state: NodeState,
    /// Controller fault bits (bytes 5-6, LE).
    pub faults: U16Le,
}

impl TelemetryStatus {
    /// Encoded length, bytes.
    pub const LEN: usize = 7;
}

/// Bits on the wire of one classic CAN data frame: `(nominal, worst case with bit stuffing)`.
///
/// Nominal counts SOF, arbitration, control, data, CRC, delimiters, ACK, EOF and the 3-bit
/// intermission. Stuff bits can occur in SOF..CRC, at most one per 4 bits after the first.
/// A standard 8-byte frame is 111 / 135 bits; an extended (29-bit) 8-byte frame, which this
/// protocol uses, is 131 / 160 bits.
pub const fn frame_bits(extended: bool, data_len: usize) -> (u32, u32) {
    let data = 8 * data_len as u32;
    let stuffable = if extended { 54 } else { 34 } + data;
    let nominal = stuffable + 13;
    (nominal, nominal + (stuffable - 1) / 4)
}

/// The bus budget of a telemetry configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusLoad {
    /// Telemetry samples per second (per channel).
    pub sample_rate_hz: f32,
    /// Frames per second, telemetry and heartbeat.
    pub frames_per_s: f32,
    /// Bits per second without stuff bits.
    pub bits_per_s_nominal: f32,
    /// Bits per second with worst-case stuffing.
    pub bits_per_s_worst: f32,
}

impl BusLoad {
    /// Fraction of a bus of `bitrate` bit/s (nominal, worst case). Above 1.0 it cannot fit.
    pub fn load(&self, bitrate: u32) -> (f32, f32) {
        (
            self.bits_per_s_nominal / bitrate as f32,
            self.bits_per_s_worst / bitrate as f32,
        )
    }
}

/// Bus load of telemetry at `decimation` (one sample per `decimation` loop steps) on `mask`,
/// plus a heartbeat every `heartbeat_ms` (0 = none).
pub fn bus_load(decimation: u32, mask: ChannelMask, heartbeat_ms: u32) -> BusLoad {
    let rate = LOOP_RATE_HZ as f32 / decimation.max(1) as f32;
    let (mut frames, mut nominal, mut worst) = (0.0f32, 0.0f32, 0.0f32);
    for c in mask.iter() {
        let (n, w) = frame_bits(true, c.payload_len());
        frames += rate;
        nominal += rate * n as f32;
        worst += rate * w as f32;
    }
    if heartbeat_ms > 0 {
        let hb_rate = 1000.0 / heartbeat_ms as f32;
        let (n, w) = frame_bits(true, crate::messages::Heartbeat::LEN);
        frames += hb_rate;
        nominal += hb_rate * n as f32;
        worst += hb_rate * w as f32;
    }
    BusLoad {
        sample_rate_hz: if mask.count() > 0 { rate } else { 0.0 },
        frames_per_s: frames,
        bits_per_s_nominal: nominal,
        bits_per_s_worst: worst,
    }
}

/// The smallest decimation whose worst-case load for `mask` stays within `max_load`
/// (fraction, e.g. 0.8) of `bitrate`; `None` if even decimation 10 000 (1 Hz) does not fit.
pub fn min_decimation(
    mask: ChannelMask,
    heartbeat_ms: u32,
    bitrate: u32,
    max_load: f32,
) -> Option<u32> {
    (1..=LOOP_RATE_HZ).find(|&d| bus_load(d, mask, heartbeat_ms).load(bitrate).1 <= max_load)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_bit_counts() {
        assert_eq!(frame_bits(false, 8), (111, 135));
        assert_eq!(frame_bits(true, 8), (131, 160));
        assert_eq!(frame_bits(false, 0), (47, 55));
        assert_eq!(frame_bits(true, 7), (123, 150));
    }

    #[test]
    fn bus_load_figures() {
        // 1 kHz, displacement only, no heartbeat: 1000 frames/s of 131..160 bits.
        let b = bus_load(10, ChannelMask(1), 0);
        assert_eq!(b.frames_per_s, 1000.0);
        assert_eq!(b.bits_per_s_nominal, 131_000.0);
        assert_eq!(b.bits_per_s_worst, 160_000.0);
        assert_eq!(b.load(500_000), (0.262, 0.32));
        // Heartbeat adds 10 frames/s at 100 ms.
        let b = bus_load(10, ChannelMask(1), 100);
        assert!((b.frames_per_s - 1010.0).abs() < 1e-3);
    }

    #[test]
    fn min_decimation_fits() {
        let d = min_decimation(ChannelMask::ALL, 100, 1_000_000, 0.8).unwrap();
        assert!(bus_load(d, ChannelMask::ALL, 100).load(1_000_000).1 <= 0.8);
        assert!(bus_load(d - 1, ChannelMask::ALL, 100).load(1_000_000).1 > 0.8);
    }

    #[test]
    fn mask() {
        let m = ChannelMask(0b100_0101);
        assert_eq!(m.count(), 3);
        let v: Vec<_> = m.iter().collect();
        assert_eq!(
            v,
            [Channel::Displacement, Channel::Command, Channel::Status]
        );
        assert_eq!(ChannelMask::ALL.0, 0x7F);
    }
}
