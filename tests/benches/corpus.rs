//! Criterion benchmarks of the model corpus (issue 11): ns per generated `rhs` (the fused fast
//! route, the default FMA policy) and `lagrange_rhs` of the planar pendulum chains of 1 to 21
//! links (`tests/build.rs` generates them into `OUT_DIR/corpus/`), at one state with unit masses
//! and lengths, g = 9.81, angles 0.1·k and rates 0.2 − 0.03·k. BENCHMARKS.md ("Corpus") has
//! the table.
//!
//! Run: `cargo bench -p cayley-tests --bench corpus`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

macro_rules! bench_chain {
    ($c:expr, $m:ident, $ty:ident, $params:ident, $n:literal) => {{
        #[allow(dead_code, clippy::all)]
        mod $m {
            include!(concat!(env!("OUT_DIR"), "/corpus/", stringify!($m), ".rs"));
        }
        let model = $m::$ty::new(
            $m::$params {
                m: [1.0; $n],
                l: [1.0; $n],
                g: 9.81,
            },
            Default::default(),
        );
        const D: usize = 2 * $m::$ty::M;
        let mut y = [0.0; D];
        for k in 0..$n {
            y[k] = 0.1 * k as f64;
            y[D / 2 + k] = 0.2 - 0.03 * k as f64;
        }
        let mut dy = [0.0; D];
        let mut g = $c.benchmark_group(stringify!($m));
        g.bench_function("rhs", |b| {
            b.iter(|| black_box(model.rhs(0.0, black_box(&y), black_box(&mut dy))))
        });
        g.bench_function("lagrange_rhs", |b| {
            b.iter(|| black_box(model.lagrange_rhs(0.0, black_box(&y), black_box(&mut dy))))
        });
        g.finish();
    }};
}

fn chains(c: &mut Criterion) {
    bench_chain!(c, chain1, Chain1, Chain1Params, 1);
    bench_chain!(c, chain2, Chain2, Chain2Params, 2);
    bench_chain!(c, chain3, Chain3, Chain3Params, 3);
    bench_chain!(c, chain5, Chain5, Chain5Params, 5);
    bench_chain!(c, chain7, Chain7, Chain7Params, 7);
    bench_chain!(c, chain10, Chain10, Chain10Params, 10);
    bench_chain!(c, chain15, Chain15, Chain15Params, 15);
    bench_chain!(c, chain21, Chain21, Chain21Params, 21);
}

criterion_group! {
    name = corpus;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = chains
}
criterion_main!(corpus);
