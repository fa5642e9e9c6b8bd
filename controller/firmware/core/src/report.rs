//! What the image measures and the lines it prints, one vocabulary for the image (which
//! prints) and `firmware-check` (which parses and turns them into `docs/performance.md`).
//!
//! Every line starts with [`PREFIX`]; fields are separated by single spaces:
//! - `@fw stat ITEM count=N sum=TICKS max=TICKS`: SysTick ticks of one measured [`Item`];
//! - `@fw value NAME VALUE`: a figure (f32, `{:?}`);
//! - `@fw check NAME ok|FAIL DETAIL...`: a verdict; any `FAIL` makes the image exit non-zero;
//! - `@fw trace K U D`: replay step `K`'s command and `d_hat` as f32 bit patterns (hex);
//! - `@fw end ok|FAIL`: the last line.

/// The start of every report line.
pub const PREFIX: &str = "@fw";

/// A measured piece of work.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Item {
    /// Two back-to-back reads of the timer: subtracted from every other item.
    TimerOverhead,
    /// `Realtime::step` in PID (levitating).
    StepPid,
    /// `Realtime::step` in DOB (levitating).
    StepDob,
    /// `Realtime::step` in CDOB (levitating).
    StepCdob,
    /// The sample interrupt from its exception's first instruction to the command and the
    /// telemetry enqueued, every period of the run (lift-off, mode switches and installs too).
    Interrupt,
    /// The interrupt's entry: from the timer's wrap (the exception) to its first read.
    InterruptEntry,
    /// `Realtime::step` at the period boundary after a poll queued a new tuning: the copy of
    /// the coefficients into the loop, then the step (the interrupt's own worst case).
    StepInstall,
    /// One background poll of the node with nothing received.
    PollIdle,
    /// One poll serving one `Get`.
    PollRequest,
    /// One poll reading 16 malformed frames and answering them.
    PollMalformed,
    /// One poll serving a `Set` of `tau_b`: validation and a new observer set built (f64,
    /// `tan` prewarps) in the background, queued for the interrupt.
    PollPrepare,
    /// One poll running one stage of the stability guard (`controller::guard::Check::step`:
    /// one plant's exact ZOH sampling, loop polynomial and roots, or eq. 17's peak; f64).
    PollGuardStage,
    /// `Tuning::new` alone for new observer time constants (validation, every coefficient
    /// built in f64 with `tan` prewarps): the background's "prepare".
    Prepare,
    /// One verification of a request's AES-128-CMAC trailer (`proto::auth`, the security
    /// issue's authenticated writes; the node does not demand it yet).
    MacVerify,
    /// The virtual rotor's period (the emulated hardware, not counted in the interrupt).
    Plant,
}

impl Item {
    /// Every item, in the order of the documented table.
    pub const ALL: [Item; 15] = [
        Item::StepPid,
        Item::StepDob,
        Item::StepCdob,
        Item::StepInstall,
        Item::Interrupt,
        Item::InterruptEntry,
        Item::PollIdle,
        Item::PollRequest,
        Item::PollMalformed,
        Item::PollPrepare,
        Item::PollGuardStage,
        Item::Prepare,
        Item::MacVerify,
        Item::Plant,
        Item::TimerOverhead,
    ];

    /// Its name in the report lines.
    pub const fn name(self) -> &'static str {
        match self {
            Item::TimerOverhead => "timer_overhead",
            Item::StepPid => "step_pid",
            Item::StepDob => "step_dob",
            Item::StepCdob => "step_cdob",
            Item::StepInstall => "step_install",
            Item::Interrupt => "interrupt",
            Item::InterruptEntry => "interrupt_entry",
            Item::PollIdle => "poll_idle",
            Item::PollRequest => "poll_request",
            Item::PollMalformed => "poll_malformed",
            Item::PollPrepare => "poll_prepare",
            Item::PollGuardStage => "poll_guard_stage",
            Item::Prepare => "prepare",
            Item::MacVerify => "mac_verify",
            Item::Plant => "plant",
        }
    }

    /// Measured between two timer reads (whose own instructions are then taken off), not
    /// from the period's start (the exception) or as the reads themselves.
    pub const fn is_interval(self) -> bool {
        !matches!(
            self,
            Item::Interrupt | Item::InterruptEntry | Item::TimerOverhead
        )
    }

    /// The item of a report name.
    pub fn from_name(name: &str) -> Option<Item> {
        Item::ALL.into_iter().find(|i| i.name() == name)
    }
}

/// Count, sum and maximum of one item's timer ticks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Measurements.
    pub count: u32,
    /// Sum of the ticks.
    pub sum: u64,
    /// Largest.
    pub max: u32,
}

impl Stats {
    /// No measurement yet.
    pub const fn new() -> Self {
        Self {
            count: 0,
            sum: 0,
            max: 0,
        }
    }

    /// Adds one measurement.
    pub fn add(&mut self, ticks: u32) {
        self.count += 1;
        self.sum += u64::from(ticks);
        self.max = self.max.max(ticks);
    }
}

/// SysTick ticks per executed instruction under `qemu-system-arm -icount shift=6`: every
/// instruction advances virtual time by 2^6 = 64 ns and SysTick counts the MPS2 board's
/// 25 MHz core clock (40 ns), so 64 / 40 = 1.6.
pub const TICKS_PER_INSTRUCTION: f64 = 1.6;

/// The period of the image's sample interrupt in SysTick ticks: 15,000 instructions, the
/// budget of the paper's 150 MHz DSP at 10 kHz if every instruction took one cycle. The node's
/// clock counts periods as 100 µs each.
pub const PERIOD_TICKS: u32 = 24_000;
