//! `params`, `get`, `set`, `set-gob`, `mode`, `backup`, `restore`: the parameter catalogue read
//! from the node, and writes validated against it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use proto::messages::{ErrorCode, Mode, Op};
use proto::value::{ParamId, Raw};
use serde::{Deserialize, Serialize};

use super::info::{BusLoadReport, node_bus_load};
use crate::catalogue::{Catalogue, Param};
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// Reads the node's whole catalogue with current values (`Describe` 0..count), after checking
/// its protocol.
pub fn fetch_catalogue<B: Bus>(client: &mut Client<B>) -> Result<Catalogue> {
    let info = client.info()?;
    let mut params = Vec::with_capacity(usize::from(info.param_count));
    for index in 0..info.param_count {
        match client.request(Op::Describe { index }, "describe")? {
            Answer::Descriptor(p) if p.index == index => params.push(*p),
            other => {
                return Err(Error::BadAnswer {
                    node: client.node().get(),
                    what: format!("describe {index}"),
                    detail: format!("unexpected answer {other:?}"),
                });
            }
        }
    }
    Ok(Catalogue { params })
}

/// The `params` report.
#[derive(Debug, Serialize)]
pub struct ParamsReport {
    /// The catalogue.
    pub params: Vec<Param>,
    /// Expected bus traffic of the telemetry configuration.
    pub bus: BusLoadReport,
}

impl Report for ParamsReport {
    fn human(&self) -> String {
        let mut s = format!(
            "{:<22} {:>12} {:<6} {:>12} {:>12} {:>12}  {:<4} {}\n",
            "name", "value", "unit", "min", "max", "default", "rw", "description"
        );
        for p in &self.params {
            let (min, max) = if p.choices.is_empty() {
                (p.min.clone(), p.max.clone())
            } else {
                (
                    p.choices.first().cloned().unwrap_or_default(),
                    p.choices.last().cloned().unwrap_or_default(),
                )
            };
            s.push_str(&format!(
                "{:<22} {:>12} {:<6} {:>12} {:>12} {:>12}  {:<4} {}\n",
                p.name,
                p.value,
                p.unit,
                min,
                max,
                p.default,
                match (p.writable, p.persisted) {
                    (true, true) => "rw*",
                    (true, false) => "rw",
                    _ => "ro",
                },
                p.doc
            ));
        }
        s.push_str("(rw* = saved by `save`)\n");
        s.push_str(&self.bus.human());
        s
    }
}

/// `params`: the catalogue with current values and the bus load.
pub fn params<B: Bus>(client: &mut Client<B>) -> Result<ParamsReport> {
    let cat = fetch_catalogue(client)?;
    let bus = node_bus_load(client)?;
    Ok(ParamsReport {
        params: cat.params,
        bus,
    })
}

/// One parameter's value.
#[derive(Debug, Serialize)]
pub struct ValueReport {
    /// Name.
    pub name: String,
    /// Value (number, bool or choice name).
    pub value: serde_json::Value,
    /// Unit.
    pub unit: String,
    /// What happened: "read" or "written".
    pub action: &'static str,
}

impl Report for ValueReport {
    fn human(&self) -> String {
        let v = match &self.value {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        if self.unit.is_empty() {
            format!("{} = {v}", self.name)
        } else {
            format!("{} = {v} {}", self.name, self.unit)
        }
    }
}

/// `get NAME`.
pub fn get<B: Bus>(client: &mut Client<B>, name: &str) -> Result<ValueReport> {
    let cat = fetch_catalogue(client)?;
    let p = cat.find(name)?;
    Ok(ValueReport {
        name: p.name.clone(),
        value: p.json_value(p.raw_value()),
        unit: p.unit.clone(),
        action: "read",
    })
}

/// Writes `raw` to `p`; a refusal names the catalogue's range where that is the reason.
fn write<B: Bus>(client: &mut Client<B>, p: &Param, raw: u32, text: &str) -> Result<u32> {
    let what = format!("set {} = {text}", p.name);
    match client.request(
        Op::Set {
            id: ParamId(p.id),
            raw: Raw::from_bits(raw),
        },
        &what,
    ) {
        Ok(Answer::Value { id, raw }) if id == p.id => Ok(raw),
        Ok(other) => Err(Error::BadAnswer {
            node: client.node().get(),
            what,
            detail: format!("expected the new value, got {other:?}"),
        }),
        Err(Error::Refused { reason, .. })
            if reason == ErrorCode::OutOfRange.to_string()
                || reason == ErrorCode::NotFinite.to_string() =>
        {
            Err(Error::OutOfRange(Box::new(crate::error::RangeRefusal {
                name: p.name.clone(),
                value: text.to_owned(),
                min: p.min.clone(),
                max: p.max.clone(),
                unit: p.unit.clone(),
                note: format!(" (refused by the node: {reason})"),
            })))
        }
        Err(e) => Err(e),
    }
}

/// `set NAME VALUE` (and `set-gob`): parsed and range-checked against the node's catalogue
/// first; a refusal by the node names the range too.
pub fn set<B: Bus>(client: &mut Client<B>, name: &str, text: &str) -> Result<ValueReport> {
    let cat = fetch_catalogue(client)?;
    let p = cat.find(name)?;
    let raw = p.parse(text)?;
    let now = write(client, p, raw, text)?;
    Ok(ValueReport {
        name: p.name.clone(),
        value: p.json_value(now),
        unit: p.unit.clone(),
        action: "written",
    })
}

/// `mode pid|dob|cdob`.
pub fn mode<B: Bus>(client: &mut Client<B>, m: Mode) -> Result<ValueReport> {
    client.info()?;
    match client.request(Op::SetMode(m), &format!("mode {}", m.name()))? {
        Answer::Value { raw, .. } => Ok(ValueReport {
            name: "mode".into(),
            value: Mode::from_index(raw).map_or_else(|| raw.into(), |m| m.name().into()),
            unit: String::new(),
            action: "written",
        }),
        other => Err(Error::BadAnswer {
            node: client.node().get(),
            what: "mode".into(),
            detail: format!("expected the new mode, got {other:?}"),
        }),
    }
}

/// The contents of a backup file.
#[derive(Debug, Serialize, Deserialize)]
pub struct BackupFile {
    /// Where it came from.
    pub source: BackupSource,
    /// Writable parameters by name.
    pub parameters: BTreeMap<String, serde_json::Value>,
}

/// Identity of the node a backup was taken from.
#[derive(Debug, Serialize, Deserialize)]
pub struct BackupSource {
    /// Node id.
    pub node: u8,
    /// Protocol version.
    pub protocol_version: u8,
    /// Schema hash, hex.
    pub schema_hash: String,
    /// Firmware version.
    pub firmware: String,
}

/// Result of `backup` or `restore`.
#[derive(Debug, Serialize)]
pub struct FileReport {
    /// "backup" or "restore".
    pub action: &'static str,
    /// The file.
    pub file: String,
    /// Parameters written to the file or the node.
    pub parameters: BTreeMap<String, serde_json::Value>,
}

impl Report for FileReport {
    fn human(&self) -> String {
        let mut s = match self.action {
            "backup" => format!(
                "saved {} parameters to {}\n",
                self.parameters.len(),
                self.file
            ),
            _ => format!(
                "restored {} parameters from {}\n",
                self.parameters.len(),
                self.file
            ),
        };
        for (k, v) in &self.parameters {
            s.push_str(&format!("  {k} = {v}\n"));
        }
        s
    }
}

fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

/// `backup FILE`: every writable parameter, TOML (or JSON for `.json`).
pub fn backup<B: Bus>(client: &mut Client<B>, file: &Path) -> Result<FileReport> {
    let info = client.info()?;
    let cat = fetch_catalogue(client)?;
    let parameters: BTreeMap<String, serde_json::Value> = cat
        .params
        .iter()
        .filter(|p| p.writable)
        .map(|p| (p.name.clone(), p.json_value(p.raw_value())))
        .collect();
    let [a, b, c] = info.firmware;
    let doc = BackupFile {
        source: BackupSource {
            node: info.node_id,
            protocol_version: info.protocol_version,
            schema_hash: format!("{:08x}", info.schema_hash.0),
            firmware: format!("{a}.{b}.{c}"),
        },
        parameters: parameters.clone(),
    };
    let text = if is_json(file) {
        serde_json::to_string_pretty(&doc).map_err(|e| Error::BadFile {
            path: file.into(),
            message: e.to_string(),
        })?
    } else {
        let body = toml::to_string(&doc).map_err(|e| Error::BadFile {
            path: file.into(),
            message: e.to_string(),
        })?;
        format!(
            "# AMB controller parameters, written by host-tool backup; restore with `host-tool restore FILE`\n{body}"
        )
    };
    std::fs::write(file, text).map_err(|source| Error::File {
        path: file.into(),
        source,
    })?;
    Ok(FileReport {
        action: "backup",
        file: file.display().to_string(),
        parameters,
    })
}

/// Reads and parses a backup file (TOML, or JSON by extension).
pub fn read_backup(file: &Path) -> Result<BackupFile> {
    let text = std::fs::read_to_string(file).map_err(|source| Error::File {
        path: file.into(),
        source,
    })?;
    let bad = |message: String| Error::BadFile {
        path: PathBuf::from(file),
        message,
    };
    if is_json(file) {
        serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
    } else {
        toml::from_str(&text).map_err(|e| bad(e.to_string()))
    }
}

/// Checks every entry of `doc` against `cat`; returns the writes in catalogue order, or every
/// problem at once.
pub fn validate_backup(
    cat: &Catalogue,
    doc: &BackupFile,
    file: &Path,
) -> Result<Vec<(Param, u32, String)>> {
    let mut problems = Vec::new();
    let mut writes = Vec::new();
    for (name, value) in &doc.parameters {
        match cat
            .find(name)
            .and_then(|p| p.parse_json(value).map(|raw| (p.clone(), raw)))
        {
            Ok((p, raw)) => writes.push((p, raw, value.to_string())),
            Err(Error::UnknownParameter { name, .. }) => {
                problems.push(format!("unknown parameter `{name}`"))
            }
            Err(e) => problems.push(e.to_string()),
        }
    }
    if !problems.is_empty() {
        return Err(Error::BadFile {
            path: file.into(),
            message: format!(
                "{} problem(s):\n  {}",
                problems.len(),
                problems.join("\n  ")
            ),
        });
    }
    // Mode last, so the control law switches once with the restored gains in place.
    writes.sort_by_key(|(p, _, _)| (p.name == "mode", p.index));
    Ok(writes)
}

/// `restore FILE`: validated completely against the node's catalogue before the first write;
/// values already in force are not rewritten.
pub fn restore<B: Bus>(client: &mut Client<B>, file: &Path) -> Result<FileReport> {
    let doc = read_backup(file)?;
    let cat = fetch_catalogue(client)?;
    let writes = validate_backup(&cat, &doc, file)?;
    let mut parameters = BTreeMap::new();
    for (p, raw, text) in &writes {
        if p.raw_value() == *raw {
            parameters.insert(p.name.clone(), p.json_value(*raw));
            continue; // already in force: no write, no bump
        }
        let now = write(client, p, *raw, text)?;
        parameters.insert(p.name.clone(), p.json_value(now));
    }
    Ok(FileReport {
        action: "restore",
        file: file.display().to_string(),
        parameters,
    })
}
