//! How far time measured inside a test can be trusted.
//!
//! In the VM (`tools/vcan-run`'s vm path) the CPU is emulated. With the default instruction-
//! counted clock (QEMU `-icount shift=0,sleep=off`), guest time advances 1 ns per executed
//! instruction and jumps over idle time: no host load can stretch the guest's timing (it is
//! still not replayed exactly: where interrupts fall varies from run to run). A duration
//! measured there is an instruction count, a budget check, not the speed of any real CPU.
//! With the real-time clock, guest time follows the host's, and every moment the host does
//! not run the emulator is charged to whatever guest thread was running.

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
}
