//! The bus budget of a telemetry configuration: frames per second and bits on the wire,
//! nominal and with worst-case bit stuffing.

use super::{ChannelMask, LOOP_RATE_HZ, TelemetryFrame};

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

/// Telemetry frames per sample pair on `mask` (0 to 3).
pub fn frames_per_pair(mask: ChannelMask) -> u32 {
    TelemetryFrame::ALL
        .into_iter()
        .filter(|f| f.is_sent(mask))
        .count() as u32
}

/// Bus load of telemetry at `decimation` (one sample per `decimation` loop steps, two samples
/// a frame group) on `mask`, plus a heartbeat every `heartbeat_ms` (0 = none). Every frame
/// counts as 8 bytes, as the node sends them.
pub fn bus_load(decimation: u32, mask: ChannelMask, heartbeat_ms: u32) -> BusLoad {
    let rate = LOOP_RATE_HZ as f32 / decimation.max(1) as f32;
    let (n, w) = frame_bits(true, crate::frame::PADDED_LEN);
    let mut frames = rate / 2.0 * frames_per_pair(mask) as f32;
    let (mut nominal, mut worst) = (frames * n as f32, frames * w as f32);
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
        // 1 kHz, displacement only, no heartbeat: one `measured` frame per two samples.
        let b = bus_load(10, ChannelMask(1), 0);
        assert_eq!(b.sample_rate_hz, 1000.0);
        assert_eq!(b.frames_per_s, 500.0);
        assert_eq!(b.bits_per_s_nominal, 500.0 * 131.0);
        assert_eq!(b.bits_per_s_worst, 500.0 * 160.0);
        assert_eq!(b.load(500_000), (0.131, 0.16));
        // Every channel at 100 Hz: three frames per pair, 150 frames/s, and the heartbeat's
        // 10 at 100 ms: 160 x 160 bits = 5.12 % of 500 kbit/s worst case (4.19 % nominal).
        let b = bus_load(100, ChannelMask::ALL, 100);
        assert_eq!(b.frames_per_s, 160.0);
        assert_eq!(b.bits_per_s_worst, 160.0 * 160.0);
        let (nominal, worst) = b.load(500_000);
        assert!((worst - 0.0512).abs() < 1e-6, "{worst}");
        assert!((nominal - 0.041_92).abs() < 1e-6, "{nominal}");
        assert!(worst < 0.06);
        // The estimates alone are two frames a pair; the status alone needs all three.
        assert_eq!(bus_load(100, ChannelMask(0b11_1000), 0).frames_per_s, 100.0);
        assert_eq!(
            bus_load(100, ChannelMask(0b100_0000), 0).frames_per_s,
            150.0
        );
        assert_eq!(bus_load(100, ChannelMask(0), 100).frames_per_s, 10.0);
    }

    #[test]
    fn min_decimation_fits() {
        let d = min_decimation(ChannelMask::ALL, 100, 1_000_000, 0.8).unwrap();
        assert!(bus_load(d, ChannelMask::ALL, 100).load(1_000_000).1 <= 0.8);
        assert!(bus_load(d - 1, ChannelMask::ALL, 100).load(1_000_000).1 > 0.8);
    }
}
