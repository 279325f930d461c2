//! The build.rs entry point (`Builder::model`) writes each model file's generated code to `<stem>.rs`, identical to
//! `compile_model_file`, and reports every failing file.

use cayley_codegen::builder::{BuildError, Builder};
use cayley_codegen::compile::compile_model_file;

fn model_path(name: &str) -> String {
    format!(
        "{}/../models/models/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

#[test]
fn model_build_writes_one_file_per_model() {
    let dir = std::env::temp_dir().join(format!("cayley-model-build-{}", std::process::id()));
    let report = Builder::new()
        .model(model_path("wheels"))
        .model(model_path("spacecraft"))
        .out_dir(&dir)
        .quiet(true)
        .generate()
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(report.files.len(), 2);
    assert_eq!(report.written, ["wheels.rs", "spacecraft.rs"]);
    assert!(report
        .functions
        .iter()
        .any(|f| f.file == "spacecraft.rs" && f.name == "rhs" && f.ops.flops() > 0));
    for name in ["wheels", "spacecraft"] {
        let written = std::fs::read_to_string(dir.join(format!("{name}.rs"))).unwrap();
        assert_eq!(written, compile_model_file(model_path(name)).unwrap());
    }
    assert!(report.notes.is_empty(), "M = 6 needs no padding");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn model_build_reports_every_failing_file() {
    let dir = std::env::temp_dir().join(format!("cayley-model-build-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"Bad\"\ncoords = [\"x\"]\n[dynamics]\nmass_matrix = 'y'\nforces = 'z'\n",
    )
    .unwrap();
    let err = Builder::new()
        .model(&bad)
        .model(dir.join("missing.toml"))
        .out_dir(&dir)
        .quiet(true)
        .generate()
        .unwrap_err();
    let BuildError::Models(errors) = &err else {
        panic!("expected model errors, got {err}")
    };
    assert_eq!(errors.0.len(), 2);
    let s = err.to_string();
    assert!(s.contains("bad.toml:4:16: error: unknown name `y`"), "{s}");
    assert!(s.contains("bad.toml:5:11: error: unknown name `z`"), "{s}");
    assert!(
        s.contains("missing.toml: error: cannot read the model file"),
        "{s}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
