//! A parameter catalogue as the host sees it: this build's own ([`Catalogue::built_in`], from
//! `proto`) or one read from a node whose schema differs (see [`crate::node_catalogue`]), with
//! parsing, range checks and formatting of values in SI units. Entries are definitions only:
//! current values are read with `Get` when a command needs them.

use proto::messages::Descriptor;
use proto::value::{Access, ParamId, ParamType, Raw, Value};
use serde::Serialize;

use crate::error::{Error, Result};

/// One catalogue entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Param {
    /// Catalogue index.
    pub index: u8,
    /// Wire key.
    pub id: u8,
    /// Name.
    pub name: String,
    /// Type name: f32, u32, bool, enum.
    #[serde(rename = "type")]
    pub ty: &'static str,
    /// SI unit.
    pub unit: String,
    /// Writable from the bus.
    pub writable: bool,
    /// Saved by `save`.
    pub persisted: bool,
    /// Smallest value, as text.
    pub min: String,
    /// Largest value, as text.
    pub max: String,
    /// Factory default, as text.
    pub default: String,
    /// Enum choices.
    pub choices: Vec<String>,
    /// Description.
    pub doc: String,
    #[serde(skip)]
    kind: ParamType,
    #[serde(skip)]
    raw: Raws,
    /// The choices as the descriptor carries them, `|`-joined.
    #[serde(skip)]
    joined: String,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Raws {
    min: u32,
    max: u32,
    default: u32,
}

fn type_name(t: ParamType) -> &'static str {
    match t {
        ParamType::F32 => "f32",
        ParamType::U32 => "u32",
        ParamType::Bool => "bool",
        ParamType::Enum => "enum",
    }
}

impl Param {
    /// From the wire descriptor (its current value is not kept).
    pub fn from_descriptor(d: &Descriptor<'_>) -> Self {
        let choices: Vec<String> = if d.choices.is_empty() {
            Vec::new()
        } else {
            d.choices.split('|').map(str::to_owned).collect()
        };
        let raw = Raws {
            min: d.min.bits(),
            max: d.max.bits(),
            default: d.default.bits(),
        };
        let mut p = Param {
            index: d.index,
            id: d.id.0,
            name: d.name.to_owned(),
            ty: type_name(d.ty),
            unit: d.unit.to_owned(),
            writable: d.access == Access::ReadWrite,
            persisted: d.persisted,
            min: String::new(),
            max: String::new(),
            default: String::new(),
            choices,
            doc: d.doc.to_owned(),
            kind: d.ty,
            raw,
            joined: d.choices.to_owned(),
        };
        p.min = p.format_raw(raw.min);
        p.max = p.format_raw(raw.max);
        p.default = p.format_raw(raw.default);
        p
    }

    /// The entry as a wire descriptor with `value` as its current value (what the node's
    /// `Describe` answers; the form the schema hash and the catalogue cache are built from).
    pub fn descriptor(&self, value: u32) -> Descriptor<'_> {
        Descriptor {
            index: self.index,
            id: ParamId(self.id),
            name: &self.name,
            ty: self.kind,
            unit: &self.unit,
            access: if self.writable {
                Access::ReadWrite
            } else {
                Access::ReadOnly
            },
            persisted: self.persisted,
            min: Raw::from_bits(self.raw.min),
            max: Raw::from_bits(self.raw.max),
            default: Raw::from_bits(self.raw.default),
            value: Raw::from_bits(value),
            choices: self.choices_joined(),
            doc: &self.doc,
        }
    }

    fn choices_joined(&self) -> &str {
        &self.joined
    }

    /// The parameter's type.
    pub fn kind(&self) -> ParamType {
        self.kind
    }

    /// The wire key.
    pub fn key(&self) -> ParamId {
        ParamId(self.id)
    }

    /// Text of raw bits of this parameter's type (enum choices by name).
    pub fn format_raw(&self, raw: u32) -> String {
        match Value::from_raw(self.kind, Raw::from_bits(raw)) {
            Some(Value::Enum(i)) => self
                .choices
                .get(usize::from(i))
                .cloned()
                .unwrap_or_else(|| format!("#{i}")),
            Some(v) => v.to_string(),
            None => format!("invalid bits 0x{raw:08X}"),
        }
    }

    /// The value as a JSON/TOML-friendly number, bool or string.
    pub fn json_value(&self, raw: u32) -> serde_json::Value {
        match Value::from_raw(self.kind, Raw::from_bits(raw)) {
            // Via f32's shortest text, so 0.0003f32 is written 0.0003 (and reads back exactly),
            // not 0.00030000001424923539.
            Some(Value::F32(v)) => {
                serde_json::Number::from_f64(v.to_string().parse().unwrap_or(f64::NAN))
                    .map_or(serde_json::Value::Null, serde_json::Value::Number)
            }
            Some(Value::U32(v)) => v.into(),
            Some(Value::Bool(v)) => v.into(),
            Some(Value::Enum(_)) => self.format_raw(raw).into(),
            None => serde_json::Value::Null,
        }
    }

    fn range_error(&self, value: &str, note: &str) -> Error {
        let (min, max) = if self.kind == ParamType::Enum {
            (
                self.choices.first().cloned().unwrap_or_default(),
                self.choices.last().cloned().unwrap_or_default(),
            )
        } else {
            (self.min.clone(), self.max.clone())
        };
        Error::OutOfRange(Box::new(crate::error::RangeRefusal {
            name: self.name.clone(),
            value: value.to_owned(),
            min,
            max,
            unit: self.unit.clone(),
            note: note.to_owned(),
        }))
    }

    /// Parses `text` as a value of this parameter and checks it against the catalogue (access,
    /// finiteness, range). Returns the raw bits to send.
    pub fn parse(&self, text: &str) -> Result<u32> {
        if !self.writable {
            return Err(Error::ReadOnly {
                name: self.name.clone(),
            });
        }
        let t = text.trim();
        let bad = |expected: &str| Error::BadValue {
            name: self.name.clone(),
            value: text.to_owned(),
            expected: expected.to_owned(),
        };
        let value = match self.kind {
            ParamType::F32 => {
                let v: f32 = t
                    .parse()
                    .map_err(|_| bad(&format!("a number in {}", self.unit_or("units"))))?;
                if !v.is_finite() {
                    return Err(self.range_error(text, " (NaN and infinities are never accepted)"));
                }
                let (lo, hi) = (f32::from_bits(self.raw.min), f32::from_bits(self.raw.max));
                if !(lo..=hi).contains(&v) {
                    return Err(self.range_error(text, ""));
                }
                Value::F32(v)
            }
            ParamType::U32 if self.name == CHANNELS => {
                let v = parse_channels(t).map_err(|unknown| {
                    bad(&format!(
                        "a channel mask such as 0x7f, or channel names separated by commas, \
                         each one of {} (or none); `{unknown}` is no channel",
                        channel_names()
                    ))
                })?;
                if !(self.raw.min..=self.raw.max).contains(&v) {
                    return Err(self.range_error(text, ""));
                }
                Value::U32(v)
            }
            ParamType::U32 => {
                let v = parse_u32(t).ok_or_else(|| bad("a whole number, or hex as 0x..."))?;
                if !(self.raw.min..=self.raw.max).contains(&v) {
                    return Err(self.range_error(text, ""));
                }
                Value::U32(v)
            }
            ParamType::Bool => match t.to_ascii_lowercase().as_str() {
                "true" | "1" | "on" | "yes" => Value::Bool(true),
                "false" | "0" | "off" | "no" => Value::Bool(false),
                _ => return Err(bad("true or false")),
            },
            ParamType::Enum => {
                let i = match self.choices.iter().position(|c| c.eq_ignore_ascii_case(t)) {
                    Some(i) => i,
                    None => t
                        .parse::<usize>()
                        .map_err(|_| bad(&format!("one of {}", self.choices.join(", "))))?,
                };
                let i = u8::try_from(i).map_err(|_| self.range_error(text, ""))?;
                if i as usize >= self.choices.len()
                    || !(self.raw.min..=self.raw.max).contains(&u32::from(i))
                {
                    return Err(self.range_error(text, ""));
                }
                Value::Enum(i)
            }
        };
        Ok(value.to_raw().bits())
    }

    /// Like [`Param::parse`] for a value from a JSON/TOML file.
    pub fn parse_json(&self, v: &serde_json::Value) -> Result<u32> {
        match v {
            serde_json::Value::String(s) => self.parse(s),
            serde_json::Value::Number(n) => self.parse(&n.to_string()),
            serde_json::Value::Bool(b) => self.parse(if *b { "true" } else { "false" }),
            other => Err(Error::BadValue {
                name: self.name.clone(),
                value: other.to_string(),
                expected: format!("a {}", self.ty),
            }),
        }
    }

    fn unit_or<'a>(&'a self, fallback: &'a str) -> &'a str {
        if self.unit.is_empty() {
            fallback
        } else {
            &self.unit
        }
    }
}

/// A whole catalogue, in `Describe` index order.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Catalogue {
    /// Entries.
    pub params: Vec<Param>,
}

impl Catalogue {
    /// The catalogue this host-tool was built with (`proto::CATALOGUE`): the one a node whose
    /// schema hash equals [`proto::SCHEMA_HASH`] serves.
    pub fn built_in() -> Self {
        let params = proto::CATALOGUE
            .iter()
            .enumerate()
            .map(|(i, spec)| {
                let index = u8::try_from(i).expect("the catalogue has fewer than 256 entries");
                Param::from_descriptor(&spec.descriptor(index, spec.default.to_raw()))
            })
            .collect();
        Self { params }
    }

    /// The schema hash of a node with this build's messages serving this catalogue.
    pub fn schema_hash(&self) -> u32 {
        proto::schema::schema_hash_of(self.params.iter().map(|p| p.descriptor(0)))
    }

    /// The entry called `name`.
    pub fn find(&self, name: &str) -> Result<&Param> {
        self.params
            .iter()
            .find(|p| p.name == name)
            .ok_or_else(|| Error::UnknownParameter {
                name: name.to_owned(),
                known: self
                    .params
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The entry with wire key `id`.
    pub fn by_id(&self, id: u8) -> Option<&Param> {
        self.params.iter().find(|p| p.id == id)
    }
}

/// The parameter whose value is a channel mask, which also takes channel names.
const CHANNELS: &str = "telemetry_channels";

/// A whole number, decimal or hex (`0x7f`).
fn parse_u32(t: &str) -> Option<u32> {
    match t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16).ok(),
        None => t.parse().ok(),
    }
}

/// A channel mask as a number (`0x7f`, `127`) or names (`z,i,d_hat`); `Err` names the first
/// word that is neither.
fn parse_channels(t: &str) -> std::result::Result<u32, String> {
    if let Some(v) = parse_u32(t) {
        return Ok(v);
    }
    proto::telemetry::ChannelMask::from_names(t)
        .map(|m| m.0)
        .map_err(str::to_owned)
}

/// The channel names, comma-separated.
fn channel_names() -> String {
    proto::telemetry::Channel::ALL.map(|c| c.name()).join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gob() -> Param {
        Param::from_descriptor(&Descriptor {
            index: 0,
            id: ParamId(1),
            name: "g_ob",
            ty: ParamType::F32,
            unit: "",
            access: Access::ReadWrite,
            persisted: true,
            min: Value::F32(0.0).to_raw(),
            max: Value::F32(1.0).to_raw(),
            default: Value::F32(0.5).to_raw(),
            value: Value::F32(0.5).to_raw(),
            choices: "",
            doc: "fusion gain",
        })
    }

    #[test]
    fn range_and_nan_refused_with_the_range() {
        let p = gob();
        assert_eq!(p.parse("0.7").unwrap(), 0.7f32.to_bits());
        let e = p.parse("1.5").unwrap_err().to_string();
        assert!(e.contains("0 ..= 1"), "{e}");
        let e = p.parse("nan").unwrap_err();
        assert!(matches!(e, Error::OutOfRange(_)));
        assert!(
            e.to_string().contains("0 ..= 1") && e.to_string().contains("NaN"),
            "{e}"
        );
        assert!(matches!(p.parse("inf").unwrap_err(), Error::OutOfRange(_)));
        assert!(matches!(
            p.parse("abc").unwrap_err(),
            Error::BadValue { .. }
        ));
    }

    #[test]
    fn telemetry_channels_by_mask_or_names() {
        let cat = Catalogue::built_in();
        let p = cat.find("telemetry_channels").unwrap();
        assert_eq!(p.parse("0x7f").unwrap(), 0x7F);
        assert_eq!(p.parse("127").unwrap(), 0x7F);
        assert_eq!(p.parse("z,i,d_hat").unwrap(), 0b10_0011);
        assert_eq!(p.parse("z, status").unwrap(), 0b100_0001);
        assert_eq!(p.parse("none").unwrap(), 0);
        assert!(matches!(p.parse("0x80").unwrap_err(), Error::OutOfRange(_)));
        let e = p.parse("z,dhat").unwrap_err();
        assert!(matches!(e, Error::BadValue { .. }), "{e:?}");
        let text = e.to_string();
        assert!(text.contains("`dhat` is no channel"), "{text}");
        assert!(
            text.contains("z, i, u, d1, d2, d_hat, status"),
            "lists the valid names: {text}"
        );
        // Other whole numbers take hex too.
        let d = cat.find("telemetry_decimation").unwrap();
        assert_eq!(d.parse("0x10").unwrap(), 16);
        assert!(matches!(d.parse("z").unwrap_err(), Error::BadValue { .. }));
    }

    #[test]
    fn enum_by_name_or_index() {
        let p = Param::from_descriptor(&Descriptor {
            index: 1,
            id: ParamId(2),
            name: "mode",
            ty: ParamType::Enum,
            unit: "",
            access: Access::ReadWrite,
            persisted: true,
            min: Value::Enum(0).to_raw(),
            max: Value::Enum(2).to_raw(),
            default: Value::Enum(2).to_raw(),
            value: Value::Enum(0).to_raw(),
            choices: "pid|dob|cdob",
            doc: "",
        });
        assert_eq!(p.default, "cdob");
        assert_eq!(p.parse("CDOB").unwrap(), 2);
        assert_eq!(p.parse("1").unwrap(), 1);
        assert!(matches!(p.parse("3").unwrap_err(), Error::OutOfRange(_)));
        assert!(matches!(
            p.parse("lqr").unwrap_err(),
            Error::BadValue { .. }
        ));
    }

    #[test]
    fn built_in_catalogue_is_protos_and_hashes_to_its_schema() {
        let cat = Catalogue::built_in();
        let names: Vec<&str> = cat.params.iter().map(|p| p.name.as_str()).collect();
        let expected: Vec<&str> = proto::CATALOGUE.iter().map(|s| s.name).collect();
        assert_eq!(names, expected);
        assert_eq!(cat.schema_hash(), proto::SCHEMA_HASH);
        // Each entry round-trips through its descriptor.
        for p in &cat.params {
            assert_eq!(&Param::from_descriptor(&p.descriptor(0)), p);
        }
        let mut changed = cat.clone();
        changed.params[1] = Param::from_descriptor(&Descriptor {
            max: Value::F32(0.9).to_raw(),
            ..cat.params[1].descriptor(0)
        });
        assert_ne!(changed.schema_hash(), proto::SCHEMA_HASH);
    }
}
