//! Criterion benchmark of the state transition matrix (issue 12): one orbit of the paper's
//! spacecraft (the generated Cayley form, `ode45`, RelTol = AbsTol = 1e-10, Refine 4, the
//! allocation-free sink API) with the STM — the generated `SpacecraftWithStm`, 156 components,
//! error control on the 12 state components (`ErrorControl::First(12)`, so the state takes the
//! state-only run's 247 steps) — against the state-only orbit, in the same run; also the generic
//! loop-based `cayley_runtime::Variational` of the same model for comparison. Target: the STM
//! orbit at most 10× the state-only orbit.
//!
//! Run: `cargo bench -p cayley-models --bench stm -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};

use cayley_models::generated::spacecraft::{Spacecraft as Generated, SpacecraftWithStm};
use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_runtime::ode::{ErrorControl, Options};
use cayley_runtime::{OdeSystem, Variational};

/// One orbit of `ode45` through the sink API (`cayley bench --stm`'s); returns the steps.
fn one_orbit<S: OdeSystem<E>, const E: usize>(
    sys: &S,
    y0: [f64; E],
    period: f64,
    opts: &Options<E>,
) -> usize {
    cayley_models::bench::stm::one_orbit(sys, y0, period, opts).expect("one orbit")
}

fn spacecraft_stm_orbit(c: &mut Criterion) {
    let m = Spacecraft::new(&SpacecraftParams::default()).expect("default spacecraft");
    let period = m.orbit_period();
    let y0 = m.to_cayley(&m.initial);
    let plain = m.generated();
    let stm = SpacecraftWithStm::new(plain);
    let generic = Variational::<Generated, 12, 156>::new(plain);
    let z0 = SpacecraftWithStm::initial(&y0);
    let mut opts = Options::<12>::with_tolerances(1e-10, 1e-10);
    opts.refine = 4;
    let mut stm_opts = Options::<156>::with_tolerances(1e-10, 1e-10);
    stm_opts.refine = 4;
    stm_opts.error_control = ErrorControl::First(12);
    let steps = (
        one_orbit(&plain, y0, period, &opts),
        one_orbit(&stm, z0, period, &stm_opts),
    );
    eprintln!(
        "one orbit: {} steps state-only, {} with the STM",
        steps.0, steps.1
    );
    assert_eq!(
        steps.0, steps.1,
        "error control on the state: the same steps"
    );
    let mut g = c.benchmark_group("spacecraft_one_orbit_stm_ode45");
    g.sample_size(10);
    g.bench_function("state_only", |b| {
        b.iter(|| one_orbit(&plain, black_box(y0), period, &opts))
    });
    g.bench_function("with_stm_generated", |b| {
        b.iter(|| one_orbit(&stm, black_box(z0), period, &stm_opts))
    });
    g.bench_function("with_stm_generic", |b| {
        b.iter(|| one_orbit(&generic, black_box(z0), period, &stm_opts))
    });
    g.finish();
}

criterion_group! {
    name = stm;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = spacecraft_stm_orbit
}

criterion_main!(stm);
