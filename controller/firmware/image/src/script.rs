//! The background: the CAN node in the idle loop, driven by the image's scripted host.
//!
//! The session a control engineer would run, each answer checked: identify the node, read a
//! parameter, select PID, lift off, survive a burst of malformed frames, then with a 50 Hz
//! disturbance on measure the displacement under PID, DOB and CDOB (after writing `g_ob`),
//! switching the law with `SetMode` requests. The node's work (serving requests, building new
//! coefficients in f64) happens here, between interrupts; the interrupt preempts it at every
//! period boundary.

use core::sync::atomic::Ordering;

use crate::node_slot::TheNode;
use controller::link::Background;
use firmware_core::generated::CDOB_G_OB;
use firmware_core::host::{HostError, MALFORMED, ScriptedHost};
use firmware_core::mailbox::Mailbox;
use proto::catalogue::{self, defaults, id};
use proto::ids::NodeId;
use proto::{BearingState, Mode, Op, ParamId, Reply, Value};

use crate::out::Verdicts;
use crate::sample::{DISTURBANCE_ON, PERIODS, WINDOW, WINDOW_SAMPLES, Window};

/// The pump's node id.
pub const NODE: NodeId = NodeId::DEFAULT;
/// The key the image's node is provisioned with at start (its end-of-line step) and its
/// scripted host signs with.
pub const IMAGE_KEY: proto::auth::Key = proto::auth::Key::from_bytes(*b"firmware image!!");
/// Periods allowed for one request's answer.
const ANSWER_PERIODS: u32 = 100;
/// Periods the loop gets after a law switch before its lock-in window (0.3 s).
const SETTLE_PERIODS: u32 = 3_000;
/// Periods allowed for the lift-off (1 s).
const LIFTOFF_PERIODS: u32 = 10_000;

/// The node's time: the periods as 100 µs each.
pub fn now_us(periods: u32) -> u64 {
    u64::from(periods) * 100
}

/// The idle loop's state.
pub struct Idle {
    /// The CAN node.
    pub node: &'static mut TheNode,
    /// The controller's background half.
    pub bg: Background<'static>,
    /// The RAM CAN bus.
    pub bus: Mailbox,
    /// The scripted host.
    pub host: ScriptedHost,
}

/// Waits for the next period, then polls the node once; returns the node's time.
fn pump(node: &mut TheNode, bg: &mut Background<'static>, bus: &mut Mailbox) -> u64 {
    let p = PERIODS.load(Ordering::Acquire);
    while PERIODS.load(Ordering::Acquire) == p {
        // sleep until the next interrupt (a `yield` spin would make QEMU leave its
        // translated code on every iteration)
        cortex_m::asm::wfi();
    }
    let now = now_us(p.wrapping_add(1));
    node.poll(bus, bg, now);
    now
}

impl Idle {
    /// Lets `periods` periods pass, polling the node and reading what it broadcasts.
    pub fn idle(&mut self, periods: u32) {
        for _ in 0..periods {
            let now = pump(self.node, &mut self.bg, &mut self.bus);
            // heartbeats and telemetry: read (and counted) so the bus never fills
            let _ = self.host.receive(&mut self.bus, now);
        }
    }

    /// One request and its answer.
    pub fn transact(&mut self, op: Op) -> Result<Reply<'_>, HostError> {
        let Idle {
            node,
            bg,
            bus,
            host,
        } = self;
        host.transact(bus, op, ANSWER_PERIODS, |bus| pump(node, bg, bus))
    }

    /// A parameter's value, read with `Get`.
    pub fn get(&mut self, key: ParamId) -> Result<Value, HostError> {
        match self.transact(Op::Get { id: key })? {
            Reply::Value { id, raw } if id == key => Value::from_raw(
                catalogue::by_id(key).map_or(proto::ParamType::U32, |s| s.ty),
                raw,
            )
            .ok_or(HostError::Decode),
            _ => Err(HostError::Decode),
        }
    }

    /// Sends `op` and checks that the reply is the value `want` of `key`.
    fn expect_value(&mut self, v: &mut Verdicts, name: &str, op: Op, key: ParamId, want: Value) {
        let got = self.transact(op).map(|r| match r {
            Reply::Value { id, raw } if id == key => {
                catalogue::by_id(key).and_then(|s| Value::from_raw(s.ty, raw))
            }
            _ => None,
        });
        v.check(
            name,
            got == Ok(Some(want)),
            format_args!("want={want:?} got={got:?}"),
        );
    }

    /// The whole session; `false` if the rotor never levitated (the rest is then skipped).
    pub fn session(&mut self, v: &mut Verdicts) -> bool {
        // identify
        let info = self.transact(Op::Info).map(|r| match r {
            Reply::Info(i) => Some((i.protocol_version, i.schema_hash.0, i.node_id)),
            _ => None,
        });
        let want = Some((proto::PROTOCOL_VERSION, proto::SCHEMA_HASH, NODE.get()));
        v.check(
            "info",
            info == Ok(want),
            format_args!("want={want:?} got={info:?}"),
        );
        let g = self.get(id::G_OB);
        v.check(
            "get_g_ob",
            g == Ok(Value::F32(defaults::G_OB)),
            format_args!("got={g:?}"),
        );
        self.expect_value(
            v,
            "set_mode_pid",
            Op::SetMode(Mode::Pid),
            id::MODE,
            Value::Enum(Mode::Pid as u8),
        );

        // lift off: the store says to wait for the host
        self.idle(ANSWER_PERIODS);
        let state = self.get(id::BEARING_STATE);
        v.check(
            "landed_until_enabled",
            state == Ok(Value::Enum(BearingState::Landed as u8)),
            format_args!("bearing_state={state:?} after {ANSWER_PERIODS} periods"),
        );
        let start = PERIODS.load(Ordering::Acquire);
        let r = self
            .transact(Op::Enable)
            .map(|r| matches!(r, Reply::Value { .. }));
        v.check("enable", r == Ok(true), format_args!("got={r:?}"));
        let mut levitating = false;
        while PERIODS.load(Ordering::Acquire).wrapping_sub(start) < LIFTOFF_PERIODS {
            if self.get(id::LEVITATING_STABLE) == Ok(Value::Bool(true)) {
                levitating = true;
                break;
            }
            self.idle(100);
        }
        let took = PERIODS.load(Ordering::Acquire).wrapping_sub(start);
        let state = self.get(id::BEARING_STATE);
        v.check(
            "liftoff",
            levitating && state == Ok(Value::Enum(BearingState::Levitating as u8)),
            format_args!("levitating_and_stable_after_periods={took} bearing_state={state:?}"),
        );
        if !levitating {
            return false;
        }

        self.malformed_burst(v);

        // 50 Hz under each law
        DISTURBANCE_ON.store(true, Ordering::Relaxed);
        self.measure(Window::Pid);
        self.expect_value(
            v,
            "set_mode_dob",
            Op::SetMode(Mode::Dob),
            id::MODE,
            Value::Enum(Mode::Dob as u8),
        );
        self.measure(Window::Dob);
        self.expect_value(
            v,
            "set_g_ob",
            Op::Set {
                id: id::G_OB,
                raw: Value::F32(CDOB_G_OB).to_raw(),
            },
            id::G_OB,
            Value::F32(CDOB_G_OB),
        );
        let g = self.get(id::G_OB);
        v.check(
            "get_g_ob_after_set",
            g == Ok(Value::F32(CDOB_G_OB)),
            format_args!("got={g:?}"),
        );
        self.expect_value(
            v,
            "set_mode_cdob",
            Op::SetMode(Mode::Cdob),
            id::MODE,
            Value::Enum(Mode::Cdob as u8),
        );
        self.measure(Window::Cdob);

        // new observer time constants while levitating: the costliest tuning the interrupt
        // takes (its observers restart), so the interrupt's worst case includes one
        self.expect_value(
            v,
            "set_tau_b",
            Op::Set {
                id: id::TAU_B,
                raw: Value::F32(0.0004).to_raw(),
            },
            id::TAU_B,
            Value::F32(0.0004),
        );
        self.idle(SETTLE_PERIODS);

        let faults = self.transact(Op::ReadFaults).map(|r| match r {
            Reply::Faults(f) => Some(f.faults.0),
            _ => None,
        });
        v.check(
            "no_faults",
            faults == Ok(Some(0)),
            format_args!("got={faults:?}"),
        );
        true
    }

    /// Lets the law settle, then fills its lock-in window.
    fn measure(&mut self, w: Window) {
        self.idle(SETTLE_PERIODS);
        WINDOW.store(w as u8, Ordering::Relaxed);
        self.idle(WINDOW_SAMPLES + 1);
        WINDOW.store(0, Ordering::Relaxed);
    }

    /// Sixteen malformed frames at once: each answered as it must be (or counted unanswered),
    /// the counters up by as many, nothing else changed.
    fn malformed_burst(&mut self, v: &mut Verdicts) {
        let counters = |s: &mut Self| {
            (
                s.get(id::RX_MALFORMED),
                s.get(id::RX_UNKNOWN),
                s.get(id::G_OB),
                s.get(id::MODE),
            )
        };
        let before = counters(self);
        for f in MALFORMED {
            let sent = self.host.send_raw(&mut self.bus, f.data);
            if sent.is_err() {
                v.check("malformed_sent", false, format_args!("{sent:?}"));
                return;
            }
        }
        let mut answers = 0;
        let mut wrong = 0;
        let expected = MALFORMED.iter().filter_map(|f| f.answer);
        let mut expected = expected.peekable();
        for _ in 0..ANSWER_PERIODS {
            let now = pump(self.node, &mut self.bg, &mut self.bus);
            while let Ok(true) = self.host.receive(&mut self.bus, now) {
                let got = self.host.response().map(|r| (r.seq, r.reply));
                let want = expected.next().map(|(seq, e)| (seq, Reply::Error(e)));
                if got.ok() != want {
                    wrong += 1;
                }
                answers += 1;
                self.host.clear_response();
            }
            if expected.peek().is_none() {
                break;
            }
        }
        let want_answers = MALFORMED.iter().filter(|f| f.answer.is_some()).count();
        v.check(
            "malformed_answers",
            answers == want_answers && wrong == 0,
            format_args!("answers={answers} want={want_answers} wrong={wrong}"),
        );
        let after = counters(self);
        let delta = |a: &Result<Value, HostError>, b: &Result<Value, HostError>| match (a, b) {
            (Ok(Value::U32(a)), Ok(Value::U32(b))) => Some(b.wrapping_sub(*a)),
            _ => None,
        };
        let unanswered = MALFORMED.iter().filter(|f| f.answer.is_none()).count() as u32;
        let unknown = MALFORMED
            .iter()
            .filter(|f| matches!(f.answer, Some((_, proto::ErrorCode::UnknownRequest))))
            .count() as u32;
        let malformed = MALFORMED.len() as u32 - unknown;
        let (dm, du) = (delta(&before.0, &after.0), delta(&before.1, &after.1));
        v.check(
            "malformed_counted",
            dm == Some(malformed) && du == Some(unknown),
            format_args!(
                "rx_malformed+={dm:?} want={malformed} (unanswered {unanswered}) rx_unknown+={du:?} want={unknown}"
            ),
        );
        v.check(
            "malformed_changed_nothing",
            before.2 == after.2 && before.3 == after.3 && before.2.is_ok() && before.3.is_ok(),
            format_args!(
                "g_ob {:?} -> {:?}, mode {:?} -> {:?}",
                before.2, after.2, before.3, after.3
            ),
        );
    }
}
