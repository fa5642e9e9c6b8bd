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

    /// A train of the given pulses `(start s, signed peak)` (sorted here), e.g. one droplet.
    pub fn from_pulses(spec: ImpactSpec, mut pulses: Vec<(f64, f64)>) -> Self {
        pulses.sort_by(|a, b| a.0.total_cmp(&b.0));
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

    /// Mean and first moment over `[a, a + h]` (see [`Signal::moments`]).
    pub fn moments(&self, a: f64, h: f64) -> (f64, f64) {
        let d = self.spec.pulse_s;
        // pulses that started in (a - d, a + h)
        let end = self.pulses.partition_point(|p| p.0 < a + h);
        let first = self.pulses[..end].partition_point(|p| p.0 + d <= a);
        self.sum_moments(first, end, a, h)
    }

    /// [`ImpactTrain::moments`] for successive periods: `cursor` holds the index of the first
    /// pulse that had not ended at the last call's `a`, so a period costs the pulses it
    /// overlaps, not a search of the train (the same pulses, summed in the same order).
    #[inline(never)]
    fn moments_from(&self, a: f64, h: f64, cursor: &mut Cursor) -> (f64, f64) {
        let d = self.spec.pulse_s;
        if a < cursor.a || cursor.first > self.pulses.len() {
            // time went back (a new run on the same cache): search afresh
            cursor.first = self.pulses.partition_point(|p| p.0 + d <= a);
        }
        cursor.a = a;
        let pulses = &self.pulses;
        let mut first = cursor.first;
        while first < pulses.len() && pulses[first].0 + d <= a {
            first += 1;
        }
        cursor.first = first;
        let mut end = first;
        while end < pulses.len() && pulses[end].0 < a + h {
            end += 1;
        }
        self.sum_moments(first, end, a, h)
    }

    /// The moments of pulses `first..end` over `[a, a + h]`, the latest first.
    fn sum_moments(&self, first: usize, end: usize, a: f64, h: f64) -> (f64, f64) {
        let d = self.spec.pulse_s;
        let w = std::f64::consts::PI / d;
        let (mut m0, mut m1) = (0.0, 0.0);
        for &(t0, peak) in self.pulses[first..end].iter().rev() {
            let (p0, p1) = clipped_sine_moments(peak, w, 0.0, (t0, t0 + d), a, h);
            m0 += p0;
            m1 += p1;
        }
        (m0, m1)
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

    /// Mean and first moment over `[a, a + h]`: `(1/h) ∫ w dt` and `(1/h) ∫ w (t − a)/h dt`,
    /// exact (the integrator's affine fit, [`Disturbances::affine`]).
    pub fn moments(&self, a: f64, h: f64) -> (f64, f64) {
        match self {
            Signal::Sine {
                amplitude,
                freq_hz,
                phase_rad,
                t0,
            } => {
                let w = 2.0 * std::f64::consts::PI * freq_hz;
                clipped_sine_moments(*amplitude, w, *phase_rad, (*t0, f64::INFINITY), a, h)
            }
            Signal::Step { amplitude, t0 } => {
                let lo = t0.clamp(a, a + h) - a;
                (
                    amplitude * (h - lo) / h,
                    amplitude * (h * h - lo * lo) / (2.0 * h * h),
                )
            }
            Signal::Impacts(train) => train.moments(a, h),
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

    /// The best affine fit (least squares) of every injection point over `[t0, t0 + h]`:
    /// `(value at t0, change over the period)`, from the signals' exact moments. What the
    /// exponential integrator holds the disturbance to within a period: exact for a constant
    /// or a ramp, and the impulse and its centre of each period's part of a pulse are kept.
    pub fn affine(&self, t0: f64, h: f64) -> (DisturbanceValue, DisturbanceValue) {
        let (mut start, mut change) = (DisturbanceValue::default(), DisturbanceValue::default());
        for (inj, s) in &self.items {
            let (m0, m1) = s.moments(t0, h);
            // w ≈ c0 + c1 τ (τ = (t − t0)/h): mean c0 + c1/2 = m0, first moment c0/2 + c1/3 = m1
            let c1 = 12.0 * (m1 - 0.5 * m0);
            let c0 = m0 - 0.5 * c1;
            let (v, dv) = match inj {
                Injection::RotorForce => (&mut start.rotor_force_n, &mut change.rotor_force_n),
                Injection::Amplifier => (&mut start.amplifier_v, &mut change.amplifier_v),
            };
            *v += c0;
            *dv += c1;
        }
        (start, change)
    }

    /// [`Disturbances::affine`] for successive periods, a sine's `sin_cos` carried from one
    /// period to the next in `cache` (to the rounding of its phase, about 1e-12 of the
    /// amplitude after 20 s), an impact train's pulses found from where the last period left
    /// them (the same values as [`Disturbances::affine`], bit for bit).
    pub fn affine_cached(
        &self,
        t0: f64,
        h: f64,
        cache: &mut PhasorCache,
    ) -> (DisturbanceValue, DisturbanceValue) {
        // sums in locals, the rare paths out of line: the every-period sine is a few flops
        let (mut force, mut volts) = ((0.0, 0.0), (0.0, 0.0));
        for (k, (inj, s)) in self.items.iter().enumerate() {
            let (m0, m1) = match s {
                Signal::Sine {
                    amplitude,
                    freq_hz,
                    phase_rad,
                    t0: on,
                } if t0 >= *on
                    && 2.0 * std::f64::consts::PI * freq_hz * h <= MIDPOINT_SERIES_MAX =>
                {
                    let w = 2.0 * std::f64::consts::PI * freq_hz;
                    let theta = w * (t0 + 0.5 * h - on) + phase_rad;
                    let (mid, series) = cache.sin_cos(k, w, h, theta);
                    whole_period_moments(*amplitude, series, mid)
                }
                Signal::Impacts(train) => train.moments_from(t0, h, cache.cursor(k)),
                _ => other_moments(s, t0, h),
            };
            let c1 = 12.0 * (m1 - 0.5 * m0);
            let c0 = m0 - 0.5 * c1;
            let sums = match inj {
                Injection::RotorForce => &mut force,
                Injection::Amplifier => &mut volts,
            };
            sums.0 += c0;
            sums.1 += c1;
        }
        (
            DisturbanceValue {
                rotor_force_n: force.0,
                amplifier_v: volts.0,
            },
            DisturbanceValue {
                rotor_force_n: force.1,
                amplifier_v: volts.1,
            },
        )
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

/// [`Signal::moments`] out of line: the signals [`Disturbances::affine_cached`] has no
/// cached path for (a sine starting or too fast for its series, a step).
#[inline(never)]
fn other_moments(s: &Signal, a: f64, h: f64) -> (f64, f64) {
    s.moments(a, h)
}

/// The two series of [`whole_period_moments`] for a phase step `x = w h`
/// (`x ≤` [`MIDPOINT_SERIES_MAX`]): `S0 = (2/x) sin(x/2)` and `S1 = ∫ σ sin(x σ) dσ` over
/// `[-1/2, 1/2]`.
fn midpoint_series(x: f64) -> (f64, f64) {
    let x2 = x * x;
    let s0 = 1.0 - x2 / 24.0 * (1.0 - x2 / 80.0 * (1.0 - x2 / 168.0 * (1.0 - x2 / 288.0)));
    let s1 =
        x / 12.0 * (1.0 - x2 / 40.0 * (1.0 - x2 / 112.0 * (1.0 - x2 / 216.0 * (1.0 - x2 / 352.0))));
    (s0, s1)
}

/// Moments of `amplitude · sin(θ)` over a whole period, from `(sin θ_m, cos θ_m)` at its
/// middle and the period's [`midpoint_series`].
fn whole_period_moments(
    amplitude: f64,
    (s0, s1): (f64, f64),
    (s_mid, c_mid): (f64, f64),
) -> (f64, f64) {
    let m0 = amplitude * s_mid * s0;
    (m0, 0.5 * m0 + amplitude * c_mid * s1)
}

/// Periods a [`PhasorCache`] rotates a sine's phasor before it evaluates `sin_cos` afresh (the
/// rotation's rounding grows by about an ulp per period).
const PHASOR_RESYNC: u32 = 256;

/// One sine's phasor at the middle of the next period.
#[derive(Debug, Clone, Copy)]
struct Phasor {
    w: f64,
    h: f64,
    theta_next: f64,
    sin_cos: (f64, f64),
    step: (f64, f64),
    series: (f64, f64),
    age: u32,
}

/// `(sin θ, cos θ)` of each sine of a [`Disturbances`] at successive period middles, by
/// rotating the last one by the period's phase step instead of a `sin_cos` each period, and
/// each impact train's position (its first pulse not yet ended): what
/// [`Disturbances::affine_cached`] keeps between periods. A phase that is not the expected next
/// one (another signal, a skipped period) is evaluated afresh, a time earlier than the last
/// searched afresh.
#[derive(Debug, Clone, Default)]
pub struct PhasorCache {
    slots: Vec<Option<Phasor>>,
    cursors: Vec<Cursor>,
}

/// Where an impact train's last period started, and its first pulse not ended then.
#[derive(Debug, Clone, Copy, Default)]
struct Cursor {
    a: f64,
    first: usize,
}

impl PhasorCache {
    /// The impact cursor of signal `item`.
    fn cursor(&mut self, item: usize) -> &mut Cursor {
        if self.cursors.len() <= item {
            self.cursors.resize(item + 1, Cursor::default());
        }
        &mut self.cursors[item]
    }

    /// `((sin θ, cos θ), midpoint_series(w h))` of sine `item` at phase `theta`.
    #[inline]
    fn sin_cos(&mut self, item: usize, w: f64, h: f64, theta: f64) -> ((f64, f64), (f64, f64)) {
        if let Some(Some(p)) = self.slots.get_mut(item)
            && p.w == w
            && p.h == h
            && p.age < PHASOR_RESYNC
            && (theta - p.theta_next).abs() <= 1e-9 * theta.abs().max(1.0)
        {
            let ((s, c), (sd, cd)) = (p.sin_cos, p.step);
            p.sin_cos = (s * cd + c * sd, c * cd - s * sd);
            p.theta_next = theta + w * h;
            p.age += 1;
            return (p.sin_cos, p.series);
        }
        self.start_phasor(item, w, h, theta)
    }

    /// A sine's phasor evaluated afresh (the first period, a jump, every
    /// [`PHASOR_RESYNC`] periods): out of line, the rotation above is the every-period path.
    #[cold]
    #[inline(never)]
    fn start_phasor(
        &mut self,
        item: usize,
        w: f64,
        h: f64,
        theta: f64,
    ) -> ((f64, f64), (f64, f64)) {
        if self.slots.len() <= item {
            self.slots.resize(item + 1, None);
        }
        let sin_cos = theta.sin_cos();
        self.slots[item] = Some(Phasor {
            w,
            h,
            theta_next: theta + w * h,
            sin_cos,
            step: (w * h).sin_cos(),
            series: midpoint_series(w * h),
            age: 0,
        });
        (sin_cos, midpoint_series(w * h))
    }
}

/// Largest `w h` for which [`clipped_sine_moments`] uses its midpoint series (truncation error
/// below `x^10 / 10^8`, under 1e-14 relative there).
const MIDPOINT_SERIES_MAX: f64 = 0.3;

/// Moments over `[a, a + h]` (see [`Signal::moments`]) of `amplitude · sin(w (t − on) + phase)`
/// where `t ∈ [on, off)`, zero elsewhere: closed forms, so a pulse or a sine that starts or
/// ends inside the interval is exact.
fn clipped_sine_moments(
    amplitude: f64,
    w: f64,
    phase: f64,
    (on, off): (f64, f64),
    a: f64,
    h: f64,
) -> (f64, f64) {
    let lo = on.max(a);
    let hi = off.min(a + h);
    if hi <= lo {
        return (0.0, 0.0);
    }
    let f = |t: f64| amplitude * (w * (t - on) + phase).sin();
    if lo == a && hi == a + h && w * h <= MIDPOINT_SERIES_MAX {
        let mid = (w * (a + 0.5 * h - on) + phase).sin_cos();
        return whole_period_moments(amplitude, midpoint_series(w * h), mid);
    }
    if w * h < 1e-3 {
        // slow enough for Simpson's rule on the clipped part (relative error (w h)^4 / 2880),
        // and no division by a vanishing w
        let mid = 0.5 * (lo + hi);
        let len = hi - lo;
        let m0 = len / 6.0 * (f(lo) + 4.0 * f(mid) + f(hi));
        let m1 = len / 6.0 * (f(lo) * (lo - a) + 4.0 * f(mid) * (mid - a) + f(hi) * (hi - a));
        return (m0 / h, m1 / (h * h));
    }
    let (s_lo, c_lo) = (w * (lo - on) + phase).sin_cos();
    let (s_hi, c_hi) = (w * (hi - on) + phase).sin_cos();
    // ∫ sin = −cos/w; ∫ (t − a) sin = −(t − a) cos/w + sin/w²
    let m0 = (c_lo - c_hi) / w;
    let m1 = ((lo - a) * c_lo - (hi - a) * c_hi) / w + (s_hi - s_lo) / (w * w);
    (amplitude * m0 / h, amplitude * m1 / (h * h))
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

    /// The exact moments of every signal kind against a fine midpoint quadrature, on periods
    /// where a sine starts, a step rises, and impact pulses start and end inside the period.
    #[test]
    fn moments_are_the_integrals_of_the_signal() {
        let train = ImpactTrain::generate(
            ImpactSpec {
                rate_hz: 2000.0,
                ..ImpactSpec::default()
            },
            0.0,
            0.01,
            9,
        );
        let signals = [
            Signal::Sine {
                amplitude: 0.7,
                freq_hz: 50.0,
                phase_rad: 0.4,
                t0: 1.03e-3,
            },
            Signal::sine(1.3, 0.001, 0.0),
            Signal::Step {
                amplitude: 2.0,
                t0: 1.07e-3,
            },
            Signal::Impacts(train),
        ];
        let h = 1e-4;
        for s in &signals {
            for k in 0..100 {
                let a = k as f64 * h;
                let n = 20_000;
                let (mut m0, mut m1) = (0.0, 0.0);
                for j in 0..n {
                    let tau = (j as f64 + 0.5) / n as f64;
                    let v = s.value(a + tau * h);
                    m0 += v / n as f64;
                    m1 += v * tau / n as f64;
                }
                let (e0, e1) = s.moments(a, h);
                // the quadrature's own error at a jump or a kink: about 1/n of the signal
                assert!((e0 - m0).abs() < 1e-4, "{s:?} at {a}: {e0} vs {m0}");
                assert!((e1 - m1).abs() < 1e-4, "{s:?} at {a}: {e1} vs {m1}");
            }
        }
    }

    /// The cached phasor gives the uncached fit to 5e-12 of the amplitude over 100 000
    /// periods (a 50 Hz and an 80 Hz sine, the second starting late), and follows a jump to
    /// 20 s. (The phase itself, about 6000 rad at 20 s, is only known to its ulp, 1e-12.)
    #[test]
    fn cached_affine_fit_equals_the_uncached() {
        let mut d = Disturbances::single(Injection::Amplifier, Signal::sine(0.7, 50.0, 0.0));
        d.push(Injection::RotorForce, Signal::sine(3.0, 80.0, 0.05));
        let mut cache = PhasorCache::default();
        let h = 1e-4;
        let mut worst = 0.0f64;
        for k in (0..100_000).chain(200_000..200_010) {
            let t0 = k as f64 * h;
            let (a0, a1) = d.affine(t0, h);
            let (c0, c1) = d.affine_cached(t0, h, &mut cache);
            for (x, y) in [
                (a0.amplifier_v / 0.7, c0.amplifier_v / 0.7),
                (a1.amplifier_v / 0.7, c1.amplifier_v / 0.7),
                (a0.rotor_force_n / 3.0, c0.rotor_force_n / 3.0),
                (a1.rotor_force_n / 3.0, c1.rotor_force_n / 3.0),
            ] {
                worst = worst.max((x - y).abs());
            }
        }
        assert!(worst < 5e-12, "{worst}");
    }

    #[test]
    fn the_affine_fit_is_exact_for_a_ramp_and_keeps_the_mean() {
        // a slow sine is locally a ramp: the fit's ends are its values
        let d = Disturbances::single(Injection::RotorForce, Signal::sine(1.0, 0.01, 0.0));
        let (t0, h) = (3.0, 1e-4);
        let (w0, dw) = d.affine(t0, h);
        // (to rounding: the change over the period is 6e-6 of the 0.19 N value)
        assert!((w0.rotor_force_n - d.value(t0).rotor_force_n).abs() < 1e-10);
        assert!(
            (w0.rotor_force_n + dw.rotor_force_n - d.value(t0 + h).rotor_force_n).abs() < 1e-10
        );
        assert!(dw.rotor_force_n > 1e-6);
        // a step halfway: mean 1/2, first moment 3/8 of the height
        let d = Disturbances::single(
            Injection::Amplifier,
            Signal::Step {
                amplitude: 1.0,
                t0: 0.5e-4,
            },
        );
        let (w0, dw) = d.affine(0.0, h);
        assert!((w0.amplifier_v + 0.5 * dw.amplifier_v - 0.5).abs() < 1e-12);
        assert!((0.5 * w0.amplifier_v + dw.amplifier_v / 3.0 - 0.375).abs() < 1e-12);
        assert_eq!(w0.rotor_force_n, 0.0);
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
