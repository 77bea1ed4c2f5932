//! Bad arm definitions fail to compile with one spanned error each; the
//! committed `.stderr` files pin message and location. The same files feed
//! the xtask's `file:line:col` tests (xtask/tests/cli.rs), which check that
//! the xtask points at the same line and column as the compiler.

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
    t.pass("tests/pass/*.rs");
}
