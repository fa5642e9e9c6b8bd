//! Guarded and transactional tuning in the node ([`crate::guard`], docs/tuning.md):
//!
//! - a `Set` that changes the law (`τ_a`, `τ_b`, `g_ob`, the PID gains: judged on all six
//!   plants), a mode switch (`SetMode`, `Set` of `mode`) or a setpoint move (judged on the
//!   plants of the operating region, [`crate::guard::judgement`]) and every `Commit` are parked before they are served while the stability guard checks the
//!   candidate set, one stage per poll ([`Check::STAGES`] polls); the requests behind wait
//!   in order. A failing check answers `GuardRefused` (the plant and its finding) and changes
//!   nothing; a passing one is served as usual, rebuilt and installed at one period boundary;
//! - `Stage` collects up to [`MAX_STAGED`] control parameters, `Commit` puts them in force
//!   together; with a watch window the node compares the vibration with the level before and
//!   restores the previous set by itself when it grows beyond `watch_ratio` or a fault trips;
//!   `force` applies a set the guard refuses, only under a watch;
//! - each outcome goes to the audit log ([`AuditLog`]), read with `ReadAudit`.

use heapless::Vec;
use proto::catalogue;
use proto::tune::{self, Change, CommitReply, GuardVerdict, MAX_STAGED, Outcome};
use proto::{Access, ErrorCode, Op, Raw, Reply, Request, U16Le};

use super::settings::{self, Settings};
use super::storage::Storage;
use super::{Node, inbox};
use crate::capture::RingStore;
use crate::guard::{ALL_PLANTS, AuditLog, Check, Trip, Watch, judged, judgement};
use crate::link::{Background, Report};
use crate::{NominalModel, Params};

/// A request held back while the guard checks what it would put in force.
#[derive(Debug)]
struct Parked {
    req: Request,
    check: Check,
    /// The verdict once the check is done (a pass may wait a poll for its rebuild).
    decided: Option<GuardVerdict>,
    /// The law in force when the check started (a change in between restarts it).
    base: InForce,
    at_ms: u32,
}

/// A UDS `2E` write of a control parameter under the guard's check (the UDS request stays at
/// the head of its queue meanwhile; docs/diagnostics.md).
#[derive(Debug)]
struct UdsCheck {
    change: Change,
    check: Check,
    decided: Option<GuardVerdict>,
    base: InForce,
    at_ms: u32,
    /// When the last `7F 2E 78` (responsePending) went out, µs.
    pending_sent_us: Option<u64>,
}

/// What the guard made of a UDS write ([`Node::guard_uds_write`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum UdsGate {
    /// Write it now: nothing to judge, or the check passed.
    Clear,
    /// Still checking: the request waits (a responsePending went out).
    Pending,
    /// Refused: the failing finding (recorded, nothing changed).
    Refused(GuardVerdict),
}

/// What [`Node::guard_gate`] made of a request.
pub(super) enum Gate {
    /// Serve it now.
    Serve(Request),
    /// Held for the guard's check (the requests behind it wait).
    Parked,
    /// Answered already.
    Answered,
}

/// What the loop runs: its parameters and the nominal model its observers invert.
#[derive(Debug, Clone, Copy, PartialEq)]
struct InForce {
    params: Params,
    model: NominalModel,
}

impl InForce {
    fn of(bg: &Background<'_>) -> Self {
        InForce {
            params: *bg.params(),
            model: *bg.model(),
        }
    }

    fn of_settings(s: &Settings) -> Self {
        InForce {
            params: s.params,
            model: s.model,
        }
    }
}

/// A committed change under watch.
#[derive(Debug, Clone, Copy)]
struct Watching {
    audit: u16,
    previous: InForce,
    applied: InForce,
}

/// The node's tuning state: staged parameters, the check in progress, the watch, the log.
#[derive(Debug, Default)]
pub(super) struct Tuner {
    staged: Vec<Change, MAX_STAGED>,
    parked: Option<Parked>,
    /// The verdict of the request being served after its check.
    cleared: Option<(GuardVerdict, u32)>,
    watch: Watch,
    watching: Option<Watching>,
    trip: Option<Trip>,
    audit: AuditLog,
    /// The UDS write under check.
    uds: Option<UdsCheck>,
}

impl<S: Storage, R: RingStore> Node<S, R> {
    fn now_ms(&self) -> u32 {
        (self.now_us / 1000).min(u32::MAX as u64) as u32
    }

    /// One report into the watch's windows (every report, so the level before a change is
    /// always known).
    pub(super) fn watch_report(&mut self, report: &Report, limit_v: f32) {
        if let Some(trip) = self.tuner.watch.on_report(report, limit_v)
            && self.tuner.watching.is_some()
        {
            self.tuner.trip.get_or_insert(trip);
        }
    }

    /// Settles the watch: a rollback after a trip (it takes the poll's rebuild; without one it
    /// waits for the next poll), the end of a quiet window, or another change taking over.
    pub(super) fn guard_poll(&mut self, bg: &mut Background<'_>) {
        let Some(w) = self.tuner.watching else {
            self.tuner.trip = None;
            return;
        };
        let now_ms = self.now_ms();
        if InForce::of(bg) != w.applied {
            let ratio = self.tuner.watch.disarm();
            self.tuner
                .audit
                .settle(w.audit, Outcome::Superseded, now_ms, ratio, 0);
            self.tuner.watching = None;
            self.tuner.trip = None;
            return;
        }
        if let Some(trip) = self.tuner.trip {
            if !self.inbox.take_rebuild() {
                return;
            }
            let (params, model) = (w.previous.params, w.previous.model);
            let restored = bg.prepare_for(&params, &model).map(|t| bg.install(t));
            if restored != Ok(Ok(())) {
                return; // the loop has not taken the last tuning yet: next poll
            }
            let worst = self.tuner.watch.disarm();
            let (outcome, ratio, faults) = match trip {
                Trip::Vibration(r) => (Outcome::RolledBackVibration, r, 0),
                Trip::Fault(f) => (Outcome::RolledBackFault, worst, f),
            };
            self.tuner
                .audit
                .settle(w.audit, outcome, now_ms, ratio, faults);
            self.tuner.watching = None;
            self.tuner.trip = None;
        } else if self.tuner.watch.expired(self.now_us) {
            let ratio = self.tuner.watch.disarm();
            self.tuner
                .audit
                .settle(w.audit, Outcome::Applied, now_ms, ratio, 0);
            self.tuner.watching = None;
        }
    }

    /// Advances the parked request's check by one stage and serves or refuses it once
    /// decided (a pass waits for the poll's rebuild). `true` when nothing is parked any more
    /// (the inbox may go on).
    pub(super) fn serve_parked(&mut self, bg: &mut Background<'_>) -> bool {
        let Some(parked) = &mut self.tuner.parked else {
            return true;
        };
        if InForce::of(bg) != parked.base {
            // Something else changed the set in force (a UDS write, the fallback): check again.
            let req = parked.req;
            self.tuner.parked = None;
            return match self.guard_gate(req, bg) {
                Gate::Serve(req) => {
                    self.serve_now(req, bg);
                    true
                }
                Gate::Answered => true,
                Gate::Parked => false,
            };
        }
        let verdict = match parked.decided {
            Some(v) => v,
            None => match parked.check.step() {
                Some(v) => *parked.decided.insert(v),
                None => return false,
            },
        };
        let (req, at_ms) = (parked.req, parked.at_ms);
        if !verdict.passed() && !matches!(req.op, Op::Commit { force: true, .. }) {
            self.tuner.parked = None;
            self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
            self.counters.rx_requests = self.counters.rx_requests.wrapping_add(1);
            let changes = self.changes_of(&req.op, bg);
            let now = self.now_ms();
            self.tuner.audit.push(
                at_ms,
                now,
                &changes,
                Outcome::Refused,
                verdict,
                watch_of(&req.op),
            );
            self.respond(req.seq, Reply::GuardRefused(verdict));
            return true;
        }
        if !self.inbox.take_rebuild() {
            return false; // decided; the rebuild waits for the next poll
        }
        self.tuner.parked = None;
        self.tuner.cleared = Some((verdict, at_ms));
        self.serve_now(req, bg);
        true
    }

    fn serve_now(&mut self, req: Request, bg: &mut Background<'_>) {
        self.counters.rx_requests = self.counters.rx_requests.wrapping_add(1);
        let reply = self.serve(req.op, bg);
        self.respond(req.seq, reply);
    }

    /// What to do with the next request: serve it now, or it was parked for the guard or
    /// answered here (a control write during a watch).
    pub(super) fn guard_gate(&mut self, req: Request, bg: &mut Background<'_>) -> Gate {
        let watching = self.tuner.watching.is_some();
        if watching && inbox::rebuilds(&req.op) {
            self.counters.rx_requests = self.counters.rx_requests.wrapping_add(1);
            self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
            self.respond(req.seq, Reply::Error(ErrorCode::WatchActive));
            return Gate::Answered;
        }
        let candidate = match req.op {
            Op::Set { id, raw } if settings::is_control(id) => {
                self.candidate_of(&[Change { id, raw }], bg)
            }
            Op::SetMode(m) => self.candidate_of(
                &[Change {
                    id: catalogue::id::MODE,
                    raw: proto::Value::Enum(m as u8).to_raw(),
                }],
                bg,
            ),
            Op::Commit { .. } if !self.tuner.staged.is_empty() => {
                let staged = self.tuner.staged.clone();
                self.candidate_of(&staged, bg)
            }
            // a whole set, judged like a commit of it (a record that does not read is served,
            // and refused with its storage error)
            Op::Load => self
                .stored_settings()
                .ok()
                .map(|s| InForce::of_settings(&s)),
            Op::Defaults => Some(InForce::of_settings(&Settings::factory())),
            _ => None,
        };
        let Some(candidate) = candidate else {
            return Gate::Serve(req);
        };
        let base = InForce::of(bg);
        // A new model is judged like a change of the law: the observers it builds, on every
        // plant of the uncertainty set.
        let model_changed = candidate.model != base.model;
        let (judged, plants) = match judgement(
            &base.params,
            &candidate.params,
            rotor_at(&candidate.params, bg),
        ) {
            _ if model_changed => (judged(&base.params, &candidate.params), ALL_PLANTS),
            Some(j) => j,
            // a commit that changes nothing the guard judges is still checked as a whole
            None if matches!(req.op, Op::Commit { .. }) => {
                (judged(&base.params, &candidate.params), ALL_PLANTS)
            }
            None => return Gate::Serve(req), // the current limit, or no change: nothing to judge
        };
        match Check::new(&judged, &candidate.model, self.config.guard_peak_limit) {
            Ok(check) => {
                let check = check.on_plants(plants);
                self.tuner.parked = Some(Parked {
                    req,
                    check,
                    decided: None,
                    base,
                    at_ms: self.now_ms(),
                });
                Gate::Parked
            }
            Err(_) => Gate::Serve(req), // does not build: served, and refused as `Rejected`
        }
    }

    /// The guard for a UDS `2E` write of control parameter `id` = `raw` (validated): judged
    /// like a `Set` ([`judgement`]), in the background, one stage per poll and only in a poll
    /// whose stage the project protocol's parked request does not take. `respond_pending` is
    /// called when the tester must be told to wait (the first poll, then every half P2*).
    /// A passed check is kept until [`Node::uds_write_done`] (the write may wait for a
    /// rebuild).
    pub(super) fn guard_uds_write(
        &mut self,
        id: proto::ParamId,
        raw: Raw,
        bg: &Background<'_>,
        mut respond_pending: impl FnMut(&mut Self),
    ) -> UdsGate {
        let change = Change { id, raw };
        if self
            .tuner
            .uds
            .as_ref()
            .is_some_and(|u| u.change != change || u.base != InForce::of(bg))
        {
            self.tuner.uds = None; // another request, or the set in force changed: anew
        }
        if self.tuner.uds.is_none() {
            let base = InForce::of(bg);
            let Some(candidate) = self.candidate_of(&[change], bg) else {
                return UdsGate::Clear; // the write refuses it with its precise NRC
            };
            let (judged, plants) = if candidate.model != base.model {
                (judged(&base.params, &candidate.params), ALL_PLANTS)
            } else {
                match judgement(
                    &base.params,
                    &candidate.params,
                    rotor_at(&candidate.params, bg),
                ) {
                    Some(j) => j,
                    None => return UdsGate::Clear,
                }
            };
            let Ok(check) = Check::new(&judged, &candidate.model, self.config.guard_peak_limit)
            else {
                return UdsGate::Clear;
            };
            self.tuner.uds = Some(UdsCheck {
                change,
                check: check.on_plants(plants),
                decided: None,
                base,
                at_ms: self.now_ms(),
                pending_sent_us: None,
            });
        }
        let now_us = self.now_us;
        let project_busy = self.tuner.parked.is_some();
        let Some(u) = self.tuner.uds.as_mut() else {
            return UdsGate::Pending; // cannot happen: set above
        };
        if u.decided.is_none() && !project_busy {
            u.decided = u.check.step();
        }
        match u.decided {
            Some(v) if v.passed() => UdsGate::Clear,
            Some(v) => {
                let at_ms = u.at_ms;
                self.tuner.uds = None;
                self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
                let now = self.now_ms();
                self.tuner
                    .audit
                    .push(at_ms, now, &[change], Outcome::Refused, v, 0);
                UdsGate::Refused(v)
            }
            None => {
                let half_p2_star = u64::from(proto::uds::P2_STAR_SERVER_MS) * 500;
                if u.pending_sent_us
                    .is_none_or(|t| now_us.saturating_sub(t) >= half_p2_star)
                {
                    u.pending_sent_us = Some(now_us);
                    respond_pending(self);
                }
                UdsGate::Pending
            }
        }
    }

    /// After a UDS write the guard cleared was served: its audit record when it was judged
    /// and went through, and the check's end.
    pub(super) fn uds_write_done(&mut self, ok: bool) {
        let Some(u) = self.tuner.uds.take() else {
            return;
        };
        if let (Some(v), true) = (u.decided, ok) {
            let now = self.now_ms();
            self.tuner
                .audit
                .push(u.at_ms, now, &[u.change], Outcome::Applied, v, 0);
        }
    }

    /// The law in force with `changes` on top; `None` if one does not validate (the request
    /// is then served and refused with its precise error).
    fn candidate_of(&self, changes: &[Change], bg: &Background<'_>) -> Option<InForce> {
        let mut s = self.settings(bg);
        for c in changes {
            let spec = catalogue::by_id(c.id)?;
            let v = spec.validate(c.raw).ok()?;
            if !s.set(c.id, v) {
                return None;
            }
        }
        Some(InForce {
            params: s.params,
            model: s.model,
        })
    }

    fn changes_of(&mut self, op: &Op, bg: &Background<'_>) -> Vec<Change, MAX_STAGED> {
        let mut v = Vec::new();
        match op {
            Op::Set { id, raw } => {
                let _ = v.push(Change { id: *id, raw: *raw });
            }
            Op::SetMode(m) => {
                let raw = proto::Value::Enum(*m as u8).to_raw();
                let _ = v.push(Change {
                    id: catalogue::id::MODE,
                    raw,
                });
            }
            Op::Commit { .. } => v = self.tuner.staged.clone(),
            Op::Load => {
                if let Ok(stored) = self.stored_settings() {
                    v = control_changes(&self.settings(bg), &stored);
                }
            }
            Op::Defaults => v = control_changes(&self.settings(bg), &Settings::factory()),
            _ => {}
        }
        v
    }

    /// `Stage`: validated now, applied with the others at the commit.
    pub(super) fn stage(
        &mut self,
        key: proto::ParamId,
        raw: Raw,
    ) -> Result<Reply<'static>, ErrorCode> {
        let spec = catalogue::by_id(key).ok_or(ErrorCode::UnknownParam)?;
        if spec.access != Access::ReadWrite {
            return Err(ErrorCode::ReadOnly);
        }
        spec.validate(raw)?;
        if !settings::is_control(key) {
            return Err(ErrorCode::StageRefused);
        }
        let change = Change { id: key, raw };
        match self.tuner.staged.iter_mut().find(|c| c.id == key) {
            Some(c) => *c = change,
            None => self
                .tuner
                .staged
                .push(change)
                .map_err(|_| ErrorCode::StageRefused)?,
        }
        Ok(Reply::Staged(self.tuner.staged.len() as u8))
    }

    /// `Discard`.
    pub(super) fn discard(&mut self) -> Result<Reply<'static>, ErrorCode> {
        if self.tuner.staged.is_empty() {
            return Err(ErrorCode::NothingStaged);
        }
        self.tuner.staged.clear();
        Ok(Reply::Done)
    }

    /// `ReadAudit`.
    pub(super) fn read_audit(&self, back: u8) -> Result<Reply<'static>, ErrorCode> {
        self.tuner
            .audit
            .get(back)
            .map(|r| Reply::Audit(*r))
            .ok_or(ErrorCode::IndexOutOfRange)
    }

    /// `Commit`, after its check (`cleared`): the staged set in force at one period boundary,
    /// under a watch when asked for.
    pub(super) fn commit_staged(
        &mut self,
        watch_ms: u16,
        force: bool,
        bg: &mut Background<'_>,
    ) -> Result<Reply<'static>, ErrorCode> {
        if self.tuner.watching.is_some() {
            return Err(ErrorCode::WatchActive);
        }
        if self.tuner.staged.is_empty() {
            return Err(ErrorCode::NothingStaged);
        }
        if watch_ms > tune::MAX_WATCH_MS || (force && watch_ms == 0) {
            return Err(ErrorCode::WatchRequired);
        }
        let Some((verdict, at_ms)) = self.tuner.cleared.take() else {
            return Err(ErrorCode::Rejected); // the set did not build: nothing was checked
        };
        if !verdict.passed() && !force {
            return Ok(Reply::GuardRefused(verdict));
        }
        let mut s = self.settings(bg);
        for c in &self.tuner.staged {
            let v = catalogue::by_id(c.id)
                .and_then(|spec| spec.validate(c.raw).ok())
                .ok_or(ErrorCode::Rejected)?;
            if !s.set(c.id, v) {
                return Err(ErrorCode::InvalidValue);
            }
        }
        let previous = InForce::of(bg);
        self.commit(s, true, bg)?;
        let outcome = match (watch_ms, verdict.passed()) {
            (0, _) => Outcome::Applied,
            (_, true) => Outcome::Watching,
            (_, false) => Outcome::ForcedWatching,
        };
        let now = self.now_ms();
        let staged = core::mem::take(&mut self.tuner.staged);
        let audit = self
            .tuner
            .audit
            .push(at_ms, now, &staged, outcome, verdict, watch_ms);
        if watch_ms > 0 {
            let until = self.now_us + u64::from(watch_ms) * 1000;
            self.tuner
                .watch
                .arm(self.config.watch_ratio, until, bg.faults().bits());
            self.tuner.watching = Some(Watching {
                audit,
                previous,
                applied: InForce::of(bg),
            });
        }
        Ok(Reply::Committed(CommitReply {
            audit: U16Le(audit),
            outcome,
            verdict,
        }))
    }

    /// After a `Load` or `Defaults` the guard cleared was served: its record in the audit log,
    /// with the control parameters `after` changed from `before`.
    pub(super) fn audit_whole_set(&mut self, before: &Settings, after: &Settings, ok: bool) {
        if let Some((verdict, at_ms)) = self.tuner.cleared.take()
            && ok
        {
            let changes = control_changes(before, after);
            let now = self.now_ms();
            self.tuner
                .audit
                .push(at_ms, now, &changes, Outcome::Applied, verdict, 0);
        }
    }

    /// After a guarded `Set` was served: its record in the audit log.
    pub(super) fn audit_set(&mut self, key: proto::ParamId, raw: Raw, ok: bool) {
        if let Some((verdict, at_ms)) = self.tuner.cleared.take()
            && ok
        {
            let now = self.now_ms();
            self.tuner.audit.push(
                at_ms,
                now,
                &[Change { id: key, raw }],
                Outcome::Applied,
                verdict,
                0,
            );
        }
    }
}

/// The control parameters (law and model) `after` changes from `before`, in catalogue order;
/// an audit record holds the first [`MAX_STAGED`] of them.
fn control_changes(before: &Settings, after: &Settings) -> Vec<Change, MAX_STAGED> {
    let mut v = Vec::new();
    for spec in catalogue::CATALOGUE {
        if !settings::is_control(spec.id) {
            continue;
        }
        if let Some(new) = after.get(spec.id)
            && before.get(spec.id) != Some(new)
            && v.push(Change {
                id: spec.id,
                raw: new.to_raw(),
            })
            .is_err()
        {
            break;
        }
    }
    v
}

/// Where the rotor is for the operating region of a change to `candidate`: at the setpoint
/// while it levitates (the integral action holds its mean there; a vibration about it is no
/// other operating point), else where it is measured (landed, lifting off or landing: it
/// travels from there to the setpoint).
fn rotor_at(candidate: &Params, bg: &Background<'_>) -> f32 {
    if bg.bearing_state() == proto::BearingState::Levitating {
        candidate.z_ref
    } else {
        bg.sample().z
    }
}

fn watch_of(op: &Op) -> u16 {
    match op {
        Op::Commit { watch_ms, .. } => watch_ms.0,
        _ => 0,
    }
}
