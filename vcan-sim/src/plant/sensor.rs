//! The measurement chain: eddy-current displacement sensor and current sensor, each into the
//! DSP's 12-bit, 3 V ADC, with seeded Gaussian noise at the sensor output.
//!
//! Unit chain (the same constants as `controller::units`, see `docs/architecture.md`):
//! `z [m] → V_z = 1.5 V + z · 2.5 V / 0.6 mm → code = round(V / (3 V / 4096))`, clamped to
//! `0..=4095`; `i [A] → V_i = 1.5 V + i · 1 V/A → code`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

/// ADC reference voltage, V.
pub const ADC_REF_V: f64 = 3.0;
/// ADC resolution: 12 bits.
pub const ADC_CODES: u16 = 4096;
/// Volts per ADC code.
pub const VOLT_PER_LSB: f64 = ADC_REF_V / ADC_CODES as f64;
/// Displacement sensor: output at the centre, V.
pub const Z_SENSOR_OFFSET_V: f64 = 1.5;
/// Displacement sensor sensitivity: 2.5 V over 0.6 mm, V/m.
pub const Z_SENSOR_V_PER_M: f64 = 2.5 / 0.6e-3;
/// Current sensor: output at 0 A, V.
pub const I_SENSOR_OFFSET_V: f64 = 1.5;
/// Current sensor sensitivity, V/A.
pub const I_SENSOR_V_PER_A: f64 = 1.0;

/// Noise levels of the two sensors (rms at the sensor output).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SensorNoise {
    /// Displacement sensor noise, V rms. Default 1 mV: 1.37 ADC codes, 0.24 µm rms.
    pub z_volts_rms: f64,
    /// Current sensor noise, V rms. Default 1 mV: 1.37 codes, 1 mA rms.
    pub i_volts_rms: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self {
            z_volts_rms: 1.0e-3,
            i_volts_rms: 1.0e-3,
        }
    }
}

impl SensorNoise {
    /// No noise (quantisation only).
    pub const NONE: Self = Self {
        z_volts_rms: 0.0,
        i_volts_rms: 0.0,
    };
}

/// Raw ADC codes of one synchronous sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Codes {
    /// Displacement channel code.
    pub z: u16,
    /// Current channel code.
    pub i: u16,
}

/// Volts to a clamped 12-bit code (to the nearest, halves away from zero: `f64::round`).
pub fn volts_to_code(v: f64) -> u16 {
    let x = v / VOLT_PER_LSB;
    // `round` without its libm call: for x ≥ 0.5, x + 0.5 rounds (if at all) to a value of the
    // same integer part, so truncating it is `x.round()`; below 0.5 (and NaN) it is code 0.
    if x >= 0.5 {
        (x + 0.5).min(f64::from(ADC_CODES - 1)) as u16
    } else {
        0
    }
}

/// Displacement that a code stands for, m (the inverse of the sensor line, at the code's centre).
pub fn code_to_z(code: u16) -> f64 {
    (f64::from(code) * VOLT_PER_LSB - Z_SENSOR_OFFSET_V) / Z_SENSOR_V_PER_M
}

/// Current that a code stands for, A.
pub fn code_to_i(code: u16) -> f64 {
    (f64::from(code) * VOLT_PER_LSB - I_SENSOR_OFFSET_V) / I_SENSOR_V_PER_A
}

/// The two sensors and the ADC, with their noise generator.
#[derive(Debug, Clone)]
pub struct Sensors {
    noise: SensorNoise,
    rng: ChaCha8Rng,
    z_normal: Option<Normal<f64>>,
    i_normal: Option<Normal<f64>>,
    z_gain: f64,
}

impl Sensors {
    /// Sensors with `noise`, the noise drawn from a generator seeded with `seed`.
    pub fn new(noise: SensorNoise, seed: u64) -> Self {
        let normal = |s: f64| (s > 0.0).then(|| Normal::new(0.0, s).expect("finite positive std"));
        Self {
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
            z_normal: normal(noise.z_volts_rms),
            i_normal: normal(noise.i_volts_rms),
            z_gain: 1.0,
        }
    }

    /// The same sensors with a displacement-sensor gain error: it reads `gain · z`.
    pub fn with_z_gain(mut self, gain: f64) -> Self {
        self.z_gain = gain;
        self
    }

    /// The noise levels.
    pub fn noise(&self) -> SensorNoise {
        self.noise
    }

    /// Sample displacement `z` (m) and current `i` (A).
    pub fn sample(&mut self, z: f64, i: f64) -> Codes {
        let nz = self.z_normal.map_or(0.0, |n| n.sample(&mut self.rng));
        let ni = self.i_normal.map_or(0.0, |n| n.sample(&mut self.rng));
        Codes {
            z: volts_to_code(Z_SENSOR_OFFSET_V + self.z_gain * z * Z_SENSOR_V_PER_M + nz),
            i: volts_to_code(I_SENSOR_OFFSET_V + i * I_SENSOR_V_PER_A + ni),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_line_matches_the_paper() {
        // 0.25 V at -0.3 mm, 2.75 V at +0.3 mm
        assert!((Z_SENSOR_OFFSET_V - 0.3e-3 * Z_SENSOR_V_PER_M - 0.25).abs() < 1e-12);
        assert!((Z_SENSOR_OFFSET_V + 0.3e-3 * Z_SENSOR_V_PER_M - 2.75).abs() < 1e-12);
        // about 0.1758 µm per code
        let um_per_code = VOLT_PER_LSB / Z_SENSOR_V_PER_M * 1e6;
        assert!((um_per_code - 0.1758).abs() < 1e-4, "{um_per_code}");
    }

    #[test]
    fn quantisation_round_trips_within_half_a_code() {
        let mut s = Sensors::new(SensorNoise::NONE, 1);
        for k in -300..=300 {
            let z = f64::from(k) * 1e-6;
            let c = s.sample(z, 0.0);
            assert!((code_to_z(c.z) - z).abs() <= 0.5 * VOLT_PER_LSB / Z_SENSOR_V_PER_M + 1e-15);
        }
        assert_eq!(volts_to_code(-1.0), 0);
        assert_eq!(volts_to_code(5.0), 4095);
        assert!((code_to_i(s.sample(0.0, 0.3).i) - 0.3).abs() < VOLT_PER_LSB);
    }

    /// The libm-free rounding is `f64::round` clamped, on every half-code and its neighbours
    /// and beyond both ends of the range.
    #[test]
    fn volts_to_code_rounds_like_f64_round() {
        let reference = |v: f64| (v / VOLT_PER_LSB).round().clamp(0.0, 4095.0) as u16;
        for k in -4..=8200 {
            let x = f64::from(k) * 0.5;
            for x in [x.next_down(), x, x.next_up(), x + 0.123] {
                let v = x * VOLT_PER_LSB;
                assert_eq!(volts_to_code(v), reference(v), "{x} codes");
            }
        }
        assert_eq!(volts_to_code(f64::NAN), 0);
    }

    #[test]
    fn noise_has_the_stated_level_and_is_seeded() {
        let noise = SensorNoise::default();
        let mut a = Sensors::new(noise, 7);
        let mut b = Sensors::new(noise, 7);
        let n = 20_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            let (ca, cb) = (a.sample(0.0, 0.0), b.sample(0.0, 0.0));
            assert_eq!(ca, cb);
            let e = f64::from(ca.z) * VOLT_PER_LSB - Z_SENSOR_OFFSET_V;
            sum2 += e * e;
        }
        let rms = (sum2 / f64::from(n)).sqrt();
        // 1 mV noise plus quantisation (LSB/sqrt(12) = 0.21 mV): sqrt(1 + 0.045) mV
        assert!((rms - 1.022e-3).abs() < 0.05e-3, "{rms}");
    }
}
