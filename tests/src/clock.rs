//! How far time measured inside a test can be trusted.
//!
//! In the VM (`tools/vcan-run`'s vm path) the CPU is emulated. With the default instruction-
//! counted clock (QEMU `-icount shift=0,sleep=off`), guest time advances 1 ns per executed
//! instruction and jumps over idle time: no host load can stretch the guest's timing (it is
//! still not replayed exactly: where interrupts fall varies from run to run). A duration
//! measured there is an instruction count, a budget check, not the speed of any real CPU.
//! With the real-time clock, guest time follows the host's, and every moment the host does
//! not run the emulator is charged to whatever guest thread was running.
//!
//! A test asks [`TestClock::asserts_work`] or [`TestClock::asserts_schedule`] before a timing
//! assertion. Where the clock cannot support it, the check is skipped *visibly*: a line
//! [`SKIP_MARKER`]` <what> (<clock> clock)` goes to standard output, past libtest's capture.
//! `tools/vcan-run` counts these lines into its closing line (`..., K timing checks skipped`)
//! and fails the run when one appears in the VM on its instruction-counted clock, where every
//! timing check must run: a clock detection that went wrong cannot switch them off unseen.

use std::io::Write;

/// The start of the line a skipped timing check prints (what `tools/vcan-run` counts).
pub const SKIP_MARKER: &str = "@@vcan-timing skipped:";

/// The kind of clock the tests run under.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TestClock {
    /// Real hardware (the host path, no emulator).
    Native,
    /// An emulated CPU whose clock counts instructions (`AMB_VM_CLOCK=icount`).
    InstructionCounted,
    /// An emulated CPU on the host's clock: durations include host stalls.
    EmulatedRealtime,
}

impl TestClock {
    /// The clock of this environment: `AMB_VM_CLOCK` (set in the VM by `tools/vm-init`), else
    /// an emulated CPU named in `/proc/cpuinfo`, else native.
    ///
    /// # Panics
    /// On a value of `AMB_VM_CLOCK` other than `icount` and `realtime`.
    pub fn detect() -> Self {
        match std::env::var("AMB_VM_CLOCK").as_deref() {
            Ok("icount") => Self::InstructionCounted,
            Ok("realtime") => Self::EmulatedRealtime,
            Ok(other) if !other.is_empty() => {
                panic!("AMB_VM_CLOCK is `{other}`, not icount or realtime")
            }
            _ if std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|c| c.contains("QEMU")) => {
                Self::EmulatedRealtime
            }
            _ => Self::Native,
        }
    }

    /// Whether a thread's measured CPU time is its own work only, so that a limit on the
    /// loop's work per period (overruns) can be asserted.
    pub fn times_work_faithfully(self) -> bool {
        self != Self::EmulatedRealtime
    }

    /// Whether nothing outside the test's own processes can delay a thread, so that a limit
    /// on lateness against the schedule can be asserted: only in the instruction-counted VM
    /// (a native machine may be busy with other work).
    pub fn schedule_is_isolated(self) -> bool {
        self == Self::InstructionCounted
    }

    /// Whether to assert the timing check `what`, a limit on the loop's work (CPU time per
    /// period): true where [`TestClock::times_work_faithfully`]; otherwise the skip is
    /// reported (see the module docs) and false returned.
    pub fn asserts_work(self, what: &str) -> bool {
        self.runs(self.times_work_faithfully(), what)
    }

    /// Whether to assert the timing check `what`, a limit on lateness against the wall-clock
    /// schedule: true where [`TestClock::schedule_is_isolated`]; otherwise the skip is
    /// reported (see the module docs) and false returned.
    pub fn asserts_schedule(self, what: &str) -> bool {
        self.runs(self.schedule_is_isolated(), what)
    }

    fn runs(self, trusted: bool, what: &str) -> bool {
        if !trusted {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{SKIP_MARKER} {what} ({self:?} clock)");
            let _ = out.flush();
        }
        trusted
    }
}
