//! The settings of the loop (SI), their ranges, and why a set can be refused.

use crate::filter::FilterError;
use core::fmt;
use proto::catalogue::{self, ParamSpec, defaults, id};
use proto::{ParamId, Value};

/// The control law: one type for the loop, the node and the wire, defined in `proto`.
pub use proto::Mode;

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

    /// The catalogue key of the parameter this field is.
    pub const fn id(self) -> ParamId {
        match self {
            Self::Mode => id::MODE,
            Self::GOb => id::G_OB,
            Self::TauA => id::TAU_A,
            Self::TauB => id::TAU_B,
            Self::Kp => id::KP,
            Self::Ki => id::KI,
            Self::Kd => id::KD,
            Self::Kf => id::KF,
            Self::ZRef => id::Z_REF,
            Self::CurrentLimit => id::CURRENT_LIMIT,
        }
    }

    /// The field's catalogue entry: the one place its name, unit and range are written.
    pub const fn spec(self) -> &'static ParamSpec {
        match catalogue::spec(self.id()) {
            Some(spec) => spec,
            // Unreachable: `EVERY_FIELD_IS_IN_THE_CATALOGUE` checks every field at compile time.
            None => panic!("field without a catalogue entry"),
        }
    }

    /// Field name as in [`Params`] and the catalogue.
    pub const fn name(self) -> &'static str {
        self.spec().name
    }

    /// SI unit from the catalogue (empty for a dimensionless field).
    pub const fn unit(self) -> &'static str {
        self.spec().unit
    }

    /// Inclusive allowed range `(min, max)` of a numeric field (`Mode`: its codes), from the
    /// catalogue.
    ///
    /// `kf >= T/2`: a derivative filter faster than that puts the Tustin pole near `z = -1`
    /// (ringing at Nyquist). `tau >= 1e-4 s` keeps the observer bandwidth below Nyquist.
    /// `z_ref` stays 0.1 mm inside the ±0.3 mm protective clearance.
    pub const fn range(self) -> (f32, f32) {
        let spec = self.spec();
        match (spec.min, spec.max) {
            (Value::F32(lo), Value::F32(hi)) => (lo, hi),
            (Value::Enum(lo), Value::Enum(hi)) => (lo as f32, hi as f32),
            // Unreachable: the compile-time check below admits only f32 and enum entries.
            _ => (f32::NAN, f32::NAN),
        }
    }
}

/// Every field has a catalogue entry of a numeric (f32) or enum type, so [`Field::spec`] and
/// [`Field::range`] never take their unreachable arms.
const EVERY_FIELD_IS_IN_THE_CATALOGUE: () = {
    let mut i = 0;
    while i < Field::NUMERIC.len() + 1 {
        let field = if i == 0 {
            Field::Mode
        } else {
            Field::NUMERIC[i - 1]
        };
        match catalogue::spec(field.id()) {
            Some(spec) => assert!(matches!(
                (spec.min, spec.max),
                (Value::F32(_), Value::F32(_)) | (Value::Enum(_), Value::Enum(_))
            )),
            None => panic!("a Field without a catalogue entry"),
        }
        i += 1;
    }
};
const _: () = EVERY_FIELD_IS_IN_THE_CATALOGUE;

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
                let unit = field.unit();
                let sep = if unit.is_empty() { "" } else { " " };
                write!(
                    f,
                    "{} = {value}{sep}{unit} is outside {lo}..={hi}",
                    field.name()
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
}
