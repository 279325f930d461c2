//! Generated q̇ = A(q)ω (straight-line, build.rs) against the runtime's generic nalgebra reference,
//! for N = 3..8. Short measurement times: this runs on a shared machine.

use cayley_example_kinematics as ex;
use cayley_runtime::reference as r;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use std::time::Duration;

macro_rules! bench_n {
    ($c:expr, $m:ident, $n:expr, $dof:expr) => {{
        let q: [f64; $dof] = std::array::from_fn(|i| 0.1 * (i as f64 + 1.0).sin());
        let w: [f64; $dof] = std::array::from_fn(|i| 0.3 * (i as f64 + 2.0).cos());
        let mut g = $c.benchmark_group(format!("a_omega/N={}", $n));
        g.bench_function("generated", |b| {
            b.iter(|| ex::$m::qdot_from_omega(black_box(&q), black_box(&w)))
        });
        g.bench_function("generated_a_matrix_times_omega", |b| {
            b.iter(|| {
                let a = ex::$m::a_matrix(black_box(&q));
                let w = black_box(&w);
                let mut out = [0.0; $dof];
                for i in 0..$dof {
                    for j in 0..$dof {
                        out[i] += a[i][j] * w[j];
                    }
                }
                out
            })
        });
        g.bench_function("reference", |b| {
            b.iter(|| r::qdot_from_omega(black_box(&q), black_box(&w)).unwrap())
        });
        g.finish();
    }};
}

fn benches(c: &mut Criterion) {
    bench_n!(c, kinematics_n3, 3, 3);
    bench_n!(c, kinematics_n4, 4, 6);
    bench_n!(c, kinematics_n5, 5, 10);
    bench_n!(c, kinematics_n6, 6, 15);
    bench_n!(c, kinematics_n7, 7, 21);
    bench_n!(c, kinematics_n8, 8, 28);
}

criterion_group! {
    name = group;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(20);
    targets = benches
}
criterion_main!(group);
