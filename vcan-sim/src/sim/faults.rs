//! Faults injected into the simulated pump (`vcan-sim run --inject`, the tests): what fails,
//! when, for how long. `docs/faults.md` gives each one's expected reaction.
//!
//! A fault is written `KIND@START[+DURATION][:VALUE]`, times in s or ms (`2s`, `2.5`,
//! `300ms`), on the simulated clock (a paced run's wall clock, `--fast`'s virtual one):
//!
//! | kind | what fails | value (default) | duration (default) |
//! | --- | --- | --- | --- |
//! | `sensor-stuck` | displacement code frozen at its value at START | - | to the end |
//! | `sensor-noise` | a Gaussian noise burst on the displacement sensor | µm rms (`30um`) | 0.2 s |
//! | `sensor-open` | displacement sensor output at 0 V (a broken wire: the ADC's low rail) | - | 0.1 s |
//! | `current-sensor` | current sensor output at 0 V (rail) | - | to the end |
//! | `amp-limit` | amplifier output driven to its supply rail whatever the command | `+` or `-` (`+`) | 20 ms |
//! | `reboot` | the node loses power: coil off, nothing on the bus, then a cold start from storage | - | 0.1 s dark |
//! | `frame-loss` | each frame to or from the node lost with this probability (seeded) | % (`10%`) | to the end |
//! | `delay` | each frame to or from the node delivered this late (order kept) | ms (`20ms`) | to the end |
//! | `store-fail` | every flash erase and program fails (`StorageError::Io`) | - | to the end |
//! | `bus-off` | the node's CAN controller off the bus, then recovered (in-process bus only) | - | 0.1 s |
//!
//! The sensor and amplifier faults act between the plant and the law ([`Injector`], inside
//! [`crate::sim::Simulation`]); the others on the node's bus and storage
//! (`crate::can::fault_bus`) and in the loop (`crate::can::run`).

use std::fmt;
use std::str::FromStr;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::plant::params::PlantParams;
use crate::plant::sensor::{Codes, Z_SENSOR_V_PER_M, volts_to_code};

/// What fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The displacement code frozen at its value when the fault starts.
    SensorStuck,
    /// Gaussian noise of this rms on the displacement sensor, m.
    SensorNoise {
        /// rms, m.
        rms_m: f64,
    },
    /// The displacement sensor's output at 0 V (the ADC reads code 0).
    SensorOpen,
    /// The current sensor's output at 0 V.
    CurrentSensor,
    /// The amplifier's output at its supply rail on this side (+1 or -1).
    AmpLimit {
        /// +1.0 or -1.0.
        side: f64,
    },
    /// The node and controller lose power; they start again from storage when it ends.
    Reboot,
    /// Each frame to or from the node lost with this probability.
    FrameLoss {
        /// Probability, 0..=1.
        probability: f64,
    },
    /// Each frame to or from the node delivered this much later, s.
    Delay {
        /// Delay, s.
        delay_s: f64,
    },
    /// Every flash erase and program fails.
    StoreFail,
    /// The node's CAN controller is bus-off (in-process bus only).
    BusOff,
}

impl FaultKind {
    /// Every kind's name, as written on the command line.
    pub const NAMES: [&'static str; 10] = [
        "sensor-stuck",
        "sensor-noise",
        "sensor-open",
        "current-sensor",
        "amp-limit",
        "reboot",
        "frame-loss",
        "delay",
        "store-fail",
        "bus-off",
    ];

    /// The name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            FaultKind::SensorStuck => "sensor-stuck",
            FaultKind::SensorNoise { .. } => "sensor-noise",
            FaultKind::SensorOpen => "sensor-open",
            FaultKind::CurrentSensor => "current-sensor",
            FaultKind::AmpLimit { .. } => "amp-limit",
            FaultKind::Reboot => "reboot",
            FaultKind::FrameLoss { .. } => "frame-loss",
            FaultKind::Delay { .. } => "delay",
            FaultKind::StoreFail => "store-fail",
            FaultKind::BusOff => "bus-off",
        }
    }

    /// Whether it acts between the plant and the law (a sensor or the amplifier), not on the
    /// node's bus, storage or power.
    pub fn acts_on_the_plant(&self) -> bool {
        matches!(
            self,
            FaultKind::SensorStuck
                | FaultKind::SensorNoise { .. }
                | FaultKind::SensorOpen
                | FaultKind::CurrentSensor
                | FaultKind::AmpLimit { .. }
        )
    }

    /// The duration when none is written, s (infinite: to the end of the run).
    fn default_duration_s(&self) -> f64 {
        match self {
            FaultKind::SensorNoise { .. } => 0.2,
            FaultKind::SensorOpen | FaultKind::Reboot | FaultKind::BusOff => 0.1,
            FaultKind::AmpLimit { .. } => 0.02,
            _ => f64::INFINITY,
        }
    }
}

/// One fault: what, from when, until when (simulated time, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What fails.
    pub kind: FaultKind,
    /// Start, s.
    pub start_s: f64,
    /// End, s (`INFINITY`: to the end of the run).
    pub end_s: f64,
}

impl Fault {
    /// Whether the fault is present at `t` (s): `start <= t < end`.
    pub fn active(&self, t: f64) -> bool {
        t >= self.start_s && t < self.end_s
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}s", self.kind.name(), self.start_s)?;
        if self.end_s.is_finite() {
            write!(f, "+{}s", round_us(self.end_s - self.start_s))?;
        }
        match self.kind {
            FaultKind::SensorNoise { rms_m } => write!(f, ":{}um", round_us(rms_m * 1e6)),
            FaultKind::AmpLimit { side } => write!(f, ":{}", if side > 0.0 { '+' } else { '-' }),
            FaultKind::FrameLoss { probability } => write!(f, ":{}%", probability * 100.0),
            FaultKind::Delay { delay_s } => write!(f, ":{}ms", round_us(delay_s * 1e3)),
            _ => Ok(()),
        }
    }
}

/// Rounds to six decimals (a printed spec reads as written).
fn round_us(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// A time with an optional unit: `2`, `2s`, `2.5s`, `300ms`; finite and not negative.
fn parse_time(s: &str, what: &str) -> Result<f64, String> {
    let s = s.trim();
    let (num, scale) = if let Some(n) = s.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = s.strip_suffix('s') {
        (n, 1.0)
    } else {
        (s, 1.0)
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("`{s}`: {what} must be a time such as 2s, 2.5 or 300ms"))?;
    if !v.is_finite() || v < 0.0 {
        return Err(format!("`{s}`: {what} must be finite and not negative"));
    }
    Ok(v * scale)
}

/// A number with an optional unit suffix, finite.
fn parse_number(s: &str, suffix: &str, what: &str) -> Result<f64, String> {
    let s = s.trim();
    let v: f64 = s
        .strip_suffix(suffix)
        .unwrap_or(s)
        .parse()
        .map_err(|_| format!("`{s}`: {what} must be a number (e.g. 10{suffix})"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}`: {what} must be finite"))
    }
}

fn parse_kind(name: &str, value: Option<&str>) -> Result<FaultKind, String> {
    let no_value = |k: FaultKind| match value {
        None => Ok(k),
        Some(v) => Err(format!("`{name}` takes no value (got `:{v}`)")),
    };
    match name {
        "sensor-stuck" => no_value(FaultKind::SensorStuck),
        "sensor-open" => no_value(FaultKind::SensorOpen),
        "current-sensor" => no_value(FaultKind::CurrentSensor),
        "reboot" => no_value(FaultKind::Reboot),
        "store-fail" => no_value(FaultKind::StoreFail),
        "bus-off" => no_value(FaultKind::BusOff),
        "sensor-noise" => {
            let um = value.map_or(Ok(30.0), |v| parse_number(v, "um", "noise rms"))?;
            if !(um > 0.0 && um <= 1000.0) {
                return Err(format!("noise {um} um rms: must be in (0, 1000]"));
            }
            Ok(FaultKind::SensorNoise { rms_m: um / 1e6 })
        }
        "amp-limit" => match value.map(str::trim) {
            None | Some("+") => Ok(FaultKind::AmpLimit { side: 1.0 }),
            Some("-") => Ok(FaultKind::AmpLimit { side: -1.0 }),
            Some(v) => Err(format!("`{v}`: amp-limit's rail is + or -")),
        },
        "frame-loss" => {
            let pct = value.map_or(Ok(10.0), |v| parse_number(v, "%", "frame loss"))?;
            if !(0.0..=100.0).contains(&pct) {
                return Err(format!("frame loss {pct} %: must be in 0..=100"));
            }
            Ok(FaultKind::FrameLoss {
                probability: pct / 100.0,
            })
        }
        "delay" => {
            let ms = value.map_or(Ok(20.0), |v| parse_number(v, "ms", "delay"))?;
            if !(0.0..=10_000.0).contains(&ms) {
                return Err(format!("delay {ms} ms: must be in 0..=10000"));
            }
            Ok(FaultKind::Delay { delay_s: ms / 1e3 })
        }
        other => Err(format!(
            "unknown fault `{other}`; one of: {}",
            FaultKind::NAMES.join(", ")
        )),
    }
}

impl FromStr for Fault {
    type Err = String;

    /// `KIND@START[+DURATION][:VALUE]`, e.g. `sensor-stuck@2s`, `frame-loss@0+10s:20%`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (head, value) = match s.split_once(':') {
            Some((h, v)) => (h, Some(v)),
            None => (s, None),
        };
        let (name, when) = head.split_once('@').ok_or_else(|| {
            format!("`{s}`: expected KIND@START[+DURATION][:VALUE], e.g. sensor-stuck@2s")
        })?;
        let kind = parse_kind(name.trim(), value)?;
        let (start, duration) = match when.split_once('+') {
            Some((a, d)) => (a, Some(d)),
            None => (when, None),
        };
        let start_s = parse_time(start, "start")?;
        let duration_s = match duration {
            Some(d) => parse_time(d, "duration")?,
            None => kind.default_duration_s(),
        };
        if duration_s <= 0.0 {
            return Err(format!("`{s}`: the duration must be positive"));
        }
        Ok(Fault {
            kind,
            start_s,
            end_s: start_s + duration_s,
        })
    }
}

/// The sensor and amplifier faults of a run, applied between the plant and the law.
#[derive(Debug, Clone)]
pub struct Injector {
    faults: Vec<Fault>,
    rng: ChaCha8Rng,
    stuck_z: Option<u16>,
    /// Command that drives the amplifier's output into its supply rail, V (a margin over
    /// `supply / k_amp` plus the current feedback at the current limit).
    rail_u: f64,
}

impl Injector {
    /// The sensor and amplifier faults among `faults` (the rest are ignored here), with noise
    /// drawn from `seed`, on the amplifier of `plant`.
    pub fn new(faults: &[Fault], seed: u64, plant: &PlantParams) -> Self {
        Self {
            faults: faults
                .iter()
                .filter(|f| f.kind.acts_on_the_plant())
                .copied()
                .collect(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xFA17),
            stuck_z: None,
            rail_u: 2.0 * (plant.supply_v / plant.k_amp + plant.k_is * plant.current_limit_a),
        }
    }

    /// Whether it has anything to do.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// The codes the law sees at `t` instead of the sensors' `codes`.
    pub fn codes(&mut self, t: f64, mut codes: Codes) -> Codes {
        let mut stuck = false;
        for f in &self.faults {
            if !f.active(t) {
                continue;
            }
            match f.kind {
                FaultKind::SensorStuck => {
                    stuck = true;
                    codes.z = *self.stuck_z.get_or_insert(codes.z);
                }
                FaultKind::SensorNoise { rms_m } => {
                    let n = Normal::new(0.0, rms_m * Z_SENSOR_V_PER_M)
                        .expect("validated: finite, positive")
                        .sample(&mut self.rng);
                    let v = f64::from(codes.z) * crate::plant::sensor::VOLT_PER_LSB + n;
                    codes.z = volts_to_code(v);
                }
                FaultKind::SensorOpen => codes.z = 0,
                FaultKind::CurrentSensor => codes.i = 0,
                _ => {}
            }
        }
        if !stuck {
            self.stuck_z = None;
        }
        codes
    }

    /// The amplifier reference the plant gets at `t` instead of the law's `u`.
    pub fn command(&self, t: f64, u: f64) -> f64 {
        self.faults
            .iter()
            .find_map(|f| match f.kind {
                FaultKind::AmpLimit { side } if f.active(t) => Some(side * self.rail_u),
                _ => None,
            })
            .unwrap_or(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(s: &str) -> Fault {
        s.parse().unwrap_or_else(|e| panic!("{s}: {e}"))
    }

    #[test]
    fn specs_parse_with_units_and_defaults() {
        let stuck = f("sensor-stuck@2.0s");
        assert_eq!(stuck.kind, FaultKind::SensorStuck);
        assert_eq!((stuck.start_s, stuck.end_s), (2.0, f64::INFINITY));
        let open = f("sensor-open@1500ms+50ms");
        assert!((open.start_s - 1.5).abs() < 1e-12 && (open.end_s - 1.55).abs() < 1e-12);
        assert_eq!(f("reboot@3").end_s, 3.1);
        assert_eq!(
            f("frame-loss@0+10s:25%").kind,
            FaultKind::FrameLoss { probability: 0.25 }
        );
        assert_eq!(f("delay@1s:50ms").kind, FaultKind::Delay { delay_s: 0.05 });
        assert_eq!(f("amp-limit@1s:-").kind, FaultKind::AmpLimit { side: -1.0 });
        assert_eq!(
            f("sensor-noise@1s:40um").kind,
            FaultKind::SensorNoise { rms_m: 40e-6 }
        );
        // A spec prints as it parses.
        for s in [
            "frame-loss@0+10s:25%",
            "sensor-noise@1s+0.2s:40um",
            "amp-limit@1s+0.02s:-",
        ] {
            assert_eq!(f(&f(s).to_string()), f(s), "{s}");
        }
    }

    #[test]
    fn bad_specs_are_refused_with_a_reason() {
        for (s, why) in [
            ("sensor-stuck", "expected KIND@START"),
            ("sensor-melt@2s", "unknown fault"),
            ("sensor-stuck@-1s", "not negative"),
            ("sensor-stuck@2s+0s", "positive"),
            ("frame-loss@0:150%", "0..=100"),
            ("reboot@1s:3", "takes no value"),
            ("amp-limit@1s:up", "+ or -"),
            ("delay@1s:soon", "must be a number"),
            ("sensor-noise@1s:nanum", "finite"),
        ] {
            let e = s.parse::<Fault>().expect_err(s);
            assert!(e.contains(why), "{s}: {e}");
        }
    }

    #[test]
    fn sensor_faults_change_the_codes_only_while_active() {
        let plant = PlantParams::paper();
        let faults = [
            f("sensor-stuck@1s+1s"),
            f("current-sensor@3s+1s"),
            f("amp-limit@5s+10ms:-"),
        ];
        let mut inj = Injector::new(&faults, 1, &plant);
        let c = |z| Codes { z, i: 2048 };
        assert_eq!(inj.codes(0.5, c(100)), c(100));
        assert_eq!(inj.codes(1.0, c(200)).z, 200);
        assert_eq!(
            inj.codes(1.5, c(300)).z,
            200,
            "stuck at its value at the start"
        );
        assert_eq!(inj.codes(2.0, c(400)).z, 400, "released at the end");
        assert_eq!(inj.codes(3.5, c(400)).i, 0);
        assert_eq!(inj.command(4.0, 0.1), 0.1);
        let rail = inj.command(5.005, 0.1);
        // Beyond what the amplifier can turn into volts at any current: its output is the rail.
        let v = PlantParams::paper();
        assert!(
            v.k_amp * (rail + v.k_is * v.current_limit_a) <= -v.supply_v,
            "{rail}"
        );
        assert_eq!(inj.command(5.01, 0.1), 0.1);
    }

    #[test]
    fn a_noise_burst_has_its_rms_and_is_seeded() {
        let plant = PlantParams::paper();
        let faults = [f("sensor-noise@0+10s:20um")];
        let (mut a, mut b) = (
            Injector::new(&faults, 3, &plant),
            Injector::new(&faults, 3, &plant),
        );
        let n = 20_000;
        let mut sum2 = 0.0;
        for k in 0..n {
            let t = f64::from(k) * 1e-4;
            let (ca, cb) = (
                a.codes(t, Codes { z: 2048, i: 2048 }),
                b.codes(t, Codes { z: 2048, i: 2048 }),
            );
            assert_eq!(ca, cb);
            let dz = crate::plant::sensor::code_to_z(ca.z) - crate::plant::sensor::code_to_z(2048);
            sum2 += dz * dz;
        }
        let rms = (sum2 / f64::from(n)).sqrt();
        assert!((rms - 20e-6).abs() < 1e-6, "{rms}");
        assert_eq!(
            a.codes(10.0, Codes { z: 2048, i: 7 }),
            Codes { z: 2048, i: 7 }
        );
    }
}
