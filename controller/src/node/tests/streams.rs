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
    let seqs = |frame| -> Vec<u8> {
        t.iter()
            .filter(|(f, _)| *f == frame)
            .map(|(_, n)| *n)
            .collect()
    };
    let measured = seqs(TelemetryFrame::Measured);
    assert!((999..=1001).contains(&measured.len()), "{}", measured.len());
    // One sample, one seq: +1 per sample (wrapping), the same in both frames of a sample.
    assert!(
        measured.windows(2).all(|w| w[1] == w[0].wrapping_add(1)),
        "seq not consecutive"
    );
    assert_eq!(seqs(TelemetryFrame::Estimates), measured);
    // Two frames per sample, nothing else.
    assert_eq!(t.len(), 2 * measured.len());
    assert_eq!(b.node.counters().tx_overflow, 0);
    // Channel selection: z alone is the measured frame alone; d1 alone the estimates frame.
    for (mask, frame) in [
        (0b000_0001, TelemetryFrame::Measured),
        (0b000_1000, TelemetryFrame::Estimates),
    ] {
        b.set(id::TELEMETRY_CHANNELS, Value::U32(mask));
        b.sent();
        b.steps(1000);
        let t = telemetry(&b.sent());
        assert!(t.iter().all(|(f, _)| *f == frame), "{mask:#b}");
        assert!((98..=102).contains(&t.len()), "{mask:#b}: {}", t.len());
    }
    // Mask 0: no telemetry at all.
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0));
    b.sent();
    b.steps(1000);
    assert!(telemetry(&b.sent()).is_empty());
}

/// The decoded telemetry against the controller's own sample: `z` and `i` exactly (they are
/// ADC codes), the volt channels to half a code (0.05 mV), state and faults as they are;
/// channels not selected read as not available.
#[test]
fn telemetry_values_are_the_controller_sample() {
    for mask in [ChannelMask::ALL.0, 0b000_0101] {
        let mut b = Bench::new();
        b.stream_stored();
        b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
        b.set(id::TELEMETRY_CHANNELS, Value::U32(mask));
        b.sent();
        b.interrupt(Measurement::from_si(50e-6, 0.1));
        b.poll();
        let s = *b.ctl().sample();
        let mask = ChannelMask(mask);
        let mut seen = 0;
        let mut seqs = Vec::new();
        for f in b.sent() {
            let (m, e) = match codec::decode_broadcast(&f) {
                Ok((_, Broadcast::Measured(m))) => (Some(m), None),
                Ok((_, Broadcast::Estimates(e))) => (None, Some(e)),
                _ => continue,
            };
            assert_eq!(f.data().len(), 8);
            seen += 1;
            let value = |c: Channel| m.and_then(|m| m.value(c)).or(e.and_then(|e| e.value(c)));
            let half_code = 0.5e-4 * 1.000_1;
            for (c, want, tol) in [
                (Channel::Displacement, s.z, 0.0),
                (Channel::CoilCurrent, s.i, 0.0),
                (Channel::Command, s.u, half_code),
                (Channel::D1, s.d1, half_code),
                (Channel::D2, s.d2, half_code),
                (Channel::DHat, s.d_hat, half_code),
            ] {
                if c.frame()
                    != if m.is_some() {
                        TelemetryFrame::Measured
                    } else {
                        TelemetryFrame::Estimates
                    }
                {
                    continue;
                }
                match value(c) {
                    Some(got) => {
                        assert!(mask.contains(c), "{c:?} sent but not selected");
                        assert!((got - want).abs() <= tol, "{c:?}: {got} vs {want}");
                    }
                    None => assert!(!mask.contains(c), "{c:?} selected but not available"),
                }
            }
            if let Some(m) = m {
                let want = if mask.contains(Channel::Status) {
                    Some(proto::Mode::Cdob)
                } else {
                    None
                };
                assert_eq!(m.state.mode(), want);
                seqs.push(m.seq);
            }
            if let Some(e) = e {
                assert_eq!(e.faults, s.faults.bits() as u8);
                seqs.push(e.seq);
            }
        }
        assert_eq!(seen, if mask == ChannelMask::ALL { 2 } else { 1 });
        assert!(seqs.windows(2).all(|w| w[0] == w[1]), "one sample, one seq");
        // seq is the step counter over the decimation (1 here), modulo 256.
        assert_eq!(seqs[0], s.counter as u8);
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
