//! UI tests of `cayley_model!`: every family of mistakes gets `compile_error!`s at the offending
//! spans. The cases are `tests/ui/<error family>/*.rs`, the expected (normalized) compiler output
//! the `.stderr` file next to each; `ui_harness` compiles them with rustc against the
//! `cayley_macros` cargo has already built for this crate (no separate project, no rebuilt
//! dependencies). `CAYLEY_BLESS=1` (or `TRYBUILD=overwrite`) rewrites the `.stderr` files.
//!
//! The other tests check the harness itself: that it fails on a wrong or missing `.stderr` and
//! on a case that compiles, and what its normalization does.

mod ui_harness;

use std::path::Path;

/// The crate directory: rustc runs there, so case paths print as `tests/ui/…`.
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Every case fails to compile with exactly its `.stderr`.
#[test]
fn ui() {
    let suite = ui_harness::Suite {
        root: Path::new(ROOT),
        ui: Path::new("tests/ui"),
        bless: ui_harness::bless_requested(),
        print: true,
    };
    let failures = ui_harness::run_suite(&suite).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        failures.is_empty(),
        "{} UI case(s) failed (details above):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The harness on a scratch copy (quietly): the real `unknown_name` case passes with its
/// `.stderr` and fails with a changed or without one; a case that compiles fails.
#[test]
fn harness_fails_on_wrong_stderr_missing_stderr_and_compiling_case() {
    let case = include_str!("ui/names/unknown_name.rs");
    let stderr = include_str!("ui/names/unknown_name.stderr");
    let scratch = std::env::temp_dir().join(format!("cayley-ui-selftest-{}", std::process::id()));
    let dir = scratch.join("tests/ui/names");
    // The same output for the copy, except for one letter of the message.
    let changed =
        stderr
            .replace("unknown_name.rs", "changed.rs")
            .replacen("unknown name", "unknown nam", 1);
    assert_ne!(changed, stderr.replace("unknown_name.rs", "changed.rs"));
    std::fs::create_dir_all(&dir).expect("create the scratch directory");
    let files = [
        ("unknown_name.rs", case),
        ("unknown_name.stderr", stderr),
        ("changed.rs", case),
        ("changed.stderr", &changed),
        ("missing.rs", case),
        ("compiles.rs", "fn main() {}\n"),
        ("compiles.stderr", ""),
    ];
    for (name, text) in files {
        std::fs::write(dir.join(name), text).expect("write a scratch case");
    }
    let suite = ui_harness::Suite {
        root: &scratch,
        ui: Path::new("tests/ui"),
        bless: false,
        print: false,
    };
    let result = ui_harness::run_suite(&suite);
    let _ = std::fs::remove_dir_all(&scratch);
    let failures = result.unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = failures
        .iter()
        .map(|f| f.split(':').next().unwrap_or(""))
        .collect();
    assert_eq!(
        names,
        [
            "tests/ui/names/changed.rs",
            "tests/ui/names/compiles.rs",
            "tests/ui/names/missing.rs",
        ],
        "{failures:#?}"
    );
    assert!(failures[0].contains("mismatch"), "{}", failures[0]);
    assert!(failures[1].contains("it compiled"), "{}", failures[1]);
    assert!(failures[2].contains("no .stderr file"), "{}", failures[2]);
}

/// Normalization of a hand-written rustc output: summary lines dropped, trailing spaces
/// trimmed, blank lines collapsed, crate paths made relative, other workspace and std
/// locations replaced with their line numbers hidden.
#[test]
fn normalization() {
    let raw = "\
error: unknown name `k`   \n \
--> /ws/tests/tests/ui/a/b.rs:8:14\n  \
|\n\
8 |     forces: -k * x;\n  \
|              ^\n\n\n\
error[E0308]: mismatched types\n   \
--> /ws/cayley-runtime/src/lib.rs:120:5\n    \
|\n\
120 |     fn f() {}\n    \
|     ^\n   \
::: /home/u/.rustup/toolchains/x/lib/rustlib/src/rust/library/core/src/ops.rs:9:1\n\n\
error: aborting due to 2 previous errors\n\n\
For more information about this error, try `rustc --explain E0308`.\n";
    let expected = "\
error: unknown name `k`
 --> tests/ui/a/b.rs:8:14
  |
8 |     forces: -k * x;
  |              ^

error[E0308]: mismatched types
   --> $WORKSPACE/cayley-runtime/src/lib.rs
    |
    |     fn f() {}
    |     ^
   ::: $RUST/core/src/ops.rs
";
    assert_eq!(ui_harness::normalize(raw, Path::new("/ws/tests")), expected);
}
