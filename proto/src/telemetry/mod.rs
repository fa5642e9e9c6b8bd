//! Telemetry: channels, their packed frames, and the bus-load budget.
//!
//! Samples are taken on the control steps whose counter `k` the decimation `N`
//! (`telemetry_decimation`) divides; sample number `n = k / N`. Two consecutive samples,
//! `n = 2p` (the *first*) and `2p + 1` (the *second*), form **pair** `p` and travel in three
//! 8-byte frames, each with its own CAN id ([`crate::ids::telemetry_id`]):
//!
//! | frame | carries | sent |
//! | --- | --- | --- |
//! | [`TelemetryFrame::Measured`] (`0xFFB0`) | `z`, `i` and the fault bits of both samples | with the second sample |
//! | [`TelemetryFrame::First`] (`0xFFB1`) | `u`, `d1`, `d2`, `d_hat` and the node state of the first | with the first sample |
//! | [`TelemetryFrame::Second`] (`0xFFB2`) | the same of the second | with the second sample |
//!
//! Every frame starts with the pair number `p` (8 bits in the estimates frames, its low 4 bits
//! in `measured`): a receiver pairs the frames of a pair by it, counts lost frames from its
//! steps, and, knowing `N` and one recent step counter (the `sample_counter` parameter), puts
//! every sample at its step `k = (2p + slot) N`. Every field sits at a fixed bit position
//! ([`layout`]), so a DBC describes each frame on its own.
//!
//! Values are 12-bit signed codes with fixed scales (the DBC's factors): `z` and `i` are the
//! 12-bit ADC codes minus mid-scale (2048), so nothing of the measurement is lost but the
//! bottom rail code (ADC code 0, beyond the protective bearing and the current limit, sent as
//! code 1); `u`, `d1`, `d2`, `d_hat` are in steps of [`VOLT_PER_LSB`] (1 mV), saturating at
//! ±2.047 V ([`CODE_MAX`]: "at least this much"). The command never gets there (it is limited
//! to `current_limit / k_wz`, at most ±1.53 V); in the paper's scenarios and lift-offs the
//! estimates stay within ±0.8 V (`vcan-sim --example telemetry_span` measures it).
//! [`NOT_AVAILABLE`] (-2048) marks a channel that is not selected (or a value that is not
//! finite, or a sample that was not taken); [`STATE_NOT_AVAILABLE`] and
//! [`FAULTS_NOT_AVAILABLE`] do so for the status channel. A frame is sent when any of its
//! channels is selected.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

pub mod budget;
pub mod bus_load;
pub mod layout;

pub use budget::{BudgetRefusal, BusBudget, Traffic, worst_case_permille};
pub use bus_load::{BusLoad, bus_load, frame_bits, min_decimation};
pub use layout::{Estimates, Field, FieldKind, Measured, SamplePart, Slot};

/// Control loop rate the telemetry is decimated from, Hz.
pub const LOOP_RATE_HZ: u32 = 10_000;

/// Width of a value code, bits (two's complement).
pub const CODE_BITS: u32 = 12;
/// The code of a value that is not available (channel not selected, not finite, or no sample).
pub const NOT_AVAILABLE: i16 = -(1 << (CODE_BITS - 1));
/// The largest code; its negative is the smallest. A value beyond saturates there.
pub const CODE_MAX: i16 = (1 << (CODE_BITS - 1)) - 1;
/// `state` byte when the status channel is not selected (mode code 3 is no mode).
pub const STATE_NOT_AVAILABLE: u8 = 0xFF;
/// Width of a fault field of the `measured` frame, bits (fault bits 0-5).
pub const FAULT_BITS: u32 = 6;
/// Fault field when the status channel is not selected or the sample was not taken: all six
/// bits (so six faults latched at once read as "not available" here; the heartbeat and the
/// fault events carry every bit).
pub const FAULTS_NOT_AVAILABLE: u8 = (1 << FAULT_BITS) - 1;
/// ADC mid-scale: the code of `z = 0` and `i = 0`, subtracted before sending.
pub const ADC_MID_CODE: i16 = 2048;
/// Metres per displacement code: 3 V / 4096 over 2.5 V / 0.6 mm (the sensor chain of
/// `controller::units`, which checks it is the same number), exactly as a decimal.
pub const METRE_PER_LSB_F64: f64 = 1.757_812_5e-7;
/// Amperes per current code: 3 V / 4096 at 1 V/A.
pub const AMPERE_PER_LSB_F64: f64 = 7.324_218_75e-4;
/// Volts per code of `u`, `d1`, `d2`, `d_hat`: 1 mV, about one current code's worth of
/// amplifier current (`k_wz` is about 0.98 A/V), over ±2.047 V.
pub const VOLT_PER_LSB_F64: f64 = 1.0e-3;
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

    /// The channel named `name` (as [`Channel::name`] gives it, any case).
    pub fn from_name(name: &str) -> Option<Channel> {
        Self::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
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

    /// The field code of a value in this channel's unit: rounded, saturated to
    /// ±[`CODE_MAX`], [`NOT_AVAILABLE`] when not finite. Exact for `z` and `i` built from ADC
    /// codes 1..=4095 (code 0 saturates to code 1).
    pub fn encode(self, value: f32) -> i16 {
        if !value.is_finite() || self == Channel::Status {
            return NOT_AVAILABLE;
        }
        let code = libm::roundf(value / self.per_lsb());
        let max = CODE_MAX as f32;
        code.clamp(-max, max) as i16
    }

    /// The value of a field code in this channel's unit; `None` for [`NOT_AVAILABLE`].
    /// Computed in f64 with the exact scale and rounded once, so it is the f32 of what a DBC
    /// tool computes from the same bits.
    pub fn decode(self, code: i16) -> Option<f32> {
        (code != NOT_AVAILABLE && self != Channel::Status)
            .then(|| (f64::from(code) * self.per_lsb_f64()) as f32)
    }

    /// Whether `code` is a saturated one (the value was at least this large).
    pub const fn is_saturated(code: i16) -> bool {
        code == CODE_MAX || code == -CODE_MAX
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

    /// The mask of a comma-separated list of channel names (`z,i,d_hat`; spaces around a
    /// name are ignored, `none` is the empty mask); `Err` carries the first name that is no
    /// channel.
    pub fn from_names(text: &str) -> Result<ChannelMask, &str> {
        if text.trim().eq_ignore_ascii_case("none") {
            return Ok(ChannelMask(0));
        }
        text.split(',')
            .map(str::trim)
            .try_fold(ChannelMask(0), |m, name| {
                Channel::from_name(name)
                    .map(|c| ChannelMask(m.0 | 1 << c as u32))
                    .ok_or(name)
            })
    }
}

/// The frames of a sample pair. The discriminant is the frame's offset from
/// [`crate::ids::GE_TELEMETRY_BASE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum TelemetryFrame {
    /// `z`, `i` and the fault bits of both samples: [`Measured`].
    Measured = 0,
    /// `u`, `d1`, `d2`, `d_hat` and the node state of the first sample: [`Estimates`].
    First = 1,
    /// The same of the second sample: [`Estimates`].
    Second = 2,
}

impl TelemetryFrame {
    /// Every frame, in id order.
    pub const ALL: [TelemetryFrame; 3] = [
        TelemetryFrame::Measured,
        TelemetryFrame::First,
        TelemetryFrame::Second,
    ];

    /// The frame with offset `i` from the base group extension.
    pub const fn from_index(i: u8) -> Option<TelemetryFrame> {
        match i {
            0 => Some(TelemetryFrame::Measured),
            1 => Some(TelemetryFrame::First),
            2 => Some(TelemetryFrame::Second),
            _ => None,
        }
    }

    /// Name (the DBC message name).
    pub const fn name(self) -> &'static str {
        match self {
            TelemetryFrame::Measured => "measured",
            TelemetryFrame::First => "estimates_first",
            TelemetryFrame::Second => "estimates_second",
        }
    }

    /// The channels whose fields this frame carries (status: its faults or state part).
    pub const fn channels(self) -> ChannelMask {
        match self {
            TelemetryFrame::Measured => ChannelMask(0b100_0011),
            TelemetryFrame::First | TelemetryFrame::Second => ChannelMask(0b111_1100),
        }
    }

    /// The fields of this frame, in bit order.
    pub const fn fields(self) -> &'static [Field] {
        match self {
            TelemetryFrame::Measured => &layout::MEASURED,
            TelemetryFrame::First | TelemetryFrame::Second => &layout::ESTIMATES,
        }
    }

    /// Width of the frame's pair counter, bits (it is the pair number's low bits).
    pub const fn counter_bits(self) -> u32 {
        self.fields()[0].bits as u32
    }

    /// Data length of the layout, bytes (every frame is 8).
    pub const fn payload_len(self) -> usize {
        layout::LEN
    }

    /// Whether a sample pair on `mask` sends this frame.
    pub const fn is_sent(self, mask: ChannelMask) -> bool {
        mask.0 & self.channels().0 != 0
    }

    /// The slot of the sample this estimates frame carries (`None` for `measured`).
    pub const fn slot(self) -> Option<Slot> {
        match self {
            TelemetryFrame::Measured => None,
            TelemetryFrame::First => Some(Slot::First),
            TelemetryFrame::Second => Some(Slot::Second),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn channel_masks_from_names() {
        use super::ChannelMask;
        assert_eq!(
            ChannelMask::from_names("z,i,d_hat"),
            Ok(ChannelMask(0b10_0011))
        );
        assert_eq!(
            ChannelMask::from_names(" Z , status"),
            Ok(ChannelMask(0b100_0001))
        );
        let all = "z,i,u,d1,d2,d_hat,status";
        assert_eq!(ChannelMask::from_names(all), Ok(ChannelMask::ALL));
        assert_eq!(ChannelMask::from_names("none"), Ok(ChannelMask(0)));
        assert_eq!(ChannelMask::from_names("z,dhat"), Err("dhat"));
        assert_eq!(ChannelMask::from_names(""), Err(""));
    }

    use super::*;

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
    fn every_channel_is_carried_and_status_by_every_frame() {
        let mut all = 0;
        for f in TelemetryFrame::ALL {
            all |= f.channels().0;
            assert!(f.channels().contains(Channel::Status), "{f:?}");
        }
        assert_eq!(all, ChannelMask::ALL.0);
        // The fields say the same as `channels`.
        for f in TelemetryFrame::ALL {
            let mut m = 0;
            for field in f.fields() {
                m |= match field.kind {
                    FieldKind::Counter => 0,
                    FieldKind::Value(c, _) => 1 << c as u32,
                    FieldKind::State | FieldKind::Faults(_) => 1 << Channel::Status as u32,
                };
            }
            assert_eq!(m, f.channels().0, "{f:?}");
        }
    }

    #[test]
    fn codes_scale_saturate_and_mark_missing_values() {
        // z and i: every ADC code but the bottom rail survives the round trip exactly.
        for c in [Channel::Displacement, Channel::CoilCurrent] {
            for code in 1..4096i16 {
                let si = (f64::from(code - ADC_MID_CODE) * c.per_lsb_f64()) as f32;
                assert_eq!(c.encode(si), code - ADC_MID_CODE, "{c:?} {code}");
                assert_eq!(c.decode(c.encode(si)), Some(si));
            }
            let rail = (f64::from(-ADC_MID_CODE) * c.per_lsb_f64()) as f32;
            assert_eq!(
                c.encode(rail),
                -CODE_MAX,
                "ADC code 0 is not 'not available'"
            );
        }
        let u = Channel::Command;
        assert_eq!(u.encode(1.2346), 1235);
        assert_eq!(u.encode(-0.000_4), 0);
        assert_eq!(u.encode(2.047), CODE_MAX);
        assert_eq!(u.encode(5.0), CODE_MAX);
        assert_eq!(u.encode(-5.0), -CODE_MAX);
        assert!(Channel::is_saturated(u.encode(-5.0)));
        assert!(!Channel::is_saturated(u.encode(2.0)));
        assert_eq!(u.encode(f32::NAN), NOT_AVAILABLE);
        assert_eq!(u.encode(f32::INFINITY), NOT_AVAILABLE);
        assert_eq!(u.decode(NOT_AVAILABLE), None);
        assert_eq!(u.decode(-1000), Some(-1.0));
        assert_eq!(NOT_AVAILABLE, -2048);
        assert_eq!(CODE_MAX, 2047);
    }
}
