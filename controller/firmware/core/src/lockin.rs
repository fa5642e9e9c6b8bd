//! The 50 Hz amplitude of a signal sampled at 10 kHz: a single-bin DFT over whole periods of
//! the disturbance (200 samples each), so a constant offset and the other harmonics of 50 Hz
//! fall out exactly and the ADC's quantisation averages down.

/// Samples per period of the 50 Hz disturbance at 10 kHz.
pub const PERIOD_SAMPLES: usize = 200;

/// One period of `sin` at the sample instants, to make the disturbance and to demodulate it.
#[derive(Clone, Debug, PartialEq)]
pub struct SineTable([f32; PERIOD_SAMPLES]);

impl SineTable {
    /// `sin(2π k / 200)` for `k = 0..200` (built once, outside the interrupt).
    pub fn new() -> Self {
        Self(core::array::from_fn(|k| {
            libm::sinf(2.0 * core::f32::consts::PI * k as f32 / PERIOD_SAMPLES as f32)
        }))
    }

    /// `sin` at sample `k` (any `k`: taken modulo a period).
    pub fn sin(&self, k: u32) -> f32 {
        self.0[k as usize % PERIOD_SAMPLES]
    }

    /// `cos` at sample `k`.
    pub fn cos(&self, k: u32) -> f32 {
        self.0[(k as usize + PERIOD_SAMPLES / 4) % PERIOD_SAMPLES]
    }
}

impl Default for SineTable {
    fn default() -> Self {
        Self::new()
    }
}

/// Accumulates `x(k) sin`, `x(k) cos`; the amplitude once whole periods are in.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LockIn {
    in_phase: f32,
    quadrature: f32,
    samples: u32,
}

impl LockIn {
    /// Adds sample `x` taken at step `k` of the disturbance's clock.
    pub fn add(&mut self, table: &SineTable, k: u32, x: f32) {
        self.in_phase += x * table.sin(k);
        self.quadrature += x * table.cos(k);
        self.samples += 1;
    }

    /// Samples added.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Amplitude at 50 Hz; `None` unless a whole number of periods has been added.
    pub fn amplitude(&self) -> Option<f32> {
        let n = self.samples as usize;
        (n > 0 && n.is_multiple_of(PERIOD_SAMPLES)).then(|| {
            2.0 / n as f32
                * libm::sqrtf(self.in_phase * self.in_phase + self.quadrature * self.quadrature)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_amplitude_of_a_shifted_sine_with_an_offset() {
        let t = SineTable::new();
        let mut l = LockIn::default();
        for k in 0..2000u32 {
            let phase = 2.0 * core::f32::consts::PI * k as f32 / 200.0 + 0.7;
            l.add(
                &t,
                k,
                3e-5 + 1e-4 * libm::sinf(phase) + 2e-5 * libm::sinf(3.0 * phase),
            );
            if k == 1000 {
                assert!(l.amplitude().is_none(), "part of a period");
            }
        }
        let a = l.amplitude().unwrap();
        assert!((a / 1e-4 - 1.0).abs() < 1e-4, "{a}");
    }
}
