//! The bus and storage faults of [`crate::sim::faults`] at the node's driver and flash: a
//! pass-through `embedded_can::nb::Can` that loses (seeded), delays or cuts off (bus-off)
//! the node's frames, and a [`Storage`] whose writes fail on command.
//!
//! Both sit between the node and what it drives, as a failing transceiver, a congested
//! gateway or a worn flash would: the node's code is the product's, unchanged.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use controller::node::storage::Geometry;
use controller::node::{Storage, StorageError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::sim::faults::{Fault, FaultKind};

/// What the fault bus did to the node's frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct FaultBusStats {
    /// Frames to the node that were lost.
    pub rx_lost: u64,
    /// Frames from the node that were lost.
    pub tx_lost: u64,
    /// Frames (either way) held back by a delay.
    pub delayed: u64,
    /// Transmissions refused while bus-off.
    pub bus_off_refused: u64,
    /// Frames to the node that arrived while it was bus-off (never seen).
    pub bus_off_missed: u64,
    /// Times the controller went bus-off.
    pub bus_off_events: u64,
}

/// An error of the wrapped driver, or the fault bus's own bus-off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultBusError<E> {
    /// The driver's error.
    Inner(E),
    /// The CAN controller is bus-off: nothing goes out, nothing comes in.
    BusOff,
}

impl<E: embedded_can::Error> embedded_can::Error for FaultBusError<E> {
    fn kind(&self) -> embedded_can::ErrorKind {
        match self {
            FaultBusError::Inner(e) => e.kind(),
            // embedded-can has no bus-off kind: a bus-off follows a run of bit errors.
            FaultBusError::BusOff => embedded_can::ErrorKind::Bit,
        }
    }
}

/// A held-back frame and when it may go on.
struct Held<F> {
    due_s: f64,
    frame: F,
}

/// The node's driver `C` with the frame loss, delay and bus-off faults of a run.
pub struct FaultBus<C: embedded_can::nb::Can> {
    inner: C,
    faults: Vec<Fault>,
    rng: ChaCha8Rng,
    now_s: f64,
    rx_held: VecDeque<Held<C::Frame>>,
    tx_held: VecDeque<Held<C::Frame>>,
    was_bus_off: bool,
    stats: FaultBusStats,
}

impl<C: embedded_can::nb::Can> FaultBus<C> {
    /// Wraps `inner` with the bus faults among `faults` (frame-loss, delay, bus-off), the
    /// losses drawn from `seed`.
    pub fn new(inner: C, faults: &[Fault], seed: u64) -> Self {
        Self {
            inner,
            faults: faults
                .iter()
                .filter(|f| {
                    matches!(
                        f.kind,
                        FaultKind::FrameLoss { .. } | FaultKind::Delay { .. } | FaultKind::BusOff
                    )
                })
                .copied()
                .collect(),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xB05),
            now_s: 0.0,
            rx_held: VecDeque::new(),
            tx_held: VecDeque::new(),
            was_bus_off: false,
            stats: FaultBusStats::default(),
        }
    }

    /// Sets the simulated time (s) the faults are scheduled on; call before each poll.
    pub fn set_time(&mut self, now_s: f64) {
        self.now_s = now_s;
        let off = self.bus_off();
        if off && !self.was_bus_off {
            self.stats.bus_off_events += 1;
            // A controller that goes bus-off loses what waited in its mailboxes.
            self.tx_held.clear();
        }
        self.was_bus_off = off;
    }

    /// What it did so far.
    pub fn stats(&self) -> FaultBusStats {
        self.stats
    }

    /// The driver inside.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// Whether the controller is bus-off now.
    pub fn bus_off(&self) -> bool {
        self.faults
            .iter()
            .any(|f| f.kind == FaultKind::BusOff && f.active(self.now_s))
    }

    fn loss_probability(&self) -> f64 {
        self.faults
            .iter()
            .filter(|f| f.active(self.now_s))
            .find_map(|f| match f.kind {
                FaultKind::FrameLoss { probability } => Some(probability),
                _ => None,
            })
            .unwrap_or(0.0)
    }

    fn delay_s(&self) -> f64 {
        self.faults
            .iter()
            .filter(|f| f.active(self.now_s))
            .find_map(|f| match f.kind {
                FaultKind::Delay { delay_s } => Some(delay_s),
                _ => None,
            })
            .unwrap_or(0.0)
    }

    /// Draws whether the next frame is lost.
    fn lose(&mut self) -> bool {
        let p = self.loss_probability();
        p > 0.0 && self.rng.random_bool(p.min(1.0))
    }

    /// Sends the held frames that are due, oldest first, while the driver takes them.
    fn flush_tx(&mut self) {
        while self.tx_held.front().is_some_and(|h| h.due_s <= self.now_s) {
            let h = self.tx_held.pop_front().expect("checked");
            if self.inner.transmit(&h.frame).is_err() {
                self.tx_held.push_front(h);
                return;
            }
        }
    }
}

impl<C: embedded_can::nb::Can> embedded_can::nb::Can for FaultBus<C> {
    type Frame = C::Frame;
    type Error = FaultBusError<C::Error>;

    fn transmit(&mut self, frame: &Self::Frame) -> nb::Result<Option<Self::Frame>, Self::Error> {
        if self.bus_off() {
            self.stats.bus_off_refused += 1;
            return Err(nb::Error::Other(FaultBusError::BusOff));
        }
        self.flush_tx();
        if self.lose() {
            // Sent, as far as the node can tell (no one acknowledged it on the far side).
            self.stats.tx_lost += 1;
            return Ok(None);
        }
        let delay = self.delay_s();
        if delay > 0.0 || !self.tx_held.is_empty() {
            self.stats.delayed += u64::from(delay > 0.0);
            self.tx_held.push_back(Held {
                due_s: self.now_s + delay,
                frame: clone_frame(frame),
            });
            return Ok(None);
        }
        self.inner
            .transmit(frame)
            .map_err(|e| e.map(FaultBusError::Inner))
    }

    fn receive(&mut self) -> nb::Result<Self::Frame, Self::Error> {
        self.flush_tx();
        if self.bus_off() {
            // Off the bus: what others send meanwhile never reaches this controller.
            while self.inner.receive().is_ok() {
                self.stats.bus_off_missed += 1;
            }
            return Err(nb::Error::Other(FaultBusError::BusOff));
        }
        loop {
            match self.inner.receive() {
                Ok(f) => {
                    if self.lose() {
                        self.stats.rx_lost += 1;
                        continue;
                    }
                    let delay = self.delay_s();
                    if delay > 0.0 || !self.rx_held.is_empty() {
                        self.stats.delayed += u64::from(delay > 0.0);
                        self.rx_held.push_back(Held {
                            due_s: self.now_s + delay,
                            frame: f,
                        });
                        continue;
                    }
                    return Ok(f);
                }
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => {
                    if self.rx_held.is_empty() {
                        return Err(nb::Error::Other(FaultBusError::Inner(e)));
                    }
                    break;
                }
            }
        }
        match self.rx_held.front() {
            Some(h) if h.due_s <= self.now_s => {
                Ok(self.rx_held.pop_front().expect("checked").frame)
            }
            _ => Err(nb::Error::WouldBlock),
        }
    }
}

/// A copy of a frame through the `embedded_can::Frame` interface (the trait has no `Clone`).
fn clone_frame<F: embedded_can::Frame>(f: &F) -> F {
    if f.is_remote_frame() {
        F::new_remote(f.id(), f.dlc())
    } else {
        F::new(f.id(), f.data())
    }
    .expect("a frame's own id and data make a frame")
}

/// A switch the loop flips to make a [`FailingStorage`]'s writes fail.
#[derive(Debug, Clone, Default)]
pub struct StoreSwitch(Arc<AtomicBool>);

impl StoreSwitch {
    /// Writes fail from now on (`true`) or work again (`false`).
    pub fn set_failing(&self, failing: bool) {
        self.0.store(failing, Ordering::Relaxed);
    }

    /// Whether writes fail now.
    pub fn failing(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Storage `S` whose erases and programs fail (`StorageError::Io`, nothing written) while
/// its switch is on; reads always work.
#[derive(Debug, Clone)]
pub struct FailingStorage<S> {
    inner: S,
    switch: StoreSwitch,
    refused: u64,
}

impl<S: Storage> FailingStorage<S> {
    /// `inner` behind `switch`.
    pub fn new(inner: S, switch: StoreSwitch) -> Self {
        Self {
            inner,
            switch,
            refused: 0,
        }
    }

    /// The storage inside.
    pub fn inner(&self) -> &S {
        &self.inner
    }

    /// Erases and programs that failed by the switch.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    fn check(&mut self) -> Result<(), StorageError> {
        if self.switch.failing() {
            self.refused += 1;
            Err(StorageError::Io)
        } else {
            Ok(())
        }
    }
}

impl<S: Storage> Storage for FailingStorage<S> {
    fn geometry(&self) -> Geometry {
        self.inner.geometry()
    }

    fn read(&mut self, addr: usize, buf: &mut [u8]) -> Result<(), StorageError> {
        self.inner.read(addr, buf)
    }

    fn erase(&mut self, page: usize) -> Result<(), StorageError> {
        self.check()?;
        self.inner.erase(page)
    }

    fn program(&mut self, addr: usize, data: &[u8]) -> Result<(), StorageError> {
        self.check()?;
        self.inner.program(addr, data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::inproc_bus::InprocBus;
    use controller::node::MemStorage;
    use controller::node::storage::{RecordKind, load_record, save_record};
    use embedded_can::nb::Can as _;
    use socketcan::{CanFrame, EmbeddedFrame, ExtendedId};

    fn frame(n: u8) -> CanFrame {
        CanFrame::new(ExtendedId::new(0x18EF_80F9).unwrap(), &[n]).unwrap()
    }

    fn fault(s: &str) -> Fault {
        s.parse().unwrap()
    }

    #[test]
    fn frame_loss_drops_its_share_both_ways_and_is_seeded() {
        let bus = InprocBus::new();
        let peer = bus.endpoint("peer", 100_000);
        let run = |seed| {
            let mut node = FaultBus::new(
                bus.endpoint("node", 100_000),
                &[fault("frame-loss@0:30%")],
                seed,
            );
            let mut got = Vec::new();
            for k in 0..10_000u32 {
                peer.send_frame(&frame(k as u8));
                if let Ok(f) = node.receive() {
                    got.push(f.data()[0]);
                }
                node.transmit(&frame(1)).unwrap();
            }
            (got, node.stats())
        };
        let (a, sa) = run(5);
        let (b, sb) = run(5);
        assert_eq!((a, sa), (b, sb), "the same seed loses the same frames");
        for lost in [sa.rx_lost, sa.tx_lost] {
            // 30 % of 10,000 (binomial sd 46): within 5 sd.
            assert!((2770..=3230).contains(&lost), "{sa:?}");
        }
        while peer.try_receive().is_some() {}
        let (_, sc) = run(6);
        assert_ne!(sa, sc, "another seed, other losses");
    }

    #[test]
    fn delayed_frames_arrive_late_in_order() {
        let bus = InprocBus::new();
        let peer = bus.endpoint("peer", 64);
        let mut node = FaultBus::new(bus.endpoint("node", 64), &[fault("delay@1s+1s:20ms")], 1);
        node.set_time(1.0);
        peer.send_frame(&frame(1));
        peer.send_frame(&frame(2));
        node.transmit(&frame(9)).unwrap();
        assert!(node.receive().is_err(), "not yet");
        assert!(peer.try_receive().is_none(), "not yet");
        node.set_time(1.019);
        assert!(node.receive().is_err());
        node.set_time(1.02);
        assert_eq!(node.receive().unwrap().data(), &[1]);
        assert_eq!(node.receive().unwrap().data(), &[2]);
        assert_eq!(peer.try_receive().unwrap().data(), &[9]);
        // After the fault, frames pass at once.
        node.set_time(2.0);
        peer.send_frame(&frame(3));
        assert_eq!(node.receive().unwrap().data(), &[3]);
        assert_eq!(node.stats().delayed, 3);
    }

    #[test]
    fn bus_off_refuses_and_misses_then_recovers() {
        let bus = InprocBus::new();
        let peer = bus.endpoint("peer", 64);
        let mut node = FaultBus::new(bus.endpoint("node", 64), &[fault("bus-off@1s+0.1s")], 1);
        node.set_time(1.05);
        assert!(node.bus_off());
        peer.send_frame(&frame(1));
        assert_eq!(
            node.transmit(&frame(2)),
            Err(nb::Error::Other(FaultBusError::BusOff))
        );
        assert!(node.receive().is_err());
        assert!(peer.try_receive().is_none());
        node.set_time(1.1);
        assert!(!node.bus_off());
        node.transmit(&frame(3)).unwrap();
        assert_eq!(peer.try_receive().unwrap().data(), &[3]);
        peer.send_frame(&frame(4));
        assert_eq!(
            node.receive().unwrap().data(),
            &[4],
            "the missed frame stays missed"
        );
        let s = node.stats();
        assert_eq!(
            (s.bus_off_events, s.bus_off_refused, s.bus_off_missed),
            (1, 1, 1)
        );
    }

    #[test]
    fn a_failing_store_writes_nothing_and_recovers() {
        let switch = StoreSwitch::default();
        let mut s = FailingStorage::new(MemStorage::default(), switch.clone());
        save_record(&mut s, RecordKind::Params, b"old").unwrap();
        switch.set_failing(true);
        assert_eq!(
            save_record(&mut s, RecordKind::Params, b"new"),
            Err(StorageError::Io)
        );
        let mut buf = [0u8; 16];
        assert_eq!(load_record(&mut s, RecordKind::Params, &mut buf), Ok(3));
        assert_eq!(&buf[..3], b"old", "a refused write changes nothing");
        assert!(s.refused() >= 1);
        switch.set_failing(false);
        save_record(&mut s, RecordKind::Params, b"new").unwrap();
        assert_eq!(load_record(&mut s, RecordKind::Params, &mut buf), Ok(3));
        assert_eq!(&buf[..3], b"new");
    }
}
