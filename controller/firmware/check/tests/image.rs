//! The Cortex-M4F image in `qemu-system-arm`: its own checks, the determinism against the
//! host, its figures against `docs/performance.md`. One build and run for all the tests.

use std::sync::OnceLock;

use firmware_check::image::{self, Run};
use firmware_check::{doc, repo_root};
use firmware_core::replay;
use firmware_core::report::Item;

fn run() -> &'static Run {
    static RUN: OnceLock<Result<Run, String>> = OnceLock::new();
    match RUN.get_or_init(|| image::build_and_run().map_err(|e| format!("{e:#}"))) {
        Ok(r) => r,
        Err(e) => panic!("the image did not run: {e}"),
    }
}

/// The checks the image must print (a check that disappears fails here).
const REQUIRED_CHECKS: [&str; 20] = [
    "replay",
    "info",
    "get_g_ob",
    "set_mode_pid",
    "landed_until_enabled",
    "enable",
    "liftoff",
    "malformed_answers",
    "malformed_counted",
    "malformed_changed_nothing",
    "set_mode_dob",
    "set_g_ob",
    "set_mode_cdob",
    "pid_amplitude",
    "rejection_dob",
    "rejection_cdob",
    "set_tau_b",
    "no_faults",
    "no_touchdown_levitating",
    "interrupt_budget",
];

#[test]
fn the_image_levitates_switches_to_cdob_and_rejects_50_hz_as_the_simulator_says() {
    let r = run();
    assert_eq!(r.report.panic, None, "the image panicked");
    let failed: Vec<_> = r.report.checks.iter().filter(|c| !c.ok).collect();
    assert!(failed.is_empty(), "checks failed in the image: {failed:#?}");
    for name in REQUIRED_CHECKS {
        assert!(
            r.report.checks.iter().any(|c| c.name == name),
            "the image printed no check {name}"
        );
    }
    assert!(r.report.end_ok, "the image's report did not end with ok");
    assert!(r.status_ok, "qemu exited with {:?}", r.status);
}

/// Bit patterns of f32s of one sign map monotonically to integers: their distance in ULPs.
fn ulps(a: u32, b: u32) -> u64 {
    let key = |x: u32| -> i64 {
        if x & 0x8000_0000 != 0 {
            -i64::from(x & 0x7FFF_FFFF)
        } else {
            i64::from(x)
        }
    };
    key(a).abs_diff(key(b))
}

/// The tolerance: none. Both sides run the same Rust source through IEEE-754 binary32
/// arithmetic in the same order: Rust never contracts `a * b + c` into a fused multiply-add
/// (the Cortex-M4F's `vfma` appears only for an explicit `mul_add`), the step uses no function
/// that could round differently (only `fabsf` and `fmaxf`, which are exact),
/// and the coefficients come from the same `libm` crate's f64 code on both (not the host's C
/// library). So any difference is a real one: a changed coefficient, an operation reordered,
/// a function that takes another path on one target.
const TOLERANCE_ULPS: u64 = 0;

#[test]
fn the_image_computes_bit_for_bit_what_the_host_computes() {
    let r = run();
    let mut host = Vec::with_capacity(replay::steps());
    replay::replay(|_, o| host.push((o.u.to_bits(), o.d_hat.to_bits()))).unwrap();
    assert_eq!(
        r.report.trace.len(),
        host.len(),
        "the image replayed {} of {} steps",
        r.report.trace.len(),
        host.len()
    );
    let mut worst = (0, 0u64);
    let mut first_diff = None;
    for (k, (t, h)) in r.report.trace.iter().zip(&host).enumerate() {
        let d = ulps(t.0, h.0).max(ulps(t.1, h.1));
        if d > worst.1 {
            worst = (k, d);
        }
        if d > TOLERANCE_ULPS && first_diff.is_none() {
            first_diff = Some((k, *t, *h));
        }
    }
    assert!(
        first_diff.is_none(),
        "target and host differ by up to {} ULP (step {}); first at step, (u, d_hat) bits \
         target vs host: {first_diff:x?}",
        worst.1,
        worst.0
    );
    // the trace is no trivial input: the command moves, the observers estimate something
    let distinct: std::collections::BTreeSet<_> = host.iter().map(|h| h.0).collect();
    assert!(
        distinct.len() > host.len() / 2,
        "{} distinct commands",
        distinct.len()
    );
}

#[test]
fn the_interrupts_worst_case_stays_under_a_fifth_of_the_15000_cycle_period() {
    let r = run();
    let isr = r.report.instructions(Item::Interrupt).unwrap();
    assert!(isr.count >= 30_000, "{} periods measured", isr.count);
    assert!(
        isr.max < doc::BUDGET_SHARE_LIMIT * doc::BUDGET_CYCLES,
        "worst interrupt {:.0} instructions",
        isr.max
    );
    for item in [Item::StepPid, Item::StepDob, Item::StepCdob] {
        let s = r.report.instructions(item).unwrap();
        assert!(s.count >= 10_000, "{}: {} periods", item.name(), s.count);
    }
    // a coefficient build in the background costs more than the whole budget: it must not
    // run in the interrupt, and the interrupt's figure shows it does not
    let prepare = r.report.instructions(Item::PollPrepare).unwrap();
    assert!(
        prepare.max > isr.max,
        "prepare {prepare:?}, interrupt {isr:?}"
    );
}

#[test]
fn docs_performance_md_holds_the_figures_of_a_fresh_run() {
    let r = run();
    let path = repo_root().join(doc::DOC_PATH);
    let page = std::fs::read_to_string(&path).unwrap();
    let fresh = doc::replace(&page, &doc::section(r).unwrap()).unwrap();
    assert!(
        fresh == page,
        "{} differs from this run of the image (instruction counts under -icount are \
         deterministic: the code or the toolchain changed them): run \
         `cargo run -p firmware-check -- run --write-doc` and commit the page",
        doc::DOC_PATH
    );
}
