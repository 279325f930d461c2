//! Criterion benchmarks of the right-hand sides (issue 6): the generated Cayley form (fast route
//! `rhs` with hardware FMA when the CPU has it and, as `generated_unfused`, without; the faithful
//! Table 2 assembly `rhs_table2`), the runtime's generic runtime-N
//! automatic-differentiation Cayley path, and the hand-written traditional equations, for the
//! spacecraft and the momentum-wheel satellite at a fixed realistic state; and a whole one-orbit
//! `ode45` integration (RelTol = AbsTol = 1e-10, Refine 4, allocation-free sink API) of the
//! spacecraft in the traditional and the Cayley form. The Jacobians (issue 12): the spacecraft's
//! and the wheels' generated `rhs_jacobian` (∂ẏ/∂y, 12 × 12) and `rhs_param_jacobian` (∂ẏ/∂p)
//! next to their `rhs` in the same group, so the ratios are of the same run.
//!
//! The states are those of `cayley bench`: the paper's default case 30 min into the orbit
//! (spacecraft, about a quarter orbit) or 5 s into the run (wheels), reached by integrating the
//! traditional equations; the Cayley implementations get the same physical state in [q, ω].
//!
//! Run: `cargo bench -p cayley-models --bench rhs` (short measurement times: the reference machine
//! has two shared cores).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

use cayley_models::run::{spacecraft_generic, wheels_generic};
use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_models::wheels::{Wheels, WheelsParams};
use cayley_runtime::fma::{self, FmaPolicy};
use cayley_runtime::ode::{ode45, solve_with, Ode45, Options, OutputMode};
use cayley_runtime::OdeSystem;

/// The traditional state of a default case after integrating to `t` (as `cayley bench` does).
fn state_at<S: OdeSystem<12>>(sys: &S, y0: [f64; 12], t: f64) -> [f64; 12] {
    let sol = ode45(sys, 0.0, t, y0, &Options::with_tolerances(1e-10, 1e-12))
        .expect("integrating to the benchmark state");
    *sol.y.last().expect("at least one output point")
}

/// Benchmarks one right-hand side at `y`.
fn bench_rhs<S: OdeSystem<12>>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    sys: &S,
    y: &[f64; 12],
) {
    let mut dy = [0.0; 12];
    sys.rhs(0.0, y, &mut dy)
        .expect("rhs at the benchmark state");
    c.bench_function(name, |b| {
        b.iter(|| {
            let r = sys.rhs(0.0, black_box(y), black_box(&mut dy));
            black_box(r)
        })
    });
}

/// Adapts the generated faithful Table 2 assembly to [`OdeSystem`] for the benchmark.
struct Table2<'a, G>(&'a G);

impl OdeSystem<12> for Table2<'_, cayley_models::generated::spacecraft::Spacecraft> {
    fn rhs(
        &self,
        t: f64,
        y: &[f64; 12],
        dydt: &mut [f64; 12],
    ) -> Result<(), cayley_runtime::RhsError> {
        self.0.rhs_table2(t, y, dydt)
    }
}

impl OdeSystem<12> for Table2<'_, cayley_models::generated::wheels::Wheels> {
    fn rhs(
        &self,
        t: f64,
        y: &[f64; 12],
        dydt: &mut [f64; 12],
    ) -> Result<(), cayley_runtime::RhsError> {
        self.0.rhs_table2(t, y, dydt)
    }
}

fn spacecraft_rhs(c: &mut Criterion) {
    let m = Spacecraft::new(&SpacecraftParams::default()).expect("default spacecraft");
    let y = state_at(&m, m.initial, 1800.0);
    let z = m.to_cayley(&y);
    let generated = m.generated();
    let generic = spacecraft_generic(&m).expect("generic spacecraft");
    let mut g = c.benchmark_group("spacecraft_rhs");
    bench_rhs(&mut g, "generated", &generated, &z);
    // The same kernel without fused multiply-adds (the code a CPU without FMA runs).
    fma::set_policy(FmaPolicy::Never);
    bench_rhs(&mut g, "generated_unfused", &generated, &z);
    fma::set_policy(FmaPolicy::Auto);
    bench_rhs(&mut g, "generated_table2", &Table2(&generated), &z);
    bench_rhs(&mut g, "generic", &generic, &z);
    bench_rhs(&mut g, "traditional", &m, &y);
    g.finish();
}

fn wheels_rhs(c: &mut Criterion) {
    let m = Wheels::new(&WheelsParams::default()).expect("default wheels");
    let y = state_at(&m, m.initial, 5.0);
    let z = m.to_cayley(&y);
    let generated = m.generated();
    let generic = wheels_generic(&m).expect("generic wheels");
    let mut g = c.benchmark_group("wheels_rhs");
    bench_rhs(&mut g, "generated", &generated, &z);
    // The same kernel without fused multiply-adds (the code a CPU without FMA runs).
    fma::set_policy(FmaPolicy::Never);
    bench_rhs(&mut g, "generated_unfused", &generated, &z);
    fma::set_policy(FmaPolicy::Auto);
    bench_rhs(&mut g, "generated_table2", &Table2(&generated), &z);
    bench_rhs(&mut g, "generic", &generic, &z);
    bench_rhs(&mut g, "traditional", &m, &y);
    g.finish();
}

/// The generated `rhs`, `rhs_jacobian` and `rhs_param_jacobian` of one model at `z`, in one
/// group (same run).
macro_rules! bench_jacobians {
    ($c:expr, $group:expr, $gen:expr, $z:expr, $p:expr) => {{
        let (gen, z) = (&$gen, &$z);
        let mut jac = [[0.0; 12]; 12];
        let mut pjac = [[0.0; $p]; 12];
        gen.rhs_jacobian(0.0, z, &mut jac)
            .expect("Jacobian at the benchmark state");
        let mut g = $c.benchmark_group($group);
        bench_rhs(&mut g, "rhs", gen, z);
        g.bench_function("rhs_jacobian", |b| {
            b.iter(|| {
                let r = gen.rhs_jacobian(0.0, black_box(z), black_box(&mut jac));
                black_box(r)
            })
        });
        g.bench_function("rhs_param_jacobian", |b| {
            b.iter(|| {
                let r = gen.rhs_param_jacobian(0.0, black_box(z), black_box(&mut pjac));
                black_box(r)
            })
        });
        g.finish();
    }};
}

fn jacobians(c: &mut Criterion) {
    let m = Spacecraft::new(&SpacecraftParams::default()).expect("default spacecraft");
    let y = state_at(&m, m.initial, 1800.0);
    let p = cayley_models::generated::spacecraft::Spacecraft::PARAM_JACOBIAN_COLUMNS.len();
    assert_eq!(p, 13);
    bench_jacobians!(c, "spacecraft_jacobian", m.generated(), m.to_cayley(&y), 13);
    let m = Wheels::new(&WheelsParams::default()).expect("default wheels");
    let y = state_at(&m, m.initial, 5.0);
    let p = cayley_models::generated::wheels::Wheels::PARAM_JACOBIAN_COLUMNS.len();
    assert_eq!(p, 17);
    bench_jacobians!(c, "wheels_jacobian", m.generated(), m.to_cayley(&y), 17);
}

/// One orbit of `ode45` at RelTol = AbsTol = 1e-10 with Refine 4 through the sink API; returns the
/// number of output points (consumed by `black_box`).
fn one_orbit<S: OdeSystem<12>>(sys: &S, y0: [f64; 12], period: f64, opts: &Options<12>) -> usize {
    let mut st = Ode45::new(sys, 0.0, period, y0, opts).expect("ode45 set-up");
    let mut last = [0.0; 12];
    let mut sink = |_t: f64, y: &[f64; 12]| last = *y;
    let summary =
        solve_with(&mut st, OutputMode::Refine(4), &mut [], &mut sink).expect("one orbit");
    black_box(last);
    summary.stats.output_points
}

fn spacecraft_orbit(c: &mut Criterion) {
    let m = Spacecraft::new(&SpacecraftParams::default()).expect("default spacecraft");
    let period = m.orbit_period();
    let mut opts = Options::with_tolerances(1e-10, 1e-10);
    opts.refine = 4;
    let z0 = m.to_cayley(&m.initial);
    let generated = m.generated();
    let generic = spacecraft_generic(&m).expect("generic spacecraft");
    let mut g = c.benchmark_group("spacecraft_one_orbit_ode45");
    g.sample_size(10);
    for (name, points) in [
        ("traditional", one_orbit(&m, m.initial, period, &opts)),
        ("generated", one_orbit(&generated, z0, period, &opts)),
    ] {
        // The output length is MATLAB's 4·steps + 1 (CONVENTIONS.md: 192 and 247 steps).
        eprintln!("one orbit, {name}: {points} output points");
    }
    g.bench_function(BenchmarkId::new("traditional", "1e-10"), |b| {
        b.iter(|| one_orbit(&m, black_box(m.initial), period, &opts))
    });
    g.bench_function(BenchmarkId::new("generated", "1e-10"), |b| {
        b.iter(|| one_orbit(&generated, black_box(z0), period, &opts))
    });
    g.bench_function(BenchmarkId::new("generic", "1e-10"), |b| {
        b.iter(|| one_orbit(&generic, black_box(z0), period, &opts))
    });
    g.finish();
}

criterion_group! {
    name = rhs;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30);
    targets = spacecraft_rhs, wheels_rhs, jacobians
}

criterion_group! {
    name = orbit;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = spacecraft_orbit
}

criterion_main!(rhs, orbit);
