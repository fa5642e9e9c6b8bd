//! Parameter keys, types and values.
//!
//! On the wire a value is 4 raw bytes ([`Raw`]); its type comes from the catalogue entry of the
//! key (as in miniconf's packed keys), so a key plus its value fits one single-frame message.

use postcard_schema::Schema;
use serde::{Deserialize, Serialize};

use crate::wire::U32Le;

/// Key of a parameter in the catalogue.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Schema,
)]
pub struct ParamId(pub u8);

/// Type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum ParamType {
    /// IEEE 754 binary32; must be finite.
    F32,
    /// Unsigned 32-bit integer.
    U32,
    /// Boolean: raw 0 or 1.
    Bool,
    /// One of the entry's named choices: raw index.
    Enum,
}

/// Who may write a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Schema)]
pub enum Access {
    /// Read-only (measured or fixed by the firmware).
    ReadOnly,
    /// Read-write.
    ReadWrite,
}

/// The 4 wire bytes of a value, little-endian: f32 bits, u32, bool (0/1) or enum index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, Schema)]
pub struct Raw(pub U32Le);

impl Raw {
    /// Raw bits.
    pub const fn bits(self) -> u32 {
        self.0.0
    }

    /// From raw bits.
    pub const fn from_bits(bits: u32) -> Raw {
        Raw(U32Le(bits))
    }
}

/// A typed parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// An f32 value.
    F32(f32),
    /// A u32 value.
    U32(u32),
    /// A boolean.
    Bool(bool),
    /// Index of a choice.
    Enum(u8),
}

impl Value {
    /// The type of this value.
    pub const fn ty(self) -> ParamType {
        match self {
            Value::F32(_) => ParamType::F32,
            Value::U32(_) => ParamType::U32,
            Value::Bool(_) => ParamType::Bool,
            Value::Enum(_) => ParamType::Enum,
        }
    }

    /// Its wire bytes.
    pub const fn to_raw(self) -> Raw {
        Raw::from_bits(match self {
            Value::F32(v) => v.to_bits(),
            Value::U32(v) => v,
            Value::Bool(v) => v as u32,
            Value::Enum(v) => v as u32,
        })
    }

    /// Reads wire bytes as type `ty`, without range checks; `None` if the bits are not a value
    /// of that type at all (bool other than 0/1, enum index above 255).
    pub const fn from_raw(ty: ParamType, raw: Raw) -> Option<Value> {
        let b = raw.bits();
        match ty {
            ParamType::F32 => Some(Value::F32(f32::from_bits(b))),
            ParamType::U32 => Some(Value::U32(b)),
            ParamType::Bool => match b {
                0 => Some(Value::Bool(false)),
                1 => Some(Value::Bool(true)),
                _ => None,
            },
            ParamType::Enum => {
                if b <= u8::MAX as u32 {
                    Some(Value::Enum(b as u8))
                } else {
                    None
                }
            }
        }
    }

    /// As f32 (integers converted), for tables and SI maths.
    pub fn as_f32(self) -> f32 {
        match self {
            Value::F32(v) => v,
            Value::U32(v) => v as f32,
            Value::Bool(v) => v as u8 as f32,
            Value::Enum(v) => v as f32,
        }
    }
}

impl core::fmt::Display for Value {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Value::F32(v) => write!(f, "{v}"),
            Value::U32(v) => write!(f, "{v}"),
            Value::Bool(v) => write!(f, "{v}"),
            Value::Enum(v) => write!(f, "{v}"),
        }
    }
}
