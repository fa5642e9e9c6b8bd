//! The background's work timed alone: the sample interrupt off, SysTick free-running as the
//! instruction counter, the loop (handed back by the interrupt) stepped by hand where a
//! measurement needs it. The work is deterministic, so a few hundred repetitions give the same
//! mean and maximum as thousands; the step's own figures come from the live run's periods.

use controller::link::Realtime;
use controller::{Params, Tuning};
use firmware_core::host::MALFORMED;
use firmware_core::report::{Item, Stats};
use proto::auth::{AuthTrailer, Key};
use proto::catalogue::id;
use proto::{Op, Reply, Value};

use crate::out::{self, Verdicts};
use crate::sample::Loop;
use crate::script::{Idle, NODE, now_us};
use crate::timer;

const TIMER_READS: u32 = 10_000;
const IDLE_POLLS: u32 = 10_000;
const REQUEST_POLLS: u32 = 1_000;
const MALFORMED_POLLS: u32 = 1_000;
const PREPARE_POLLS: u32 = 100;
/// Guarded `Set`s of `tau_b` timed (each a few polls of f64 work).
const GUARDED_SETS: u32 = 20;
/// Polls a guarded `Set` may take at most before it is installed (`Check::STAGES` and one).
const GUARD_POLLS_MAX: u32 = 40;
const MAC_VERIFICATIONS: u32 = 100;

/// One period by hand; returns the ticks of `Realtime::step` alone.
fn step(l: &mut Loop) -> u32 {
    let m = l.adc;
    let t0 = timer::now();
    let cmd = Realtime::step(&mut l.rt, m);
    let t = timer::ticks(t0, timer::now());
    l.amplifier_v = cmd.u_volts;
    l.rotor.advance(l.amplifier_v, 0.0);
    l.adc = l.rotor.measurement();
    t
}

/// Times the background items; prints them. `period`: the node's clock goes on from here.
pub fn run(idle: &mut Idle, l: &mut Loop, mut period: u32, v: &mut Verdicts) {
    let mut s = Stats::new();
    for _ in 0..TIMER_READS {
        let t0 = timer::now();
        let t1 = timer::now();
        s.add(timer::ticks(t0, t1));
    }
    out::stat(Item::TimerOverhead, &s);

    let mut s = Stats::new();
    for _ in 0..IDLE_POLLS {
        period += 1;
        let t0 = timer::now();
        idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
        s.add(timer::ticks(t0, timer::now()));
        let _ = idle.host.receive(&mut idle.bus, now_us(period));
    }
    out::stat(Item::PollIdle, &s);

    let mut s = Stats::new();
    let mut answered = 0;
    for _ in 0..REQUEST_POLLS {
        period += 1;
        let _ = idle.host.send(&mut idle.bus, Op::Get { id: id::G_OB });
        let t0 = timer::now();
        idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
        s.add(timer::ticks(t0, timer::now()));
        if idle.host.receive(&mut idle.bus, now_us(period)) == Ok(true)
            && matches!(
                idle.host.response().map(|r| r.reply),
                Ok(Reply::Value { .. })
            )
        {
            answered += 1;
        }
    }
    out::stat(Item::PollRequest, &s);
    v.check(
        "bench_request_answered",
        answered == REQUEST_POLLS,
        format_args!("answered={answered} of {REQUEST_POLLS} in the poll that read them"),
    );

    let mut s = Stats::new();
    for _ in 0..MALFORMED_POLLS {
        period += 1;
        for f in MALFORMED {
            let _ = idle.host.send_raw(&mut idle.bus, f.data);
        }
        let t0 = timer::now();
        idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
        s.add(timer::ticks(t0, timer::now()));
        // the answers leave over the next polls (32 frames a poll at most)
        while idle.host.receive(&mut idle.bus, now_us(period)) == Ok(true) {
            idle.host.clear_response();
        }
        for _ in 0..4 {
            period += 1;
            idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
            while idle.host.receive(&mut idle.bus, now_us(period)) == Ok(true) {
                idle.host.clear_response();
            }
        }
    }
    out::stat(Item::PollMalformed, &s);
    v.check(
        "bench_malformed_drained",
        idle.bus.pending_for_node() == 0,
        format_args!("left={}", idle.bus.pending_for_node()),
    );

    // A `Set` of `tau_b` is checked by the stability guard first: the poll that receives it
    // parks it, each poll after runs one stage (one plant's loop poles, or eq. 17's peak), and
    // the poll after the last stage builds and queues the tuning.
    let mut s = Stats::new();
    let mut stages = Stats::new();
    let mut install = Stats::new();
    let mut installed = 0;
    for k in 0..GUARDED_SETS {
        period += 1;
        let tau_b = if k % 2 == 0 { 0.0004 } else { 0.0003 };
        let _ = idle.host.send(
            &mut idle.bus,
            Op::Set {
                id: id::TAU_B,
                raw: Value::F32(tau_b).to_raw(),
            },
        );
        idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
        for _ in 0..GUARD_POLLS_MAX {
            period += 1;
            let t0 = timer::now();
            idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
            let t = timer::ticks(t0, timer::now());
            if idle.bg.install_pending() {
                s.add(t);
                break;
            }
            stages.add(t);
        }
        // the period boundary: the interrupt's half takes the new tuning
        install.add(step(l));
        if l.rt.controller().params().tau_b == tau_b {
            installed += 1;
        }
        period += 1;
        idle.node.poll(&mut idle.bus, &mut idle.bg, now_us(period));
        while idle.host.receive(&mut idle.bus, now_us(period)) == Ok(true) {
            idle.host.clear_response();
        }
    }
    out::stat(Item::PollGuardStage, &stages);
    out::stat(Item::PollPrepare, &s);

    let mut s = Stats::new();
    let model = *l.rt.controller().model();
    let mut built = 0;
    for k in 0..PREPARE_POLLS {
        let params = Params {
            tau_b: if k % 2 == 0 { 0.0004 } else { 0.0003 },
            ..*l.rt.controller().params()
        };
        let t0 = timer::now();
        let tuning = Tuning::new(core::hint::black_box(&params), &model);
        s.add(timer::ticks(t0, timer::now()));
        built += u32::from(core::hint::black_box(tuning).is_ok());
    }
    out::stat(Item::Prepare, &s);
    v.check(
        "bench_prepare_built",
        built == PREPARE_POLLS,
        format_args!("built={built} of {PREPARE_POLLS}"),
    );
    v.check(
        "bench_prepare_installed",
        installed == GUARDED_SETS,
        format_args!("installed={installed} of {GUARDED_SETS} at the next period boundary"),
    );
    l.stats.step_install = merge(l.stats.step_install, install);

    let key = Key::from_bytes(*b"firmware-test-k!");
    let request = [0x21, 0x02, 0x02, 0x33, 0x33, 0x33, 0x3F];
    let mut s = Stats::new();
    let mut verified = 0;
    for freshness in 0..MAC_VERIFICATIONS {
        let trailer = AuthTrailer::sign(&key, NODE, &request, freshness);
        let t0 = timer::now();
        let ok = core::hint::black_box(&trailer).verifies(&key, NODE, &request);
        s.add(timer::ticks(t0, timer::now()));
        verified += u32::from(ok);
    }
    out::stat(Item::MacVerify, &s);
    // and a trailer with one bit of its MAC flipped is refused
    let mut bytes = AuthTrailer::sign(&key, NODE, &request, 7).to_bytes();
    bytes[bytes.len() - 1] ^= 1;
    let forged = AuthTrailer::from_bytes(&bytes).is_some_and(|t| t.verifies(&key, NODE, &request));
    v.check(
        "bench_mac_verified",
        verified == MAC_VERIFICATIONS && !forged,
        format_args!("verified={verified} of {MAC_VERIFICATIONS}, forged accepted={forged}"),
    );
}

fn merge(a: Stats, b: Stats) -> Stats {
    Stats {
        count: a.count + b.count,
        sum: a.sum + b.sum,
        max: a.max.max(b.max),
    }
}
