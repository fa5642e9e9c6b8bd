//! Runner self-test fixture: a test executable whose one test passes. Built only with the
//! `runner-self-test` feature, by `tools/vcan-run --self-test`.

#[test]
fn passes() {
    assert_eq!(u8::MAX.count_ones(), 8);
}
