//! Criterion benchmarks of code generation (issue 6): the whole pipeline from a model file to
//! formatted Rust (parse → lower to the expression DAG → derive the Cayley-form equations → CSE
//! and straight-line programs → emit with quote + prettyplease) for the paper's spacecraft and
//! momentum-wheel models (`models/models/*.toml`, N = 4), as `build.rs` runs it; and the
//! spacecraft without its Jacobians (`RustOptions::jacobians` off), whose difference to the
//! whole file is the generation time of the three Jacobians.
//!
//! Before measuring, it writes the operation counts of the generated programs to
//! `<target>/criterion/cayley_op_counts.json` (every function of both models, and the kinematics
//! items for N = 2..10) for `bench/report.py`.
//!
//! Run: `cargo bench -p cayley-models --bench generation`.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};

use cayley_codegen::compile::{generate_model_str, generate_model_str_with};
use cayley_codegen::emit::rust::RustOptions;
use cayley_codegen::kinematics::{self, Item};
use serde_json::{json, Map, Value};

/// The criterion output directory (`$CARGO_TARGET_DIR/criterion` or `<workspace>/target/criterion`).
fn criterion_dir() -> std::path::PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"));
    target.join("criterion")
}

/// Writes the operation counts of the model functions and of the kinematics for N = 2..10.
fn write_op_counts() {
    let mut models = Map::new();
    for file in ["spacecraft.toml", "wheels.toml"] {
        let (text, path) = model(file);
        let gen = generate_model_str(&text, &path).expect("generation");
        let fns: Map<String, Value> = gen
            .functions
            .iter()
            .map(|f| (f.name.to_string(), json!(f.ops.flops())))
            .collect();
        models.insert(
            file.trim_end_matches(".toml").to_string(),
            Value::Object(fns),
        );
    }
    let mut kin = Map::new();
    for n in 2..=10 {
        let fns = kinematics::functions(n, &Item::ALL).expect("kinematics");
        let counts: Map<String, Value> = fns
            .iter()
            .map(|f| {
                (
                    f.item.name().to_string(),
                    json!(f.program.op_counts().flops()),
                )
            })
            .collect();
        kin.insert(n.to_string(), Value::Object(counts));
    }
    let dir = criterion_dir();
    std::fs::create_dir_all(&dir).expect("criterion dir");
    let out = json!({ "models": models, "kinematics": kin });
    std::fs::write(dir.join("cayley_op_counts.json"), out.to_string()).expect("write op counts");
}

fn model(name: &str) -> (String, std::path::PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("model file");
    (text, path)
}

fn generation(c: &mut Criterion) {
    write_op_counts();
    let mut g = c.benchmark_group("generate_model");
    g.sample_size(10);
    for file in ["spacecraft.toml", "wheels.toml"] {
        let (text, path) = model(file);
        let gen = generate_model_str(&text, &path).expect("generation");
        eprintln!("{}", gen.report());
        g.bench_function(file.trim_end_matches(".toml"), |b| {
            b.iter(|| generate_model_str(black_box(&text), &path).map(|g| g.code.len()))
        });
    }
    // What the Jacobians (rhs_jacobian, lagrange_jacobian, rhs_param_jacobian) cost: the same
    // spacecraft file without them, in the same group.
    let (text, path) = model("spacecraft.toml");
    let opts = RustOptions {
        jacobians: false,
        ..RustOptions::default()
    };
    g.bench_function("spacecraft_without_jacobians", |b| {
        b.iter(|| generate_model_str_with(black_box(&text), &path, &opts).map(|g| g.code.len()))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(5));
    targets = generation
}

criterion_main!(benches);
