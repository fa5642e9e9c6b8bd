//! The report lines (`firmware_core::report`), over semihosting.

use core::fmt::Write as _;

use cortex_m_semihosting::hio;
use firmware_core::report::{Item, PREFIX, Stats};

/// Prints one report line: `@fw ` and the arguments, formatted as `format!` would.
#[macro_export]
macro_rules! report {
    ($($arg:tt)*) => {
        $crate::out::write_line(format_args!($($arg)*))
    };
}

/// Formats one line into a buffer, then writes it with one semihosting call (a call per
/// formatted piece would cost the emulator a trap each).
pub fn write_line(args: core::fmt::Arguments<'_>) {
    let mut buf: heapless::String<512> = heapless::String::new();
    let _ = write!(buf, "{PREFIX} {args}");
    let _ = buf.push('\n');
    if let Ok(mut out) = hio::hstdout() {
        let _ = out.write_all(buf.as_bytes());
    }
}

/// The verdicts so far; any failure makes the image exit non-zero.
#[derive(Debug, Default)]
pub struct Verdicts {
    failed: u32,
}

impl Verdicts {
    /// Prints `@fw check NAME ok|FAIL DETAIL` and counts a failure.
    pub fn check(&mut self, name: &str, ok: bool, detail: core::fmt::Arguments<'_>) {
        if !ok {
            self.failed += 1;
        }
        crate::report!("check {name} {} {detail}", if ok { "ok" } else { "FAIL" });
    }

    /// No check failed.
    pub fn all_ok(&self) -> bool {
        self.failed == 0
    }
}

/// Prints one item's ticks.
pub fn stat(item: Item, s: &Stats) {
    crate::report!(
        "stat {} count={} sum={} max={}",
        item.name(),
        s.count,
        s.sum,
        s.max
    );
}

/// Prints a named figure.
pub fn value(name: &str, v: f32) {
    crate::report!("value {name} {v:?}");
}
