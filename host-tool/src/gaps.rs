//! Lost-frame accounting from sample counters: each telemetry frame carries the counter of the
//! sample it belongs to; a jump larger than the expected stride is a loss.

/// Tracks one stream's sample counter (wrapping at `2^bits`).
#[derive(Debug, Clone)]
pub struct CounterTracker {
    bits: u32,
    stride: u32,
    last: Option<u32>,
    received: u64,
    lost: u64,
    gaps: u64,
    repeats: u64,
}

impl CounterTracker {
    /// A tracker for a counter of `bits` bits that advances by `stride` per frame.
    pub fn new(bits: u32, stride: u32) -> Self {
        assert!(
            (1..=32).contains(&bits) && stride >= 1,
            "counter of 1..=32 bits, stride >= 1"
        );
        Self {
            bits,
            stride,
            last: None,
            received: 0,
            lost: 0,
            gaps: 0,
            repeats: 0,
        }
    }

    fn mask(&self) -> u32 {
        if self.bits == 32 {
            u32::MAX
        } else {
            (1u32 << self.bits) - 1
        }
    }

    /// Records the counter of a received frame; returns the number of frames missing before it.
    pub fn observe(&mut self, counter: u32) -> u64 {
        let counter = counter & self.mask();
        self.received += 1;
        let missing = match self.last {
            None => 0,
            Some(last) => {
                let step = counter.wrapping_sub(last) & self.mask();
                if step == 0 {
                    self.repeats += 1;
                    0
                } else if step.is_multiple_of(self.stride) && step <= self.mask() / 2 {
                    u64::from(step / self.stride - 1)
                } else {
                    // Out of order or a restart of the node: not counted as loss, but as a gap.
                    self.gaps += 1;
                    0
                }
            }
        };
        if missing > 0 {
            self.gaps += 1;
            self.lost += missing;
        }
        self.last = Some(counter);
        missing
    }

    /// Frames seen.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Frames missing according to the counter.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Discontinuities seen (losses, restarts, reordering).
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// Frames that repeated the previous counter.
    pub fn repeats(&self) -> u64 {
        self.repeats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contiguous_stream_has_no_loss() {
        let mut t = CounterTracker::new(16, 1);
        for c in 0..70_000u32 {
            assert_eq!(t.observe(c), 0, "at {c}");
        }
        assert_eq!((t.received(), t.lost(), t.gaps()), (70_000, 0, 0));
    }

    #[test]
    fn counts_missing_frames_across_wrap() {
        let mut t = CounterTracker::new(16, 10);
        t.observe(65_520);
        assert_eq!(t.observe(65_530), 0);
        assert_eq!(t.observe(14), 1); // 65_530 -> 4 would be next; 14 means one frame missing
        assert_eq!(t.lost(), 1);
        assert_eq!(t.gaps(), 1);
    }

    #[test]
    fn restart_is_a_gap_not_a_loss() {
        let mut t = CounterTracker::new(32, 1);
        t.observe(1_000);
        t.observe(3);
        assert_eq!((t.lost(), t.gaps()), (0, 1));
        t.observe(3);
        assert_eq!(t.repeats(), 1);
    }
}
