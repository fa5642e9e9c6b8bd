//! The generated section of `docs/performance.md`: the image's instruction counts, memory and
//! verdicts, between two marker lines. Instruction counts under `-icount` are deterministic,
//! so the section is compared exactly with a fresh run (`tests/image.rs`).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, ensure};
use firmware_core::report::Item;

use crate::image::Run;

/// The page, from the repository's root.
pub const DOC_PATH: &str = "docs/performance.md";
/// The line before the generated section.
pub const BEGIN: &str =
    "<!-- firmware-check:begin (generated: cargo run -p firmware-check -- run --write-doc) -->";
/// The line after it.
pub const END: &str = "<!-- firmware-check:end -->";
/// Cycles per control period of the paper's DSP: 150 MHz at 10 kHz.
pub const BUDGET_CYCLES: f64 = 15_000.0;
/// The share of the budget the interrupt's worst case must stay under.
pub const BUDGET_SHARE_LIMIT: f64 = 0.20;

fn context(item: Item) -> &'static str {
    match item {
        Item::StepPid | Item::StepDob | Item::StepCdob | Item::StepInstall => "interrupt",
        Item::Interrupt | Item::InterruptEntry => "interrupt",
        Item::PollIdle
        | Item::PollRequest
        | Item::PollMalformed
        | Item::PollPrepare
        | Item::PollGuardStage
        | Item::Prepare
        | Item::MacVerify => "background",
        Item::Plant => "emulated hardware",
        Item::TimerOverhead => "measurement",
    }
}

fn what(item: Item) -> &'static str {
    match item {
        Item::StepPid => "`Realtime::step`, PID, levitating",
        Item::StepDob => "`Realtime::step`, DOB, levitating",
        Item::StepCdob => "`Realtime::step`, CDOB, levitating",
        Item::StepInstall => "`Realtime::step` taking a new tuning at the period boundary",
        Item::Interrupt => "the whole sample interrupt, every period of the run",
        Item::InterruptEntry => "its entry (timer wrap to the first instruction timed)",
        Item::PollIdle => "`Node::poll`, nothing received",
        Item::PollRequest => "`Node::poll` serving one `Get`",
        Item::PollMalformed => "`Node::poll` reading 16 malformed frames",
        Item::PollPrepare => {
            "`Node::poll` serving a `Set` of `tau_b` once the guard passed it (validate, build, queue)"
        }
        Item::PollGuardStage => {
            "`Node::poll` running one stage of the stability guard (one plant's loop poles, or eq. 17's peak)"
        }
        Item::Prepare => "`Tuning::new` for a new `tau_b` alone (f64, `tan` prewarps)",
        Item::MacVerify => "one request MAC verified (`proto::auth`, AES-128-CMAC in software)",
        Item::Plant => "the virtual rotor's period (not part of the interrupt's figure)",
        Item::TimerOverhead => "two timer reads (taken off every interval)",
    }
}

/// The section's lines, markers included.
pub fn section(run: &Run) -> Result<String> {
    let r = &run.report;
    let mut s = String::new();
    writeln!(s, "{BEGIN}")?;
    writeln!(
        s,
        "| item | context | measured | mean (instructions) | max (instructions) | max / 15,000 |"
    )?;
    writeln!(s, "| --- | --- | --- | --- | --- | --- |")?;
    for item in Item::ALL {
        let i = r
            .instructions(item)
            .with_context(|| format!("the report has no {}", item.name()))?;
        writeln!(
            s,
            "| {} | {} | {} | {:.1} | {:.1} | {:.2} % |",
            what(item),
            context(item),
            i.count,
            i.mean,
            i.max,
            100.0 * i.max / BUDGET_CYCLES
        )?;
    }
    let isr = r
        .instructions(Item::Interrupt)
        .context("no interrupt figure")?;
    let stack = r.values.get("stack_bytes").context("no stack figure")?;
    writeln!(s)?;
    writeln!(
        s,
        "- **Interrupt worst case:** {:.0} instructions, {:.1} % of the 15,000-cycle period (limit {:.0} %, checked by the image).",
        isr.max,
        100.0 * isr.max / BUDGET_CYCLES,
        100.0 * BUDGET_SHARE_LIMIT
    )?;
    writeln!(
        s,
        "- **Memory (static, from the ELF):** flash {} bytes ({:.1} KiB), RAM {} bytes ({:.1} KiB); stack high-water mark {} bytes (painted).",
        run.sizes.flash,
        run.sizes.flash as f64 / 1024.0,
        run.sizes.ram,
        run.sizes.ram as f64 / 1024.0,
        stack
    )?;
    for c in &r.checks {
        if c.name.starts_with("rejection") || c.name.starts_with("pid_amplitude") {
            writeln!(
                s,
                "- `{}`: {} ({})",
                c.name,
                if c.ok { "ok" } else { "FAIL" },
                c.detail
            )?;
        }
    }
    writeln!(s, "{END}")?;
    Ok(s)
}

/// `doc` with its generated section replaced by `section`.
pub fn replace(doc: &str, section: &str) -> Result<String> {
    let b = doc
        .find(BEGIN)
        .with_context(|| format!("{DOC_PATH} has no line {BEGIN}"))?;
    let e = doc[b..]
        .find(END)
        .map(|e| b + e + END.len())
        .with_context(|| format!("{DOC_PATH} has no line {END} after the begin marker"))?;
    let e = if doc[e..].starts_with('\n') { e + 1 } else { e };
    Ok(format!("{}{}{}", &doc[..b], section, &doc[e..]))
}

/// Rewrites the section in the page at `path`.
pub fn write(path: &Path, run: &Run) -> Result<()> {
    ensure!(
        run.status_ok,
        "the image failed: not documenting its figures"
    );
    let doc =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let new = replace(&doc, &section(run)?)?;
    std::fs::write(path, new).with_context(|| format!("writing {}", path.display()))
}
