//! A pass-through `embedded_can::nb::Can` that counts what the node does with the socket in
//! each poll: evidence that its work per poll is bounded whatever arrives on the bus.

/// Wraps a driver and counts frames read and written per poll.
#[derive(Debug)]
pub struct Counting<C> {
    inner: C,
    rx_this_poll: u32,
    tx_this_poll: u32,
    /// Most frames read in one poll.
    pub max_rx_per_poll: u32,
    /// Most frames written in one poll.
    pub max_tx_per_poll: u32,
    /// Frames read in total.
    pub rx_total: u64,
}

impl<C> Counting<C> {
    /// Counts around `inner`.
    pub fn new(inner: C) -> Self {
        Self {
            inner,
            rx_this_poll: 0,
            tx_this_poll: 0,
            max_rx_per_poll: 0,
            max_tx_per_poll: 0,
            rx_total: 0,
        }
    }

    /// The driver inside.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// The driver inside, mutably.
    pub fn inner_mut(&mut self) -> &mut C {
        &mut self.inner
    }

    /// Call after each poll: closes the poll's counts.
    pub fn end_poll(&mut self) {
        self.max_rx_per_poll = self.max_rx_per_poll.max(self.rx_this_poll);
        self.max_tx_per_poll = self.max_tx_per_poll.max(self.tx_this_poll);
        self.rx_this_poll = 0;
        self.tx_this_poll = 0;
    }
}

impl<C: embedded_can::nb::Can> embedded_can::nb::Can for Counting<C> {
    type Frame = C::Frame;
    type Error = C::Error;

    fn transmit(&mut self, frame: &Self::Frame) -> nb::Result<Option<Self::Frame>, Self::Error> {
        let r = self.inner.transmit(frame);
        if r.is_ok() {
            self.tx_this_poll += 1;
        }
        r
    }

    fn receive(&mut self) -> nb::Result<Self::Frame, Self::Error> {
        let r = self.inner.receive();
        if r.is_ok() {
            self.rx_this_poll += 1;
            self.rx_total += 1;
        }
        r
    }
}
