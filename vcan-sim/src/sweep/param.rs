//! The numeric quantities a sweep can vary, with their TOML keys, units, defaults and valid
//! ranges.
//!
//! Plant quantities are *factors* on the paper's pump (1 = nominal, `crate::plant::params`), so a
//! spread reads as a tolerance; `kxz` scales the stiffness at all three table positions and
//! `kxz_minus` / `kxz_centre` / `kxz_plus` one of them on top (the same for `kiz`, which scales
//! both the small-signal and the 0.4 A current stiffness, and for `inductance`). The controller's
//! quantities are absolute, in the units of their keys, defaulting to the shipped tuning; the
//! controller's own validation (`controller::Params::validate`) decides their ranges.

use serde::Serialize;

use crate::experiments::dec;
use controller::Params;

/// A numeric quantity of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[allow(missing_docs)] // each variant's meaning is in `Param::ALL`'s table
pub enum Param {
    Kxz,
    KxzMinus,
    KxzCentre,
    KxzPlus,
    Kiz,
    KizMinus,
    KizCentre,
    KizPlus,
    Inductance,
    InductanceMinus,
    InductanceCentre,
    InductancePlus,
    Mass,
    SensorGain,
    GOb,
    TauAMs,
    TauBMs,
    Kp,
    KiS,
    KdS,
    KfS,
    SineAmplitude,
    SineFreqHz,
    ImpactRateHz,
    ImpactMedian,
    ImpactLogSigma,
    ImpactPulseMs,
    ImpactPositiveFraction,
}

/// The TOML section a quantity is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// `[plant]`: factors on the paper's pump.
    Plant,
    /// `[controller]`: the controller's settings.
    Controller,
    /// `[disturbance]`.
    Disturbance,
}

/// What values a quantity accepts (checked on every value a run can take).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Domain {
    /// A factor: above 0, at most 10.
    Factor,
    /// A closed interval.
    Closed(f64, f64),
    /// Above the bound (open), at most the second.
    AboveAtMost(f64, f64),
    /// Whatever `controller::Params::validate` accepts.
    Controller,
}

impl Domain {
    /// Whether `v` is in the domain (for `Controller`, the caller asks the controller).
    pub fn contains(self, v: f64) -> bool {
        match self {
            Domain::Factor => v > 0.0 && v <= 10.0,
            Domain::Closed(lo, hi) => (lo..=hi).contains(&v),
            Domain::AboveAtMost(lo, hi) => v > lo && v <= hi,
            Domain::Controller => true,
        }
    }

    /// The domain in words.
    pub fn describe(self) -> String {
        match self {
            Domain::Factor => "a factor in (0, 10]".into(),
            Domain::Closed(lo, hi) => format!("in [{lo}, {hi}]"),
            Domain::AboveAtMost(lo, hi) => format!("in ({lo}, {hi}]"),
            Domain::Controller => "what the controller accepts".into(),
        }
    }
}

/// One row of the quantity table.
#[derive(Debug, Clone, Copy)]
pub struct Info {
    /// The quantity.
    pub param: Param,
    /// Its section.
    pub section: Section,
    /// Its key in the section and its column in the CSV.
    pub key: &'static str,
    /// Unit (empty: a factor or a fraction).
    pub unit: &'static str,
    /// Valid values.
    pub domain: Domain,
}

const fn info(
    param: Param,
    section: Section,
    key: &'static str,
    unit: &'static str,
    domain: Domain,
) -> Info {
    Info {
        param,
        section,
        key,
        unit,
        domain,
    }
}

use Domain::{AboveAtMost, Closed, Factor};
use Section::{Controller as Ctl, Disturbance as Dist, Plant as Pl};

impl Param {
    /// Every quantity, in CSV column order.
    pub const ALL: [Info; 28] = [
        info(Param::Kxz, Pl, "kxz", "", Factor),
        info(Param::KxzMinus, Pl, "kxz_minus", "", Factor),
        info(Param::KxzCentre, Pl, "kxz_centre", "", Factor),
        info(Param::KxzPlus, Pl, "kxz_plus", "", Factor),
        info(Param::Kiz, Pl, "kiz", "", Factor),
        info(Param::KizMinus, Pl, "kiz_minus", "", Factor),
        info(Param::KizCentre, Pl, "kiz_centre", "", Factor),
        info(Param::KizPlus, Pl, "kiz_plus", "", Factor),
        info(Param::Inductance, Pl, "inductance", "", Factor),
        info(Param::InductanceMinus, Pl, "inductance_minus", "", Factor),
        info(Param::InductanceCentre, Pl, "inductance_centre", "", Factor),
        info(Param::InductancePlus, Pl, "inductance_plus", "", Factor),
        info(Param::Mass, Pl, "mass", "", Factor),
        info(Param::SensorGain, Pl, "sensor_gain", "", Factor),
        info(Param::GOb, Ctl, "g_ob", "", Domain::Controller),
        info(Param::TauAMs, Ctl, "tau_a_ms", "ms", Domain::Controller),
        info(Param::TauBMs, Ctl, "tau_b_ms", "ms", Domain::Controller),
        info(Param::Kp, Ctl, "kp", "V/m", Domain::Controller),
        info(Param::KiS, Ctl, "ki_s", "s", Domain::Controller),
        info(Param::KdS, Ctl, "kd_s", "s", Domain::Controller),
        info(Param::KfS, Ctl, "kf_s", "s", Domain::Controller),
        info(
            Param::SineAmplitude,
            Dist,
            "sine_amplitude",
            "N or V",
            Closed(0.0, 1e3),
        ),
        // below the 5 kHz Nyquist frequency of the loop
        info(
            Param::SineFreqHz,
            Dist,
            "sine_freq_hz",
            "Hz",
            AboveAtMost(0.0, 5e3),
        ),
        info(
            Param::ImpactRateHz,
            Dist,
            "impact_rate_hz",
            "1/s",
            Closed(0.0, 1e4),
        ),
        info(
            Param::ImpactMedian,
            Dist,
            "impact_median",
            "N or V",
            AboveAtMost(0.0, 1e3),
        ),
        info(
            Param::ImpactLogSigma,
            Dist,
            "impact_log_sigma",
            "",
            Closed(0.0, 3.0),
        ),
        info(
            Param::ImpactPulseMs,
            Dist,
            "impact_pulse_ms",
            "ms",
            AboveAtMost(0.0, 1e3),
        ),
        info(
            Param::ImpactPositiveFraction,
            Dist,
            "impact_positive_fraction",
            "",
            Closed(0.0, 1.0),
        ),
    ];

    /// Number of quantities.
    pub const COUNT: usize = Self::ALL.len();

    /// Position in [`Param::ALL`] (and in a run's value array).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The quantity's table row.
    pub fn info(self) -> &'static Info {
        &Self::ALL[self.index()]
    }

    /// Its TOML key and CSV column.
    pub fn key(self) -> &'static str {
        self.info().key
    }

    /// The quantity whose key is `key`.
    pub fn from_key(key: &str) -> Option<Param> {
        Self::ALL.iter().find(|i| i.key == key).map(|i| i.param)
    }

    /// Its value when the spec does not set it: 1 for the plant's factors, the shipped tuning
    /// for the controller, and for the disturbance no sine, no impacts, and otherwise the
    /// impacts of `crate::sim::disturbance::ImpactSpec::default()`.
    pub fn default_value(self) -> f64 {
        let p = Params::SHIPPED;
        let imp = crate::sim::disturbance::ImpactSpec::default();
        match self {
            Param::GOb => dec(p.g_ob),
            Param::TauAMs => dec(p.tau_a * 1e3),
            Param::TauBMs => dec(p.tau_b * 1e3),
            Param::Kp => dec(p.kp),
            Param::KiS => dec(p.ki),
            Param::KdS => dec(p.kd),
            Param::KfS => dec(p.kf),
            Param::SineAmplitude | Param::ImpactRateHz => 0.0,
            Param::SineFreqHz => 50.0,
            Param::ImpactMedian => imp.median,
            Param::ImpactLogSigma => imp.log_sigma,
            Param::ImpactPulseMs => imp.pulse_s * 1e3,
            Param::ImpactPositiveFraction => imp.positive_fraction,
            _ => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_variant_order_with_unique_keys() {
        for (k, i) in Param::ALL.iter().enumerate() {
            assert_eq!(i.param.index(), k, "{}", i.key);
            assert_eq!(Param::from_key(i.key), Some(i.param));
        }
        let defaults: Vec<f64> = Param::ALL.iter().map(|i| i.param.default_value()).collect();
        for (i, v) in Param::ALL.iter().zip(&defaults) {
            assert!(
                i.domain.contains(*v),
                "default {v} of {} outside {:?}",
                i.key,
                i.domain
            );
        }
        assert_eq!(Param::TauAMs.default_value(), 0.3);
    }
}
