//! `params`, `get`, `set`, `set-gob`, `mode`, `backup`, `restore`: the parameter catalogue read
//! from the node, and writes validated against it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use proto::messages::{ErrorCode, Op};
use proto::value::{ParamId, Raw};
use serde::{Deserialize, Serialize};

use super::info::{BusLoadReport, NodeBus, get_raw, node_bus, node_bus_load};
use crate::catalogue::{Catalogue, Param};
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// Parameters named for `get`, checked against this build's catalogue before the bus is
/// opened (and against the node's when it reports another schema).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reads {
    names: Vec<String>,
}

impl Reads {
    /// `names`, each of which this build's catalogue must have.
    pub fn new(names: &[String]) -> Result<Self> {
        let built_in = Catalogue::built_in();
        for name in names {
            built_in.find(name)?;
        }
        Ok(Self {
            names: names.to_vec(),
        })
    }
}

/// Values to write, in the order given, each parsed and checked (type, finiteness, range,
/// access) against this build's catalogue before the bus is opened.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Writes {
    items: Vec<(String, String)>,
}

impl Writes {
    /// From the command line: `NAME=VALUE ...`, or one `NAME VALUE`.
    pub fn parse(args: &[String]) -> Result<Self> {
        let usage = |value: String| Error::BadValue {
            name: "set".into(),
            value,
            expected: "NAME=VALUE pairs (e.g. `set kp=2000 kd=0.0012`) or one `NAME VALUE`".into(),
        };
        let items: Vec<(String, String)> = match args {
            [name, value] if !name.contains('=') && !value.contains('=') => {
                vec![(name.clone(), value.clone())]
            }
            _ => args
                .iter()
                .map(|a| match a.split_once('=') {
                    Some((name, value)) if !name.trim().is_empty() => {
                        Ok((name.trim().to_owned(), value.to_owned()))
                    }
                    _ => Err(usage(a.clone())),
                })
                .collect::<Result<_>>()?,
        };
        if items.is_empty() {
            return Err(usage(String::new()));
        }
        for (i, (name, _)) in items.iter().enumerate() {
            if items[..i].iter().any(|(n, _)| n == name) {
                return Err(usage(format!("{name} given twice")));
            }
        }
        Self::checked(items)
    }

    /// One value (`set-gob`).
    pub fn one(name: &str, value: &str) -> Result<Self> {
        Self::checked(vec![(name.to_owned(), value.to_owned())])
    }

    fn checked(items: Vec<(String, String)>) -> Result<Self> {
        let built_in = Catalogue::built_in();
        for (name, text) in &items {
            built_in.find(name)?.parse(text)?;
        }
        Ok(Self { items })
    }

    /// The `(name, value text)` pairs, in the order given.
    pub fn items(&self) -> &[(String, String)] {
        &self.items
    }

    /// Each value parsed for `cat` (the node's catalogue): every one is checked before the
    /// first is sent.
    pub(crate) fn against(&self, cat: &Catalogue) -> Result<Vec<(Param, u32, String)>> {
        self.items
            .iter()
            .map(|(name, text)| {
                let p = cat.find(name)?;
                Ok((p.clone(), p.parse(text)?, text.clone()))
            })
            .collect()
    }
}

/// Reads the current value of `p`.
fn read_value<B: Bus>(client: &mut Client<B>, p: &Param) -> Result<u32> {
    get_raw(client, p.key(), &format!("get {}", p.name))
}

/// One catalogue row of `params`: the entry and its value.
#[derive(Debug, Serialize)]
pub struct ParamRow {
    /// The entry.
    #[serde(flatten)]
    pub param: Param,
    /// Its value when read, as text.
    pub value: String,
}

/// The `params` report.
#[derive(Debug, Serialize)]
pub struct ParamsReport {
    /// The catalogue with values.
    pub params: Vec<ParamRow>,
    /// Expected bus traffic of the telemetry configuration.
    pub bus: BusLoadReport,
}

impl Report for ParamsReport {
    fn human(&self) -> String {
        let mut s = format!(
            "{:<22} {:>12} {:<6} {:>12} {:>12} {:>12}  {:<4} {}\n",
            "name", "value", "unit", "min", "max", "default", "rw", "description"
        );
        for row in &self.params {
            let p = &row.param;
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
                row.value,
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

/// `params`: the catalogue with current values (one `Get` each) and the bus load.
pub fn params<B: Bus>(client: &mut Client<B>) -> Result<ParamsReport> {
    let cat = client.catalogue()?;
    let mut params = Vec::with_capacity(cat.params.len());
    for p in &cat.params {
        let raw = read_value(client, p)?;
        params.push(ParamRow {
            param: p.clone(),
            value: p.format_raw(raw),
        });
    }
    let bus = node_bus_load(client)?;
    Ok(ParamsReport { params, bus })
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

impl ValueReport {
    fn of(p: &Param, raw: u32, action: &'static str) -> Self {
        Self {
            name: p.name.clone(),
            value: p.json_value(raw),
            unit: p.unit.clone(),
            action,
        }
    }
}

/// `get NAME...`: one `Get` per name, in the order given.
pub fn get<B: Bus>(client: &mut Client<B>, reads: &Reads) -> Result<Vec<ValueReport>> {
    let cat = client.catalogue()?;
    let params = reads
        .names
        .iter()
        .map(|name| cat.find(name).cloned())
        .collect::<Result<Vec<_>>>()?;
    params
        .iter()
        .map(|p| Ok(ValueReport::of(p, read_value(client, p)?, "read")))
        .collect()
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

/// Writes `writes` in order, one `Set` each; the node applies each atomically. The first
/// refusal stops the rest: with several values it is [`Error::PartlyApplied`], naming those
/// already in force and those not sent.
fn apply<B: Bus>(
    client: &mut Client<B>,
    writes: &[(Param, u32, String)],
) -> Result<Vec<ValueReport>> {
    let mut applied = Vec::with_capacity(writes.len());
    for (i, (p, raw, text)) in writes.iter().enumerate() {
        match write(client, p, *raw, text) {
            Ok(now) => applied.push(ValueReport::of(p, now, "written")),
            Err(e) if writes.len() == 1 => return Err(e),
            Err(e) => {
                return Err(Error::PartlyApplied {
                    applied: applied.iter().map(Report::human).collect(),
                    not_applied: writes[i..].iter().map(|(p, _, _)| p.name.clone()).collect(),
                    source: Box::new(e),
                });
            }
        }
    }
    Ok(applied)
}

/// `set NAME=VALUE...` (and `set-gob`): every value checked against the node's catalogue
/// before the first is sent, then written in the order given, each applied atomically by the
/// node; the first refusal stops the rest ([`Error::PartlyApplied`] with several values). A
/// refusal by the node names the range too.
pub fn set<B: Bus>(client: &mut Client<B>, writes: &Writes) -> Result<Vec<ValueReport>> {
    let cat = client.catalogue()?;
    let planned = writes.against(&cat)?;
    check_budget(client, &planned)?;
    apply(client, &planned)
}

/// host-tool's bus-budget check before anything is sent: the node's budget inputs (read
/// from it) with each write applied in order must pass the node's own check
/// ([`NodeBus::check`]); else [`Error::OverBudget`] with the load, and nothing is sent.
fn check_budget<B: Bus>(client: &mut Client<B>, planned: &[(Param, u32, String)]) -> Result<()> {
    let is_input = |p: &Param| NodeBus::PARAMS.contains(&ParamId(p.id));
    if !planned.iter().any(|(p, _, _)| is_input(p)) {
        return Ok(());
    }
    let mut bus = node_bus(client)?;
    for (p, raw, text) in planned.iter().filter(|(p, _, _)| is_input(p)) {
        bus = bus.with(ParamId(p.id), *raw);
        if let Err(refusal) = bus.check() {
            return Err(Error::OverBudget {
                by: format!(
                    "host-tool's check of node {}'s bus budget (nothing sent)",
                    client.node().get()
                ),
                what: format!("set {} = {text}", p.name),
                refusal,
            });
        }
    }
    Ok(())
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

/// Checks, before the bus is opened, that `file` can be written: its folder exists.
pub fn check_backup_target(file: &Path) -> Result<()> {
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if dir.is_dir() {
        Ok(())
    } else {
        Err(Error::File {
            path: file.into(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("folder {} does not exist: create it first", dir.display()),
            ),
        })
    }
}

/// `backup FILE`: every writable parameter (one `Get` each), TOML (or JSON for `.json`).
pub fn backup<B: Bus>(client: &mut Client<B>, file: &Path) -> Result<FileReport> {
    check_backup_target(file)?;
    let info = client.info()?;
    let cat = client.catalogue()?;
    let mut parameters = BTreeMap::new();
    for p in cat.params.iter().filter(|p| p.writable) {
        let raw = read_value(client, p)?;
        parameters.insert(p.name.clone(), p.json_value(raw));
    }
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

/// A backup file read and checked against this build's catalogue, before the bus is opened.
#[derive(Debug)]
pub struct Restore {
    file: PathBuf,
    doc: BackupFile,
}

impl Restore {
    /// Reads `file` and checks every entry against this build's catalogue.
    pub fn read(file: &Path) -> Result<Self> {
        let doc = read_backup(file)?;
        validate_backup(&Catalogue::built_in(), &doc, file)?;
        Ok(Self {
            file: file.to_owned(),
            doc,
        })
    }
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
/// values already in force (read with `Get`) are not rewritten.
pub fn restore<B: Bus>(client: &mut Client<B>, restore: &Restore) -> Result<FileReport> {
    let cat = client.catalogue()?;
    let writes = validate_backup(&cat, &restore.doc, &restore.file)?;
    let mut parameters = BTreeMap::new();
    let mut changed = Vec::new();
    for (p, raw, text) in writes {
        let now = read_value(client, &p)?;
        if now == raw {
            parameters.insert(p.name.clone(), p.json_value(raw));
            continue; // already in force: no write, no bump
        }
        changed.push(((p, raw, text), now));
    }
    // The node holds every step to its bus budget: room is made before the telemetry
    // settings change and taken back after (each end fits, so every step between does).
    let room = |(p, raw, _): &(Param, u32, String), now: u32| {
        let bus = [
            proto::catalogue::id::BUS_BITRATE,
            proto::catalogue::id::BUS_BUDGET_PCT,
        ];
        match bus.contains(&ParamId(p.id)) {
            true if *raw > now => 0,
            true => 2,
            false => 1,
        }
    };
    changed.sort_by_key(|(w, now)| room(w, *now));
    let changed: Vec<_> = changed.into_iter().map(|(w, _)| w).collect();
    for v in apply(client, &changed)? {
        parameters.insert(v.name, v.value);
    }
    Ok(FileReport {
        action: "restore",
        file: restore.file.display().to_string(),
        parameters,
    })
}
