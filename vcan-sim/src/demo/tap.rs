//! A pass-through [`Bus`] that decodes, with `proto`'s codec (through host-tool's decoder),
//! every broadcast of the node the host sees: telemetry is kept whoever reads the frame — the
//! client waiting for an answer or the demo waiting for samples.

use std::time::{Duration, Instant};

use host_tool::telemetry::{Broadcast, Skip, StepClock, decode};
use host_tool::transport::{Bus, Received, TransportError};
use proto::ids::NodeId;
use proto::telemetry::Channel;
use socketcan::CanFrame;

/// What the host received from the node.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TelemetryLog {
    /// Displacement samples `(counter, z m)` in arrival order.
    pub z: Vec<(u32, f32)>,
    /// `(counter, mode)` where the status channel first showed each new mode.
    pub mode_changes: Vec<(u32, proto::Mode)>,
    /// Highest sample counter seen on any telemetry channel.
    pub last_counter: Option<u32>,
    /// Highest sample counter whose displacement arrived (a pair's displacements come with its
    /// second sample, after the first sample's other channels).
    pub last_z_counter: Option<u32>,
    /// Frames received (all ids).
    pub frames: u64,
    /// Telemetry frames received.
    pub telemetry: u64,
    /// Heartbeats received.
    pub heartbeats: u64,
    /// Fault events received.
    pub fault_events: u64,
    /// Frames of the node that did not decode.
    pub undecodable: u64,
    /// Frames the host sent.
    pub sent: u64,
    /// Telemetry before the host anchored the step clock (not placed in time, not kept).
    pub unplaced: u64,
    clock: Option<StepClock>,
}

impl TelemetryLog {
    /// Places the samples from now on: the node samples every `decimation` steps and was at
    /// step `counter` recently (its `sample_counter` answer).
    pub fn anchor(&mut self, counter: u32, decimation: u32) {
        self.clock = Some(StepClock::anchored(counter, decimation));
    }

    /// Mode in force at `counter` as the status channel told it (`None` before the first status).
    pub fn mode_at(&self, counter: u32) -> Option<proto::Mode> {
        self.mode_changes
            .iter()
            .take_while(|(c, _)| *c <= counter)
            .last()
            .map(|&(_, m)| m)
    }

    /// Peak-to-peak of the received displacement over the counters `first..=last`, m, with the
    /// number of samples it is taken over.
    pub fn z_pp(&self, first: u32, last: u32) -> (f64, usize) {
        let (mut lo, mut hi, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0);
        for &(c, z) in &self.z {
            if (first..=last).contains(&c) {
                lo = lo.min(f64::from(z));
                hi = hi.max(f64::from(z));
                n += 1;
            }
        }
        (if n > 0 { hi - lo } else { f64::NAN }, n)
    }

    fn observe(&mut self, node: NodeId, frame: &CanFrame) {
        self.frames += 1;
        let b = match decode(node, frame) {
            Ok(b) => b,
            Err(Skip::Undecodable) => {
                self.undecodable += 1;
                return;
            }
            Err(Skip::NotOurs) => return,
        };
        match b {
            Broadcast::Heartbeat(_) => self.heartbeats += 1,
            Broadcast::FaultEvent(_) => self.fault_events += 1,
            Broadcast::Measured(_) | Broadcast::Estimates(_) => {}
        }
        let Some((counter, bits)) = b.pair_counter() else {
            return;
        };
        self.telemetry += 1;
        let Some(clock) = self.clock.as_mut() else {
            self.unplaced += 1;
            return;
        };
        let pair = clock.pair_of(counter, bits);
        for part in b.parts().into_iter().flatten() {
            let c = clock.step_of(pair, part.slot);
            self.last_counter = Some(self.last_counter.map_or(c, |l| l.max(c)));
            if let Some(z) = part.values[Channel::Displacement as usize] {
                self.z.push((c, z));
                self.last_z_counter = Some(self.last_z_counter.map_or(c, |l| l.max(c)));
            }
            if let Some(mode) = part.state.and_then(|st| st.mode())
                && self
                    .mode_changes
                    .last()
                    .is_none_or(|&(_, last)| last != mode)
            {
                self.mode_changes.push((c, mode));
            }
        }
    }
}

/// Wraps the host's bus and logs the node's broadcasts.
#[derive(Debug)]
pub struct Tap<B> {
    inner: B,
    node: NodeId,
    /// What arrived so far.
    pub log: TelemetryLog,
}

impl<B: Bus> Tap<B> {
    /// Taps `inner` for the broadcasts of `node`.
    pub fn new(inner: B, node: NodeId) -> Self {
        Self {
            inner,
            node,
            log: TelemetryLog::default(),
        }
    }

    /// The bus underneath.
    pub fn inner_mut(&mut self) -> &mut B {
        &mut self.inner
    }

    /// The bus underneath.
    pub fn inner(&self) -> &B {
        &self.inner
    }
}

impl<B: Bus> Bus for Tap<B> {
    fn iface(&self) -> &str {
        self.inner.iface()
    }
    fn send(&mut self, frame: &CanFrame, timeout: Duration) -> Result<(), TransportError> {
        self.inner.send(frame, timeout)?;
        self.log.sent += 1;
        Ok(())
    }
    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        let r = self.inner.recv_until(deadline)?;
        if let Some(rx) = &r {
            self.log.observe(self.node, &rx.frame);
        }
        Ok(r)
    }
    fn dropped(&self) -> u32 {
        self.inner.dropped()
    }
}
