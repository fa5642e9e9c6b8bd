//! The 10 kHz sample interrupt (SysTick) and the virtual hardware around it.
//!
//! Per period the interrupt does what the pump's DSP does: read the two ADC results, run
//! [`Realtime::step`] (it takes the changes the background queued at this boundary, steps the
//! controller and enqueues the step's report, from which the background makes telemetry), and
//! write the command to the amplifier. Nothing in it waits: the queues are wait-free, the
//! handler takes no lock after its first period. Then, after its own timing has been taken, it
//! plays the hardware: the virtual rotor moves over the period under the held command and the
//! disturbance, and the ADCs sample the result for the next period.
//!
//! **Ownership.** `main` builds a [`Loop`] (SysTick in it), leaves it in [`HANDOFF`] and pends
//! the exception once; that first run takes it into the handler's own `static mut`
//! (cortex-m-rt makes that a plain `&mut` inside the handler), starts the periods and returns,
//! and the handler owns the loop from then on. When the background raises
//! [`STOP`], the handler puts it back into [`RETURNED`] and does nothing more.

use core::cell::RefCell;
use core::sync::atomic::{AtomicBool, AtomicU8, AtomicU32, Ordering};

use controller::link::Realtime;
use controller::{BearingState, Measurement, Mode, Params};
use cortex_m::peripheral::SYST;
use critical_section::Mutex;
use firmware_core::generated::DISTURBANCE_V;
use firmware_core::lockin::{LockIn, SineTable};
use firmware_core::plant::Rotor;
use firmware_core::report::Stats;

use crate::timer;

/// Periods of the sample interrupt since it started (written by the interrupt only).
pub static PERIODS: AtomicU32 = AtomicU32::new(0);
/// Background -> interrupt: switch the 50 Hz disturbance on (from the next period).
pub static DISTURBANCE_ON: AtomicBool = AtomicBool::new(false);
/// Background -> interrupt: the lock-in window to fill, 0 for none (see [`Window`]).
pub static WINDOW: AtomicU8 = AtomicU8::new(0);
/// Background -> interrupt: hand the loop back and stop.
pub static STOP: AtomicBool = AtomicBool::new(false);
/// Interrupt -> background: the loop is in [`RETURNED`] (so the background waits without
/// taking a critical section over and over).
pub static STOPPED: AtomicBool = AtomicBool::new(false);

/// The loop, from `main` to the first interrupt.
pub static HANDOFF: Mutex<RefCell<Option<Loop>>> = Mutex::new(RefCell::new(None));
/// The loop, from the interrupt back to `main` after [`STOP`].
pub static RETURNED: Mutex<RefCell<Option<Loop>>> = Mutex::new(RefCell::new(None));

/// Samples each lock-in window takes: 1 s, 50 periods of the disturbance.
pub const WINDOW_SAMPLES: u32 = 10_000;

/// A lock-in window: the displacement's 50 Hz amplitude under one law.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Window {
    /// Under PID.
    Pid = 1,
    /// Under DOB.
    Dob = 2,
    /// Under CDOB.
    Cdob = 3,
}

/// Timer ticks of the interrupt's parts, collected by the interrupt.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoopStats {
    /// `Realtime::step` while levitating, by the law in force (PID, DOB, CDOB).
    pub step: [Stats; 3],
    /// `Realtime::step` in periods where it installed a new tuning.
    pub step_install: Stats,
    /// The whole interrupt, every period.
    pub interrupt: Stats,
    /// The interrupt's entry.
    pub entry: Stats,
    /// The virtual rotor's period.
    pub plant: Stats,
    /// Periods whose interrupt was still running when the next period began (the timer
    /// wrapped during it): its figure would then be taken modulo a period, so any overrun
    /// fails the budget check instead.
    pub overruns: u32,
}

/// Everything the sample interrupt owns.
pub struct Loop {
    /// SysTick, owned by the interrupt while it runs (to read its wrap flag).
    pub syst: SYST,
    /// The controller's interrupt half.
    pub rt: Realtime<'static>,
    /// The virtual rotor.
    pub rotor: Rotor,
    /// The ADC results of the last conversion.
    pub adc: Measurement,
    /// The amplifier reference register.
    pub amplifier_v: f32,
    sine: SineTable,
    period: u32,
    disturbance_from: Option<u32>,
    /// The lock-ins of the [`Window`]s, in their order.
    pub lockin: [LockIn; 3],
    /// Touchdowns while levitating (the virtual rotor hit the protective bearing).
    pub touchdowns_levitating: u32,
    /// The controller's parameters after the last step (a change means a tuning came in).
    params_in_force: Params,
    /// Timing.
    pub stats: LoopStats,
}

impl Loop {
    /// The loop around `rt`, the rotor resting on its bearing.
    pub fn new(syst: SYST, rt: Realtime<'static>, rotor: Rotor) -> Self {
        Self {
            syst,
            params_in_force: *rt.controller().params(),
            adc: rotor.measurement(),
            rt,
            rotor,
            amplifier_v: 0.0,
            sine: SineTable::new(),
            period: 0,
            disturbance_from: None,
            lockin: [LockIn::default(); 3],
            touchdowns_levitating: 0,
            stats: LoopStats::default(),
        }
    }

    /// One period. `entry`: the ticks from the exception to the handler's first timer read.
    pub fn period(&mut self, entry: u32) {
        // clears the timer's wrap flag, which the wrap that raised this exception set
        let _ = self.syst.has_wrapped();
        // -- the interrupt's work: measurement, step (with changes and report), command
        let m = self.adc;
        let t0 = timer::now();
        let cmd = self.rt.step(m);
        let t1 = timer::now();
        self.amplifier_v = cmd.u_volts;
        let end = timer::since_period_start();
        let overran = self.syst.has_wrapped();

        // -- bookkeeping, outside the timed part
        self.stats.entry.add(entry);
        self.stats.interrupt.add(end);
        self.stats.overruns += u32::from(overran);
        let step = timer::ticks(t0, t1);
        let ctl = self.rt.controller();
        let installed = *ctl.params() != self.params_in_force;
        self.params_in_force = *ctl.params();
        let levitating = ctl.bearing_state() == BearingState::Levitating;
        if installed {
            self.stats.step_install.add(step);
        } else if levitating {
            let law = match ctl.active_mode() {
                Mode::Pid => 0,
                Mode::Dob => 1,
                Mode::Cdob => 2,
            };
            self.stats.step[law].add(step);
        }

        // -- the emulated hardware: the rotor moves over the period, the ADCs convert
        let p0 = timer::now();
        if self.disturbance_from.is_none() && DISTURBANCE_ON.load(Ordering::Relaxed) {
            self.disturbance_from = Some(self.period);
        }
        let phase = self.disturbance_from.map(|s| self.period - s);
        let d = phase.map_or(0.0, |k| DISTURBANCE_V * self.sine.sin(k));
        let window = WINDOW.load(Ordering::Relaxed);
        if let (Some(k), 1..=3) = (phase, window) {
            let l = &mut self.lockin[usize::from(window - 1)];
            if l.samples() < WINDOW_SAMPLES {
                l.add(&self.sine, k, self.rotor.z());
            }
        }
        let touched = self.rotor.touchdowns();
        self.rotor.advance(self.amplifier_v, d);
        if levitating && self.rotor.touchdowns() != touched {
            self.touchdowns_levitating += 1;
        }
        self.adc = self.rotor.measurement();
        self.stats.plant.add(timer::ticks(p0, timer::now()));

        self.period = self.period.wrapping_add(1);
        PERIODS.store(self.period, Ordering::Release);
    }
}

/// The sample interrupt.
#[cortex_m_rt::exception]
fn SysTick() {
    static mut LOOP: Option<Loop> = None;
    let entry = timer::since_period_start();
    if LOOP.is_none() {
        // once, pended by main: take the loop (the only lock this handler ever takes) and
        // start the periods, so the first one is timed like every other
        *LOOP = critical_section::with(|cs| HANDOFF.borrow_ref_mut(cs).take());
        if let Some(l) = LOOP.as_mut() {
            timer::start_sample_interrupt(&mut l.syst);
        }
        return;
    }
    let Some(l) = LOOP.as_mut() else {
        return;
    };
    l.period(entry);
    if STOP.load(Ordering::Acquire) {
        let l = LOOP.take();
        critical_section::with(|cs| *RETURNED.borrow_ref_mut(cs) = l);
        STOPPED.store(true, Ordering::Release);
    }
}
