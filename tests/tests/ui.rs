//! UI tests of `cayley_model!`: every family of mistakes gets `compile_error!`s at the offending
//! spans (the expected messages are the `.stderr` files next to each case).

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*/*.rs");
}
