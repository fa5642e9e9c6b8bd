//! How far time measured inside a test can be trusted.
//!
//! In the VM (`tools/vcan-run`'s vm path) the CPU is emulated. With the default instruction-
//! counted clock (QEMU `-icount`), guest time advances 1 ns per executed instruction and skips
//! idle time: the guest is a deterministic 1-GIPS machine whose timing no host load can
//! stretch. With the real-time clock, guest time follows the host's, and every moment the host
//! does not run the emulator is charged to whatever guest thread was running.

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
    pub fn detect() -> Self {
        match std::env::var("AMB_VM_CLOCK").as_deref() {
            Ok("icount") => Self::InstructionCounted,
            Ok("realtime") => Self::EmulatedRealtime,
            _ if std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|c| c.contains("QEMU")) => {
                Self::EmulatedRealtime
            }
            _ => Self::Native,
        }
    }

    /// Whether a thread's measured CPU time is its own work only, so that loop-timing limits
    /// (overruns, lateness) can be asserted.
    pub fn times_work_faithfully(self) -> bool {
        self != Self::EmulatedRealtime
    }
}
