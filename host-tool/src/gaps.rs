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

/// Loss accounting when the stride is not known (listen-only logging): the stride is the
/// greatest common divisor of the counter distances seen, and the loss is what the span from
/// first to last counter should have held minus what arrived. Exact once two frames in a row
/// arrived somewhere in the stream; counters are unwrapped across the 32-bit wrap.
#[derive(Debug, Clone, Default)]
pub struct SpanTracker {
    first: Option<u64>,
    last: u64,
    stride: u64,
    received: u64,
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

impl SpanTracker {
    /// Records a 32-bit counter.
    pub fn observe(&mut self, counter: u32) {
        self.received += 1;
        let Some(first) = self.first else {
            self.first = Some(u64::from(counter));
            self.last = u64::from(counter);
            return;
        };
        // Unwrap: the counter moves forward by less than half its range between frames.
        let step = counter.wrapping_sub(self.last as u32);
        if step == 0 || step > u32::MAX / 2 {
            return; // repeat or out of order: no span change
        }
        self.last += u64::from(step);
        self.stride = gcd(self.stride, self.last - first);
    }

    /// The inferred stride (0 until two distinct counters arrived).
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// Frames seen.
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Frames missing inside the span seen.
    pub fn lost(&self) -> u64 {
        match (self.first, self.stride) {
            (Some(first), s) if s > 0 => {
                ((self.last - first) / s + 1).saturating_sub(self.received)
            }
            _ => 0,
        }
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
    fn span_tracker_infers_stride_despite_early_loss() {
        let mut t = SpanTracker::default();
        // Stride 12; the second and fifth frames are lost; the counter wraps.
        let start = u32::MAX - 30;
        for k in [0u32, 2, 3, 5, 6, 7] {
            t.observe(start.wrapping_add(12 * k));
        }
        assert_eq!(t.stride(), 12);
        assert_eq!((t.received(), t.lost()), (6, 2));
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
