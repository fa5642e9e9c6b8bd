//! Wall-clock pacing of the 10 kHz loop: steps run in batches, the thread sleeps until the
//! batch's deadline, and a batch that ends too late counts as an overrun.
//!
//! Sleeping after every 100 µs step would cost a syscall and the scheduler's wake-up latency
//! (often 50-100 µs) per step; batching keeps the average rate exact while each batch runs
//! ahead and then waits. A batch that ends more than [`Pacer::slack`] behind its deadline is an
//! overrun; after a long stall the schedule is re-anchored instead of catching up in a burst,
//! so the bus never sees a telemetry burst faster than the configured rate.

use std::time::{Duration, Instant};

/// Lag beyond which the schedule is re-anchored rather than caught up.
const REANCHOR_AFTER: Duration = Duration::from_millis(20);

/// Paces steps of `period` to the wall clock.
#[derive(Debug, Clone)]
pub struct Pacer {
    period: Duration,
    slack: Duration,
    anchor: Instant,
    steps_since_anchor: u64,
    overruns: u64,
    max_lag: Duration,
    reanchors: u64,
    paced: bool,
}

/// Counters of a paced run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct PaceStats {
    /// Batches that ended later than the slack allows.
    pub overruns: u64,
    /// Largest lag behind the schedule seen, µs.
    pub max_lag_us: u64,
    /// Times the schedule was re-anchored after a stall.
    pub reanchors: u64,
}

impl Pacer {
    /// A pacer for steps of `period`, allowing `slack` of lag before counting an overrun;
    /// `paced = false` never sleeps and never counts overruns (`--fast`).
    pub fn new(period: Duration, slack: Duration, paced: bool) -> Self {
        Self {
            period,
            slack,
            anchor: Instant::now(),
            steps_since_anchor: 0,
            overruns: 0,
            max_lag: Duration::ZERO,
            reanchors: 0,
            paced,
        }
    }

    /// The overrun threshold.
    pub fn slack(&self) -> Duration {
        self.slack
    }

    /// Time of the schedule for the steps done so far.
    fn deadline(&self) -> Instant {
        let nanos = u128::from(self.steps_since_anchor) * self.period.as_nanos();
        self.anchor + Duration::from_nanos(u64::try_from(nanos).unwrap_or(u64::MAX))
    }

    /// Records that `steps` more steps ran, then sleeps until their deadline (when paced).
    pub fn after_batch(&mut self, steps: u32) {
        self.steps_since_anchor += u64::from(steps);
        if !self.paced {
            return;
        }
        let deadline = self.deadline();
        let now = Instant::now();
        if now > deadline {
            let lag = now - deadline;
            self.max_lag = self.max_lag.max(lag);
            if lag > self.slack {
                self.overruns += 1;
            }
            if lag > REANCHOR_AFTER {
                self.anchor = now;
                self.steps_since_anchor = 0;
                self.reanchors += 1;
            }
        } else {
            std::thread::sleep(deadline - now);
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> PaceStats {
        PaceStats {
            overruns: self.overruns,
            max_lag_us: u64::try_from(self.max_lag.as_micros()).unwrap_or(u64::MAX),
            reanchors: self.reanchors,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paced_rate_matches_wall_clock() {
        let mut p = Pacer::new(Duration::from_micros(100), Duration::from_millis(50), true);
        let t0 = Instant::now();
        for _ in 0..20 {
            p.after_batch(50); // 20 batches of 5 ms = 100 ms
        }
        let el = t0.elapsed();
        assert!(el >= Duration::from_millis(100), "{el:?}");
        assert!(el < Duration::from_millis(400), "{el:?}");
    }

    #[test]
    fn a_stall_is_an_overrun_and_reanchors() {
        let mut p = Pacer::new(Duration::from_micros(100), Duration::from_millis(2), true);
        p.after_batch(10);
        std::thread::sleep(Duration::from_millis(40));
        p.after_batch(10);
        let s = p.stats();
        assert_eq!((s.overruns, s.reanchors), (1, 1));
        assert!(s.max_lag_us >= 30_000);
        // After re-anchoring, the next batch is on time again.
        p.after_batch(10);
        assert_eq!(p.stats().overruns, 1);
    }

    #[test]
    fn unpaced_never_sleeps_or_counts() {
        let mut p = Pacer::new(Duration::from_secs(1), Duration::ZERO, false);
        let t0 = Instant::now();
        p.after_batch(1000);
        assert!(t0.elapsed() < Duration::from_millis(50));
        assert_eq!(p.stats().overruns, 0);
    }
}
