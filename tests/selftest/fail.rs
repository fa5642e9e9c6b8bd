//! Runner self-test fixture: one test passes and one fails on purpose, so the runner must
//! report `1 passed, 1 failed` for this executable and exit non-zero. Built only with the
//! `runner-self-test` feature, by `tools/vcan-run --self-test`.

#[test]
fn passes() {
    assert!(std::env::var_os("AMB_BIN_DIR").is_some() || std::env::var_os("PATH").is_some());
}

#[test]
fn fails_on_purpose() {
    assert_eq!(1 + 1, 3, "deliberate failure: the runner must report it");
}
