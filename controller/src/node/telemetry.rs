//! Packing controller samples into the telemetry frames of `proto::telemetry`: two samples in
//! three frames. Runs in [`super::Node::poll`] once per step's report (the background): a few scalings by
//! constants and roundings per sample, at most three frames, no loop over anything longer.
//!
//! The first sample of a pair goes out at once in its estimates frame; its `z`, `i` and faults
//! wait in the [`Packer`] for the second sample's `measured` frame. When the stream stops or
//! changes (session end, new decimation or channels) before the second sample, the next step
//! sends the waiting `measured` with the second sample "not available", so no sample that was
//! taken is lost to a reconfiguration.

use proto::telemetry::{
    self, Channel, ChannelMask, Estimates, FAULTS_NOT_AVAILABLE, Measured, NOT_AVAILABLE,
    STATE_NOT_AVAILABLE, Slot, TelemetryFrame,
};
use proto::{Broadcast, NodeState};

use super::session::Telemetry;
use crate::Sample;
use crate::faults::Faults;
use crate::units;

// The wire's scales are the sensor chain's: the codes of `z` and `i` are the ADC's codes.
const _: () = {
    const fn close(a: f32, b: f32) -> bool {
        ((a - b) / b).abs() < 1e-6
    }
    assert!(close(units::METRE_PER_LSB, telemetry::METRE_PER_LSB));
    assert!(close(units::AMPERE_PER_LSB, telemetry::AMPERE_PER_LSB));
    assert!(units::AdcCode::MID.get() as i16 == telemetry::ADC_MID_CODE);
};

// A `faults` field carries fault bits 0-5: every fault the controller knows must fit.
const _: () = {
    let mut i = 0;
    while i < Faults::ALL.len() {
        assert!(Faults::ALL[i].0.bits() < 1 << telemetry::FAULT_BITS);
        i += 1;
    }
};

/// The SI value channel `c` carries from a controller sample; `None` for the status channel.
pub fn channel_value(s: &Sample, c: Channel) -> Option<f32> {
    match c {
        Channel::Displacement => Some(s.z),
        Channel::CoilCurrent => Some(s.i),
        Channel::Command => Some(s.u),
        Channel::D1 => Some(s.d1),
        Channel::D2 => Some(s.d2),
        Channel::DHat => Some(s.d_hat),
        Channel::Status => None,
    }
}

/// The code of channel `c`: its value's when `mask` selects it, else "not available".
fn code(s: &Sample, mask: ChannelMask, c: Channel) -> i16 {
    match channel_value(s, c) {
        Some(v) if mask.contains(c) => c.encode(v),
        _ => NOT_AVAILABLE,
    }
}

/// The `measured` fields of one sample: `z`, `i` codes and fault bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct MeasuredPart {
    z: i16,
    i: i16,
    faults: u8,
}

impl MeasuredPart {
    const MISSING: MeasuredPart = MeasuredPart {
        z: NOT_AVAILABLE,
        i: NOT_AVAILABLE,
        faults: FAULTS_NOT_AVAILABLE,
    };

    fn of(s: &Sample, mask: ChannelMask) -> Self {
        MeasuredPart {
            z: code(s, mask, Channel::Displacement),
            i: code(s, mask, Channel::CoilCurrent),
            // Every fault bit fits the field (checked above).
            faults: if mask.contains(Channel::Status) {
                s.faults.bits() as u8
            } else {
                FAULTS_NOT_AVAILABLE
            },
        }
    }
}

/// The first sample of a pair, waiting for the second.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Pending {
    pair: u32,
    stream: Telemetry,
    first: MeasuredPart,
}

/// Up to three frames of one step.
pub type StepFrames = heapless::Vec<Broadcast, 3>;

/// The pairing state between the two samples of a pair.
#[derive(Debug, Clone, Default)]
pub struct Packer {
    pending: Option<Pending>,
}

impl Packer {
    /// The frames of control step `s` under `stream`, with the node state `state`: nothing on
    /// most steps; the first sample's estimates frame; or the pair's `measured` and second
    /// estimates frame — and first, if the stream stopped or changed mid-pair, the waiting
    /// `measured`.
    pub fn step(&mut self, s: &Sample, stream: Telemetry, state: NodeState) -> StepFrames {
        let mut out = StepFrames::new();
        let mask = stream.channels;
        let decimation = stream.decimation.max(1);
        let on_sample = mask.count() > 0 && s.counter.is_multiple_of(decimation);
        let number = s.counter / decimation;
        let (pair, slot) = (
            number / 2,
            if number.is_multiple_of(2) {
                Slot::First
            } else {
                Slot::Second
            },
        );
        // A waiting first sample that this step cannot complete goes out alone now.
        if let Some(p) = self.pending
            && (p.stream != stream || (on_sample && !(p.pair == pair && slot == Slot::Second)))
        {
            self.pending = None;
            push_measured(
                &mut out,
                p.pair,
                p.stream.channels,
                p.first,
                MeasuredPart::MISSING,
            );
        }
        if !on_sample {
            return out;
        }
        let part = MeasuredPart::of(s, mask);
        match slot {
            Slot::First => {
                self.pending = Some(Pending {
                    pair,
                    stream,
                    first: part,
                });
            }
            Slot::Second => {
                // A stream that starts on a second sample has no first one.
                let first = self
                    .pending
                    .take()
                    .map_or(MeasuredPart::MISSING, |p| p.first);
                push_measured(&mut out, pair, mask, first, part);
            }
        }
        if slot.frame().is_sent(mask) {
            let status = mask.contains(Channel::Status);
            let _ = out.push(Broadcast::Estimates(Estimates {
                slot,
                counter: pair as u8,
                u: code(s, mask, Channel::Command),
                d1: code(s, mask, Channel::D1),
                d2: code(s, mask, Channel::D2),
                d_hat: code(s, mask, Channel::DHat),
                state: if status {
                    state
                } else {
                    NodeState(STATE_NOT_AVAILABLE)
                },
            }));
        }
        out
    }
}

fn push_measured(
    out: &mut StepFrames,
    pair: u32,
    mask: ChannelMask,
    first: MeasuredPart,
    second: MeasuredPart,
) {
    if TelemetryFrame::Measured.is_sent(mask) {
        // Room for three: at most this one, the pair's `measured` and one estimates frame.
        let _ = out.push(Broadcast::Measured(Measured {
            counter: (pair % (1 << TelemetryFrame::Measured.counter_bits())) as u8,
            z: [first.z, second.z],
            i: [first.i, second.i],
            faults: [first.faults, second.faults],
        }));
    }
}
