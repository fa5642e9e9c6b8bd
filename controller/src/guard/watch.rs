//! The watch after a commit: vibration (peak-to-peak of `z` and the number of saturated
//! commands) over fixed windows of [`WINDOW_STEPS`] steps, from the reports the node already
//! reads, against the level of the last [`BASELINE_WINDOWS`] windows before the change.
//!
//! A window whose peak-to-peak or saturated count exceeds `ratio` times the level before (each
//! level at least its floor, so a quiet rotor's ADC noise is no alarm), or a controller fault
//! that rises, trips the watch; the node then restores the previous set. O(1) per report.

use heapless::Deque;

use crate::link::Report;

/// Steps per window (10 ms at 10 kHz): short enough that an unstable mode growing by 2x per
/// window is caught a few windows after it starts, long enough to span a 100 Hz period.
pub const WINDOW_STEPS: u32 = 100;
/// Windows the level before a change is taken over (the worst of them), 0.1 s.
pub const BASELINE_WINDOWS: usize = 10;
/// Smallest level of peak-to-peak a window is compared with, m (about 11 ADC codes).
pub const PP_FLOOR_M: f32 = 2e-6;
/// Smallest level of saturated samples per window a window is compared with.
pub const SAT_FLOOR: u32 = 5;

/// One window's vibration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WindowStats {
    /// Peak-to-peak of `z`, m.
    pub pp_m: f32,
    /// Steps whose command sat at the limit.
    pub saturated: u32,
}

/// Why a watch tripped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trip {
    /// A window's vibration over the level before: the larger of the two ratios.
    Vibration(f32),
    /// Fault bits that rose.
    Fault(u16),
}

/// Rolling windows (always running) and the watch of one commit.
#[derive(Debug, Default)]
pub struct Watch {
    steps: u32,
    z_min: f32,
    z_max: f32,
    saturated: u32,
    recent: Deque<WindowStats, BASELINE_WINDOWS>,
    armed: Option<Armed>,
}

#[derive(Debug, Clone, Copy)]
struct Armed {
    baseline: WindowStats,
    ratio: f32,
    until_us: u64,
    worst: f32,
    faults_before: u16,
}

impl Watch {
    /// Feeds one step's report; `limit_v` is the command limit, V. Returns a trip while armed.
    pub fn on_report(&mut self, report: &Report, limit_v: f32) -> Option<Trip> {
        let s = &report.sample;
        if self.steps == 0 {
            (self.z_min, self.z_max, self.saturated) = (s.z, s.z, 0);
        }
        self.z_min = self.z_min.min(s.z);
        self.z_max = self.z_max.max(s.z);
        if s.u.abs() >= limit_v * 0.999 {
            self.saturated += 1;
        }
        self.steps += 1;
        let faults = report.faults().bits() | report.faults_since.bits();
        if let Some(a) = &self.armed
            && faults & !a.faults_before != 0
        {
            return Some(Trip::Fault(faults & !a.faults_before));
        }
        if self.steps < WINDOW_STEPS {
            return None;
        }
        let w = WindowStats {
            pp_m: self.z_max - self.z_min,
            saturated: self.saturated,
        };
        self.steps = 0;
        if self.recent.is_full() {
            self.recent.pop_front();
        }
        let _ = self.recent.push_back(w);
        let a = self.armed.as_mut()?;
        let pp = w.pp_m / a.baseline.pp_m.max(PP_FLOOR_M);
        let sat = w.saturated as f32 / a.baseline.saturated.max(SAT_FLOOR) as f32;
        let r = pp.max(sat);
        a.worst = a.worst.max(r);
        (r > a.ratio).then_some(Trip::Vibration(r))
    }

    /// The level before now: the worst of the recent windows.
    pub fn level(&self) -> WindowStats {
        self.recent
            .iter()
            .fold(WindowStats::default(), |acc, w| WindowStats {
                pp_m: acc.pp_m.max(w.pp_m),
                saturated: acc.saturated.max(w.saturated),
            })
    }

    /// Arms the watch until `until_us` against the level now; `faults_now` are the faults
    /// already active (only a rise trips).
    pub fn arm(&mut self, ratio: f32, until_us: u64, faults_now: u16) {
        self.armed = Some(Armed {
            baseline: self.level(),
            ratio,
            until_us,
            worst: 0.0,
            faults_before: faults_now,
        });
    }

    /// Whether a watch runs.
    pub fn armed(&self) -> bool {
        self.armed.is_some()
    }

    /// Whether the armed window has passed at `now_us`.
    pub fn expired(&self, now_us: u64) -> bool {
        self.armed.is_some_and(|a| now_us >= a.until_us)
    }

    /// Ends the watch; the worst window's ratio to the level before.
    pub fn disarm(&mut self) -> f32 {
        self.armed.take().map_or(0.0, |a| a.worst)
    }
}
