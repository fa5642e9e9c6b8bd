//! Serving requests. A refused request changes nothing: every write is validated against the
//! catalogue, built into a complete new parameter set and a complete [`Tuning`](crate::Tuning)
//! (here, in the background), and only then queued for the loop, which installs it atomically
//! at its next period boundary. Live values (bearing state, faults, the sample counter) come
//! from the background's live view of the loop ([`Background::latest`]).

use proto::catalogue::{self, CATALOGUE, id};
use proto::{
    Access, ChannelMask, ErrorCode, FaultsReply, InfoReply, NodeState, Op, ParamId, Raw, Reply,
    SessionReply, U16Le, U32Le, Value,
};

use super::budget::WriteError;
use super::session::Telemetry;
use super::settings::{self, Settings};
use super::storage::{self, RecordError, RecordKind, Storage, StorageError};
use super::{FIRMWARE_VERSION, Node};
use crate::capture::RingStore;
use crate::link::{Background, EnableError};
use crate::supervisor::Refusal;

impl<S: Storage, R: RingStore> Node<S, R> {
    pub(super) fn serve(&mut self, op: Op, bg: &mut Background<'_>) -> Reply<'static> {
        let result = match op {
            Op::Info => Ok(Reply::Info(InfoReply {
                protocol_version: proto::PROTOCOL_VERSION,
                schema_hash: U32Le(proto::SCHEMA_HASH),
                firmware: FIRMWARE_VERSION,
                node_id: self.id.get(),
                param_count: CATALOGUE.len() as u8,
                uptime_s: U32Le(self.uptime_s()),
                state: self.state(bg),
                auth_refused: U32Le(self.auth_refused()),
            })),
            Op::Get { id } => self.read(id, bg).map(|raw| Reply::Value { id, raw }),
            Op::Set { id, raw } => {
                let written = self.write(id, raw, bg);
                self.audit_set(id, raw, written.is_ok());
                match written {
                    Ok(()) => Ok(self.value_reply(id, bg)),
                    Err(e) => return e.reply(),
                }
            }
            Op::SetMode(m) => {
                let raw = Value::Enum(m as u8).to_raw();
                let written = self.write(id::MODE, raw, bg);
                self.audit_set(id::MODE, raw, written.is_ok());
                match written {
                    Ok(()) => Ok(self.value_reply(id::MODE, bg)),
                    Err(e) => return e.reply(),
                }
            }
            Op::Describe { index } => match CATALOGUE.get(index as usize) {
                Some(spec) => {
                    let value = self.read(spec.id, bg).unwrap_or_default();
                    Ok(Reply::Descriptor(spec.descriptor(index, value)))
                }
                None => Err(ErrorCode::IndexOutOfRange),
            },
            Op::Save => self.save(bg).map(|()| Reply::Done),
            Op::Load => {
                let before = self.settings(bg);
                let after = self.stored_settings().unwrap_or(before);
                let loaded = self.load(bg);
                self.audit_whole_set(&before, &after, loaded.is_ok());
                match loaded {
                    Ok(()) => Ok(Reply::Done),
                    Err(e) => return e.reply(),
                }
            }
            Op::Defaults => {
                let before = self.settings(bg);
                let restored = self.commit_checked(Settings::factory(), bg);
                self.audit_whole_set(&before, &Settings::factory(), restored.is_ok());
                match restored {
                    Ok(()) => Ok(Reply::Done),
                    Err(e) => return e.reply(),
                }
            }
            Op::ReadFaults => Ok(self.faults_reply(bg)),
            Op::ClearFaults => bg
                .clear_faults()
                .map(|()| {
                    self.flags &= !(NodeState::FLAG_COMM_TIMEOUT
                        | NodeState::FLAG_FALLBACK
                        | NodeState::FLAG_STORE_DEFAULTED);
                    self.faults_reply(bg)
                })
                .map_err(|_| ErrorCode::Busy),
            Op::OpenSession { token } => {
                let before = self.telemetry();
                let opened = self.session.open(token.0, self.now_us, before);
                opened.map(|()| self.session_reply())
            }
            Op::KeepAlive { token } => self
                .session
                .keep_alive(token.0, self.now_us)
                .map(|()| self.session_reply()),
            Op::CloseSession { token } => {
                let closed = self.session.close(token.0);
                if closed.is_ok() {
                    // best effort: a full change queue leaves the loop's own stops
                    let _ = self.sysid_stop(proto::sysid::SysidAbort::Stopped, bg);
                }
                closed.map(|()| Reply::Done)
            }
            Op::Enable => bg
                .enable()
                .map(|()| {
                    self.recovery.host_enabled();
                    self.value_reply(id::BEARING_STATE, bg)
                })
                .map_err(|e| match e {
                    EnableError::Refused(Refusal::FaultLatched) => ErrorCode::FaultLatched,
                    EnableError::QueueFull => ErrorCode::Busy,
                    _ => ErrorCode::StateConflict,
                }),
            Op::Land => bg
                .land()
                .map(|()| {
                    self.recovery.host_landed();
                    self.value_reply(id::BEARING_STATE, bg)
                })
                .map_err(|_| ErrorCode::Busy),
            // (`CaptureRead` is answered by `Node::respond_capture_read`: its reply borrows
            // the ring)
            op @ (Op::CaptureArm { .. } | Op::CaptureTrigger | Op::CaptureStatus) => self
                .capture
                .serve(op, bg.faults())
                .unwrap_or(Err(ErrorCode::UnknownRequest)),
            Op::Stage { id, raw } => self.stage(id, raw),
            Op::Commit { watch_ms, force } => self.commit_staged(watch_ms.0, force, bg),
            Op::Discard => self.discard(),
            Op::ReadAudit { back } => self.read_audit(back),
            Op::SysidStart {
                freq,
                amplitude,
                periods,
            } => self.sysid_start(freq, amplitude, periods, bg),
            Op::SysidStatus => Ok(self.sysid_reply(bg)),
            Op::SysidStop => {
                if self.sysid_stop(proto::sysid::SysidAbort::Stopped, bg) {
                    Ok(self.sysid_reply(bg))
                } else {
                    Err(ErrorCode::Busy)
                }
            }
            // `Op` is non-exhaustive: a request this firmware does not know.
            _ => Err(ErrorCode::UnknownRequest),
        };
        result.unwrap_or_else(Reply::Error)
    }

    fn session_reply(&self) -> Reply<'static> {
        Reply::Session(SessionReply {
            timeout_ms: U32Le(self.config.comm_timeout_ms),
        })
    }

    fn faults_reply(&self, bg: &Background<'_>) -> Reply<'static> {
        Reply::Faults(FaultsReply {
            faults: U16Le(bg.faults().bits()),
            state: self.state(bg),
        })
    }

    fn value_reply(&self, id: ParamId, bg: &Background<'_>) -> Reply<'static> {
        Reply::Value {
            id,
            raw: self.read(id, bg).unwrap_or_default(),
        }
    }

    pub(super) fn settings(&self, bg: &Background<'_>) -> Settings {
        Settings {
            params: *bg.params(),
            model: *bg.model(),
            config: self.config,
        }
    }

    /// The current value of parameter `key`; a session-scoped telemetry setting reads the
    /// session's while one is open.
    pub(super) fn read(&self, key: ParamId, bg: &Background<'_>) -> Result<Raw, ErrorCode> {
        catalogue::by_id(key).ok_or(ErrorCode::UnknownParam)?;
        if let Some(t) = self.session.telemetry() {
            match key {
                id::TELEMETRY_DECIMATION => return Ok(Value::U32(t.decimation).to_raw()),
                id::TELEMETRY_CHANNELS => return Ok(Value::U32(t.channels.0).to_raw()),
                _ => {}
            }
        }
        if let Some(v) = self.settings(bg).get(key) {
            return Ok(v.to_raw());
        }
        if key == id::BEARING_STATE {
            return Ok(Value::Enum(bg.bearing_state() as u8).to_raw());
        }
        if key == id::LEVITATING_STABLE {
            return Ok(Value::Bool(bg.levitating_stable()).to_raw());
        }
        let c = self.counters();
        let [major, minor, patch] = FIRMWARE_VERSION;
        let v = match key {
            id::PROTOCOL_VERSION => proto::PROTOCOL_VERSION as u32,
            id::SCHEMA_HASH => proto::SCHEMA_HASH,
            id::FIRMWARE_VERSION => (major as u32) << 16 | (minor as u32) << 8 | patch as u32,
            id::UPTIME_S => self.uptime_s(),
            id::SAMPLE_COUNTER => bg.sample().counter,
            id::FAULTS => bg.faults().bits() as u32,
            id::RX_REQUESTS => c.rx_requests,
            id::RX_MALFORMED => c.rx_malformed,
            id::RX_UNKNOWN => c.rx_unknown,
            id::RX_FOREIGN => c.rx_foreign,
            id::TX_OVERFLOW => c.tx_overflow,
            id::ISOTP_ABORTS => c.isotp_aborts,
            id::COMM_TIMEOUTS => c.comm_timeouts,
            id::REFUSED_WRITES => c.refused_writes,
            id::AUTH_FRESHNESS => self.auth_freshness(),
            id::AUTH_REFUSED => self.auth_refused(),
            id::AUTH_BAD_MAC => self.auth_counters().bad_mac,
            id::AUTH_STALE => self.auth_counters().stale,
            id::LOCKOUT_S => self.lockout_s(),
            _ => return Err(ErrorCode::UnknownParam),
        };
        Ok(Value::U32(v).to_raw())
    }

    pub(super) fn write(
        &mut self,
        key: ParamId,
        raw: Raw,
        bg: &mut Background<'_>,
    ) -> Result<(), WriteError> {
        let outcome = (|| {
            let spec = catalogue::by_id(key).ok_or(ErrorCode::UnknownParam)?;
            if spec.access != Access::ReadWrite {
                return Err(ErrorCode::ReadOnly.into());
            }
            let v = spec.validate(raw)?;
            if settings::is_session_scoped(key)
                && let Some(now) = self.session.telemetry()
            {
                let t = session_telemetry_with(now, key, raw);
                self.check_budget(&self.config, Some(t))
                    .map_err(WriteError::OverBudget)?;
                return Ok(Planned::Session(t));
            }
            let mut s = self.settings(bg);
            if !s.set(key, v) {
                return Err(ErrorCode::InvalidValue.into());
            }
            self.check_budget(&s.config, self.session.telemetry())
                .map_err(WriteError::OverBudget)?;
            Ok(Planned::Settings(s, settings::is_control(key)))
        })();
        match outcome {
            Ok(Planned::Settings(s, control)) => Ok(self.commit(s, control, bg)?),
            Ok(Planned::Session(t)) => {
                // Validated and within the budget: a telemetry setting of the open session.
                if let Some(now) = self.session.telemetry_mut() {
                    *now = t;
                }
                Ok(())
            }
            Err(e) => {
                self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
                Err(e)
            }
        }
    }

    /// [`Node::commit`] of a whole new settings set (`Load`, `Defaults`) after the bus
    /// budget's check.
    fn commit_checked(&mut self, s: Settings, bg: &mut Background<'_>) -> Result<(), WriteError> {
        if let Err(r) = self.check_budget(&s.config, self.session.telemetry()) {
            self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
            return Err(WriteError::OverBudget(r));
        }
        Ok(self.commit(s, true, bg)?)
    }

    /// Makes `s` the settings in force: the controller's part built here and queued for the
    /// loop's next period boundary (installed there atomically), then the node's. On `Err`
    /// nothing changed: `Rejected` when the parameters do not build, `Busy` when the change
    /// queue is full.
    pub(super) fn commit(
        &mut self,
        s: Settings,
        control: bool,
        bg: &mut Background<'_>,
    ) -> Result<(), ErrorCode> {
        if control && (s.params != *bg.params() || s.model != *bg.model()) {
            let queued = match bg.prepare_for(&s.params, &s.model) {
                Ok(tuning) => bg.install(tuning).map_err(|_| ErrorCode::Busy),
                Err(_) => Err(ErrorCode::Rejected),
            };
            if let Err(e) = queued {
                self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
                return Err(e);
            }
        }
        if control {
            self.flags &= !NodeState::FLAG_FALLBACK; // the host has taken over again
        }
        if s.config.heartbeat_ms != self.config.heartbeat_ms {
            self.next_heartbeat_us = None;
        }
        self.config = s.config;
        Ok(())
    }

    fn save(&mut self, bg: &Background<'_>) -> Result<(), ErrorCode> {
        let s = self.settings(bg);
        let mut buf = [0u8; storage::RECORD_MAX];
        let entries = CATALOGUE
            .iter()
            .filter(|p| p.persisted)
            .filter_map(|p| s.get(p.id).map(|v| (p.id, v.to_raw())));
        let n = storage::encode_record(entries, &mut buf);
        storage::save_record(&mut self.storage, RecordKind::Params, &buf[..n])
            .map_err(|_| ErrorCode::StorageFailed)
    }

    fn load(&mut self, bg: &mut Background<'_>) -> Result<(), WriteError> {
        match self.stored_settings() {
            Ok(s) => self.commit_checked(s, bg),
            Err(e) => {
                self.counters.refused_writes = self.counters.refused_writes.wrapping_add(1);
                Err(e.into())
            }
        }
    }

    /// The settings `Load` would put in force: the stored record over the factory settings.
    pub(super) fn stored_settings(&mut self) -> Result<Settings, ErrorCode> {
        let mut buf = [0u8; storage::RECORD_MAX];
        let n = match storage::load_record(&mut self.storage, RecordKind::Params, &mut buf) {
            Ok(n) => n,
            Err(StorageError::Corrupt) => return Err(ErrorCode::StorageCorrupt),
            Err(_) => return Err(ErrorCode::StorageFailed),
        };
        let mut s = Settings::factory();
        match storage::decode_record(&buf[..n], |k, v| {
            s.set(k, v);
        }) {
            Ok(()) => Ok(s),
            Err(RecordError::Empty) => Err(ErrorCode::StorageEmpty),
            Err(RecordError::Corrupt) => Err(ErrorCode::StorageCorrupt),
        }
    }
}

/// What a validated write changes.
enum Planned {
    /// The node's settings, becoming these (and whether a control parameter changes).
    Settings(Settings, bool),
    /// The open session's telemetry, becoming this.
    Session(Telemetry),
}

/// The session's telemetry `now` with the session-scoped setting `key` set to `raw`.
fn session_telemetry_with(now: Telemetry, key: ParamId, raw: Raw) -> Telemetry {
    match key {
        id::TELEMETRY_DECIMATION => Telemetry {
            decimation: raw.bits(),
            ..now
        },
        id::TELEMETRY_CHANNELS => Telemetry {
            channels: ChannelMask(raw.bits()),
            ..now
        },
        _ => now,
    }
}
