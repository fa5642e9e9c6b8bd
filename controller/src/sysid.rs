//! System identification in closed loop (paper, section 3.2; docs/sysid.md): a stepped sine
//! added to the amplifier input, and its correlation with the measured signals.
//!
//! **Which context computes what.** [`Excitation::new`] (the background: f64, `sin`/`cos`,
//! divisions, the checks) turns a frequency, an amplitude and a number of whole periods into
//! the few f32 numbers the step needs: the oscillator's rotation per step, the amplitude and
//! the step counts. The 10 kHz step ([`Sysid::excite`], [`Sysid::record`]) then runs a
//! rotation recurrence (`(c, s)` turned by the angle of one step: four multiplies and two
//! adds, renormalised every [`RENORMALISE_EVERY`] steps by one Newton step towards the unit
//! circle, no division, no libm) and six multiply-adds of the correlation. The phasors (a
//! division by the step count) are made in the background ([`Sums::phasors`]). The largest
//! thing the interrupt does for it is that handful of f32 operations and a copy of
//! [`Sums`] into its report.
//!
//! **Whole periods.** The frequency is moved so that `periods` whole periods are a whole
//! number of steps `N`: `f = periods · fs / N`. Over whole periods the sums of `sin θ` and
//! `cos θ` vanish, so each signal's mean drops out, and the reply says the frequency used.
//!
//! **Safety.** The step stops the excitation by itself when a fault latches, when the bearing
//! leaves levitation, or when the law in force changes; the node stops it on the host's
//! request, when the host's session ends or times out (`crate::node`).

use crate::params::Mode;
use proto::sysid::{MAX_FREQ_HZ, MAX_MEASURE_STEPS, MIN_FREQ_HZ, SysidAbort, SysidPhase};

/// The oscillator is pulled back to the unit circle once every this many steps.
pub const RENORMALISE_EVERY: u32 = 256;
const _: () = assert!(RENORMALISE_EVERY.is_power_of_two());

/// The control loop's sampling rate, Hz.
const FS_HZ: f64 = 1.0 / crate::filter::SAMPLE_PERIOD;

/// Why [`Excitation::new`] refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ExcitationError {
    /// Outside `MIN_FREQ_HZ..=MAX_FREQ_HZ` (0.45 fs), or not finite.
    Frequency,
    /// Not above 0, not finite, or above the limit given.
    Amplitude,
    /// No period, or a correlation longer than `MAX_MEASURE_STEPS`.
    Length,
}

impl core::fmt::Display for ExcitationError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ExcitationError::Frequency => "frequency outside 1 Hz ..= 0.45 fs",
            ExcitationError::Amplitude => "amplitude not in (0, limit]",
            ExcitationError::Length => "no period, or a correlation longer than the node's limit",
        })
    }
}

impl core::error::Error for ExcitationError {}

/// One frequency's excitation, built in the background: what the step needs, nothing more.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excitation {
    /// Amplitude, V at the amplifier input.
    pub amplitude: f32,
    /// `cos` of the phase advance per step.
    cos_step: f32,
    /// `sin` of the phase advance per step.
    sin_step: f32,
    /// Steps before the correlation starts.
    pub settle_steps: u32,
    /// Steps correlated (whole periods).
    pub measure_steps: u32,
    /// Whole periods correlated.
    pub periods: u8,
    /// The frequency excited, Hz (moved to whole periods in whole steps).
    pub freq_hz: f32,
    /// The law in force at the start: a change aborts.
    pub mode: Mode,
}

impl Excitation {
    /// The excitation at `freq_hz` (moved to whole periods), `amplitude` volts (at most
    /// `max_amplitude`), `settle_s` of settling, correlated over `periods` whole periods
    /// under the law `mode`. f64 and `sin`/`cos`: the background's work.
    pub fn new(
        freq_hz: f64,
        amplitude: f64,
        max_amplitude: f64,
        settle_s: f64,
        periods: u8,
        mode: Mode,
    ) -> Result<Self, ExcitationError> {
        if !(f64::from(MIN_FREQ_HZ)..=f64::from(MAX_FREQ_HZ)).contains(&freq_hz) {
            return Err(ExcitationError::Frequency);
        }
        if !(amplitude > 0.0 && amplitude <= max_amplitude) {
            return Err(ExcitationError::Amplitude);
        }
        let steps = libm::round(f64::from(periods) * FS_HZ / freq_hz);
        if periods == 0 || steps > f64::from(MAX_MEASURE_STEPS) {
            return Err(ExcitationError::Length);
        }
        let measure_steps = (steps as u32).max(1);
        let freq = f64::from(periods) * FS_HZ / f64::from(measure_steps);
        let step_angle = 2.0 * core::f64::consts::PI * freq / FS_HZ;
        Ok(Self {
            amplitude: amplitude as f32,
            cos_step: libm::cos(step_angle) as f32,
            sin_step: libm::sin(step_angle) as f32,
            settle_steps: libm::round(settle_s.max(0.0) * FS_HZ) as u32,
            measure_steps,
            periods,
            freq_hz: freq as f32,
            mode,
        })
    }
}

/// The correlation sums of one frequency: `Σ (x_k - x_0) sin θ_k` and `Σ (x_k - x_0) cos θ_k`
/// for the current, the displacement and the amplifier input, and the steps summed so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sums {
    /// Where it is.
    pub phase: SysidPhase,
    /// Why it ended early.
    pub abort: SysidAbort,
    /// Steps correlated so far.
    pub measured: u32,
    /// `[i sin, i cos, z sin, z cos, u sin, u cos]`.
    pub sums: [f32; 6],
}

impl Sums {
    /// The phasors `(re, im)` of `i` (A), `z` (m) and `u` (V) over `steps` steps:
    /// `(2/N) (Σ x sin θ + j Σ x cos θ)` (background: a division).
    pub fn phasors(&self, steps: u32) -> [(f32, f32); 3] {
        let k = 2.0 / steps.max(1) as f32;
        let s = &self.sums;
        [
            (k * s[0], k * s[1]),
            (k * s[2], k * s[3]),
            (k * s[4], k * s[5]),
        ]
    }
}

/// The identification's state in the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sysid {
    exc: Option<Excitation>,
    /// The oscillator: `(cos θ, sin θ)`.
    c: f32,
    s: f32,
    /// Steps since the start.
    k: u32,
    /// Signals at the first measured step (their means drop out; subtracting them keeps the
    /// f32 sums small).
    x0: [f32; 3],
    out: Sums,
}

impl Default for Sysid {
    fn default() -> Self {
        Self::IDLE
    }
}

impl Sysid {
    /// Nothing running, nothing measured.
    pub const IDLE: Self = Self {
        exc: None,
        c: 1.0,
        s: 0.0,
        k: 0,
        x0: [0.0; 3],
        out: Sums {
            phase: SysidPhase::Idle,
            abort: SysidAbort::None,
            measured: 0,
            sums: [0.0; 6],
        },
    };

    /// Starts `exc` from phase 0 (replacing whatever ran).
    pub fn start(&mut self, exc: Excitation) {
        *self = Self {
            exc: Some(exc),
            out: Sums {
                phase: SysidPhase::Settling,
                ..Self::IDLE.out
            },
            ..Self::IDLE
        };
    }

    /// Ends the excitation now for `why` (a no-op unless running).
    pub fn abort(&mut self, why: SysidAbort) {
        if self.exc.take().is_some() {
            self.out.phase = SysidPhase::Aborted;
            self.out.abort = why;
        }
    }

    /// The law the excitation started under (while running).
    pub fn mode(&self) -> Option<Mode> {
        self.exc.map(|e| e.mode)
    }

    /// Running: settling or measuring.
    pub fn running(&self) -> bool {
        self.exc.is_some()
    }

    /// The sums and phase (what the report carries).
    pub fn sums(&self) -> Sums {
        self.out
    }

    /// The command with this step's excitation added, within `±u_max`. `u` unchanged when
    /// nothing runs.
    #[inline]
    pub fn excite(&self, u: f32, u_max: f32) -> f32 {
        match &self.exc {
            // max/min, not clamp: no panic path in the step
            Some(e) => (u + e.amplitude * self.s).max(-u_max).min(u_max),
            None => u,
        }
    }

    /// Correlates this step's `i`, `z`, `u` (the command sent, excitation included) and turns
    /// the oscillator by one step; moves on from settling to measuring to done. `stop`: a
    /// reason to end now instead (the excitation stops from the next step).
    #[inline]
    pub fn record(&mut self, i: f32, z: f32, u: f32, stop: Option<SysidAbort>) {
        let Some(e) = self.exc else {
            return;
        };
        if let Some(why) = stop {
            self.abort(why);
            return;
        }
        if self.k == e.settle_steps {
            self.out.phase = SysidPhase::Measuring;
            self.x0 = [i, z, u];
        }
        if self.k >= e.settle_steps {
            let (s, c) = (self.s, self.c);
            let x = [i - self.x0[0], z - self.x0[1], u - self.x0[2]];
            let sums = &mut self.out.sums;
            sums[0] += x[0] * s;
            sums[1] += x[0] * c;
            sums[2] += x[1] * s;
            sums[3] += x[1] * c;
            sums[4] += x[2] * s;
            sums[5] += x[2] * c;
            self.out.measured += 1;
            if self.out.measured >= e.measure_steps {
                self.out.phase = SysidPhase::Done;
                self.exc = None;
                return;
            }
        }
        // turn (c, s) by one step's angle
        let (c, s) = (self.c, self.s);
        self.c = c * e.cos_step - s * e.sin_step;
        self.s = s * e.cos_step + c * e.sin_step;
        self.k = self.k.wrapping_add(1);
        // a mask, not a remainder: no division in the step
        if self.k & (RENORMALISE_EVERY - 1) == 0 {
            // one Newton step of 1/sqrt(c² + s²) from 1: exact to second order in the drift
            let g = 1.5 - 0.5 * (self.c * self.c + self.s * self.s);
            self.c *= g;
            self.s *= g;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    fn exc(freq: f64, periods: u8) -> Excitation {
        Excitation::new(freq, 0.02, 0.2, 0.001, periods, Mode::Cdob).unwrap()
    }

    #[test]
    fn whole_periods_in_whole_steps() {
        let e = exc(123.0, 10);
        assert_eq!(e.measure_steps, 813); // 10 * 10000 / 123 = 813.0
        assert!((e.freq_hz - 10.0 * 10_000.0 / 813.0).abs() < 1e-3);
        assert_eq!(e.settle_steps, 10);
    }

    #[test]
    fn bad_requests_are_refused() {
        let f = |freq, amp, periods| Excitation::new(freq, amp, 0.2, 0.01, periods, Mode::Pid);
        assert_eq!(f(4501.0, 0.02, 10), Err(ExcitationError::Frequency));
        assert_eq!(f(0.5, 0.02, 10), Err(ExcitationError::Frequency));
        assert_eq!(f(f64::NAN, 0.02, 10), Err(ExcitationError::Frequency));
        assert_eq!(f(100.0, 0.0, 10), Err(ExcitationError::Amplitude));
        assert_eq!(f(100.0, 0.21, 10), Err(ExcitationError::Amplitude));
        assert_eq!(f(100.0, f64::NAN, 10), Err(ExcitationError::Amplitude));
        assert_eq!(f(100.0, 0.02, 0), Err(ExcitationError::Length));
        assert_eq!(f(1.0, 0.02, 11), Err(ExcitationError::Length));
        assert!(f(4500.0, 0.2, 255).is_ok());
    }

    /// A signal `x0 + a sin(θ + φ)` correlates to the phasor `a e^{jφ}`; the excitation added
    /// to the command is `amplitude sin θ`; the oscillator stays on the unit circle over a
    /// long run.
    #[test]
    fn correlation_recovers_amplitude_and_phase() {
        let e = exc(37.0, 20);
        let mut id = Sysid::default();
        id.start(e);
        let w = 2.0 * PI * e.freq_hz / 10_000.0;
        let mut k = 0u32;
        while id.running() {
            let th = w * k as f32;
            let u = id.excite(0.5, 10.0);
            assert!((u - 0.5 - 0.02 * th.sin()).abs() < 1e-4, "step {k}");
            let i = 0.1 + 0.3 * (th + 0.4).sin();
            let z = -2e-5 + 1e-5 * (th - 2.0).sin();
            id.record(i, z, u, None);
            k += 1;
        }
        assert_eq!(k, e.settle_steps + e.measure_steps);
        let out = id.sums();
        assert_eq!(out.phase, SysidPhase::Done);
        let [pi, pz, pu] = out.phasors(e.measure_steps);
        let check = |(re, im): (f32, f32), a: f32, phi: f32| {
            assert!((re - a * phi.cos()).abs() < 2e-3 * a, "{re} {a} {phi}");
            assert!((im - a * phi.sin()).abs() < 2e-3 * a, "{im} {a} {phi}");
        };
        check(pi, 0.3, 0.4);
        check(pz, 1e-5, -2.0);
        check(pu, 0.02, 0.0);
        assert!((id.c * id.c + id.s * id.s - 1.0).abs() < 1e-5);
        // excitation off once done
        assert_eq!(id.excite(0.5, 10.0), 0.5);
    }

    #[test]
    fn stop_aborts_and_ends_the_excitation() {
        let mut id = Sysid::default();
        id.start(exc(100.0, 5));
        for _ in 0..20 {
            id.record(0.0, 0.0, 0.0, None);
        }
        id.record(0.0, 0.0, 0.0, Some(SysidAbort::Fault));
        assert!(!id.running());
        assert_eq!(id.sums().phase, SysidPhase::Aborted);
        assert_eq!(id.sums().abort, SysidAbort::Fault);
        assert_eq!(id.excite(0.1, 1.0), 0.1);
        // the command stays within the limit while it runs
        id.start(exc(100.0, 5));
        for _ in 0..25 {
            id.record(0.0, 0.0, 0.0, None);
        }
        assert!(id.excite(0.999, 1.0) <= 1.0);
    }
}
