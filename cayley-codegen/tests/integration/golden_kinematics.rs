//! The generated N = 3 kinematics (Rust, C header, C source) are checked in under `golden/`; this
//! test fails when they are stale. Regenerate with `CAYLEY_BLESS=1 cargo test -p cayley-codegen
//! --test golden_kinematics`.

use cayley_codegen::builder::Builder;
use std::path::Path;

#[test]
fn golden_n3_kinematics_is_current() {
    let report = Builder::new()
        .kinematics(3)
        .c_output(true)
        .render()
        .unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("golden");
    let bless = std::env::var_os("CAYLEY_BLESS").is_some_and(|v| v == "1");
    assert_eq!(report.files.len(), 3);
    for f in &report.files {
        let path = dir.join(&f.name);
        if bless {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&path, &f.content).unwrap();
            continue;
        }
        let old = std::fs::read_to_string(&path)
            .unwrap_or_else(|_| panic!("{} is missing; run with CAYLEY_BLESS=1", path.display()));
        assert!(
            old == f.content,
            "{} is stale; regenerate with CAYLEY_BLESS=1 and review the diff",
            path.display()
        );
    }
}

#[test]
fn generation_is_deterministic() {
    let a = Builder::new()
        .kinematics(4)
        .c_output(true)
        .render()
        .unwrap();
    let b = Builder::new()
        .kinematics(4)
        .c_output(true)
        .render()
        .unwrap();
    assert_eq!(a.files, b.files);
}
