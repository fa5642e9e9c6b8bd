//! SysTick: the 10 kHz sample interrupt and, under `qemu-system-arm -icount shift=6`, the
//! instruction counter (1.6 ticks per instruction, `firmware_core::report`).
//!
//! SysTick counts down from its reload value to 0, raises the exception and reloads. So within
//! a period, `RELOAD - VAL` is the ticks since the exception was raised, and between two reads
//! `a`, `b` (in that order) `a - b` ticks passed (24-bit counter, modulo its wrap).

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use firmware_core::report::PERIOD_TICKS;

/// The counter's width: 24 bits.
const MASK: u32 = 0x00FF_FFFF;
/// The reload value of the sample interrupt: one period is [`PERIOD_TICKS`] ticks.
pub const RELOAD: u32 = PERIOD_TICKS - 1;

/// The timer's current count (counting down).
#[inline(always)]
pub fn now() -> u32 {
    SYST::get_current()
}

/// Ticks from `earlier` to `later` (two [`now`] reads).
#[inline(always)]
pub fn ticks(earlier: u32, later: u32) -> u32 {
    earlier.wrapping_sub(later) & MASK
}

/// Ticks since the sample interrupt's exception was raised (in its handler).
#[inline(always)]
pub fn since_period_start() -> u32 {
    RELOAD - SYST::get_current()
}

/// Sets SysTick up for the 10 kHz sample interrupt (one exception every [`PERIOD_TICKS`]
/// ticks), its interrupt still off: [`start_sample_interrupt`] starts it.
pub fn configure_sample_interrupt(syst: &mut SYST) {
    syst.disable_interrupt();
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(RELOAD);
    syst.clear_current();
    syst.enable_counter();
}

/// Starts the periods: the count from the top, the interrupt on.
pub fn start_sample_interrupt(syst: &mut SYST) {
    syst.clear_current();
    syst.enable_interrupt();
}

/// Stops the interrupt and lets the counter run free over its whole range, for timing
/// background work alone (the bench phase).
pub fn free_running(syst: &mut SYST) {
    syst.disable_interrupt();
    syst.set_reload(MASK);
    syst.clear_current();
    syst.enable_counter();
    // the first read after enabling can see the wrap: read once before measuring
    let _ = now();
}
