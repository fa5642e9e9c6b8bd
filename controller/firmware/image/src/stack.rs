//! The stack's high-water mark, by painting: fill the free stack with a pattern at boot, find
//! the lowest word that no longer holds it at the end.
//!
//! cortex-m-rt places the stack at the top of RAM (`_stack_start`) growing down to the end of
//! the static data (`_stack_end`). Everything between `_stack_end` and the current stack
//! pointer is free at the start of `main`.

use core::ptr;

const PATTERN: u32 = 0xDEAD_C0DE;
/// Words below the current stack pointer left unpainted (room for `paint`'s own frame).
const MARGIN_WORDS: usize = 64;

// SAFETY: the two symbols are defined by cortex-m-rt's link.x; only their addresses are taken.
#[allow(unsafe_code)]
unsafe extern "C" {
    /// Top of the stack (cortex-m-rt's `link.x`).
    static _stack_start: u32;
    /// Lowest address the stack may reach (cortex-m-rt's `link.x`).
    static _stack_end: u32;
}

fn region() -> (usize, usize) {
    // only the symbols' addresses are used, never their contents
    (
        ptr::addr_of!(_stack_end) as usize,
        ptr::addr_of!(_stack_start) as usize,
    )
}

/// Paints the free stack; call first thing in `main`.
pub fn paint() {
    let (bottom, _) = region();
    let sp = cortex_m::register::msp::read() as usize;
    let mut a = bottom;
    while a + 4 * MARGIN_WORDS < sp {
        // SAFETY: [bottom, sp - margin) is RAM that cortex-m-rt reserves for the stack and that
        // nothing uses yet (it is below the live frames); volatile so the writes are not elided.
        #[allow(unsafe_code)]
        unsafe {
            ptr::write_volatile(a as *mut u32, PATTERN)
        };
        a += 4;
    }
}

/// The deepest the stack has been since [`paint`], bytes below its top.
pub fn high_water_bytes() -> usize {
    let (bottom, top) = region();
    let mut a = bottom;
    // SAFETY: reads of the same reserved stack RAM, word-aligned (cortex-m-rt asserts it).
    #[allow(unsafe_code)]
    while a < top && unsafe { ptr::read_volatile(a as *const u32) } == PATTERN {
        a += 4;
    }
    top - a
}

/// The stack region's size, bytes.
pub fn size_bytes() -> usize {
    let (bottom, top) = region();
    top - bottom
}
