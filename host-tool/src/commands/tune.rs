//! `tune`: a guarded, transactional change of several control parameters (docs/tuning.md,
//! "Guarded changes"); `mode` is a `tune` of the mode alone.
//!
//! 1. host-tool's fuller check ([`host_check`]): the candidate set (the node's parameters with
//!    the new values) on more plants than the node's six (each with and without back-EMF, and
//!    the operating points half-way to ±0.1 mm) with a stricter pole-radius limit; a failure
//!    refuses unless `--force`, naming the plant and the margin;
//! 2. `Stage` of each value (authenticated like every write), then one `Commit` with the watch
//!    window: the node runs its own guard, installs the whole set at one period boundary and,
//!    under the watch, restores the previous set by itself when the vibration grows;
//! 3. with a watch, host-tool follows the node's audit record until the window's outcome;
//!    exit status 8 when the node rolled back;
//! 4. every attempt and outcome is appended as one JSON line to the local audit log.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use controller::analysis::{DiscretePlant, Law, closed_loop_radius, sensitivity_peak};
use controller::filter::SAMPLE_PERIOD;
use controller::node::{NodeConfig, Settings};
use controller::nominal::{NominalModel, PhysicalParams};
use controller::{Mode, Params};
use proto::catalogue::{self, id};
use proto::tune::{AuditRecord, GuardCheck, GuardVerdict, Outcome, plant_name};
use proto::{ErrorCode, Op, ParamId, Raw, U16Le, Value};
use serde::Serialize;

use super::info::get_raw;
use super::params::Writes;
use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::output::Report;
use crate::transport::Bus;

/// Pole-radius limit of host-tool's check: stricter than the node's 0.9999 (a pole at 0.999
/// decays to 1/e in 100 ms; the shipped design's slowest sits at 0.9961).
pub const HOST_RADIUS_LIMIT: f64 = 0.999;

/// What `tune` is asked to do.
#[derive(Debug, Clone)]
pub struct TuneOptions {
    /// The values, checked against the catalogue.
    pub writes: Writes,
    /// Watch window, s (0: none).
    pub watch_s: f64,
    /// Skip host-tool's refusal and ask the node to apply under the watch even if its guard
    /// refuses.
    pub force: bool,
    /// Local audit log (JSON lines); `None`: none written.
    pub audit_log: Option<PathBuf>,
}

/// One plant's finding of host-tool's check.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PlantFinding {
    /// Plant name (`minus100um_0.4A`, `minus50um_0.4A`, ..., `+emf` when with back-EMF).
    pub plant: String,
    /// Largest closed-loop pole magnitude.
    pub radius: f64,
    /// `HOST_RADIUS_LIMIT - radius`: negative fails.
    pub margin: f64,
}

/// host-tool's fuller check of a candidate set.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct HostCheck {
    /// Every plant, in check order.
    pub plants: Vec<PlantFinding>,
    /// Eq. 17's peak with the nominal model (1 for PID).
    pub sensitivity_peak: f64,
    /// The node's `guard_peak_limit`.
    pub peak_limit: f64,
}

impl HostCheck {
    /// The first failing finding as text, `None` if all pass.
    pub fn failure(&self) -> Option<String> {
        if let Some(p) = self.plants.iter().find(|p| p.margin <= 0.0) {
            return Some(format!(
                "unstable on plant {}: closed-loop pole radius {:.5} >= {HOST_RADIUS_LIMIT} (margin {:+.5})",
                p.plant, p.radius, p.margin
            ));
        }
        (self.sensitivity_peak > self.peak_limit).then(|| {
            format!(
                "eq. 17 sensitivity peak {:.3} above guard_peak_limit {:.3} (margin {:+.3})",
                self.sensitivity_peak,
                self.peak_limit,
                self.peak_limit - self.sensitivity_peak
            )
        })
    }

    /// The plant with the smallest margin.
    pub fn worst(&self) -> Option<&PlantFinding> {
        self.plants
            .iter()
            .min_by(|a, b| a.margin.total_cmp(&b.margin))
    }
}

fn midpoint(a: &PhysicalParams, b: &PhysicalParams) -> PhysicalParams {
    PhysicalParams {
        kxz: 0.5 * (a.kxz + b.kxz),
        kiz: 0.5 * (a.kiz + b.kiz),
        inductance: 0.5 * (a.inductance + b.inductance),
        ..*a
    }
}

/// The plants of host-tool's check: the node's six, and the operating points half-way between
/// the centre and each offset (at both current stiffnesses), each with and without back-EMF.
pub fn host_plants() -> Vec<(String, PhysicalParams, bool)> {
    offset_plants()
        .into_iter()
        .flat_map(|(n, p, _)| [(format!("{n}+emf"), p, true), (n, p, false)])
        .collect()
}

/// The ten operating points of [`host_plants`] with their axial offsets, m.
fn offset_plants() -> Vec<(String, PhysicalParams, f32)> {
    let six = PhysicalParams::SIX;
    let offsets = [0.0, -1e-4, 1e-4, 0.0, -1e-4, 1e-4];
    let mut plants: Vec<(String, PhysicalParams, f32)> = six
        .iter()
        .zip(offsets)
        .map(|((n, p), z)| ((*n).to_owned(), *p, z))
        .collect();
    for (centre, minus, plus, suffix) in [(0, 1, 2, ""), (3, 4, 5, "_0.4A")] {
        plants.push((
            format!("minus50um{suffix}"),
            midpoint(&six[centre].1, &six[minus].1),
            -5e-5,
        ));
        plants.push((
            format!("plus50um{suffix}"),
            midpoint(&six[centre].1, &six[plus].1),
            5e-5,
        ));
    }
    plants
}

/// The plants of [`host_plants`] in the operating region `[lo, hi]` (m), by the node's rule
/// (`controller::guard::region_plants`): the centre ones, and each offset one the region
/// comes within `REGION_REACH_M` of.
pub fn region_host_plants(lo: f32, hi: f32) -> Vec<(String, PhysicalParams, bool)> {
    let reach = controller::guard::REGION_REACH_M;
    offset_plants()
        .into_iter()
        .filter(|(_, _, z)| *z == 0.0 || (lo - reach <= *z && *z <= hi + reach))
        .flat_map(|(n, p, _)| [(format!("{n}+emf"), p, true), (n, p, false)])
        .collect()
}

/// host-tool's check of `params` with observers for `model`, on every plant of
/// [`host_plants`].
pub fn host_check(params: &Params, model: &NominalModel, peak_limit: f64) -> Result<HostCheck> {
    host_check_on(params, model, peak_limit, host_plants())
}

/// host-tool's check of `params` on `plants`.
pub fn host_check_on(
    params: &Params,
    model: &NominalModel,
    peak_limit: f64,
    plants: Vec<(String, PhysicalParams, bool)>,
) -> Result<HostCheck> {
    let law = Law::new(params, model).map_err(|e| Error::BadValue {
        name: "tune".into(),
        value: format!("{params:?}"),
        expected: format!("a parameter set the controller builds ({e})"),
    })?;
    let plants = plants
        .into_iter()
        .map(|(plant, p, emf)| {
            let radius = closed_loop_radius(&law, &DiscretePlant::new(&p, emf, SAMPLE_PERIOD));
            PlantFinding {
                plant,
                radius,
                margin: HOST_RADIUS_LIMIT - radius,
            }
        })
        .collect();
    let sensitivity_peak = match params.mode {
        Mode::Pid => 1.0,
        Mode::Dob => sensitivity_peak(0.0, params.tau_a.into(), params.tau_b.into()).value,
        Mode::Cdob => {
            sensitivity_peak(params.g_ob.into(), params.tau_a.into(), params.tau_b.into()).value
        }
    };
    Ok(HostCheck {
        plants,
        sensitivity_peak,
        peak_limit,
    })
}

/// The node guard's verdict in words: which plant fails which check, by how much.
pub fn describe_verdict(v: &GuardVerdict) -> String {
    let (value, limit) = (v.value(), v.limit());
    match v.check {
        GuardCheck::PoleRadius => format!(
            "{} on plant {}: closed-loop pole radius {value:.5} {} {limit} (margin {:+.5})",
            if v.passed() { "stable" } else { "unstable" },
            plant_name(v.plant),
            if v.passed() { "<" } else { ">=" },
            limit - value
        ),
        GuardCheck::SensitivityPeak => format!(
            "eq. 17 sensitivity peak {value:.3} {} guard_peak_limit {limit:.3} (margin {:+.3})",
            if v.passed() { "<=" } else { "above" },
            limit - value
        ),
    }
}

/// The `tune` report.
#[derive(Debug, Serialize)]
pub struct TuneReport {
    /// The values, `name = value`.
    pub changes: Vec<String>,
    /// host-tool's check (skipped with `--force`: still run and shown).
    pub host_check: HostCheck,
    /// The node's verdict.
    pub node_verdict: String,
    /// The node's audit record number.
    pub audit: u16,
    /// `applied`, or the watch's outcome.
    pub outcome: &'static str,
    /// Worst window's vibration over the level before (with a watch).
    pub ratio: f32,
}

impl Report for TuneReport {
    fn human(&self) -> String {
        let worst = self
            .host_check
            .worst()
            .map(|w| format!("{} (pole radius {:.5})", w.plant, w.radius))
            .unwrap_or_default();
        format!(
            "{}\n  host check: worst plant {worst}, eq. 17 peak {:.3}\n  node guard: {}\n  outcome: {} (audit #{}{})\n",
            self.changes.join(", "),
            self.host_check.sensitivity_peak,
            self.node_verdict,
            self.outcome,
            self.audit,
            if self.ratio > 0.0 {
                format!(", vibration {:.2}x the level before", self.ratio)
            } else {
                String::new()
            }
        )
    }
}

const LAW_FIELDS: [ParamId; 9] = [
    id::MODE,
    id::Z_REF,
    id::G_OB,
    id::TAU_A,
    id::TAU_B,
    id::KP,
    id::KI,
    id::KD,
    id::KF,
];

/// The nominal model's parameters (`set-model`).
pub const MODEL_FIELDS: [ParamId; 5] = [
    id::MODEL_MASS,
    id::MODEL_KXZ,
    id::MODEL_KIZ,
    id::MODEL_K_WZ,
    id::MODEL_W_PZ,
];

/// The node's law parameters, setpoint and the nominal model its observers invert, now.
pub fn node_law<B: Bus>(client: &mut Client<B>) -> Result<(Params, NominalModel)> {
    let mut law = (Params::default(), NominalModel::centre());
    for key in LAW_FIELDS.into_iter().chain(MODEL_FIELDS) {
        let raw = get_raw(client, key, "the parameters in force")?;
        apply(&mut law, key, raw);
    }
    Ok(law)
}

/// `key` = `raw` into the law and model by the node's own mapping ([`Settings::set`]; a
/// model value that is its f64 rounded to f32 keeps the f64, as on the node).
fn apply((p, m): &mut (Params, NominalModel), key: ParamId, raw: u32) {
    let Some(v) =
        catalogue::by_id(key).and_then(|spec| Value::from_raw(spec.ty, Raw::from_bits(raw)))
    else {
        return;
    };
    let mut s = Settings {
        params: *p,
        model: *m,
        config: NodeConfig::default(),
    };
    if s.set(key, v) {
        (*p, *m) = (s.params, s.model);
    }
}

/// The plants host-tool judges a change from `before` to `after` on, by the node's rule
/// (`controller::guard::judgement`): every plant for a change of the law's parameters, the
/// operating region's (the setpoint before and after) for a mode switch or a setpoint move.
/// (The node adds the rotor's measured position while it does not levitate.)
fn plants_judged(before: &Params, after: &Params) -> Vec<(String, PhysicalParams, bool)> {
    let region = !controller::guard::guards_law(before, after)
        && (before.mode != after.mode || before.z_ref != after.z_ref);
    if region {
        let lo = before.z_ref.min(after.z_ref);
        let hi = before.z_ref.max(after.z_ref);
        region_host_plants(lo, hi)
    } else {
        host_plants()
    }
}

/// `tune`: checks, stages, commits, follows the watch. `Err(Error::Unstable)` when a guard
/// refuses, `Err(Error::RolledBack)` when the node took the change back.
pub fn tune<B: Bus>(client: &mut Client<B>, opts: &TuneOptions) -> Result<TuneReport> {
    tune_by(client, opts, None)
}

/// `mode pid|dob|cdob`: a guarded change of the mode alone, judged by host-tool on the plants
/// of the operating region and then by the node. Without a watch it is one `SetMode` (the
/// node's guard judges it the same way); with `--watch` (and `--force`) a [`tune`] of `mode`.
pub fn mode<B: Bus>(client: &mut Client<B>, m: Mode, opts: &TuneOptions) -> Result<TuneReport> {
    let opts = TuneOptions {
        writes: Writes::one("mode", m.name())?,
        ..opts.clone()
    };
    let plain = opts.watch_s == 0.0 && !opts.force;
    tune_by(client, &opts, plain.then_some(m))
}

/// [`tune`], or with `set_mode` one `SetMode` in place of the stage and commit.
fn tune_by<B: Bus>(
    client: &mut Client<B>,
    opts: &TuneOptions,
    set_mode: Option<Mode>,
) -> Result<TuneReport> {
    let watch_ms = (opts.watch_s * 1000.0).round();
    if !(0.0..=f64::from(proto::tune::MAX_WATCH_MS)).contains(&watch_ms)
        || (opts.force && watch_ms < 1.0)
    {
        return Err(Error::BadValue {
            name: "--watch".into(),
            value: opts.watch_s.to_string(),
            expected: format!(
                "seconds in 0..={} ({}); --force needs a watch window",
                proto::tune::MAX_WATCH_MS / 1000,
                "the node watches the vibration that long"
            ),
        });
    }
    let watch_ms = watch_ms as u16;
    let cat = client.catalogue()?;
    let values = opts.writes.against(&cat)?;
    let changes: Vec<String> = values
        .iter()
        .map(|(p, raw, _)| format!("{} = {}", p.name, p.format_raw(*raw)))
        .collect();
    let what = format!("tune {}", changes.join(", "));
    let mut log = LocalAudit::new(client.node().get(), &changes, opts);

    let before = node_law(client)?;
    let mut candidate = before;
    for (p, raw, _) in &values {
        apply(&mut candidate, p.key(), *raw);
    }
    let peak_limit = f32::from_bits(get_raw(client, id::GUARD_PEAK_LIMIT, "guard_peak_limit")?);
    // a new model is judged on every plant, as the node does
    let plants = if candidate.1 == before.1 {
        plants_judged(&before.0, &candidate.0)
    } else {
        host_plants()
    };
    let check = host_check_on(&candidate.0, &candidate.1, peak_limit.into(), plants)?;
    log.host_check = check.failure();
    if let (Some(finding), false) = (check.failure(), opts.force) {
        log.outcome = "refused_by_host_check";
        log.write(opts.audit_log.as_deref())?;
        return Err(Error::Unstable {
            by: "host-tool's check".into(),
            what,
            finding,
        });
    }

    if let Some(m) = set_mode {
        let what = format!("mode {}", m.name());
        match client.request(Op::SetMode(m), &what) {
            Ok(Answer::Value { .. }) => {}
            Ok(other) => {
                return Err(Error::BadAnswer {
                    node: client.node().get(),
                    what,
                    detail: format!("expected the new mode, got {other:?}"),
                });
            }
            Err(e) => {
                log.outcome = "refused_by_node";
                log.node_guard = Some(e.to_string());
                log.write(opts.audit_log.as_deref())?;
                return Err(e);
            }
        }
        // the node's record of it (a read: no signature), unless the mode was in force already
        let record = match client.request(Op::ReadAudit { back: 0 }, "read the audit log") {
            Ok(Answer::Audit(r)) if before.0.mode != m => Some(r),
            _ => None,
        };
        log.audit = record.map(|r| r.number.0);
        log.node_guard = record.map(|r| describe_verdict(&r.verdict));
        log.outcome = Outcome::Applied.name();
        log.write(opts.audit_log.as_deref())?;
        return Ok(TuneReport {
            changes,
            host_check: check,
            node_verdict: log
                .node_guard
                .clone()
                .unwrap_or_else(|| "not needed".into()),
            audit: log.audit.unwrap_or_default(),
            outcome: Outcome::Applied.name(),
            ratio: 0.0,
        });
    }

    // A clean stage: what another session left staged is dropped first.
    match client.request(Op::Discard, "discard") {
        Ok(_) => {}
        Err(Error::Refused { .. }) => {} // nothing staged
        Err(e) => return Err(e),
    }
    for (p, raw, _) in &values {
        client.request(
            Op::Stage {
                id: p.key(),
                raw: proto::Raw::from_bits(*raw),
            },
            &format!("stage {}", p.name),
        )?;
    }
    let committed = match client.request(
        Op::Commit {
            watch_ms: U16Le(watch_ms),
            force: opts.force,
        },
        &what,
    ) {
        Ok(Answer::Committed(c)) => c,
        Ok(other) => {
            return Err(Error::BadAnswer {
                node: client.node().get(),
                what,
                detail: format!("expected a commit, got {other:?}"),
            });
        }
        Err(e) => {
            log.outcome = "refused_by_node";
            log.node_guard = Some(e.to_string());
            log.write(opts.audit_log.as_deref())?;
            return Err(e);
        }
    };
    log.audit = Some(committed.audit.0);
    log.node_guard = Some(describe_verdict(&committed.verdict));
    let mut record = None;
    if committed.outcome.watching() {
        let deadline = Instant::now() + Duration::from_millis(u64::from(watch_ms) + 3000);
        loop {
            let r = read_record(client, committed.audit.0)?;
            if !r.outcome.watching() || Instant::now() >= deadline {
                record = Some(r);
                break;
            }
            wait_for_heartbeat(client);
        }
    }
    let (outcome, ratio) = match record {
        Some(r) => (r.outcome, r.ratio()),
        None => (committed.outcome, 0.0),
    };
    log.outcome = outcome.name();
    log.ratio = ratio;
    log.write(opts.audit_log.as_deref())?;
    if outcome.rolled_back() {
        let r = record.expect("a watch record");
        return Err(Error::RolledBack {
            node: client.node().get(),
            what,
            after_ms: r.decided_ms.0.saturating_sub(r.at_ms.0),
            reason: match outcome {
                Outcome::RolledBackFault => format!("fault bits 0x{:04x} tripped", r.faults.0),
                _ => format!("vibration {ratio:.2}x the level before (limit watch_ratio)"),
            },
        });
    }
    Ok(TuneReport {
        changes,
        host_check: check,
        node_verdict: describe_verdict(&committed.verdict),
        audit: committed.audit.0,
        outcome: outcome.name(),
        ratio,
    })
}

/// The node's audit record `number` (searched from the newest).
fn read_record<B: Bus>(client: &mut Client<B>, number: u16) -> Result<AuditRecord> {
    for back in 0..proto::tune::AUDIT_CAPACITY as u8 {
        match client.request(Op::ReadAudit { back }, "read the audit log")? {
            Answer::Audit(r) if r.number.0 == number => return Ok(r),
            Answer::Audit(_) => {}
            other => {
                return Err(Error::BadAnswer {
                    node: client.node().get(),
                    what: "read the audit log".into(),
                    detail: format!("expected an audit record, got {other:?}"),
                });
            }
        }
    }
    Err(Error::BadAnswer {
        node: client.node().get(),
        what: "read the audit log".into(),
        detail: format!("record #{number} is no longer in the node's log"),
    })
}

/// Waits for the node's next heartbeat (about 0.1 s), whatever else arrives: the pace of the
/// watch's polling, on a real bus and on the in-process one (whose time runs while the host
/// waits for a frame).
fn wait_for_heartbeat<B: Bus>(client: &mut Client<B>) {
    let hb = socketcan::Id::Extended(proto::ids::heartbeat_id(client.node()));
    let deadline = Instant::now() + Duration::from_millis(250);
    while let Ok(Some(r)) = client.bus_mut().recv_until(deadline) {
        if socketcan::EmbeddedFrame::id(&r.frame) == hb {
            return;
        }
    }
}

/// `audit`: the node's audit log, newest first.
pub fn audit<B: Bus>(client: &mut Client<B>) -> Result<AuditReport> {
    let cat = client.catalogue()?;
    let mut records = Vec::new();
    for back in 0..proto::tune::AUDIT_CAPACITY as u8 {
        match client.request(Op::ReadAudit { back }, "read the audit log") {
            Ok(Answer::Audit(r)) => records.push(AuditRow::of(&r, &cat)),
            Ok(other) => {
                return Err(Error::BadAnswer {
                    node: client.node().get(),
                    what: "read the audit log".into(),
                    detail: format!("expected an audit record, got {other:?}"),
                });
            }
            Err(Error::Refused { reason, .. })
                if reason == ErrorCode::IndexOutOfRange.to_string() =>
            {
                break;
            }
            Err(e) => return Err(e),
        }
    }
    Ok(AuditReport { records })
}

/// One record of the node's audit log, for people and `--json`.
#[derive(Debug, Serialize, PartialEq)]
pub struct AuditRow {
    /// Running number.
    pub number: u16,
    /// Asked for, s since the node's start.
    pub at_s: f64,
    /// Decided, s since the node's start.
    pub decided_s: f64,
    /// Outcome name.
    pub outcome: &'static str,
    /// The changes, `name = value`.
    pub changes: Vec<String>,
    /// The guard's finding.
    pub verdict: String,
    /// Watch window, s.
    pub watch_s: f64,
    /// Worst window's vibration over the level before.
    pub ratio: f32,
    /// Faults that tripped the watch.
    pub faults: u16,
}

impl AuditRow {
    fn of(r: &AuditRecord, cat: &crate::catalogue::Catalogue) -> Self {
        AuditRow {
            number: r.number.0,
            at_s: f64::from(r.at_ms.0) / 1000.0,
            decided_s: f64::from(r.decided_ms.0) / 1000.0,
            outcome: r.outcome.name(),
            changes: r
                .changes()
                .iter()
                .map(|c| match cat.params.iter().find(|p| p.key() == c.id) {
                    Some(p) => format!("{} = {}", p.name, p.format_raw(c.raw.bits())),
                    None => format!("0x{:02x} = 0x{:08x}", c.id.0, c.raw.bits()),
                })
                .collect(),
            verdict: describe_verdict(&r.verdict),
            watch_s: f64::from(r.watch_ms.0) / 1000.0,
            ratio: r.ratio(),
            faults: r.faults.0,
        }
    }
}

/// The `audit` report.
#[derive(Debug, Serialize)]
pub struct AuditReport {
    /// Newest first.
    pub records: Vec<AuditRow>,
}

impl Report for AuditReport {
    fn human(&self) -> String {
        if self.records.is_empty() {
            return "no changes recorded since the node started\n".into();
        }
        let mut s = String::new();
        for r in &self.records {
            s.push_str(&format!(
                "#{:<4} {:>9.3} s  {:<22} {}\n        guard: {}{}\n",
                r.number,
                r.at_s,
                r.outcome,
                r.changes.join(", "),
                r.verdict,
                if r.watch_s > 0.0 {
                    format!(
                        "\n        watch {:.1} s, vibration {:.2}x, decided at {:.3} s",
                        r.watch_s, r.ratio, r.decided_s
                    )
                } else {
                    String::new()
                }
            ));
        }
        s
    }
}

/// The default local audit log: `$XDG_STATE_HOME/amb-host-tool/audit.jsonl`, else
/// `$HOME/.local/state/amb-host-tool/audit.jsonl`.
pub fn default_audit_log() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_STATE_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|h| !h.is_empty())
                .map(|h| PathBuf::from(h).join(".local/state"))
        })?;
    Some(base.join("amb-host-tool").join("audit.jsonl"))
}

/// One line of the local audit log.
#[derive(Debug, Serialize)]
struct LocalAudit {
    time_unix_s: f64,
    node: u8,
    changes: Vec<String>,
    watch_s: f64,
    force: bool,
    host_check: Option<String>,
    node_guard: Option<String>,
    audit: Option<u16>,
    outcome: &'static str,
    ratio: f32,
}

impl LocalAudit {
    fn new(node: u8, changes: &[String], opts: &TuneOptions) -> Self {
        LocalAudit {
            time_unix_s: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
            node,
            changes: changes.to_vec(),
            watch_s: opts.watch_s,
            force: opts.force,
            host_check: None,
            node_guard: None,
            audit: None,
            outcome: "",
            ratio: 0.0,
        }
    }

    fn write(&self, path: Option<&Path>) -> Result<()> {
        let Some(path) = path else { return Ok(()) };
        let file_error = |source| Error::File {
            path: path.to_owned(),
            source,
        };
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(file_error)?;
        }
        let mut line = serde_json::to_string(self).expect("serialises");
        line.push('\n');
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .and_then(|mut f| f.write_all(line.as_bytes()))
            .map_err(file_error)
    }
}
