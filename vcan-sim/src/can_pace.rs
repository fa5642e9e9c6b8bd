//! Wall-clock pacing of the 10 kHz loop: steps run in batches, the thread sleeps until the
//! batch's deadline, and the loop's timing is checked two ways.
//!
//! Sleeping after every 100 µs step would cost a syscall and the scheduler's wake-up latency
//! (often 50-100 µs) per step; batching keeps the average rate exact while each batch runs
//! ahead and then waits.
//!
//! - An **overrun** is a batch whose own CPU time (`CLOCK_THREAD_CPUTIME_ID`) exceeds the wall
//!   time it stands for: the loop's work (plant, controller, CAN node) did not fit its period
//!   even with the CPU to itself. This is the loop-timing fault of a real controller.
//! - A **late** batch ended more than the slack behind the schedule for any reason, including
//!   the operating system running other processes (common under CPU emulation). After a long
//!   stall the schedule is re-anchored instead of caught up in a burst, so the bus never sees a
//!   telemetry burst faster than the configured rate.

use std::time::{Duration, Instant};

use nix::time::{ClockId, clock_gettime};

/// Lag beyond which the schedule is re-anchored rather than caught up.
const REANCHOR_AFTER: Duration = Duration::from_millis(20);

/// CPU time this thread has used (zero if the clock is unavailable).
pub fn thread_cpu_time() -> Duration {
    clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map(Duration::from)
        .unwrap_or_default()
}

/// Paces steps of `period` to the wall clock.
#[derive(Debug, Clone)]
pub struct Pacer {
    period: Duration,
    slack: Duration,
    anchor: Instant,
    steps_since_anchor: u64,
    overruns: u64,
    late: u64,
    max_lag: Duration,
    max_batch_cpu: Duration,
    reanchors: u64,
    sleeps: u64,
    paced: bool,
}

/// Counters of a paced run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct PaceStats {
    /// Batches whose CPU time exceeded the time they stand for (the loop's work did not fit).
    pub overruns: u64,
    /// Batches that ended more than the slack behind the wall-clock schedule (any cause).
    pub late: u64,
    /// Largest lag behind the schedule seen, µs.
    pub max_lag_us: u64,
    /// Largest CPU time of one batch, µs.
    pub max_batch_cpu_us: u64,
    /// Times the schedule was re-anchored after a stall.
    pub reanchors: u64,
    /// Batches followed by a sleep to their deadline (none when unpaced).
    pub sleeps: u64,
}

impl Pacer {
    /// A pacer for steps of `period`, allowing `slack` of lag before a batch counts as late;
    /// `paced = false` never sleeps and never counts lateness (`--fast`).
    pub fn new(period: Duration, slack: Duration, paced: bool) -> Self {
        Self {
            period,
            slack,
            anchor: Instant::now(),
            steps_since_anchor: 0,
            overruns: 0,
            late: 0,
            max_lag: Duration::ZERO,
            max_batch_cpu: Duration::ZERO,
            reanchors: 0,
            sleeps: 0,
            paced,
        }
    }

    /// Time of the schedule for the steps done so far.
    fn deadline(&self) -> Instant {
        let nanos = u128::from(self.steps_since_anchor) * self.period.as_nanos();
        self.anchor + Duration::from_nanos(u64::try_from(nanos).unwrap_or(u64::MAX))
    }

    /// Records that `steps` more steps ran using `cpu` of CPU time, then sleeps until their
    /// deadline (when paced).
    pub fn after_batch(&mut self, steps: u32, cpu: Duration) {
        self.steps_since_anchor += u64::from(steps);
        self.max_batch_cpu = self.max_batch_cpu.max(cpu);
        if cpu > self.period * steps {
            self.overruns += 1;
        }
        if !self.paced {
            return;
        }
        let deadline = self.deadline();
        let now = Instant::now();
        if now > deadline {
            let lag = now - deadline;
            self.max_lag = self.max_lag.max(lag);
            if lag > self.slack {
                self.late += 1;
            }
            if lag > REANCHOR_AFTER {
                self.anchor = now;
                self.steps_since_anchor = 0;
                self.reanchors += 1;
            }
        } else {
            self.sleeps += 1;
            std::thread::sleep(deadline - now);
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> PaceStats {
        let us = |d: Duration| u64::try_from(d.as_micros()).unwrap_or(u64::MAX);
        PaceStats {
            overruns: self.overruns,
            late: self.late,
            max_lag_us: us(self.max_lag),
            max_batch_cpu_us: us(self.max_batch_cpu),
            reanchors: self.reanchors,
            sleeps: self.sleeps,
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
            p.after_batch(50, Duration::from_micros(10)); // 20 batches of 5 ms = 100 ms
        }
        let el = t0.elapsed();
        assert!(el >= Duration::from_millis(100), "{el:?}");
        assert!(el < Duration::from_millis(400), "{el:?}");
        assert_eq!(p.stats().overruns, 0);
        assert!(p.stats().sleeps > 0, "a paced loop waits for its deadlines");
    }

    #[test]
    fn a_stall_is_late_and_reanchors_but_no_overrun() {
        let mut p = Pacer::new(Duration::from_micros(100), Duration::from_millis(2), true);
        p.after_batch(10, Duration::from_micros(50));
        std::thread::sleep(Duration::from_millis(40)); // the OS ran something else
        p.after_batch(10, Duration::from_micros(50));
        let s = p.stats();
        assert_eq!((s.late, s.reanchors, s.overruns), (1, 1, 0));
        assert!(s.max_lag_us >= 30_000);
        p.after_batch(10, Duration::from_micros(50));
        assert_eq!(p.stats().late, 1, "on time again after re-anchoring");
    }

    #[test]
    fn work_longer_than_its_period_is_an_overrun() {
        let mut p = Pacer::new(Duration::from_micros(100), Duration::from_secs(1), false);
        p.after_batch(10, Duration::from_micros(999));
        p.after_batch(10, Duration::from_micros(1001));
        assert_eq!(p.stats().overruns, 1);
        assert_eq!(p.stats().sleeps, 0, "unpaced never sleeps");
        assert_eq!(p.stats().max_batch_cpu_us, 1001);
    }

    #[test]
    fn thread_cpu_time_advances_with_work() {
        let t0 = thread_cpu_time();
        let mut x = 0u64;
        for i in 0..2_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(thread_cpu_time() > t0);
    }
}
