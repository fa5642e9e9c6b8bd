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
use crate::messages::{FaultEvent, Heartbeat, Request, Response};
use crate::telemetry::{TelemetryStatus, TelemetryValue};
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

const fn hash_entry(mut h: u64, p: &ParamSpec) -> u64 {
    h = fnv(h, &[p.id.0, p.ty as u8, p.access as u8, p.persisted as u8]);
    h = fnv(h, p.name.as_bytes());
    h = fnv(h, &[0]);
    h = fnv(h, p.unit.as_bytes());
    h = fnv(h, &[0]);
    h = fnv(h, &value_bits(p.min));
    h = fnv(h, &value_bits(p.max));
    h = fnv(h, &value_bits(p.default));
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

const fn compute() -> u64 {
    let mut h = FNV_OFFSET;
    h = hash_type::<Request>(h, "amb/request");
    h = hash_type::<Response<'static>>(h, "amb/response");
    h = hash_type::<Heartbeat>(h, "amb/heartbeat");
    h = hash_type::<FaultEvent>(h, "amb/fault_event");
    h = hash_type::<TelemetryValue>(h, "amb/telemetry_value");
    h = hash_type::<TelemetryStatus>(h, "amb/telemetry_status");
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
pub const SCHEMA_HASH: u32 = (SCHEMA_HASH_64 ^ (SCHEMA_HASH_64 >> 32)) as u32;

#[cfg(test)]
mod tests {
    use super::*;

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
}
