//! Runner self-test fixture: a test that never finishes, so the runner's per-executable
//! timeout must stop it and count a failure. Built only with the `runner-self-test` feature,
//! by `tools/vcan-run --self-test`.

#[test]
fn hangs_on_purpose() {
    loop {
        std::thread::sleep(std::time::Duration::from_secs(3600));
    }
}
