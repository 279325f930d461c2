//! Generation time (issue 6): the paper's spacecraft and momentum-wheel models
//! (`models/models/*.toml`) from the model text to the formatted Rust file (parse → lower → derive
//! → programs → emit → format), split into its stages for the spacecraft; and the Cayley
//! kinematics for N = 2..10, symbolic construction + program (CSE/schedule) only and the complete
//! render to formatted Rust text. Short measurement times: this runs on a shared machine.
//!
//! Run: `cargo bench -p cayley-codegen --bench generation`.

use cayley_codegen::builder::Builder;
use cayley_codegen::compile::generate_model_str;
use cayley_codegen::kinematics::{self, Item};
use cayley_codegen::model::lower_model_str;
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The text and path of a model file of the `models` crate.
fn model(name: &str) -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models/models")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("model file");
    (text, path)
}

fn models(c: &mut Criterion) {
    let mut g = c.benchmark_group("generate_model");
    for file in ["spacecraft.toml", "wheels.toml"] {
        let (text, path) = model(file);
        g.bench_function(file.trim_end_matches(".toml"), |b| {
            b.iter(|| {
                generate_model_str(black_box(&text), &path)
                    .map(|g| g.code.len())
                    .expect("generation")
            })
        });
    }
    // The front end alone (parse, validate, lower to the expression DAG): the rest of
    // `generate_model/spacecraft` is derivation, programs, emission and formatting.
    let (text, path) = model("spacecraft.toml");
    g.bench_function("spacecraft_lower_only", |b| {
        b.iter(|| {
            lower_model_str(black_box(&text), &path)
                .map(|m| m.graph.len())
                .expect("lowering")
        })
    });
    g.finish();
}

fn kinematics(c: &mut Criterion) {
    let mut g = c.benchmark_group("kinematics_programs");
    for n in 2..=10 {
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| kinematics::functions(black_box(n), &Item::ALL).unwrap())
        });
    }
    g.finish();
    let mut g = c.benchmark_group("kinematics_render_rust");
    for n in 2..=10 {
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| Builder::new().kinematics(black_box(n)).render().unwrap())
        });
    }
    g.finish();
}

criterion_group! {
    name = group;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(200))
        .measurement_time(Duration::from_secs(1))
        .sample_size(10);
    targets = models, kinematics
}
criterion_main!(group);
