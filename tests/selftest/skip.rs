//! Runner self-test fixture: a passing test that skips one timing check, as a test does when
//! its clock cannot support the assertion (here the clock is named, not detected, so the
//! fixture skips wherever it runs). The runner must count it in its closing line and, in the VM
//! on the instruction-counted clock, fail the run. Built only with the `runner-self-test`
//! feature, by `tools/vcan-run --self-test`.

use vcan_tests::TestClock;

#[test]
fn skips_a_timing_check() {
    let asserted = TestClock::EmulatedRealtime
        .asserts_work("self-test: a timing check the clock cannot support");
    assert!(
        !asserted,
        "a host-clock emulator cannot time the loop's work"
    );
}
