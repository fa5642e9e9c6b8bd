//! Telemetry and heartbeat (the comm timeout is the session's: `session.rs`).

use std::vec::Vec;

use proto::catalogue::id;
use proto::codec;

use proto::*;

use super::*;
use crate::Measurement;

#[test]
fn telemetry_decimation_and_counter_continuity() {
    let mut b = Bench::new();
    b.stream_stored();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(10));
    b.set(id::TELEMETRY_CHANNELS, Value::U32(ChannelMask::ALL.0));
    b.sent();
    b.steps(10_000);
    let t = telemetry(&b.sent());
    for c in Channel::ALL {
        let counters: Vec<u32> = t
            .iter()
            .filter(|(ch, _)| *ch == c)
            .map(|(_, n)| *n)
            .collect();
        assert!(
            (999..=1001).contains(&counters.len()),
            "{c:?}: {}",
            counters.len()
        );
        assert!(
            counters.windows(2).all(|w| w[1] == w[0] + 10),
            "{c:?} counters not spaced by 10"
        );
    }
    assert_eq!(b.node.counters().tx_overflow, 0);
    // Channel selection: only z and status.
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0b100_0001));
    b.sent();
    b.steps(1000);
    let t = telemetry(&b.sent());
    assert!(
        t.iter()
            .all(|(c, _)| matches!(c, Channel::Displacement | Channel::Status))
    );
    assert!((198..=202).contains(&t.len()), "{}", t.len());
    // Mask 0: no telemetry at all.
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0));
    b.sent();
    b.steps(1000);
    assert!(telemetry(&b.sent()).is_empty());
}

#[test]
fn telemetry_values_are_the_controller_sample() {
    let mut b = Bench::new();
    b.stream_stored();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
    b.sent();
    b.ctl.step(Measurement::from_si(50e-6, 0.1));
    b.node.after_step(&b.ctl);
    b.node.poll(&mut b.can, &mut b.ctl, b.t_us);
    let s = *b.ctl.sample();
    for f in b.sent() {
        match codec::decode_broadcast(&f) {
            Ok((_, Broadcast::Value { channel, sample })) => {
                let want = match channel {
                    Channel::Displacement => s.z,
                    Channel::CoilCurrent => s.i,
                    Channel::Command => s.u,
                    Channel::D1 => s.d1,
                    Channel::D2 => s.d2,
                    Channel::DHat => s.d_hat,
                    Channel::Status => unreachable!(),
                };
                assert_eq!(sample.value.to_bits(), want.to_bits(), "{channel:?}");
                assert_eq!(sample.counter.0, s.counter);
            }
            Ok((_, Broadcast::Status(st))) => assert_eq!(st.state.mode(), Some(proto::Mode::Cdob)),
            _ => {}
        }
    }
}

#[test]
fn heartbeat_timing() {
    let mut b = Bench::new();
    let mut times = Vec::new();
    for _ in 0..10_000 {
        b.step();
        if !heartbeats(&b.sent()).is_empty() {
            times.push(b.t_us - 100);
        }
    }
    assert_eq!(times.len(), 10, "1 s at 100 ms");
    assert!(
        times.windows(2).all(|w| w[1] - w[0] == 100_000),
        "{times:?}"
    );
    b.set(id::HEARTBEAT_MS, Value::U32(500));
    b.sent();
    b.steps(10_000);
    let n = heartbeats(&b.sent()).len();
    assert!((2..=3).contains(&n), "{n}");
}
