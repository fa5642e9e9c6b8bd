//! The settings of the loop (SI), their ranges, and why a set can be refused.

use crate::filter::FilterError;
use core::fmt;
use proto::catalogue::defaults;

/// The control law in force.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Mode {
    /// PID of eq. 5 alone (the observers keep running, unused).
    Pid = 0,
    /// Conventional DOB: PID + displacement observer (DOB B) only; CDOB with `g_ob = 0`.
    Dob = 1,
    /// Cascade DOB: PID + `g_ob d1 + (1 - g_ob) d2` (eq. 8).
    #[default]
    Cdob = 2,
}

impl Mode {
    /// All modes, in code order.
    pub const ALL: [Mode; 3] = [Mode::Pid, Mode::Dob, Mode::Cdob];

    /// From the wire code (`Mode as u8`).
    pub const fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::Pid),
            1 => Some(Self::Dob),
            2 => Some(Self::Cdob),
            _ => None,
        }
    }

    /// Lower-case name (`pid`, `dob`, `cdob`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::Pid => "pid",
            Self::Dob => "dob",
            Self::Cdob => "cdob",
        }
    }
}

/// Names one field of [`Params`] (for errors and catalogues).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Field {
    /// [`Params::mode`].
    Mode,
    /// [`Params::g_ob`].
    GOb,
    /// [`Params::tau_a`].
    TauA,
    /// [`Params::tau_b`].
    TauB,
    /// [`Params::kp`].
    Kp,
    /// [`Params::ki`].
    Ki,
    /// [`Params::kd`].
    Kd,
    /// [`Params::kf`].
    Kf,
    /// [`Params::z_ref`].
    ZRef,
    /// [`Params::current_limit`].
    CurrentLimit,
}

impl Field {
    /// The numeric fields, in declaration order.
    pub const NUMERIC: [Field; 9] = [
        Field::GOb,
        Field::TauA,
        Field::TauB,
        Field::Kp,
        Field::Ki,
        Field::Kd,
        Field::Kf,
        Field::ZRef,
        Field::CurrentLimit,
    ];

    /// Field name as in [`Params`].
    pub const fn name(self) -> &'static str {
        match self {
            Self::Mode => "mode",
            Self::GOb => "g_ob",
            Self::TauA => "tau_a",
            Self::TauB => "tau_b",
            Self::Kp => "kp",
            Self::Ki => "ki",
            Self::Kd => "kd",
            Self::Kf => "kf",
            Self::ZRef => "z_ref",
            Self::CurrentLimit => "current_limit",
        }
    }

    /// SI unit.
    pub const fn unit(self) -> &'static str {
        match self {
            Self::Mode | Self::GOb => "1",
            Self::TauA | Self::TauB | Self::Ki | Self::Kd | Self::Kf => "s",
            Self::Kp => "V/m",
            Self::ZRef => "m",
            Self::CurrentLimit => "A",
        }
    }

    /// Inclusive allowed range `(min, max)` of a numeric field (`Mode`: its codes).
    ///
    /// `kf >= T/2`: a derivative filter faster than that puts the Tustin pole near `z = -1`
    /// (ringing at Nyquist). `tau >= 1e-4 s` keeps the observer bandwidth below Nyquist.
    /// `z_ref` stays 0.1 mm inside the ±0.3 mm protective clearance.
    pub const fn range(self) -> (f32, f32) {
        match self {
            Self::Mode => (0.0, 2.0),
            Self::GOb => (0.0, 1.0),
            Self::TauA | Self::TauB => (1e-4, 1e-2),
            Self::Kp => (1.0, 1e5),
            Self::Ki => (1e-3, 10.0),
            Self::Kd => (0.0, 0.1),
            Self::Kf => (5e-5, 0.1),
            Self::ZRef => (-0.2e-3, 0.2e-3),
            Self::CurrentLimit => (0.05, 1.5),
        }
    }
}

/// Why a parameter set was refused. A refused set changes nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ParamError {
    /// The field is NaN or infinite.
    NonFinite {
        /// Which field.
        field: Field,
    },
    /// The field is outside [`Field::range`].
    OutOfRange {
        /// Which field.
        field: Field,
        /// The refused value.
        value: f32,
    },
    /// The nominal model handed to `Controller::with_model` has a non-finite or non-positive
    /// parameter.
    InvalidModel,
    /// The field is in range but its filter could not be built.
    Unrealisable {
        /// Which field.
        field: Field,
        /// The filter builder's reason.
        source: FilterError,
    },
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite { field } => write!(f, "{} is not finite", field.name()),
            Self::OutOfRange { field, value } => {
                let (lo, hi) = field.range();
                write!(
                    f,
                    "{} = {value} {} is outside {lo}..={hi}",
                    field.name(),
                    field.unit()
                )
            }
            Self::InvalidModel => {
                f.write_str("nominal model has a non-finite or non-positive value")
            }
            Self::Unrealisable { field, source } => {
                write!(f, "{}: {source}", field.name())
            }
        }
    }
}

impl core::error::Error for ParamError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Unrealisable { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// The settings of the loop, SI. `Default` is the shipped tuning (see `docs/control.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Control law.
    pub mode: Mode,
    /// Fusion weight of DOB A in eq. 8, `0..=1` (CDOB mode).
    pub g_ob: f32,
    /// `G_LA` time constant (eq. 16), s.
    pub tau_a: f32,
    /// `G_LB` time constant (eq. 16), s.
    pub tau_b: f32,
    /// Proportional gain, V/m (amplifier reference per metre of error).
    pub kp: f32,
    /// Integral time of eq. 5, s.
    pub ki: f32,
    /// Derivative time of eq. 5, s.
    pub kd: f32,
    /// Derivative filter time constant of eq. 5, s.
    pub kf: f32,
    /// Setpoint: axial position to hold, m.
    pub z_ref: f32,
    /// Coil current limit, A (the command saturates at `current_limit / k_wz` volts).
    pub current_limit: f32,
}

impl Default for Params {
    fn default() -> Self {
        Self::SHIPPED
    }
}

impl Params {
    /// The shipped tuning (`Default`). PID gains from the design in `docs/control.md`,
    /// asserted by `analysis` tests.
    ///
    /// The numbers live once, in the protocol's catalogue (`proto::catalogue::defaults`), which
    /// is what a host reads as each parameter's default; the mode is checked against
    /// `defaults::MODE` by the node's tests.
    pub const SHIPPED: Self = Self {
        mode: Mode::Cdob,
        g_ob: defaults::G_OB,
        tau_a: defaults::TAU_A,
        tau_b: defaults::TAU_B,
        kp: defaults::KP,
        ki: defaults::KI,
        kd: defaults::KD,
        kf: defaults::KF,
        z_ref: defaults::Z_REF,
        current_limit: defaults::CURRENT_LIMIT,
    };

    /// The value of a numeric field (`Mode`: its code).
    pub fn get(&self, field: Field) -> f32 {
        match field {
            Field::Mode => self.mode as u8 as f32,
            Field::GOb => self.g_ob,
            Field::TauA => self.tau_a,
            Field::TauB => self.tau_b,
            Field::Kp => self.kp,
            Field::Ki => self.ki,
            Field::Kd => self.kd,
            Field::Kf => self.kf,
            Field::ZRef => self.z_ref,
            Field::CurrentLimit => self.current_limit,
        }
    }

    /// Checks every numeric field for finiteness and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        for field in Field::NUMERIC {
            let value = self.get(field);
            if !value.is_finite() {
                return Err(ParamError::NonFinite { field });
            }
            let (lo, hi) = field.range();
            if !(lo..=hi).contains(&value) {
                return Err(ParamError::OutOfRange { field, value });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_is_valid() {
        assert_eq!(Params::default().validate(), Ok(()));
    }

    #[test]
    fn refuses_nan_and_range() {
        let p = Params {
            tau_b: f32::NAN,
            ..Params::default()
        };
        assert_eq!(
            p.validate(),
            Err(ParamError::NonFinite { field: Field::TauB })
        );
        let p = Params {
            g_ob: 1.5,
            ..Params::default()
        };
        assert!(matches!(
            p.validate(),
            Err(ParamError::OutOfRange {
                field: Field::GOb,
                ..
            })
        ));
        let p = Params {
            z_ref: 0.35e-3,
            ..Params::default()
        };
        assert!(p.validate().is_err());
    }

    #[test]
    fn mode_codes_round_trip() {
        for m in Mode::ALL {
            assert_eq!(Mode::from_u8(m as u8), Some(m));
        }
        assert_eq!(Mode::from_u8(3), None);
    }
}
