//! Telemetry and heartbeat (the comm timeout is the session's: `session.rs`).

use std::vec::Vec;

use proto::catalogue::id;
use proto::codec;

use proto::*;

use super::*;
use crate::Measurement;

/// The pair counters of one frame kind among `t`.
fn counters(t: &[(TelemetryFrame, u8)], frame: TelemetryFrame) -> Vec<u8> {
    t.iter()
        .filter(|(f, _)| *f == frame)
        .map(|(_, n)| *n)
        .collect()
}

#[test]
fn telemetry_decimation_and_counter_continuity() {
    let mut b = Bench::new();
    // 1510 frames/s: 24 % of 1 Mbit/s, within the budget.
    assert!(matches!(
        b.set(id::BUS_BITRATE, Value::U32(1000)),
        Reply::Value { .. }
    ));
    b.stream_stored();
    b.set(id::TELEMETRY_DECIMATION, Value::U32(10));
    b.set(id::TELEMETRY_CHANNELS, Value::U32(ChannelMask::ALL.0));
    b.sent();
    b.steps(10_000);
    let t = telemetry(&b.sent());
    // 1000 samples: 500 pairs, each one `measured` and two estimates frames.
    let second = counters(&t, TelemetryFrame::Second);
    assert!((499..=501).contains(&second.len()), "{}", second.len());
    // One pair, one counter: +1 per pair (wrapping), the same in the frames of a pair.
    assert!(
        second.windows(2).all(|w| w[1] == w[0].wrapping_add(1)),
        "pair counter not consecutive"
    );
    // The window may open between the two samples of a pair: compare the pairs both have.
    let first = counters(&t, TelemetryFrame::First);
    let at = second.iter().position(|&c| c == first[0]).unwrap();
    assert!(at <= 1, "{at}");
    let n = first.len().min(second.len() - at);
    assert!(n + 2 >= second.len(), "{n}");
    assert_eq!(first[..n], second[at..at + n]);
    let low: Vec<u8> = second.iter().map(|c| c & 0x0F).collect();
    assert_eq!(
        counters(&t, TelemetryFrame::Measured),
        low,
        "measured: low 4 bits"
    );
    // Three frames per pair, nothing else: 1.5 frames a sample.
    assert!((1499..=1501).contains(&t.len()), "{}", t.len());
    assert_eq!(b.node.counters().tx_overflow, 0);
    // Channel selection: z alone is `measured` alone, one frame a pair; d1 alone the two
    // estimates frames.
    for (mask, frames, per_1000_steps) in [
        (0b000_0001, &[TelemetryFrame::Measured][..], 50),
        (
            0b000_1000,
            &[TelemetryFrame::First, TelemetryFrame::Second],
            100,
        ),
    ] {
        b.set(id::TELEMETRY_CHANNELS, Value::U32(mask));
        b.sent();
        b.steps(1000);
        let t = telemetry(&b.sent());
        // The pair that was pending when the mask changed goes out as `measured` (and the
        // bench's set lands between samples): allow that one frame.
        let others = t.iter().filter(|(f, _)| !frames.contains(f)).count();
        assert!(others <= 1, "{mask:#b}: {t:?}");
        let ours = t.len() - others;
        assert!(
            (per_1000_steps - 2..=per_1000_steps + 2).contains(&ours),
            "{mask:#b}: {ours}"
        );
    }
    // Mask 0: no telemetry at all (after the pending pair's frame, if any).
    b.set(id::TELEMETRY_CHANNELS, Value::U32(0));
    b.steps(1);
    b.sent();
    b.steps(1000);
    assert!(telemetry(&b.sent()).is_empty());
}

/// Runs `n` steps at displacement `z` and current `i`, recording each step's controller
/// sample and the telemetry frames it sent.
fn recorded_steps(b: &mut Bench, n: usize, z: f32, i: f32) -> Vec<(crate::Sample, Vec<Broadcast>)> {
    (0..n)
        .map(|k| {
            let (z, i) = (z * (1.0 + k as f32 * 0.1), i * (1.0 - k as f32 * 0.1));
            b.interrupt(Measurement::from_si(z, i));
            b.poll();
            b.t_us += 100;
            let frames = b
                .sent()
                .iter()
                .filter_map(|f| {
                    assert_eq!(f.data().len(), 8);
                    match codec::decode_broadcast(f) {
                        Ok((_, msg @ (Broadcast::Measured(_) | Broadcast::Estimates(_)))) => {
                            Some(msg)
                        }
                        _ => None,
                    }
                })
                .collect();
            (*b.ctl().sample(), frames)
        })
        .collect()
}

/// Checks a sample part against the controller's sample: `z` and `i` exactly (they are ADC
/// codes), the volt channels to half a code (0.5 mV), state and faults as they are; channels
/// not selected read as not available.
fn check_part(part: &SamplePart, s: &crate::Sample, mask: ChannelMask, frame: TelemetryFrame) {
    let half_code = 0.5e-3 * 1.000_1;
    // The node's f32 `z` and `i` differ from the exact code times the factor by an ulp.
    let exact = |c: Channel| c.per_lsb() * 1e-3;
    for (c, want, tol) in [
        (Channel::Displacement, s.z, exact(Channel::Displacement)),
        (Channel::CoilCurrent, s.i, exact(Channel::CoilCurrent)),
        (Channel::Command, s.u, half_code),
        (Channel::D1, s.d1, half_code),
        (Channel::D2, s.d2, half_code),
        (Channel::DHat, s.d_hat, half_code),
    ] {
        let carried = frame.channels().contains(c);
        match part.values[c as usize] {
            Some(got) => {
                assert!(carried && mask.contains(c), "{c:?} sent but not selected");
                assert!((got - want).abs() <= tol, "{c:?}: {got} vs {want}");
            }
            None => assert!(
                !carried || !mask.contains(c),
                "{c:?} selected, not available"
            ),
        }
    }
    let status = mask.contains(Channel::Status);
    match frame {
        TelemetryFrame::Measured => {
            assert_eq!(part.faults, status.then_some(s.faults.bits() as u8));
            assert_eq!(part.state, None);
        }
        _ => {
            assert_eq!(
                part.state.and_then(|st| st.mode()),
                status.then_some(s.mode)
            );
            assert_eq!(part.faults, None);
        }
    }
}

/// Every sample's every channel, decoded from the frames, is the controller's sample of its
/// step; a pair is the samples `2p` and `2p + 1` and each frame goes out when its last
/// sample is taken (the first sample's estimates at once, the rest with the second).
#[test]
fn telemetry_values_are_the_controller_sample() {
    for mask in [ChannelMask::ALL.0, 0b000_0101, 0b000_0011, 0b011_1000] {
        let mut b = Bench::new();
        b.lift_budget();
        b.stream_stored();
        b.set(id::TELEMETRY_DECIMATION, Value::U32(1));
        b.set(id::TELEMETRY_CHANNELS, Value::U32(mask));
        b.sent();
        let mask = ChannelMask(mask);
        let steps = recorded_steps(&mut b, 6, 50e-6, 0.1);
        let mut parts_seen = 0;
        for (k, (s, frames)) in steps.iter().enumerate() {
            let slot = if s.counter % 2 == 0 {
                Slot::First
            } else {
                Slot::Second
            };
            let pair = s.counter / 2;
            let want: Vec<TelemetryFrame> = match slot {
                Slot::First => vec![TelemetryFrame::First],
                Slot::Second => vec![TelemetryFrame::Measured, TelemetryFrame::Second],
            }
            .into_iter()
            .filter(|f| f.is_sent(mask))
            .collect();
            let kinds: Vec<TelemetryFrame> = frames
                .iter()
                .map(|m| match m.kind() {
                    ids::Kind::Telemetry(f) => f,
                    _ => unreachable!(),
                })
                .collect();
            assert_eq!(kinds, want, "step {k} ({slot:?}), mask {mask:?}");
            for m in frames {
                let ids::Kind::Telemetry(f) = m.kind() else {
                    unreachable!()
                };
                let (counter, bits) = m.pair_counter().unwrap();
                assert_eq!(u32::from(counter), pair % (1 << bits), "{f:?}");
                for part in m.parts().into_iter().flatten() {
                    // The part's sample: this step's, or the one before for the first slot
                    // of a `measured` frame.
                    let sample = match (f, part.slot) {
                        (TelemetryFrame::Measured, Slot::First) => &steps[k - 1].0,
                        _ => s,
                    };
                    assert_eq!(sample.counter, 2 * pair + part.slot as u32);
                    check_part(&part, sample, mask, f);
                    parts_seen += 1;
                }
            }
        }
        // The bench's first recorded step is a second or a first sample; every sample from
        // the first complete pair on was seen in each of its frames.
        assert!(parts_seen >= 4, "{mask:?}: {parts_seen}");
    }
}

/// At a decimation that is not even (3 and 7 steps, and 101), each frame's pair counter and
/// slot put its samples at the step they were taken: `(2p + slot) N`.
#[test]
fn odd_decimations_place_every_sample_at_its_step() {
    for d in [3u32, 7, 101] {
        let mut b = Bench::new();
        b.lift_budget();
        b.stream_stored();
        b.set(id::TELEMETRY_DECIMATION, Value::U32(d));
        b.set(id::TELEMETRY_CHANNELS, Value::U32(ChannelMask::ALL.0));
        b.sent();
        let steps = recorded_steps(&mut b, 8 * d as usize + 1, 20e-6, 0.05);
        let mut frames = 0;
        for (s, sent) in &steps {
            for m in sent {
                let (counter, bits) = m.pair_counter().unwrap();
                let wrap = 1u32 << bits;
                // The frame's latest sample is this step's.
                let slot = match m.kind() {
                    ids::Kind::Telemetry(TelemetryFrame::First) => 0,
                    _ => 1,
                };
                assert_eq!(s.counter % d, 0, "sent on a sample step");
                let number = s.counter / d;
                assert_eq!(number % 2, slot, "d {d}: {m:?}");
                assert_eq!(u32::from(counter), (number / 2) % wrap, "d {d}");
                frames += 1;
            }
        }
        assert!(
            (11..=13).contains(&frames),
            "d {d}: 4 pairs, 3 frames each: {frames}"
        );
    }
}

/// A session that ends between the two samples of a pair: the first sample's `z`, `i` and
/// faults go out in `measured` at the next sample step, the second sample "not available";
/// a stream that starts on a second sample sends its `measured` without a first. (At
/// decimation 2, so that a request can be served between the samples of a pair: the bench's
/// step runs the sample before the poll.)
#[test]
fn a_stream_ending_or_starting_mid_pair_sends_what_was_taken() {
    let mut b = Bench::new();
    b.lift_budget();
    b.open_session(0xABCD);
    b.set(id::TELEMETRY_DECIMATION, Value::U32(2));
    b.set(id::TELEMETRY_CHANNELS, Value::U32(ChannelMask::ALL.0));
    b.sent();
    // Run until a first sample was taken (steps 4p), then end the stream before the second.
    let first = (0..8)
        .map(|_| recorded_steps(&mut b, 1, 30e-6, 0.2).remove(0))
        .find(|(s, _)| s.counter % 4 == 0)
        .expect("a first sample within four steps");
    assert_eq!(first.1.len(), 1, "the first sample's estimates at once");
    let first = first.0;
    assert_eq!(b.close_session(0xABCD), Reply::Done);
    b.steps(4);
    let late: Vec<Broadcast> = b
        .sent()
        .iter()
        .filter_map(|f| match codec::decode_broadcast(f) {
            Ok((_, m @ Broadcast::Measured(_))) => Some(m),
            Ok((_, m @ Broadcast::Estimates(_))) => panic!("stream ended: {m:?}"),
            _ => None,
        })
        .collect();
    assert_eq!(late.len(), 1, "{late:?}");
    let [Some(p0), p1] = late[0].parts() else {
        panic!("{late:?}")
    };
    assert_eq!(p1, None, "the second sample was not taken");
    check_part(&p0, &first, ChannelMask::ALL, TelemetryFrame::Measured);
    let pair = first.counter / 4;
    assert_eq!(late[0].pair_counter().unwrap().0, (pair % 16) as u8);

    // A new stream whose first sample is a second one (steps 4p + 2): select the channels
    // in the step after 4p + 3 or 4p (the set is served after that step's sample).
    b.open_session(0xABCE);
    b.set(id::TELEMETRY_DECIMATION, Value::U32(2));
    while b.ctl().sample().counter % 4 != 3 {
        b.step();
    }
    let set = b.set(id::TELEMETRY_CHANNELS, Value::U32(ChannelMask::ALL.0));
    assert!(matches!(set, Reply::Value { .. }), "{set:?}");
    b.sent();
    let (s, frames) = recorded_steps(&mut b, 4, 10e-6, 0.1)
        .into_iter()
        .find(|(_, f)| !f.is_empty())
        .expect("the stream started");
    assert_eq!(s.counter % 4, 2, "a second sample");
    let kinds: Vec<_> = frames.iter().map(Broadcast::kind).collect();
    assert_eq!(
        kinds,
        [
            ids::Kind::Telemetry(TelemetryFrame::Measured),
            ids::Kind::Telemetry(TelemetryFrame::Second)
        ]
    );
    let [p0, Some(p1)] = frames[0].parts() else {
        panic!("{frames:?}")
    };
    assert_eq!(p0, None, "no first sample before the stream started");
    check_part(&p1, &s, ChannelMask::ALL, TelemetryFrame::Measured);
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
