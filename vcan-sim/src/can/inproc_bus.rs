//! An in-process CAN bus: endpoints that see each other's frames, for running the node and a
//! host in one process without SocketCAN.
//!
//! A frame sent on one endpoint is delivered to every other endpoint (never back to the sender,
//! like a raw CAN socket without `CAN_RAW_RECV_OWN_MSGS`). Each endpoint has a bounded receive
//! queue; a frame that finds it full is dropped and counted there, as a kernel socket's receive
//! buffer does (`SO_RXQ_OVFL`). Sending never blocks: the bus has no bit rate or arbitration.
//!
//! An [`Endpoint`] is both a node's driver (`embedded_can::nb::Can`) and a host's
//! [`host_tool::transport::Bus`]; endpoints may live in different threads.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Instant, SystemTime};

use host_tool::transport::{Bus, Received, TransportError};
use socketcan::CanFrame;

/// The bus: make endpoints with [`InprocBus::endpoint`].
#[derive(Debug, Clone, Default)]
pub struct InprocBus {
    shared: Arc<Shared>,
}

#[derive(Debug, Default)]
struct Shared {
    queues: Mutex<Vec<Queue>>,
    arrived: Condvar,
}

#[derive(Debug)]
struct Queue {
    frames: VecDeque<CanFrame>,
    capacity: usize,
    stats: EndpointStats,
}

/// Counters of one endpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EndpointStats {
    /// Frames this endpoint sent.
    pub sent: u64,
    /// Frames it read from its queue.
    pub received: u64,
    /// Frames dropped because its queue was full.
    pub dropped: u64,
    /// Frames waiting in its queue now.
    pub queued: usize,
}

impl InprocBus {
    /// An empty bus.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new endpoint called `name` whose receive queue holds `rx_capacity` frames (at least 1).
    pub fn endpoint(&self, name: &str, rx_capacity: usize) -> Endpoint {
        let mut queues = lock(&self.shared.queues);
        queues.push(Queue {
            frames: VecDeque::with_capacity(rx_capacity.clamp(1, 1 << 16)),
            capacity: rx_capacity.max(1),
            stats: EndpointStats::default(),
        });
        Endpoint {
            shared: self.shared.clone(),
            index: queues.len() - 1,
            name: name.to_owned(),
        }
    }
}

/// A lock that survives a panicked holder: the queues stay consistent frame by frame.
fn lock(m: &Mutex<Vec<Queue>>) -> MutexGuard<'_, Vec<Queue>> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// One station on an [`InprocBus`].
#[derive(Debug)]
pub struct Endpoint {
    shared: Arc<Shared>,
    index: usize,
    name: String,
}

impl Endpoint {
    /// Delivers `frame` to every other endpoint (dropped and counted where a queue is full).
    pub fn send_frame(&self, frame: &CanFrame) {
        let mut queues = lock(&self.shared.queues);
        for (i, q) in queues.iter_mut().enumerate() {
            if i == self.index {
                q.stats.sent += 1;
            } else if q.frames.len() >= q.capacity {
                q.stats.dropped += 1;
            } else {
                q.frames.push_back(*frame);
            }
        }
        drop(queues);
        self.shared.arrived.notify_all();
    }

    /// The oldest queued frame, without waiting.
    pub fn try_receive(&self) -> Option<CanFrame> {
        let mut queues = lock(&self.shared.queues);
        let q = &mut queues[self.index];
        let f = q.frames.pop_front();
        if f.is_some() {
            q.stats.received += 1;
        }
        f
    }

    /// This endpoint's counters.
    pub fn stats(&self) -> EndpointStats {
        let queues = lock(&self.shared.queues);
        let q = &queues[self.index];
        EndpointStats {
            queued: q.frames.len(),
            ..q.stats
        }
    }
}

/// The in-process bus does not fail; this error type has no values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InprocError {}

impl embedded_can::Error for InprocError {
    fn kind(&self) -> embedded_can::ErrorKind {
        match *self {}
    }
}

impl embedded_can::nb::Can for Endpoint {
    type Frame = CanFrame;
    type Error = InprocError;

    fn transmit(&mut self, frame: &CanFrame) -> nb::Result<Option<CanFrame>, InprocError> {
        self.send_frame(frame);
        Ok(None)
    }

    fn receive(&mut self) -> nb::Result<CanFrame, InprocError> {
        self.try_receive().ok_or(nb::Error::WouldBlock)
    }
}

impl Bus for Endpoint {
    fn iface(&self) -> &str {
        &self.name
    }

    fn send(
        &mut self,
        frame: &CanFrame,
        _timeout: std::time::Duration,
    ) -> Result<(), TransportError> {
        self.send_frame(frame);
        Ok(())
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Option<Received>, TransportError> {
        let mut queues = lock(&self.shared.queues);
        loop {
            let q = &mut queues[self.index];
            if let Some(frame) = q.frames.pop_front() {
                q.stats.received += 1;
                return Ok(Some(Received {
                    frame,
                    time: SystemTime::now(),
                }));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            queues = match self.shared.arrived.wait_timeout(queues, left) {
                Ok((g, _)) => g,
                Err(e) => e.into_inner().0,
            };
        }
    }

    fn dropped(&self) -> u32 {
        u32::try_from(self.stats().dropped).unwrap_or(u32::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::nb::Can as _;
    use socketcan::{EmbeddedFrame, ExtendedId};
    use std::time::Duration;

    fn frame(n: u8) -> CanFrame {
        CanFrame::new(ExtendedId::new(0x18EF_80F9).unwrap(), &[n]).unwrap()
    }

    #[test]
    fn delivers_to_the_others_not_back() {
        let bus = InprocBus::new();
        let mut a = bus.endpoint("a", 4);
        let b = bus.endpoint("b", 4);
        let c = bus.endpoint("c", 4);
        a.transmit(&frame(1)).unwrap();
        assert!(a.receive().is_err(), "no echo to the sender");
        assert_eq!(b.try_receive().unwrap().data(), &[1]);
        assert_eq!(c.try_receive().unwrap().data(), &[1]);
        assert_eq!(a.stats().sent, 1);
        assert_eq!(b.stats().received, 1);
    }

    #[test]
    fn full_queue_drops_and_counts_in_order() {
        let bus = InprocBus::new();
        let a = bus.endpoint("a", 8);
        let mut b = bus.endpoint("b", 2);
        for n in 0..5 {
            a.send_frame(&frame(n));
        }
        assert_eq!(b.stats().dropped, 3);
        assert_eq!(Bus::dropped(&b), 3);
        let d = Instant::now() + Duration::from_millis(1);
        assert_eq!(b.recv_until(d).unwrap().unwrap().frame.data(), &[0]);
        assert_eq!(b.recv_until(d).unwrap().unwrap().frame.data(), &[1]);
        assert!(b.recv_until(d).unwrap().is_none());
    }

    #[test]
    fn recv_until_wakes_for_another_thread() {
        let bus = InprocBus::new();
        let a = bus.endpoint("a", 8);
        let mut b = bus.endpoint("b", 8);
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            a.send_frame(&frame(7));
        });
        let got = b
            .recv_until(Instant::now() + Duration::from_secs(5))
            .unwrap();
        assert_eq!(got.unwrap().frame.data(), &[7]);
        t.join().unwrap();
    }
}
