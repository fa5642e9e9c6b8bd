//! The host session that `monitor` and `log` hold: opened with a random token, kept alive from
//! the command's receive loop every `proto::session::keepalive_period_ms` without waiting for
//! the answers, closed on exit (also after Ctrl-C or SIGTERM). While it is open the node's comm
//! timeout is armed, and the telemetry the command asks for belongs to it: the node stops
//! streaming when the session ends, so a host that dies (SIGKILL, cable pulled) leaves a quiet
//! bus and a comm-timeout flag behind, never a stream nobody reads.
//!
//! One-shot commands (`get`, `set`, `mode`, ...) open no session.

use std::collections::hash_map::RandomState;
use std::hash::{BuildHasher, Hasher};
use std::time::{Duration, Instant};

use proto::catalogue::id;
use proto::messages::{ErrorCode, Op, Reply};
use proto::{U32Le, Value};
use socketcan::CanFrame;

use crate::client::{Answer, Client};
use crate::error::{Error, Result};
use crate::transport::Bus;

/// The telemetry a session asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stream {
    /// One sample every this many control steps.
    pub decimation: u32,
    /// Channel mask (`telemetry_channels`).
    pub channels: u32,
}

/// An open session with one node.
#[derive(Debug)]
pub struct HostSession {
    token: u32,
    period: Duration,
    next_keepalive: Instant,
    /// Sequence numbers of keep-alives whose answers have not arrived.
    pending: Vec<u8>,
    stream: Option<Stream>,
    lost: bool,
    reopened: u32,
}

/// A token no other host is likely to draw: std's per-process random hash keys.
fn random_token() -> u32 {
    let mut h = RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    h.finish() as u32
}

impl HostSession {
    /// Opens a session on the client's node and, with `stream`, sets the session's telemetry.
    /// A node whose session another host holds refuses it (`Error::Refused`, "another host
    /// holds the node's session").
    pub fn open<B: Bus>(client: &mut Client<B>, stream: Option<Stream>) -> Result<Self> {
        let mut s = HostSession {
            token: random_token(),
            period: Duration::ZERO,
            next_keepalive: Instant::now(),
            pending: Vec::new(),
            stream,
            lost: false,
            reopened: 0,
        };
        s.start(client)?;
        Ok(s)
    }

    fn start<B: Bus>(&mut self, client: &mut Client<B>) -> Result<()> {
        let op = Op::OpenSession {
            token: U32Le(self.token),
        };
        let answer = client.request(op, "open session")?;
        self.accept(client, &answer, "open session")?;
        // The setup below (and any request later) keeps the session alive while it waits.
        client.keep_session_alive(Some((self.token, self.period)));
        if let Some(st) = self.stream {
            for (key, v, what) in [
                (
                    id::TELEMETRY_DECIMATION,
                    st.decimation,
                    "set telemetry_decimation",
                ),
                (
                    id::TELEMETRY_CHANNELS,
                    st.channels,
                    "set telemetry_channels",
                ),
            ] {
                let raw = Value::U32(v).to_raw();
                client.request(Op::Set { id: key, raw }, what)?;
            }
        }
        self.lost = false;
        Ok(())
    }

    /// Takes the node's terms from a `Session` answer: the keep-alive period.
    fn accept<B: Bus>(&mut self, client: &Client<B>, a: &Answer, what: &str) -> Result<()> {
        let Answer::Session { timeout_ms } = *a else {
            return Err(Error::BadAnswer {
                node: client.node().get(),
                what: what.into(),
                detail: format!("expected the session's terms, got {a:?}"),
            });
        };
        self.set_period(timeout_ms);
        self.next_keepalive = Instant::now() + self.period;
        Ok(())
    }

    fn set_period(&mut self, timeout_ms: u32) {
        let ms = proto::session::keepalive_period_ms(timeout_ms).max(1);
        self.period = Duration::from_millis(u64::from(ms));
    }

    /// The session's token.
    pub fn token(&self) -> u32 {
        self.token
    }

    /// How often the session is kept alive.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// When the next keep-alive is due: a receive loop waits no longer than this.
    pub fn next_due(&self) -> Instant {
        self.next_keepalive
    }

    /// How often the node had lost the session (it restarted, or the host stalled past the
    /// timeout) and it was opened again, with its telemetry.
    pub fn reopened(&self) -> u32 {
        self.reopened
    }

    /// Call from the receive loop: sends the keep-alive when it is due (without waiting for
    /// the answer) and opens the session again if the node said it lost it.
    pub fn tick<B: Bus>(&mut self, client: &mut Client<B>) -> Result<()> {
        if self.lost {
            self.token = random_token();
            self.start(client)?;
            self.reopened += 1;
        }
        let now = Instant::now();
        if now < self.next_keepalive {
            return Ok(());
        }
        let op = Op::KeepAlive {
            token: U32Le(self.token),
        };
        let seq = client.send(op, "keep-alive")?;
        // Answers that never came are forgotten after a few periods.
        if self.pending.len() >= 8 {
            self.pending.remove(0);
        }
        self.pending.push(seq);
        self.next_keepalive = now + self.period;
        Ok(())
    }

    /// Call with every frame the receive loop gets: returns `true` for the answer to one of
    /// this session's keep-alives (which the caller then skips). A `NoSession` answer marks
    /// the session lost; the next [`HostSession::tick`] opens it again.
    pub fn take<B: Bus>(&mut self, client: &Client<B>, frame: &CanFrame) -> bool {
        let Some(response) = client.single_frame_response(frame) else {
            return false;
        };
        let Some(i) = self.pending.iter().position(|&p| p == response.seq) else {
            return false;
        };
        self.pending.remove(i);
        match response.reply {
            Reply::Session(terms) => self.set_period(terms.timeout_ms.0),
            Reply::Error(ErrorCode::NoSession) => self.lost = true,
            _ => {}
        }
        true
    }

    /// Closes the session: the node disarms the comm timeout and ends the session's telemetry.
    /// A session the node had already lost is not an error.
    pub fn close<B: Bus>(self, client: &mut Client<B>) -> Result<()> {
        client.keep_session_alive(None);
        let op = Op::CloseSession {
            token: U32Le(self.token),
        };
        match client.request(op, "close session") {
            // The only refusal of a close is `NoSession`: the node had already ended it.
            Ok(_) | Err(Error::Refused { .. }) => Ok(()),
            Err(e) => Err(e),
        }
    }
}
