//! Generation time of the Cayley kinematics for N = 2..10: symbolic construction + program
//! (CSE/schedule) only, and the complete render to formatted Rust text. Short measurement times:
//! this runs on a shared machine.

use cayley_codegen::builder::Builder;
use cayley_codegen::kinematics::{self, Item};
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use std::time::Duration;

fn generation(c: &mut Criterion) {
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
    targets = generation
}
criterion_main!(group);
