//! Packing a controller sample into the telemetry frames of `proto::telemetry`: which value
//! goes into which field, at which scale. Runs in [`super::Node::poll`] once per step's report
//! (the background): six scalings by constants and roundings, no loop over more than two frames.

use proto::telemetry::{
    self, Channel, ChannelMask, Estimates, Measured, STATUS_NOT_AVAILABLE, TelemetryFrame,
};
use proto::{Broadcast, I16Le, NodeState};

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

// `Estimates::faults` carries fault bits 0-7: every fault the controller knows must fit.
const _: () = {
    let mut i = 0;
    while i < Faults::ALL.len() {
        assert!(Faults::ALL[i].0.bits() < 0x100);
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

/// The field of channel `c`: its code when `mask` selects it, else "not available".
fn field(s: &Sample, mask: ChannelMask, c: Channel) -> I16Le {
    match channel_value(s, c) {
        Some(v) if mask.contains(c) => c.encode(v),
        _ => I16Le(telemetry::NOT_AVAILABLE),
    }
}

/// The frames of one telemetry sample number `seq` on `mask` (those with a selected channel,
/// in id order), with the node state `state`.
pub fn sample_frames(
    s: &Sample,
    mask: ChannelMask,
    seq: u8,
    state: NodeState,
) -> impl Iterator<Item = Broadcast> {
    let status = mask.contains(Channel::Status);
    let measured = TelemetryFrame::Measured.is_sent(mask).then(|| {
        Broadcast::Measured(Measured {
            seq,
            z: field(s, mask, Channel::Displacement),
            i: field(s, mask, Channel::CoilCurrent),
            u: field(s, mask, Channel::Command),
            state: if status {
                state
            } else {
                NodeState(STATUS_NOT_AVAILABLE)
            },
        })
    });
    let estimates = TelemetryFrame::Estimates.is_sent(mask).then(|| {
        Broadcast::Estimates(Estimates {
            seq,
            d1: field(s, mask, Channel::D1),
            d2: field(s, mask, Channel::D2),
            d_hat: field(s, mask, Channel::DHat),
            faults: if status {
                // Every fault bit fits (checked above).
                s.faults.bits() as u8
            } else {
                STATUS_NOT_AVAILABLE
            },
        })
    });
    [measured, estimates].into_iter().flatten()
}
