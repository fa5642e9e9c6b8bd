//! `SysidStart`, `SysidStatus`, `SysidStop`: the node's half of the identification
//! (`crate::sysid`). The checks and the excitation's f64 build run here; the loop only runs
//! the oscillator and the sums, and the phasors (a division) are made here from the sums its
//! reports carry.
//!
//! The excitation never outlives its host: it needs an open session to start, and it stops
//! when that session is closed or times out (`Node::check_comm_timeout`), besides the loop's
//! own stops (a fault, leaving levitation, a change of law).

use proto::sysid::{self, SysidAbort, SysidStatus};
use proto::{ErrorCode, Raw, Reply, U16Le, U32Le};

use super::{Node, Storage};
use crate::BearingState;
use crate::capture::RingStore;
use crate::link::Background;
use crate::sysid::{Excitation, ExcitationError};

impl<S: Storage, R: RingStore> Node<S, R> {
    /// Checks and queues the excitation; answers its status (settling).
    pub(super) fn sysid_start(
        &mut self,
        freq: U16Le,
        amplitude: U16Le,
        periods: u8,
        bg: &mut Background<'_>,
    ) -> Result<Reply<'static>, ErrorCode> {
        let refused = |node: &mut Self, e| {
            node.counters.refused_writes = node.counters.refused_writes.wrapping_add(1);
            Err(e)
        };
        if !sysid::freq_code_in_range(freq) {
            return refused(self, ErrorCode::BeyondNyquist);
        }
        if bg.latest().sysid.phase.running() {
            return refused(self, ErrorCode::SysidRunning);
        }
        if bg.bearing_state() != BearingState::Levitating || !bg.faults().is_empty() {
            return refused(self, ErrorCode::NotLevitating);
        }
        if !self.session.is_open() {
            return refused(self, ErrorCode::NoSession);
        }
        let exc = Excitation::new(
            f64::from(freq.0) * f64::from(sysid::FREQ_LSB_HZ),
            f64::from(amplitude.0) * f64::from(sysid::AMPLITUDE_LSB_V),
            f64::from(self.config.sysid_max_amplitude),
            f64::from(self.config.sysid_settle_ms) * 1e-3,
            periods,
            bg.latest().sample.mode,
        );
        let exc = match exc {
            Ok(e) => e,
            Err(ExcitationError::Frequency) => return refused(self, ErrorCode::BeyondNyquist),
            Err(ExcitationError::Amplitude) => {
                return refused(self, ErrorCode::AmplitudeOutOfRange);
            }
            Err(_) => return refused(self, ErrorCode::OutOfRange),
        };
        if bg.start_sysid(exc).is_err() {
            return refused(self, ErrorCode::Busy);
        }
        self.sysid = Some(exc);
        Ok(self.sysid_reply(bg))
    }

    /// Stops a running identification for `why` (nothing to do when none runs).
    pub(super) fn sysid_stop(&mut self, why: SysidAbort, bg: &mut Background<'_>) -> bool {
        if !bg.latest().sysid.phase.running() {
            return true;
        }
        bg.stop_sysid(why).is_ok()
    }

    /// The status of the last identification started, with its phasors.
    pub(super) fn sysid_reply(&self, bg: &Background<'_>) -> Reply<'static> {
        let sums = bg.latest().sysid;
        let f = |v: f32| Raw::from_bits(v.to_bits());
        let mut status = SysidStatus {
            phase: sums.phase,
            abort: sums.abort,
            measured: U32Le(sums.measured),
            ..SysidStatus::default()
        };
        if let Some(e) = self.sysid {
            let [(i_re, i_im), (z_re, z_im), (u_re, u_im)] = sums.phasors(e.measure_steps);
            status = SysidStatus {
                freq_hz: f(e.freq_hz),
                amplitude_v: f(e.amplitude),
                periods: e.periods,
                steps: U32Le(e.measure_steps),
                i_re: f(i_re),
                i_im: f(i_im),
                z_re: f(z_re),
                z_im: f(z_im),
                u_re: f(u_re),
                u_im: f(u_im),
                ..status
            };
        }
        Reply::Sysid(status)
    }
}
