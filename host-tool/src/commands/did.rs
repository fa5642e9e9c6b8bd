//! `did read ID...` (UDS `22`, several DIDs per request) and `did write ID VALUE` (`2E` in the
//! extended session after SecurityAccess, which host-tool does on its own). An ID is a DID in
//! hex (`F195`, `0x4002`) or a catalogue parameter's name (`g_ob`: its DID `0x4000 + id`). A
//! written value is checked against this build's catalogue before anything is sent (as `set`
//! does: out of range or not finite is exit 3 and nothing is written), then read back.

use serde::Serialize;
use serde_json::Value as Json;

use proto::uds::{self, DidKind, Encoding};
use proto::{Mode, Raw};

use super::uds::{Tester, hex};
use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// One DID's value.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DidValue {
    /// The identifier.
    pub did: u16,
    /// What it holds.
    pub name: String,
    /// Unit, or empty.
    pub unit: String,
    /// The value (a number, a string or a parameter's typed value).
    pub value: Json,
    /// The record's bytes as sent, hex.
    pub raw: String,
}

impl Report for DidValue {
    fn human(&self) -> String {
        let value = match &self.value {
            Json::String(s) => s.clone(),
            v => v.to_string(),
        };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "{:04X} {}: {value}{unit}  [{}]",
            self.did, self.name, self.raw
        )
    }
}

/// A DID from its text: hex (with or without `0x`) or a parameter name.
pub fn parse_did(text: &str) -> Result<u16> {
    let t = text.trim();
    let hex_part = t
        .strip_prefix("0x")
        .or_else(|| t.strip_prefix("0X"))
        .unwrap_or(t);
    if let Ok(d) = u16::from_str_radix(hex_part, 16)
        && uds::lookup(d).is_some()
    {
        return Ok(d);
    }
    if let Some(spec) = proto::CATALOGUE.iter().find(|p| p.name == t) {
        return Ok(uds::parameter_did(spec.id));
    }
    Err(Error::BadValue {
        name: "DID".into(),
        value: text.to_owned(),
        expected: "a DID the node serves (docs/diagnostics.md: F186-F197, 4000+parameter id, \
                   4100-4107) in hex, or a parameter name"
            .into(),
    })
}

/// The value of a DID's record.
pub fn decode(did: u16, record: &[u8]) -> Option<DidValue> {
    let kind = uds::lookup(did)?;
    if record.len() != kind.encoding().len() {
        return None;
    }
    let (name, unit, value) = match kind {
        DidKind::Parameter(spec) => {
            let raw = uds::decode_param(spec.ty, record)?;
            let cat = Catalogue::built_in();
            let p = cat.by_id(spec.id.0)?;
            (p.name.clone(), p.unit.clone(), p.json_value(raw.bits()))
        }
        DidKind::Fixed(f) => {
            let value = match f.encoding {
                Encoding::F32 => {
                    let v = f32::from_be_bytes(record.try_into().ok()?);
                    serde_json::Number::from_f64(f64::from(v)).map_or(Json::Null, Json::Number)
                }
                Encoding::U8 if did == uds::did::LIVE_MODE => Mode::ALL
                    .get(usize::from(record[0]))
                    .map_or(Json::from(record[0]), |m| Json::from(m.name())),
                Encoding::U8 if did == uds::did::LIVE_BEARING_STATE => {
                    ["landed", "lift-off", "levitating", "landing"]
                        .get(usize::from(record[0]))
                        .map_or(Json::from(record[0]), |s| Json::from(*s))
                }
                Encoding::U8 => Json::from(record[0]),
                Encoding::U16 => Json::from(u16::from_be_bytes(record.try_into().ok()?)),
                Encoding::U32 => Json::from(u32::from_be_bytes(record.try_into().ok()?)),
                Encoding::Ascii(_) => {
                    Json::from(String::from_utf8_lossy(record).trim_end().to_owned())
                }
            };
            (f.name.to_owned(), f.unit.to_owned(), value)
        }
    };
    Some(DidValue {
        did,
        name,
        unit,
        value,
        raw: hex(record),
    })
}

/// Reads `dids` with `22` (at most [`uds::MAX_DIDS_PER_READ`] per request).
pub fn read<B: Bus>(t: &mut Tester<B>, dids: &[u16]) -> Result<Vec<DidValue>> {
    let mut out = Vec::new();
    for chunk in dids.chunks(uds::MAX_DIDS_PER_READ) {
        let mut req = vec![0x22];
        for d in chunk {
            req.extend(d.to_be_bytes());
        }
        let data = t.read(&req, "ReadDataByIdentifier (22)")?;
        for rec in uds::records(&data) {
            let bad = |detail: String| Error::BadAnswer {
                node: t.node().get(),
                what: "ReadDataByIdentifier (22)".into(),
                detail,
            };
            let (did, bytes) = rec.map_err(|e| bad(format!("{e:?}")))?;
            out.push(
                decode(did, bytes).ok_or_else(|| bad(format!("DID {did:04X}: {}", hex(bytes))))?,
            );
        }
    }
    Ok(out)
}

/// Writes `value` (text) to the parameter DID `did`, unlocking as needed; returns it read back.
pub fn write<B: Bus>(t: &mut Tester<B>, did: u16, value: &str) -> Result<DidValue> {
    let req = write_request(did, value)?;
    send_write(t, did, &req)
}

/// The `2E` request writing `value` (text) to the parameter DID `did`, checked as the node
/// checks it (range, finiteness, access) without touching the bus: a bad value is exit 3
/// before any interface is opened.
pub fn write_request(did: u16, value: &str) -> Result<Vec<u8>> {
    let Some(DidKind::Parameter(spec)) = uds::lookup(did) else {
        return Err(Error::ReadOnly {
            name: format!("DID {did:04X}"),
        });
    };
    let cat = Catalogue::built_in();
    let param = cat.by_id(spec.id.0).ok_or_else(|| Error::ReadOnly {
        name: spec.name.into(),
    })?;
    let bits = param.parse(value)?;
    let mut rec = [0u8; 4];
    let n = uds::encode_param(spec.ty, Raw::from_bits(bits), &mut rec);
    let mut req = vec![0x2E];
    req.extend(did.to_be_bytes());
    req.extend(&rec[..n]);
    Ok(req)
}

/// Sends a `2E` request built by [`write_request`] for `did`, unlocking as needed; returns the
/// value read back.
pub fn send_write<B: Bus>(t: &mut Tester<B>, did: u16, req: &[u8]) -> Result<DidValue> {
    t.unlock()?;
    t.once(req, &format!("WriteDataByIdentifier {did:04X} (2E)"))?;
    read(t, &[did])?.pop().ok_or_else(|| Error::BadAnswer {
        node: t.node().get(),
        what: "ReadDataByIdentifier (22)".into(),
        detail: "no record".into(),
    })
}

/// Several DID values.
#[derive(Debug, Serialize)]
pub struct DidReport {
    /// Node id.
    pub node: u8,
    /// The values, in the order asked.
    pub dids: Vec<DidValue>,
}

impl Report for DidReport {
    fn human(&self) -> String {
        self.dids
            .iter()
            .map(DidValue::human)
            .collect::<Vec<_>>()
            .join("\n")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dids_by_hex_or_name_and_their_values() {
        assert_eq!(parse_did("F195").unwrap(), 0xF195);
        assert_eq!(parse_did("0x4002").unwrap(), 0x4002);
        assert_eq!(parse_did("g_ob").unwrap(), 0x4002);
        assert!(parse_did("1234").is_err(), "not served");
        assert!(parse_did("nonsense").is_err());
        let v = decode(0x4002, &0.5f32.to_be_bytes()).unwrap();
        assert_eq!(
            (v.name.as_str(), v.value.clone()),
            ("g_ob", Json::from(0.5))
        );
        let v = decode(uds::did::LIVE_BEARING_STATE, &[2]).unwrap();
        assert_eq!(v.value, Json::from("levitating"));
        let v = decode(uds::did::SOFTWARE_VERSION, b"0.1.0   ").unwrap();
        assert_eq!(v.value, Json::from("0.1.0"));
        assert!(decode(0x4002, &[0, 0]).is_none(), "wrong length");
    }
}
