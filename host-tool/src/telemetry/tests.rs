//! Placing and assembling telemetry pairs: wraps, losses, odd decimations, a stream that
//! ends between the two samples of a pair or starts on the second.

use std::time::{Duration, SystemTime};

use proto::NodeState;
use proto::telemetry::{
    Estimates, FAULTS_NOT_AVAILABLE, Measured, NOT_AVAILABLE, STATE_NOT_AVAILABLE,
};

use super::*;

const T0: SystemTime = SystemTime::UNIX_EPOCH;

/// From an anchor a little behind or ahead, every sample lands on its step, across the wrap
/// of the counters and over losses of fewer than 128 pairs in a row (8 for `measured` alone,
/// whose counter has 4 bits: there the anchor must be within 8 pairs too).
#[test]
fn step_clock_places_pairs_across_wraps_and_losses() {
    let d = 7;
    let pairs: Vec<u32> = (1000..3000u32).filter(|k| k % 11 != 3).collect();
    for (bits, reach) in [(8, 50), (4, 7)] {
        let base = pairs[0] * 2 * d;
        for anchor in [base - 2 * reach * d, base, base + 2 * reach * d] {
            let mut clock = StepClock::anchored(anchor, d);
            let lost_in_a_row = if bits == 8 { 100 } else { 5 };
            let mut skip = 0;
            for &p in &pairs {
                skip += 1;
                if (300..300 + lost_in_a_row).contains(&skip) {
                    continue;
                }
                let counter = (p % (1 << bits)) as u8;
                let placed = clock.pair_of(counter, bits);
                assert_eq!(placed, p, "anchor {anchor}, {bits} bits");
                assert_eq!(clock.step_of(placed, Slot::First), 2 * p * d);
                assert_eq!(clock.step_of(placed, Slot::Second), (2 * p + 1) * d);
            }
        }
    }
    let mut counting = StepClock::counting();
    assert!(!counting.is_anchored());
    assert_eq!(counting.pair_of(250, 8), 250);
    assert_eq!(counting.pair_of(3, 8), 259);
    assert_eq!(counting.step_of(259, Slot::Second), 519, "sample numbers");
}

fn measured(pair: u32, z: [i16; 2], faults: [u8; 2]) -> Broadcast {
    Broadcast::Measured(Measured {
        counter: (pair % 16) as u8,
        z,
        i: z.map(|c| if c == NOT_AVAILABLE { c } else { -c }),
        faults,
    })
}

fn estimates(pair: u32, slot: Slot, u: i16) -> Broadcast {
    Broadcast::Estimates(Estimates {
        slot,
        counter: pair as u8,
        u,
        d1: u + 1,
        d2: u + 2,
        d_hat: u + 3,
        state: NodeState(0x42),
    })
}

/// The frames of pair `p` as the node sends them: the first estimates, then `measured` and
/// the second estimates.
fn pair(p: u32) -> [Broadcast; 3] {
    let c = (p % 1000) as i16;
    [
        estimates(p, Slot::First, c),
        measured(p, [c, c + 1], [0, 2]),
        estimates(p, Slot::Second, c + 10),
    ]
}

fn push_all(a: &mut Assembler, frames: &[Broadcast]) -> Vec<Sample> {
    let mut out = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        out.extend(a.push(f, T0 + Duration::from_millis(k as u64)));
    }
    out.extend(a.finish());
    out
}

fn v(s: &Sample, c: Channel) -> Option<f32> {
    s.values[c as usize]
}

/// Complete pairs: every sample at its step (odd decimation), each channel from its frame,
/// a pair emitted as soon as its last frame arrived.
#[test]
fn pairs_become_samples_at_their_steps() {
    let d = 3;
    let mut a = Assembler::new(Some(ChannelMask::ALL.0), StepClock::anchored(2 * 40 * d, d));
    let frames: Vec<Broadcast> = (40..44).flat_map(pair).collect();
    let mut out = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let done = a.push(f, T0);
        // Two samples come out with the third frame of each pair, none before.
        assert_eq!(done.len(), if k % 3 == 2 { 2 } else { 0 }, "frame {k}");
        out.extend(done);
    }
    assert!(a.finish().is_empty());
    let steps: Vec<u32> = out.iter().map(|s| s.counter).collect();
    assert_eq!(steps, (80..88).map(|n| n * d).collect::<Vec<_>>());
    for (n, s) in out.iter().enumerate() {
        let p = 40 + n as i16 / 2;
        let (z, u) = if n % 2 == 0 { (p, p) } else { (p + 1, p + 10) };
        assert!(s.anchored);
        assert_eq!(v(s, Channel::Displacement), Channel::Displacement.decode(z));
        assert_eq!(v(s, Channel::CoilCurrent), Channel::CoilCurrent.decode(-z));
        assert_eq!(v(s, Channel::Command), Channel::Command.decode(u));
        assert_eq!(v(s, Channel::DHat), Channel::DHat.decode(u + 3));
        assert_eq!(s.state, Some(0x42));
        assert_eq!(s.faults, Some(if n % 2 == 0 { 0 } else { 2 }));
        assert_eq!(s.mask(), ChannelMask::ALL.0);
    }
}

/// A lost frame leaves its fields empty and the rest of the pair stands; the row still comes
/// out (when the next pair starts).
#[test]
fn a_lost_frame_leaves_only_its_fields_empty() {
    for lost in 0..3 {
        let mut a = Assembler::new(Some(ChannelMask::ALL.0), StepClock::anchored(0, 1));
        let mut frames: Vec<Broadcast> = (0..3).flat_map(pair).collect();
        frames.remove(3 + lost); // a frame of pair 1
        let out = push_all(&mut a, &frames);
        assert_eq!(
            out.len(),
            6,
            "lost frame {lost}: every sample still comes out"
        );
        let (s2, s3) = (&out[2], &out[3]);
        assert_eq!((s2.counter, s3.counter), (2, 3));
        match lost {
            0 => {
                // The first estimates: the first sample keeps z, i and faults only.
                assert_eq!(v(s2, Channel::Command), None);
                assert_eq!(s2.state, None);
                assert!(v(s2, Channel::Displacement).is_some() && s2.faults.is_some());
                assert_eq!(s3.mask(), ChannelMask::ALL.0);
            }
            1 => {
                // `measured`: both samples lose z, i and faults, keep the rest.
                for s in [s2, s3] {
                    assert_eq!(v(s, Channel::Displacement), None);
                    assert_eq!(s.faults, None);
                    assert!(v(s, Channel::D2).is_some() && s.state.is_some());
                }
            }
            _ => {
                assert_eq!(s2.mask(), ChannelMask::ALL.0);
                assert_eq!(v(s3, Channel::Command), None);
                assert!(v(s3, Channel::Displacement).is_some());
            }
        }
        for s in out.iter().filter(|s| s.counter != 2 && s.counter != 3) {
            assert_eq!(s.mask(), ChannelMask::ALL.0, "other pairs whole");
        }
    }
}

/// A session that ended between the two samples of a pair: the node's last `measured` has
/// the second sample not available, so only the first sample comes out; a stream that
/// started on a second sample gives that sample alone.
#[test]
fn half_pairs_give_the_samples_that_were_taken() {
    let mut a = Assembler::new(Some(ChannelMask::ALL.0), StepClock::anchored(20, 1));
    let frames = [
        estimates(10, Slot::First, 5),
        measured(10, [5, NOT_AVAILABLE], [1, FAULTS_NOT_AVAILABLE]),
    ];
    let out = push_all(&mut a, &frames);
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(out[0].counter, 20);
    assert_eq!(out[0].mask(), ChannelMask::ALL.0);

    let mut a = Assembler::new(Some(ChannelMask::ALL.0), StepClock::anchored(20, 1));
    let frames = [
        measured(10, [NOT_AVAILABLE, 7], [FAULTS_NOT_AVAILABLE, 0]),
        estimates(10, Slot::Second, 7),
        estimates(11, Slot::First, 8),
    ];
    let out = push_all(&mut a, &frames);
    let steps: Vec<u32> = out.iter().map(|s| s.counter).collect();
    assert_eq!(steps, [21, 22]);
    assert_eq!(out[0].mask(), ChannelMask::ALL.0);
    // Channels not selected read "not available" and stay empty.
    let e = Broadcast::Estimates(Estimates {
        slot: Slot::First,
        counter: 12,
        u: NOT_AVAILABLE,
        d1: NOT_AVAILABLE,
        d2: NOT_AVAILABLE,
        d_hat: NOT_AVAILABLE,
        state: NodeState(STATE_NOT_AVAILABLE),
    });
    let mut a = Assembler::new(None, StepClock::anchored(24, 1));
    assert!(
        push_all(&mut a, &[e]).is_empty(),
        "nothing available: no sample"
    );
}
