//! Disturbances and where they enter the plant.
//!
//! - [`Injection::RotorForce`]: a force on the rotor, N (what a water droplet's impact is).
//!   DOB A (current channel) sees it only through the coil's back-EMF.
//! - [`Injection::Amplifier`]: a voltage added at the amplifier input, V: the paper's lumped
//!   disturbance `d` for which eq. 7 holds.
//!
//! Water-droplet impacts ([`ImpactTrain`]) are a Poisson process of half-sine pulses: arrival
//! rate `rate_hz`, pulse duration `pulse_s`, peak amplitude log-normal with median `median`
//! and log-standard deviation `log_sigma`, positive (along +z: the flow pushes the impeller one
//! way) with probability `positive_fraction`. Drawn from a seeded ChaCha8 generator.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp, LogNormal};
use serde::Serialize;

use crate::plant::DisturbanceValue;

/// Where a disturbance enters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Injection {
    /// Force on the rotor, N.
    RotorForce,
    /// Voltage at the amplifier input, V.
    Amplifier,
}

impl Injection {
    /// Both injection points, in report order.
    pub const ALL: [Injection; 2] = [Injection::Amplifier, Injection::RotorForce];

    /// Name used in reports and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Injection::RotorForce => "rotor_force",
            Injection::Amplifier => "amplifier",
        }
    }

    /// Unit of the disturbance amplitude.
    pub fn unit(self) -> &'static str {
        match self {
            Injection::RotorForce => "N",
            Injection::Amplifier => "V",
        }
    }
}

/// Parameters of a water-droplet impact train.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImpactSpec {
    /// Mean arrival rate, 1/s.
    pub rate_hz: f64,
    /// Duration of one half-sine pulse, s.
    pub pulse_s: f64,
    /// Median peak amplitude (N or V, by injection).
    pub median: f64,
    /// Standard deviation of the logarithm of the peak amplitude.
    pub log_sigma: f64,
    /// Probability that a pulse pushes toward +z.
    pub positive_fraction: f64,
}

impl Default for ImpactSpec {
    /// 40 impacts per second of 1.5 ms each, peak spread over about a factor 1.6 either way.
    fn default() -> Self {
        Self {
            rate_hz: 40.0,
            pulse_s: 1.5e-3,
            median: 1.0,
            log_sigma: 0.5,
            positive_fraction: 1.0,
        }
    }
}

/// A pre-drawn train of impacts over a time window.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpactTrain {
    spec: ImpactSpec,
    /// `(start time s, signed peak)`, sorted by start.
    pulses: Vec<(f64, f64)>,
}

impl ImpactTrain {
    /// Draw the impacts of `[t_start, t_end)` from `seed`.
    pub fn generate(spec: ImpactSpec, t_start: f64, t_end: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let gaps = Exp::new(spec.rate_hz.max(1e-12)).expect("positive rate");
        let peaks =
            LogNormal::new(spec.median.max(1e-300).ln(), spec.log_sigma.max(0.0)).expect("finite");
        let mut pulses = Vec::new();
        let mut t = t_start + gaps.sample(&mut rng);
        while t < t_end {
            let sign = if rng.random::<f64>() < spec.positive_fraction {
                1.0
            } else {
                -1.0
            };
            pulses.push((t, sign * peaks.sample(&mut rng)));
            t += gaps.sample(&mut rng);
        }
        Self { spec, pulses }
    }

    /// The pulses `(start s, signed peak)`.
    pub fn pulses(&self) -> &[(f64, f64)] {
        &self.pulses
    }

    /// Sum of the half-sine pulses active at `t`.
    pub fn value(&self, t: f64) -> f64 {
        let d = self.spec.pulse_s;
        // pulses that started in (t - d, t]
        let end = self.pulses.partition_point(|p| p.0 <= t);
        let mut sum = 0.0;
        for &(t0, peak) in self.pulses[..end].iter().rev() {
            let age = t - t0;
            if age >= d {
                break;
            }
            sum += peak * (std::f64::consts::PI * age / d).sin();
        }
        sum
    }

    /// Scale every peak by `k`.
    pub fn scaled(mut self, k: f64) -> Self {
        for p in &mut self.pulses {
            p.1 *= k;
        }
        self.spec.median *= k;
        self
    }
}

/// A disturbance signal in the unit of its injection point.
#[derive(Debug, Clone, PartialEq)]
pub enum Signal {
    /// `amplitude · sin(2π f (t − t0) + phase)` for `t ≥ t0`, zero before.
    Sine {
        /// Amplitude.
        amplitude: f64,
        /// Frequency, Hz.
        freq_hz: f64,
        /// Phase at `t0`, rad.
        phase_rad: f64,
        /// Start time, s.
        t0: f64,
    },
    /// `amplitude` for `t ≥ t0`.
    Step {
        /// Height.
        amplitude: f64,
        /// Time of the step, s.
        t0: f64,
    },
    /// Water-droplet impacts.
    Impacts(ImpactTrain),
}

impl Signal {
    /// A sine starting at `t0` with zero phase.
    pub fn sine(amplitude: f64, freq_hz: f64, t0: f64) -> Self {
        Signal::Sine {
            amplitude,
            freq_hz,
            phase_rad: 0.0,
            t0,
        }
    }

    /// Value at `t`.
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Signal::Sine {
                amplitude,
                freq_hz,
                phase_rad,
                t0,
            } => {
                if t < *t0 {
                    0.0
                } else {
                    amplitude * (2.0 * std::f64::consts::PI * freq_hz * (t - t0) + phase_rad).sin()
                }
            }
            Signal::Step { amplitude, t0 } => {
                if t >= *t0 {
                    *amplitude
                } else {
                    0.0
                }
            }
            Signal::Impacts(train) => train.value(t),
        }
    }

    /// The same signal scaled by `k`.
    pub fn scaled(self, k: f64) -> Self {
        match self {
            Signal::Sine {
                amplitude,
                freq_hz,
                phase_rad,
                t0,
            } => Signal::Sine {
                amplitude: amplitude * k,
                freq_hz,
                phase_rad,
                t0,
            },
            Signal::Step { amplitude, t0 } => Signal::Step {
                amplitude: amplitude * k,
                t0,
            },
            Signal::Impacts(train) => Signal::Impacts(train.scaled(k)),
        }
    }
}

/// All disturbances acting on the plant.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Disturbances {
    items: Vec<(Injection, Signal)>,
}

impl Disturbances {
    /// None.
    pub fn none() -> Self {
        Self::default()
    }

    /// One signal at one injection point.
    pub fn single(injection: Injection, signal: Signal) -> Self {
        Self {
            items: vec![(injection, signal)],
        }
    }

    /// Add a signal.
    pub fn push(&mut self, injection: Injection, signal: Signal) {
        self.items.push((injection, signal));
    }

    /// The signals.
    pub fn items(&self) -> &[(Injection, Signal)] {
        &self.items
    }

    /// Value of every injection point at `t`.
    pub fn value(&self, t: f64) -> DisturbanceValue {
        let mut d = DisturbanceValue::default();
        for (inj, s) in &self.items {
            match inj {
                Injection::RotorForce => d.rotor_force_n += s.value(t),
                Injection::Amplifier => d.amplifier_v += s.value(t),
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impacts_are_seeded_and_have_the_stated_rate() {
        let spec = ImpactSpec::default();
        let a = ImpactTrain::generate(spec, 0.0, 100.0, 3);
        let b = ImpactTrain::generate(spec, 0.0, 100.0, 3);
        let c = ImpactTrain::generate(spec, 0.0, 100.0, 4);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let n = a.pulses().len() as f64;
        // Poisson: 4000 ± 63
        assert!((n - 4000.0).abs() < 250.0, "{n}");
        let mut peaks: Vec<f64> = a.pulses().iter().map(|p| p.1).collect();
        peaks.sort_by(f64::total_cmp);
        let median = peaks[peaks.len() / 2];
        assert!((median - 1.0).abs() < 0.06, "{median}");
        assert!(peaks[0] > 0.0, "all positive by default");
    }

    #[test]
    fn half_sine_pulse_shape() {
        let spec = ImpactSpec {
            rate_hz: 1.0,
            ..ImpactSpec::default()
        };
        let train = ImpactTrain::generate(spec, 0.0, 10.0, 1);
        let (t0, peak) = train.pulses()[0];
        assert_eq!(train.value(t0 - 1e-6), 0.0);
        assert!((train.value(t0 + 0.75e-3) - peak).abs() < 1e-12);
        assert_eq!(train.value(t0 + 1.6e-3), 0.0);
        assert!((train.clone().scaled(2.0).value(t0 + 0.75e-3) - 2.0 * peak).abs() < 1e-12);
    }

    #[test]
    fn signals_and_injection_points() {
        let mut d = Disturbances::single(Injection::Amplifier, Signal::sine(0.5, 50.0, 1.0));
        d.push(
            Injection::RotorForce,
            Signal::Step {
                amplitude: 2.0,
                t0: 0.5,
            },
        );
        assert_eq!(d.value(0.2), DisturbanceValue::default());
        let v = d.value(1.005);
        assert!((v.amplifier_v - 0.5).abs() < 1e-9);
        assert_eq!(v.rotor_force_n, 2.0);
    }
}
