//! Wall-clock pacing of the 10 kHz loop: steps run in batches, the thread sleeps until the
//! batch's deadline, and the loop's timing is checked two ways.
//!
//! Sleeping after every 100 µs step would cost a syscall and the scheduler's wake-up latency
//! (often 50-100 µs) per step; batching keeps the average rate exact while each batch runs
//! ahead and then waits.
//!
//! - An **overrun** is a step whose own CPU time (`CLOCK_THREAD_CPUTIME_ID`: plant, controller
//!   and `Realtime::step`, the work of the target's sample interrupt) exceeds the control
//!   period: on the target that step would still be running when the next sample arrives.
//!   Each step is held to its own 100 µs, not a batch to the sum of its steps, so one slow
//!   step among fast ones counts.
//! - A **long poll** is a `Node::poll` that took more CPU time than one period. On the target
//!   the poll is background work (it runs "whenever there is time", preempted by the sample
//!   interrupt), so a long poll delays no step there; it is counted and reported, and what
//!   must hold for it is the next point.
//! - A **batch overrun** is a batch whose steps and polls together needed more CPU time than
//!   the periods it stands for: the background could not keep up with the loop.
//! - A **late** batch ended more than the slack behind the schedule for any reason, including
//!   the operating system running other processes (common under CPU emulation). After a long
//!   stall the schedule is re-anchored instead of caught up in a burst, so the bus never sees a
//!   telemetry burst faster than the configured rate.
//!
//! A failing clock read is an error ([`CpuClockError`]), never zero CPU time: a loop that
//! cannot time itself must not report that it had no overrun.

use std::time::{Duration, Instant};

use nix::time::{ClockId, clock_gettime};

/// Lag beyond which the schedule is re-anchored rather than caught up.
const REANCHOR_AFTER: Duration = Duration::from_millis(20);

/// Reading the thread's CPU clock failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("reading this thread's CPU time (clock_gettime CLOCK_THREAD_CPUTIME_ID) failed: {0}")]
pub struct CpuClockError(#[from] pub nix::errno::Errno);

/// CPU time this thread has used.
pub fn thread_cpu_time() -> Result<Duration, CpuClockError> {
    Ok(Duration::from(clock_gettime(
        ClockId::CLOCK_THREAD_CPUTIME_ID,
    )?))
}

/// CPU time of the steps and polls of one batch, each held to the control period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BatchTiming {
    /// Steps in the batch.
    pub steps: u32,
    /// CPU time of the whole batch (steps and polls).
    pub cpu: Duration,
    /// Steps whose own CPU time exceeded the period.
    pub overruns: u32,
    /// Polls whose CPU time exceeded the period.
    pub long_polls: u32,
    /// CPU time of the longest step (without its poll).
    pub longest_step: Duration,
}

impl BatchTiming {
    /// Adds a step that used `step` of CPU time and then a poll that used `poll` (zero when
    /// the step did not poll); either is counted when it exceeds `period`.
    pub fn record_step(&mut self, step: Duration, poll: Duration, period: Duration) {
        self.steps += 1;
        self.cpu += step + poll;
        self.longest_step = self.longest_step.max(step);
        self.overruns += u32::from(step > period);
        self.long_polls += u32::from(poll > period);
    }

    /// Whether the batch needed more CPU time than the `period`s it stands for.
    pub fn overran(&self, period: Duration) -> bool {
        self.cpu > period * self.steps
    }
}

/// Paces steps of `period` to the wall clock.
#[derive(Debug, Clone)]
pub struct Pacer {
    period: Duration,
    slack: Duration,
    anchor: Instant,
    steps_since_anchor: u64,
    overruns: u64,
    long_polls: u64,
    batch_overruns: u64,
    late: u64,
    max_lag: Duration,
    max_batch_cpu: Duration,
    max_step_cpu: Duration,
    reanchors: u64,
    sleeps: u64,
    paced: bool,
}

/// Counters of a paced run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct PaceStats {
    /// Steps whose own CPU time exceeded the control period (plant and `Realtime::step`).
    pub overruns: u64,
    /// Node polls whose CPU time exceeded one period (background work on the target).
    pub long_polls: u64,
    /// Batches whose steps and polls together needed more CPU time than their periods.
    pub batch_overruns: u64,
    /// Batches that ended more than the slack behind the wall-clock schedule (any cause).
    pub late: u64,
    /// Largest lag behind the schedule seen, µs.
    pub max_lag_us: u64,
    /// Largest CPU time of one batch, µs.
    pub max_batch_cpu_us: u64,
    /// Largest CPU time of one step (plant and `Realtime::step`; its poll apart), µs.
    pub max_step_cpu_us: u64,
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
            long_polls: 0,
            batch_overruns: 0,
            late: 0,
            max_lag: Duration::ZERO,
            max_batch_cpu: Duration::ZERO,
            max_step_cpu: Duration::ZERO,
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

    /// The control period the steps are held to.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Records a batch of steps (its overruns, each step against the period), then sleeps
    /// until its deadline (when paced).
    pub fn after_batch(&mut self, batch: &BatchTiming) {
        self.steps_since_anchor += u64::from(batch.steps);
        self.max_batch_cpu = self.max_batch_cpu.max(batch.cpu);
        self.max_step_cpu = self.max_step_cpu.max(batch.longest_step);
        self.overruns += u64::from(batch.overruns);
        self.long_polls += u64::from(batch.long_polls);
        self.batch_overruns += u64::from(batch.overran(self.period));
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
            long_polls: self.long_polls,
            batch_overruns: self.batch_overruns,
            late: self.late,
            max_lag_us: us(self.max_lag),
            max_batch_cpu_us: us(self.max_batch_cpu),
            max_step_cpu_us: us(self.max_step_cpu),
            reanchors: self.reanchors,
            sleeps: self.sleeps,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: Duration = Duration::from_micros(100);

    /// A batch whose steps took these CPU times, µs, without polls.
    fn batch(steps_us: &[u64]) -> BatchTiming {
        polled(&steps_us.iter().map(|&s| (s, 0)).collect::<Vec<_>>())
    }

    /// A batch whose steps and their polls took these CPU times, µs.
    fn polled(steps_us: &[(u64, u64)]) -> BatchTiming {
        let mut b = BatchTiming::default();
        for &(step, poll) in steps_us {
            let us = Duration::from_micros;
            b.record_step(us(step), us(poll), PERIOD);
        }
        b
    }

    #[test]
    fn paced_rate_matches_wall_clock() {
        let mut p = Pacer::new(PERIOD, Duration::from_millis(50), true);
        let t0 = Instant::now();
        for _ in 0..20 {
            p.after_batch(&batch(&[10; 50])); // 20 batches of 5 ms = 100 ms
        }
        let el = t0.elapsed();
        assert!(el >= Duration::from_millis(100), "{el:?}");
        assert!(el < Duration::from_millis(400), "{el:?}");
        assert_eq!(p.stats().overruns, 0);
        assert!(p.stats().sleeps > 0, "a paced loop waits for its deadlines");
    }

    #[test]
    fn a_stall_is_late_and_reanchors_but_no_overrun() {
        let mut p = Pacer::new(PERIOD, Duration::from_millis(2), true);
        p.after_batch(&batch(&[5; 10]));
        std::thread::sleep(Duration::from_millis(40)); // the OS ran something else
        p.after_batch(&batch(&[5; 10]));
        let s = p.stats();
        assert_eq!((s.late, s.reanchors, s.overruns), (1, 1, 0));
        assert!(s.max_lag_us >= 30_000);
        p.after_batch(&batch(&[5; 10]));
        assert_eq!(p.stats().late, 1, "on time again after re-anchoring");
    }

    #[test]
    fn each_step_is_held_to_its_own_period() {
        let mut p = Pacer::new(PERIOD, Duration::from_secs(1), false);
        // One slow step among fast ones: the batch (20 steps, 340 µs of its 2 ms) fits, the
        // step does not.
        let mut steps = [10; 20];
        steps[7] = 150;
        p.after_batch(&batch(&steps));
        // Exactly the period is not an overrun; two steps over it are two (and this batch,
        // 551 µs of its 400, overran as a whole too).
        p.after_batch(&batch(&[100, 101, 100, 250]));
        let s = p.stats();
        assert_eq!(
            (s.overruns, s.batch_overruns, s.long_polls),
            (3, 1, 0),
            "{s:?}"
        );
        assert_eq!(s.max_step_cpu_us, 250);
        assert_eq!(s.max_batch_cpu_us, 100 + 101 + 100 + 250);
        assert_eq!(s.sleeps, 0, "unpaced never sleeps");
    }

    #[test]
    fn a_long_poll_is_counted_apart_and_the_batch_must_still_fit() {
        let mut p = Pacer::new(PERIOD, Duration::from_secs(1), false);
        // A 160 µs poll after a 30 µs step: a long poll, no step overrun; the batch of 4
        // (400 µs) holds 30 * 4 + 160 = 280 µs and fits.
        p.after_batch(&polled(&[(30, 0), (30, 160), (30, 0), (30, 0)]));
        let s = p.stats();
        assert_eq!(
            (s.overruns, s.long_polls, s.batch_overruns),
            (0, 1, 0),
            "{s:?}"
        );
        // Polls that keep the background busy beyond the batch's periods: a batch overrun.
        p.after_batch(&polled(&[(30, 90), (30, 90)]));
        let s = p.stats();
        assert_eq!(
            (s.overruns, s.long_polls, s.batch_overruns),
            (0, 1, 1),
            "{s:?}"
        );
    }

    #[test]
    fn a_batch_adds_up_its_steps_and_polls() {
        let b = polled(&[(10, 0), (20, 5), (30, 0)]);
        assert_eq!(
            (b.steps, b.cpu, b.longest_step, b.overruns, b.long_polls),
            (
                3,
                Duration::from_micros(65),
                Duration::from_micros(30),
                0,
                0
            )
        );
    }

    #[test]
    fn thread_cpu_time_advances_with_work() {
        let t0 = thread_cpu_time().expect("the thread CPU clock");
        let mut x = 0u64;
        for i in 0..2_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(thread_cpu_time().expect("the thread CPU clock") > t0);
    }
}
