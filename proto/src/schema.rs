//! The schema hash: a host refuses a node whose hash or protocol version differs.
//!
//! FNV-1a (64 bit) over the postcard-schema of every message type (names, fields, variants,
//! wire types — the fixed-width integers are distinct types, so a layout change shows) and
//! over every catalogue entry's key, name, type, unit, range, default, access and persistence.
//! Docs are left out: rewording a doc string does not break compatibility. Computed at compile
//! time.

use postcard_schema::Schema;
use postcard_schema::key::hash::fnv1a64::hash_ty_path;

use crate::catalogue::{CATALOGUE, ParamSpec};
use crate::messages::{Descriptor, FaultEvent, Heartbeat, Request, Response};
use crate::telemetry::{self, Channel, Field, FieldKind, TelemetryFrame};
use crate::value::Value;

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

const fn fnv(mut h: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(FNV_PRIME);
        i += 1;
    }
    h
}

const fn value_bits(v: Value) -> [u8; 5] {
    let tag = v.ty() as u8;
    let b = v.to_raw().bits().to_le_bytes();
    [tag, b[0], b[1], b[2], b[3]]
}

/// An entry's fields before its choices, in hash order: shared by the compile-time hash of
/// [`CATALOGUE`] and the run-time hash of a catalogue read from a node.
const fn hash_entry_head(mut h: u64, p: &ParamSpec, name: &[u8], unit: &[u8]) -> u64 {
    h = fnv(h, &[p.id.0, p.ty as u8, p.access as u8, p.persisted as u8]);
    h = fnv(h, name);
    h = fnv(h, &[0]);
    h = fnv(h, unit);
    h = fnv(h, &[0]);
    h = fnv(h, &value_bits(p.min));
    h = fnv(h, &value_bits(p.max));
    fnv(h, &value_bits(p.default))
}

const fn hash_entry(mut h: u64, p: &ParamSpec) -> u64 {
    h = hash_entry_head(h, p, p.name.as_bytes(), p.unit.as_bytes());
    let mut i = 0;
    while i < p.choices.len() {
        h = fnv(h, p.choices[i].as_bytes());
        h = fnv(h, &[0]);
        i += 1;
    }
    h
}

const fn hash_type<T: Schema + ?Sized>(h: u64, path: &str) -> u64 {
    fnv(h, &hash_ty_path::<T>(path))
}

/// The hash state after this build's message schemas, before the catalogue.
const MESSAGES_HASH: u64 = {
    let mut h = FNV_OFFSET;
    h = hash_type::<Request>(h, "amb/request");
    h = hash_type::<Response<'static>>(h, "amb/response");
    h = hash_type::<Heartbeat>(h, "amb/heartbeat");
    h = hash_type::<FaultEvent>(h, "amb/fault_event");
    // The telemetry frames are bit-packed, not postcard: their field tables are the schema.
    let mut f = 0;
    while f < TelemetryFrame::ALL.len() {
        h = fnv(h, TelemetryFrame::ALL[f].name().as_bytes());
        h = hash_fields(h, TelemetryFrame::ALL[f].fields());
        f += 1;
    }
    // The telemetry scales are part of the layout: a receiver with other factors would
    // misread every value.
    let mut c = 0;
    while c < Channel::VALUES.len() {
        h = fnv(h, &Channel::VALUES[c].per_lsb_f64().to_bits().to_le_bytes());
        h = fnv(h, &Channel::VALUES[c].code_offset().to_le_bytes());
        c += 1;
    }
    h = fnv(h, &telemetry::NOT_AVAILABLE.to_le_bytes());
    h = fnv(
        h,
        &[
            telemetry::STATE_NOT_AVAILABLE,
            telemetry::FAULTS_NOT_AVAILABLE,
        ],
    );
    h
};

/// Every field's name, position, width and content.
const fn hash_fields(mut h: u64, fields: &[Field]) -> u64 {
    let mut k = 0;
    while k < fields.len() {
        let f = &fields[k];
        h = fnv(h, f.name.as_bytes());
        let (tag, channel, slot) = match f.kind {
            FieldKind::Counter => (0, 0, 0),
            FieldKind::Value(c, None) => (1, c as u8, 0),
            FieldKind::Value(c, Some(s)) => (2, c as u8, s as u8),
            FieldKind::State => (3, 0, 0),
            FieldKind::Faults(s) => (4, 0, s as u8),
        };
        h = fnv(h, &[0, f.start, f.bits, tag, channel, slot]);
        k += 1;
    }
    h
}

const fn fold(h: u64) -> u32 {
    (h ^ (h >> 32)) as u32
}

const fn compute() -> u64 {
    let mut h = MESSAGES_HASH;
    let mut i = 0;
    while i < CATALOGUE.len() {
        h = hash_entry(h, &CATALOGUE[i]);
        i += 1;
    }
    h
}

/// 64-bit schema hash.
pub const SCHEMA_HASH_64: u64 = compute();

/// 32-bit schema hash as sent in `Info` (the two halves of [`SCHEMA_HASH_64`] xor-folded).
pub const SCHEMA_HASH: u32 = fold(SCHEMA_HASH_64);

/// The schema hash of a node that has this build's messages and serves `entries` (its
/// catalogue in `Describe` order; the descriptors' current values and docs are not hashed).
///
/// A host that reads the catalogue of a node whose `Info` reports another hash checks it with
/// this: equal, the catalogue it read is the one the node's hash stands for (and the node's
/// messages are this build's); different, it is not (a lost or changed entry, or other
/// messages under the same protocol version).
pub fn schema_hash_of<'a>(entries: impl IntoIterator<Item = Descriptor<'a>>) -> u32 {
    let mut h = MESSAGES_HASH;
    for d in entries {
        // A descriptor's range and default are of the entry's own type.
        let typed = |raw| Value::from_raw(d.ty, raw).unwrap_or(Value::U32(raw.bits()));
        let spec = ParamSpec {
            id: d.id,
            name: "",
            ty: d.ty,
            unit: "",
            min: typed(d.min),
            max: typed(d.max),
            default: typed(d.default),
            access: d.access,
            persisted: d.persisted,
            choices: &[],
            doc: "",
        };
        h = hash_entry_head(h, &spec, d.name.as_bytes(), d.unit.as_bytes());
        for choice in d.choices.split('|').filter(|c| !c.is_empty()) {
            h = fnv(h, choice.as_bytes());
            h = fnv(h, &[0]);
        }
    }
    fold(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::value::Raw;

    #[test]
    fn hash_sees_catalogue_changes() {
        let mut h = FNV_OFFSET;
        let mut changed = CATALOGUE[1];
        h = hash_entry(h, &CATALOGUE[1]);
        changed.max = Value::F32(2.0);
        assert_ne!(h, hash_entry(FNV_OFFSET, &changed));
        changed = CATALOGUE[1];
        changed.doc = "reworded";
        assert_eq!(h, hash_entry(FNV_OFFSET, &changed));
        assert_ne!(SCHEMA_HASH, 0);
    }

    fn descriptors() -> impl Iterator<Item = Descriptor<'static>> {
        CATALOGUE
            .iter()
            .enumerate()
            .map(|(i, p)| p.descriptor(i as u8, p.default.to_raw()))
    }

    #[test]
    fn run_time_hash_of_the_catalogue_is_the_compile_time_one() {
        assert_eq!(schema_hash_of(descriptors()), SCHEMA_HASH);
        // Values and docs are not part of it.
        let reworded = descriptors().map(|mut d| {
            d.doc = "reworded";
            d.value = Raw::from_bits(0x1234_5678);
            d
        });
        assert_eq!(schema_hash_of(reworded), SCHEMA_HASH);
    }

    #[test]
    fn run_time_hash_sees_every_hashed_field() {
        let changes: [fn(&mut Descriptor<'static>); 8] = [
            |d| d.name = "renamed",
            |d| d.unit = "V",
            |d| d.min = Raw::from_bits(d.min.bits() ^ 1),
            |d| d.max = Raw::from_bits(d.max.bits() ^ 1),
            |d| d.default = Raw::from_bits(d.default.bits() ^ 1),
            |d| d.persisted = !d.persisted,
            |d| d.id = crate::value::ParamId(0x7E),
            |d| d.choices = "pid|dob",
        ];
        for (k, change) in changes.iter().enumerate() {
            let changed = descriptors().map(|mut d| {
                if d.index == 0 {
                    change(&mut d);
                }
                d
            });
            assert_ne!(schema_hash_of(changed), SCHEMA_HASH, "change {k}");
        }
        // A lost entry changes it too.
        assert_ne!(schema_hash_of(descriptors().skip(1)), SCHEMA_HASH);
    }
}
