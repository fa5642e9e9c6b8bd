//! Telemetry: channels, their packed frames, and the bus-load budget.
//!
//! A telemetry sample (one every `telemetry_decimation` control steps) is a *frame group* of
//! at most two 8-byte frames, each with its own CAN id (see [`crate::ids::telemetry_id`]):
//!
//! | frame | bytes 0 | 1-2 | 3-4 | 5-6 | 7 |
//! | --- | --- | --- | --- | --- | --- |
//! | [`Measured`] (`0xFFB0`) | `seq` | `z` | `i` | `u` | `state` |
//! | [`Estimates`] (`0xFFB1`) | `seq` | `d1` | `d2` | `d_hat` | `faults` (bits 0-7) |
//!
//! Samples are taken on the control steps whose counter the decimation divides, and `seq` is
//! that counter over the decimation, modulo 256: +1 per sample. Both frames of a sample carry
//! the same `seq`, so a receiver pairs them, counts lost samples from the steps of `seq`, and,
//! knowing the decimation and one recent step counter (the `sample_counter` parameter), puts
//! every sample at its control step.
//! Values are little-endian `i16` codes with fixed scales (the DBC's factors):
//! `z` and `i` are the 12-bit ADC codes minus mid-scale (2048), so nothing of the
//! measurement is lost; `u`, `d1`, `d2`, `d_hat` are in steps of [`VOLT_PER_LSB`] (0.1 mV),
//! saturating at ±3.2767 V (the command itself never exceeds `current_limit / k_wz`, about
//! ±1.53 V at the largest current limit). The code [`NOT_AVAILABLE`] (`0x8000`) marks a
//! channel that is not selected or a value that is not finite; `state`/`faults` are `0xFF`
//! when the status channel is not selected. A frame is sent when any of its channels is
//! selected.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::messages::NodeState;
use crate::wire::I16Le;

/// Control loop rate the telemetry is decimated from, Hz.
pub const LOOP_RATE_HZ: u32 = 10_000;

/// The code of a value that is not available (channel not selected, or not finite).
pub const NOT_AVAILABLE: i16 = i16::MIN;
/// `state` and `faults` byte when the status channel is not selected.
pub const STATUS_NOT_AVAILABLE: u8 = 0xFF;
/// ADC mid-scale: the code of `z = 0` and `i = 0`, subtracted before sending.
pub const ADC_MID_CODE: i16 = 2048;
/// Metres per displacement code: 3 V / 4096 over 2.5 V / 0.6 mm (the sensor chain of
/// `controller::units`, which checks it is the same number), exactly as a decimal.
pub const METRE_PER_LSB_F64: f64 = 1.757_812_5e-7;
/// Amperes per current code: 3 V / 4096 at 1 V/A.
pub const AMPERE_PER_LSB_F64: f64 = 7.324_218_75e-4;
/// Volts per code of `u`, `d1`, `d2`, `d_hat`.
pub const VOLT_PER_LSB_F64: f64 = 1.0e-4;
/// [`METRE_PER_LSB_F64`] in single precision (what the node and host compute with).
pub const METRE_PER_LSB: f32 = METRE_PER_LSB_F64 as f32;
/// [`AMPERE_PER_LSB_F64`] in single precision.
pub const AMPERE_PER_LSB: f32 = AMPERE_PER_LSB_F64 as f32;
/// [`VOLT_PER_LSB_F64`] in single precision.
pub const VOLT_PER_LSB: f32 = VOLT_PER_LSB_F64 as f32;

/// One telemetry channel. The discriminant is the channel's bit in [`ChannelMask`].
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

    /// The value channels (all but [`Channel::Status`]), in index order.
    pub const VALUES: [Channel; 6] = [
        Channel::Displacement,
        Channel::CoilCurrent,
        Channel::Command,
        Channel::D1,
        Channel::D2,
        Channel::DHat,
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

    /// SI units per code of a value channel, exact (the DBC's factor); 0 for the status
    /// channel.
    pub const fn per_lsb_f64(self) -> f64 {
        match self {
            Channel::Displacement => METRE_PER_LSB_F64,
            Channel::CoilCurrent => AMPERE_PER_LSB_F64,
            Channel::Command | Channel::D1 | Channel::D2 | Channel::DHat => VOLT_PER_LSB_F64,
            Channel::Status => 0.0,
        }
    }

    /// [`Channel::per_lsb_f64`] in single precision.
    pub const fn per_lsb(self) -> f32 {
        self.per_lsb_f64() as f32
    }

    /// Code subtracted before scaling a value channel's field: ADC mid-scale for `z` and `i`
    /// (their field is the ADC code minus it), 0 otherwise.
    pub const fn code_offset(self) -> i16 {
        match self {
            Channel::Displacement | Channel::CoilCurrent => ADC_MID_CODE,
            _ => 0,
        }
    }

    /// The frame that carries this channel's value (the status channel's state; its faults
    /// ride in [`TelemetryFrame::Estimates`]).
    pub const fn frame(self) -> TelemetryFrame {
        match self {
            Channel::Displacement | Channel::CoilCurrent | Channel::Command | Channel::Status => {
                TelemetryFrame::Measured
            }
            Channel::D1 | Channel::D2 | Channel::DHat => TelemetryFrame::Estimates,
        }
    }

    /// The field code of a value in this channel's unit: rounded, saturated to ±32767,
    /// [`NOT_AVAILABLE`] when not finite. Exact for `z` and `i` built from ADC codes.
    pub fn encode(self, value: f32) -> I16Le {
        if !value.is_finite() || self == Channel::Status {
            return I16Le(NOT_AVAILABLE);
        }
        let code = libm::roundf(value / self.per_lsb());
        let max = i16::MAX as f32;
        I16Le(code.clamp(-max, max) as i16)
    }

    /// The value of a field code in this channel's unit; `None` for [`NOT_AVAILABLE`].
    /// Computed in f64 with the exact scale and rounded once, so it is the f32 of what a DBC
    /// tool computes from the same bits.
    pub fn decode(self, code: I16Le) -> Option<f32> {
        (code.0 != NOT_AVAILABLE && self != Channel::Status)
            .then(|| (f64::from(code.0) * self.per_lsb_f64()) as f32)
    }
}

/// The frames of a telemetry sample. The discriminant is the frame's offset from
/// [`crate::ids::GE_TELEMETRY_BASE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum TelemetryFrame {
    /// `z`, `i`, `u` and the node state: [`Measured`].
    Measured = 0,
    /// `d1`, `d2`, `d_hat` and the fault bits: [`Estimates`].
    Estimates = 1,
}

impl TelemetryFrame {
    /// Both frames, in id order.
    pub const ALL: [TelemetryFrame; 2] = [TelemetryFrame::Measured, TelemetryFrame::Estimates];

    /// The frame with offset `i` from the base group extension.
    pub const fn from_index(i: u8) -> Option<TelemetryFrame> {
        match i {
            0 => Some(TelemetryFrame::Measured),
            1 => Some(TelemetryFrame::Estimates),
            _ => None,
        }
    }

    /// Name (the DBC message name).
    pub const fn name(self) -> &'static str {
        match self {
            TelemetryFrame::Measured => "measured",
            TelemetryFrame::Estimates => "estimates",
        }
    }

    /// The channels whose fields this frame carries (status: its state or faults part).
    pub const fn channels(self) -> ChannelMask {
        match self {
            TelemetryFrame::Measured => ChannelMask(0b100_0111),
            TelemetryFrame::Estimates => ChannelMask(0b111_1000),
        }
    }

    /// Data length of the layout, bytes (frames are sent padded to 8; they are 8 already).
    pub const fn payload_len(self) -> usize {
        match self {
            TelemetryFrame::Measured => Measured::LEN,
            TelemetryFrame::Estimates => Estimates::LEN,
        }
    }

    /// Whether a sample on `mask` sends this frame.
    pub const fn is_sent(self, mask: ChannelMask) -> bool {
        mask.0 & self.channels().0 != 0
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

/// First frame of a sample: measurements, command and node state. 8 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Measured {
    /// Sample sequence number (byte 0), the same in both frames of a sample.
    pub seq: u8,
    /// Displacement ADC code minus 2048 (bytes 1-2), [`METRE_PER_LSB`].
    pub z: I16Le,
    /// Current ADC code minus 2048 (bytes 3-4), [`AMPERE_PER_LSB`].
    pub i: I16Le,
    /// Command `u` (bytes 5-6), [`VOLT_PER_LSB`].
    pub u: I16Le,
    /// Mode and node flags (byte 7), as in the heartbeat; [`STATUS_NOT_AVAILABLE`] if the
    /// status channel is not selected.
    pub state: NodeState,
}

impl Measured {
    /// Encoded length, bytes.
    pub const LEN: usize = 8;

    /// The value of channel `c` carried here, in SI units (`None` if not carried or not
    /// available).
    pub fn value(&self, c: Channel) -> Option<f32> {
        match c {
            Channel::Displacement => c.decode(self.z),
            Channel::CoilCurrent => c.decode(self.i),
            Channel::Command => c.decode(self.u),
            _ => None,
        }
    }
}

/// Second frame of a sample: the disturbance estimates and fault bits. 8 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Schema)]
pub struct Estimates {
    /// Sample sequence number (byte 0), the same in both frames of a sample.
    pub seq: u8,
    /// DOB A estimate `d1` (bytes 1-2), [`VOLT_PER_LSB`].
    pub d1: I16Le,
    /// DOB B estimate `d2` (bytes 3-4), [`VOLT_PER_LSB`].
    pub d2: I16Le,
    /// Fused estimate `d_hat` (bytes 5-6), [`VOLT_PER_LSB`].
    pub d_hat: I16Le,
    /// Controller fault bits 0-7 (byte 7; every defined fault fits, checked by the
    /// controller); [`STATUS_NOT_AVAILABLE`] if the status channel is not selected.
    pub faults: u8,
}

impl Estimates {
    /// Encoded length, bytes.
    pub const LEN: usize = 8;

    /// The value of channel `c` carried here, in SI units (`None` if not carried or not
    /// available).
    pub fn value(&self, c: Channel) -> Option<f32> {
        match c {
            Channel::D1 => c.decode(self.d1),
            Channel::D2 => c.decode(self.d2),
            Channel::DHat => c.decode(self.d_hat),
            _ => None,
        }
    }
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
/// plus a heartbeat every `heartbeat_ms` (0 = none). Every frame counts as sent: 8 bytes, as
/// the node pads them.
pub fn bus_load(decimation: u32, mask: ChannelMask, heartbeat_ms: u32) -> BusLoad {
    let rate = LOOP_RATE_HZ as f32 / decimation.max(1) as f32;
    let (mut frames, mut nominal, mut worst) = (0.0f32, 0.0f32, 0.0f32);
    for f in TelemetryFrame::ALL.into_iter().filter(|f| f.is_sent(mask)) {
        let (n, w) = frame_bits(true, crate::frame::PADDED_LEN.max(f.payload_len()));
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
        // 1 kHz, displacement only, no heartbeat: one 8-byte frame per sample, 131..160 bits.
        let b = bus_load(10, ChannelMask(1), 0);
        assert_eq!(b.frames_per_s, 1000.0);
        assert_eq!(b.bits_per_s_nominal, 131_000.0);
        assert_eq!(b.bits_per_s_worst, 160_000.0);
        assert_eq!(b.load(500_000), (0.262, 0.32));
        // Every channel: two frames per sample. Heartbeat adds 10 frames/s at 100 ms.
        let b = bus_load(100, ChannelMask::ALL, 100);
        assert!((b.frames_per_s - 210.0).abs() < 1e-3, "{}", b.frames_per_s);
        assert_eq!(b.bits_per_s_worst, 210.0 * 160.0);
        // Estimates alone are one frame too.
        assert_eq!(bus_load(100, ChannelMask(0b11_1000), 0).frames_per_s, 100.0);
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

    #[test]
    fn every_channel_is_carried_by_its_frame() {
        for c in Channel::ALL {
            assert!(c.frame().channels().contains(c), "{c:?}");
        }
        let both = TelemetryFrame::Measured.channels().0 | TelemetryFrame::Estimates.channels().0;
        assert_eq!(both, ChannelMask::ALL.0);
        // Only the status channel is in both (state in one, faults in the other).
        let common = TelemetryFrame::Measured.channels().0 & TelemetryFrame::Estimates.channels().0;
        assert_eq!(common, 1 << Channel::Status as u32);
    }

    #[test]
    fn codes_scale_saturate_and_mark_missing_values() {
        // z and i: every ADC code survives the round trip exactly.
        for c in [Channel::Displacement, Channel::CoilCurrent] {
            for code in 0..4096i16 {
                let si = (f64::from(code - ADC_MID_CODE) * c.per_lsb_f64()) as f32;
                assert_eq!(c.encode(si).0, code - ADC_MID_CODE, "{c:?} {code}");
                assert_eq!(c.decode(c.encode(si)), Some(si));
            }
        }
        let u = Channel::Command;
        assert_eq!(u.encode(1.234_56).0, 12_346);
        assert_eq!(u.encode(-0.000_04).0, 0);
        assert_eq!(u.encode(5.0).0, i16::MAX);
        assert_eq!(u.encode(-5.0).0, -i16::MAX);
        assert_eq!(u.encode(f32::NAN).0, NOT_AVAILABLE);
        assert_eq!(u.encode(f32::INFINITY).0, NOT_AVAILABLE);
        assert_eq!(u.decode(I16Le(NOT_AVAILABLE)), None);
        assert_eq!(u.decode(I16Le(-10_000)), Some(-1.0));
    }
}
