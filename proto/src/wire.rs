//! Fixed-width wire integers.
//!
//! postcard encodes `u16`/`u32` as varints by default; every multi-byte integer of this
//! protocol is fixed-width little-endian instead (`postcard::fixint::le`), so frame layouts
//! never depend on values and a DBC can describe them exactly. The newtypes carry that choice
//! in the type (and in the schema hash) instead of in a field attribute that is easy to forget.

use postcard_schema::Schema;
use postcard_schema::schema::{DataModelType, NamedType};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

macro_rules! fixed_le {
    ($(#[$doc:meta])* $name:ident, $int:ty, $n:literal, $schema_name:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
        pub struct $name(pub $int);

        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                postcard::fixint::le::serialize(&self.0, s)
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                postcard::fixint::le::deserialize(d).map($name)
            }
        }

        impl Schema for $name {
            const SCHEMA: &'static NamedType = &NamedType {
                name: $schema_name,
                ty: &DataModelType::Tuple(&[u8::SCHEMA; $n]),
            };
        }

        impl From<$int> for $name {
            fn from(v: $int) -> Self {
                $name(v)
            }
        }

        impl From<$name> for $int {
            fn from(v: $name) -> Self {
                v.0
            }
        }
    };
}

fixed_le!(
    /// A `u16` that is always 2 bytes little-endian on the wire.
    U16Le, u16, 2, "U16Le"
);
fixed_le!(
    /// A `u32` that is always 4 bytes little-endian on the wire.
    U32Le, u32, 4, "U32Le"
);
fixed_le!(
    /// An `i16` that is always 2 bytes little-endian (two's complement) on the wire.
    I16Le, i16, 2, "I16Le"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_width_not_varint() {
        let mut buf = [0u8; 8];
        assert_eq!(
            postcard::to_slice(&U32Le(1), &mut buf).unwrap(),
            &[1, 0, 0, 0]
        );
        assert_eq!(
            postcard::to_slice(&U32Le(0xDEAD_BEEF), &mut buf).unwrap(),
            &[0xEF, 0xBE, 0xAD, 0xDE]
        );
        assert_eq!(
            postcard::to_slice(&U16Le(0x1234), &mut buf).unwrap(),
            &[0x34, 0x12]
        );
        assert_eq!(
            postcard::to_slice(&I16Le(-2), &mut buf).unwrap(),
            &[0xFE, 0xFF]
        );
        let back: U32Le = postcard::from_bytes(&[0xEF, 0xBE, 0xAD, 0xDE]).unwrap();
        assert_eq!(back, U32Le(0xDEAD_BEEF));
    }
}
