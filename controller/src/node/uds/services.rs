//! The UDS services: one function per service, each checking its request in the order of
//! ISO 14229-1's NRC handling (length and sub-function first, then session, security,
//! conditions and values), so a refused request changes nothing.

use proto::uds::{
    self, DidKind, Encoding, MAX_DIDS_PER_READ, MAX_RESPONSE_LEN, Nrc, POSITIVE_OFFSET,
    SUPPRESS_POSITIVE_RESPONSE, Session, did,
};
use proto::{Access, BearingState, ErrorCode};

use super::Request;
use super::state::ResetKind;
use crate::capture::RingStore;
use crate::link::Background;
use crate::node::budget::WriteError;
use crate::node::guarded::UdsGate;
use crate::node::storage::Storage;
use crate::node::{Node, settings};

/// Vehicle manufacturer spare part number (`F187`).
pub const PART_NUMBER: &str = "AMB-AX-CDOB-01";
/// System name (`F197`).
pub const SYSTEM_NAME: &str = "AXIAL AMB CDOB";
/// Software version (`F195`): this crate's version.
pub const SOFTWARE_VERSION: &str = env!("CARGO_PKG_VERSION");

/// What serving a request produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Outcome {
    /// A positive response of this many bytes in the output buffer.
    Positive(usize),
    /// Done, and the client asked for no positive response.
    Suppressed,
    /// A negative response.
    Negative(Nrc),
}

pub(super) type Served = Result<Outcome, Nrc>;

/// The sub-function of a request of at least two bytes, without the suppress bit, and
/// whether the suppress bit was set.
pub(super) fn sub_function(b: &[u8]) -> Result<(u8, bool), Nrc> {
    match b.get(1) {
        Some(&s) => Ok((
            s & !SUPPRESS_POSITIVE_RESPONSE,
            s & SUPPRESS_POSITIVE_RESPONSE != 0,
        )),
        None => Err(Nrc::IncorrectMessageLengthOrInvalidFormat),
    }
}

pub(super) fn exact_len(b: &[u8], len: usize) -> Result<(), Nrc> {
    if b.len() == len {
        Ok(())
    } else {
        Err(Nrc::IncorrectMessageLengthOrInvalidFormat)
    }
}

/// A positive response `sid + 0x40, data..` (or none when suppressed).
pub(super) fn positive(out: &mut [u8], sid: u8, data: &[u8], suppress: bool) -> Served {
    if suppress {
        return Ok(Outcome::Suppressed);
    }
    out[0] = sid + POSITIVE_OFFSET;
    out[1..=data.len()].copy_from_slice(data);
    Ok(Outcome::Positive(1 + data.len()))
}

fn ascii(text: &[u8], out: &mut [u8]) {
    out.fill(b' ');
    let n = text.len().min(out.len());
    out[..n].copy_from_slice(&text[..n]);
}

impl<S: Storage, R: RingStore> Node<S, R> {
    /// Serves one request; `None` when it needs a coefficient rebuild and this poll's is
    /// spent (it stays queued).
    pub(super) fn serve_uds_request(
        &mut self,
        req: &Request,
        bg: &mut Background<'_>,
        out: &mut [u8; MAX_RESPONSE_LEN],
    ) -> Option<Outcome> {
        let b = &req.bytes[..];
        let sid = b.first().copied().unwrap_or(0);
        let extended = self.uds.state.session == Session::Extended;
        let served = match sid {
            0x10 => self.session_control(b, out),
            0x3E => tester_present(b, out),
            0x22 => self.read_data(b, bg, out),
            0x11 => self.ecu_reset(b, bg, out),
            0x19 => self.read_dtc_information(b, out),
            0x14 | 0x27 | 0x2E | 0x28 | 0x85 if !extended => {
                Err(Nrc::ServiceNotSupportedInActiveSession)
            }
            0x14 => self.clear_diagnostic_information(b, bg, out),
            0x27 => self.security_access(b, out),
            0x2E => self.write_data(req.target, b, bg, out)?,
            0x28 => self.communication_control(b, out),
            0x85 => self.control_dtc_setting(b, out),
            _ => Err(Nrc::ServiceNotSupported),
        };
        // Every request restarts S3 (a session change set it already).
        self.uds.state.touch(self.now_us);
        Some(served.unwrap_or_else(Outcome::Negative))
    }

    /// `10`: DiagnosticSessionControl, default (01) and extended (03).
    fn session_control(&mut self, b: &[u8], out: &mut [u8]) -> Served {
        let (sub, suppress) = sub_function(b)?;
        let session = match sub {
            0x01 => Session::Default,
            0x03 => Session::Extended,
            _ => return Err(Nrc::SubFunctionNotSupported),
        };
        exact_len(b, 2)?;
        let from = self.uds.state.session;
        if from != Session::Default && session != Session::Default {
            // Between non-default sessions only security relocks (ISO 14229-1 §9.2).
            self.uds.state.session = session;
            self.uds.state.unlocked = false;
        } else {
            self.uds.state.enter(session, self.now_us);
        }
        let t = uds::session_timing();
        positive(out, 0x10, &[sub, t[0], t[1], t[2], t[3]], suppress)
    }

    /// `11`: ECUReset, hard (01) and soft (03); refused while the rotor is off its bearing,
    /// which a reset would drop it onto.
    fn ecu_reset(&mut self, b: &[u8], bg: &Background<'_>, out: &mut [u8]) -> Served {
        let (sub, suppress) = sub_function(b)?;
        let kind = match sub {
            0x01 => ResetKind::Hard,
            0x03 => ResetKind::Soft,
            _ => return Err(Nrc::SubFunctionNotSupported),
        };
        exact_len(b, 2)?;
        if bg.bearing_state() != BearingState::Landed {
            return Err(Nrc::ConditionsNotCorrect);
        }
        self.uds.reset = Some(kind);
        positive(out, 0x11, &[sub], suppress)
    }

    /// `28`: CommunicationControl of normal communication (the project protocol and the
    /// broadcasts); never the control loop, never UDS.
    fn communication_control(&mut self, b: &[u8], out: &mut [u8]) -> Served {
        let (sub, suppress) = sub_function(b)?;
        let (rx, tx) = match sub {
            0x00 => (true, true),
            0x01 => (true, false),
            0x02 => (false, true),
            0x03 => (false, false),
            _ => return Err(Nrc::SubFunctionNotSupported),
        };
        exact_len(b, 3)?;
        // communicationType: bits 0-1 the message kinds (01 normal, 03 normal and network
        // management; the node has no NM messages), bits 4-7 the subnet (0 all, F this one).
        let kinds = b[2] & 0x03;
        let subnet = b[2] >> 4;
        if b[2] & 0x0C != 0 || !matches!(kinds, 0x01 | 0x03) || !matches!(subnet, 0x0 | 0xF) {
            return Err(Nrc::RequestOutOfRange);
        }
        self.uds.state.comm = super::CommControl { rx, tx };
        positive(out, 0x28, &[sub], suppress)
    }

    /// `85`: ControlDTCSetting on (01) / off (02), for all DTCs (an optional record must be
    /// `FF FF FF`).
    fn control_dtc_setting(&mut self, b: &[u8], out: &mut [u8]) -> Served {
        let (sub, suppress) = sub_function(b)?;
        let on = match sub {
            0x01 => true,
            0x02 => false,
            _ => return Err(Nrc::SubFunctionNotSupported),
        };
        match b.len() {
            2 => {}
            5 if b[2..5] == [0xFF; 3] => {}
            5 => return Err(Nrc::RequestOutOfRange),
            _ => return Err(Nrc::IncorrectMessageLengthOrInvalidFormat),
        }
        self.uds.state.dtc_setting_on = on;
        positive(out, 0x85, &[sub], suppress)
    }

    /// `22`: ReadDataByIdentifier of up to `MAX_DIDS_PER_READ` DIDs; unknown ones are left
    /// out, none known is NRC 0x31.
    fn read_data(&self, b: &[u8], bg: &Background<'_>, out: &mut [u8; MAX_RESPONSE_LEN]) -> Served {
        let ids = &b[1..];
        if ids.is_empty() || !ids.len().is_multiple_of(2) || ids.len() / 2 > MAX_DIDS_PER_READ {
            return Err(Nrc::IncorrectMessageLengthOrInvalidFormat);
        }
        out[0] = 0x22 + POSITIVE_OFFSET;
        let mut n = 1;
        let mut any = false;
        for pair in ids.chunks_exact(2) {
            let d = u16::from_be_bytes([pair[0], pair[1]]);
            let Some(kind) = uds::lookup(d) else { continue };
            let len = kind.encoding().len();
            let Some(slot) = out.get_mut(n..n + 2 + len) else {
                return Err(Nrc::ResponseTooLong);
            };
            slot[..2].copy_from_slice(pair);
            if !self.read_record(d, kind, bg, &mut slot[2..]) {
                continue;
            }
            n += 2 + len;
            any = true;
        }
        if !any {
            return Err(Nrc::RequestOutOfRange);
        }
        Ok(Outcome::Positive(n))
    }

    /// Fills `rec` (exactly the DID's length) with its current value; `false` if it has none.
    fn read_record(&self, d: u16, kind: DidKind, bg: &Background<'_>, rec: &mut [u8]) -> bool {
        let s = bg.sample();
        let f32_be = |rec: &mut [u8], v: f32| rec.copy_from_slice(&v.to_bits().to_be_bytes());
        match kind {
            DidKind::Parameter(spec) => {
                let Ok(raw) = self.read(spec.id, bg) else {
                    return false;
                };
                let mut buf = [0u8; 4];
                let n = uds::encode_param(spec.ty, raw, &mut buf);
                rec.copy_from_slice(&buf[..n]);
            }
            DidKind::Fixed(_) => match d {
                did::ACTIVE_SESSION => rec[0] = self.uds.state.session as u8,
                did::PART_NUMBER => ascii(PART_NUMBER.as_bytes(), rec),
                did::SERIAL_NUMBER => ascii(&self.uds.serial, rec),
                did::SOFTWARE_VERSION => ascii(SOFTWARE_VERSION.as_bytes(), rec),
                did::SYSTEM_NAME => ascii(SYSTEM_NAME.as_bytes(), rec),
                did::LIVE_Z => f32_be(rec, s.z),
                did::LIVE_I => f32_be(rec, s.i),
                did::LIVE_D_HAT => f32_be(rec, s.d_hat),
                did::LIVE_MODE => rec[0] = s.mode as u8,
                did::LIVE_FAULTS => rec.copy_from_slice(&bg.faults().bits().to_be_bytes()),
                did::LIVE_UPTIME => rec.copy_from_slice(&self.uptime_s().to_be_bytes()),
                did::LIVE_TOUCHDOWNS => rec.copy_from_slice(&self.uds.touchdowns.to_be_bytes()),
                did::LIVE_BEARING_STATE => rec[0] = bg.bearing_state() as u8,
                _ => return false,
            },
        }
        debug_assert_eq!(rec.len(), kind.encoding().len());
        true
    }

    /// `2E`: WriteDataByIdentifier of a read-write catalogue parameter, through the project
    /// protocol's own write (catalogue validation, then one tuning queued for the loop). A
    /// control parameter's write goes through the stability guard first, like a `Set`
    /// ([`crate::guard::judgement`]): while it checks, the tester gets `7F 2E 78`
    /// (responsePending) and the request waits; a refusal is NRC 0x22 conditionsNotCorrect.
    /// `None`: still checking, or this poll's rebuild is spent.
    fn write_data(
        &mut self,
        target: uds::Target,
        b: &[u8],
        bg: &mut Background<'_>,
        out: &mut [u8],
    ) -> Option<Served> {
        if b.len() < 4 {
            return Some(Err(Nrc::IncorrectMessageLengthOrInvalidFormat));
        }
        let d = u16::from_be_bytes([b[1], b[2]]);
        let spec = match uds::parameter_of(d) {
            Some(spec) if spec.access == Access::ReadWrite => spec,
            _ => return Some(Err(Nrc::RequestOutOfRange)),
        };
        if !self.uds.state.unlocked {
            return Some(Err(Nrc::SecurityAccessDenied));
        }
        let Some(raw) = uds::decode_param(spec.ty, &b[3..]) else {
            return Some(Err(Nrc::IncorrectMessageLengthOrInvalidFormat));
        };
        if settings::is_control(spec.id) {
            let pending = |node: &mut Self| {
                node.send_uds(
                    target,
                    &[
                        uds::NEGATIVE_RESPONSE,
                        0x2E,
                        Nrc::RequestCorrectlyReceivedResponsePending as u8,
                    ],
                )
            };
            match self.guard_uds_write(spec.id, raw, bg, pending) {
                UdsGate::Clear => {}
                UdsGate::Pending => return None,
                UdsGate::Refused(_) => return Some(Err(Nrc::ConditionsNotCorrect)),
            }
            if !self.inbox.take_rebuild() {
                return None;
            }
        }
        let written = self.write(spec.id, raw, bg);
        if settings::is_control(spec.id) {
            self.uds_write_done(written.is_ok());
        }
        Some(match written {
            Ok(()) => positive(out, 0x2E, &b[1..3], false),
            Err(WriteError::Code(ErrorCode::StorageFailed)) => Err(Nrc::GeneralProgrammingFailure),
            Err(_) => Err(Nrc::RequestOutOfRange),
        })
    }
}

/// `3E`: TesterPresent (sub-function 00): keeps a non-default session past S3.
fn tester_present(b: &[u8], out: &mut [u8]) -> Served {
    let (sub, suppress) = sub_function(b)?;
    if sub != 0x00 {
        return Err(Nrc::SubFunctionNotSupported);
    }
    exact_len(b, 2)?;
    positive(out, 0x3E, &[0x00], suppress)
}

const _: () = assert!(Encoding::Ascii(16).len() >= PART_NUMBER.len());
const _: () = assert!(Encoding::Ascii(16).len() >= SYSTEM_NAME.len());
const _: () = assert!(Encoding::Ascii(8).len() >= SOFTWARE_VERSION.len());
