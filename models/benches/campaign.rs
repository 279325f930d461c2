//! Criterion benchmarks of issue 13's lanes: the lane kernels of the spacecraft's and the wheel
//! satellite's `rhs` (and of the spacecraft's `lagrange_rhs`) at L = 4 and 8 against the scalar
//! kernels (per state), one-orbit spacecraft samples at RelTol = AbsTol =
//! 1e-10 (361 output times, as the shipped campaign) integrated on lanes — `ode45_each` and
//! `dop853_each` (each lane its own steps, what campaigns run) and the common-step `ode45` and
//! `dop853` — against
//! the scalar `ode45` and `Dop853` (per sample), and whole campaigns (`campaign::run`, 32 samples) at 1 and 2 threads and
//! 1 and 4 lanes. The samples are the first ones of `scenarios/spacecraft-dispersed.toml`.
//!
//! Run: `cargo bench -p cayley-models --bench campaign -- --warm-up-time 1 --measurement-time 3`
//! (the reference machine has two shared cores). Throughputs are per state / per sample.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use cayley_models::campaign::dispersions::draw_sample;
use cayley_models::campaign::{self, CampaignArgs};
use cayley_models::generated::spacecraft::Spacecraft as Generated;
use cayley_models::generated::spacecraft_lanes::{SpacecraftLagrangeLanes, SpacecraftLanes};
use cayley_models::run::initial_states;
use cayley_models::spacecraft::Spacecraft;
use cayley_runtime::ensemble::{self, set_lane_of, EachSink, LaneSink, LaneSystem, Lanes};
use cayley_runtime::ode::{solve_with, Dop853, Ode45, Options, OutputMode};
use cayley_runtime::OdeSystem;

fn scenario() -> String {
    format!(
        "{}/scenarios/spacecraft-dispersed.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn args(samples: usize, threads: usize, lanes: usize, out: PathBuf) -> CampaignArgs {
    CampaignArgs {
        scenario: scenario(),
        samples: Some(samples),
        threads: Some(threads),
        lanes: Some(lanes),
        out,
        resume: false,
        shard: None,
        stop_after: None,
        progress: false,
    }
}

/// The first `n` samples of the shipped campaign: generated model, Cayley initial state, and the
/// campaign's integration options and duration.
fn samples(n: usize) -> (Vec<(Generated, [f64; 12])>, Options<12>, f64) {
    let (job, _) = campaign::load(&args(n, 1, 1, PathBuf::from("unused"))).expect("campaign");
    let out = (0..n)
        .map(|i| {
            let d = draw_sample(&job.base, &job.spec, i);
            let m = Spacecraft::new(&d.scenario.spacecraft).expect("valid sample");
            let (_, z0) = initial_states(&m).expect("initial state");
            (m.generated(), z0)
        })
        .collect();
    let it = &job.base.integrator;
    let mut o = Options::with_tolerances(it.rtol, it.atol);
    o.output_times = job.base.output.times.clone();
    (out, o, job.base.duration)
}

fn lane_kernel(c: &mut Criterion) {
    let (s, _, _) = samples(8);
    let mut g = c.benchmark_group("spacecraft_rhs_lanes");
    let (m0, z0) = s[0];
    bench_scalar(&mut g, &m0, &z0);
    fn lanes<const L: usize>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        s: &[(Generated, [f64; 12])],
    ) {
        let models: [Generated; L] = core::array::from_fn(|k| s[k].0);
        let states: [[f64; 12]; L] = core::array::from_fn(|k| s[k].1);
        let lanes = SpacecraftLanes::<L>::from_models(&models);
        bench_lanes(g, "", &lanes, &states);
        bench_lanes(g, "lagrange_", &SpacecraftLagrangeLanes(lanes), &states);
    }
    // The Lagrange form's kernels (state [q; q̇]; the Cayley states serve as numbers).
    let mut dz = [0.0; 12];
    g.throughput(Throughput::Elements(1));
    g.bench_function("lagrange_scalar", |b| {
        b.iter(|| black_box(m0.lagrange_rhs(0.0, black_box(&z0), black_box(&mut dz))))
    });
    lanes::<4>(&mut g, &s);
    lanes::<8>(&mut g, &s);
    g.finish();
}

/// `scalar`: one call of the scalar `rhs` of `sys` at `z0` (throughput one state).
fn bench_scalar<S: OdeSystem<12>>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    sys: &S,
    z0: &[f64; 12],
) {
    let mut dz = [0.0; 12];
    g.throughput(Throughput::Elements(1));
    g.bench_function("scalar", |b| {
        b.iter(|| black_box(sys.rhs(0.0, black_box(z0), black_box(&mut dz))))
    });
}

/// `{prefix}lanes{L}`: one call of the lane kernel of `sys` at `states` (throughput L states).
fn bench_lanes<const L: usize, S: LaneSystem<12, L>>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    prefix: &str,
    sys: &S,
    states: &[[f64; 12]; L],
) {
    let mut y = [Lanes::<L>::ZERO; 12];
    for (k, z) in states.iter().enumerate() {
        set_lane_of(&mut y, k, z);
    }
    let mut d = [Lanes::<L>::ZERO; 12];
    g.throughput(Throughput::Elements(L as u64));
    g.bench_function(format!("{prefix}lanes{L}"), |b| {
        b.iter(|| black_box(sys.rhs(Lanes::ZERO, black_box(&y), black_box(&mut d))))
    });
}

/// The wheel satellite's lane kernel (`WheelsLanes<L>`) against its scalar `rhs`, per state: the
/// default model at a generic state in every lane.
fn wheels_lane_kernel(c: &mut Criterion) {
    use cayley_models::generated::wheels::Wheels as GeneratedWheels;
    use cayley_models::generated::wheels_lanes::WheelsLanes;
    use cayley_models::wheels::{Wheels, WheelsParams};
    let m0 = Wheels::new(&WheelsParams::default())
        .expect("default wheels")
        .generated();
    let z0: [f64; 12] = core::array::from_fn(|i| 0.1 + 0.05 * i as f64);
    let mut g = c.benchmark_group("wheels_rhs_lanes");
    bench_scalar(&mut g, &m0, &z0);
    fn lanes<const L: usize>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        m0: GeneratedWheels,
        z0: [f64; 12],
    ) {
        bench_lanes(g, "", &WheelsLanes::<L>::from_models(&[m0; L]), &[z0; L]);
    }
    lanes::<4>(&mut g, m0, z0);
    lanes::<8>(&mut g, m0, z0);
    g.finish();
}

/// Keeps the last output state (what a campaign's sink at least reads).
struct Last<const L: usize>([[f64; 12]; L]);

impl<const L: usize> EachSink<12> for Last<L> {
    fn output(&mut self, lane: usize, _i: usize, _t: f64, y: &[f64; 12]) {
        self.0[lane] = *y;
    }
}

impl<const L: usize> LaneSink<12, L> for Last<L> {
    fn output(&mut self, _i: usize, _t: f64, y: &[Lanes<L>; 12], _a: &[bool; L]) {
        self.0 = core::array::from_fn(|k| ensemble::lane_of(y, k));
    }
}

fn one_orbit(c: &mut Criterion) {
    let (s, opts, tf) = samples(8);
    let mut g = c.benchmark_group("spacecraft_one_orbit_samples");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1));
    g.bench_function("scalar_ode45", |b| {
        b.iter(|| {
            let (m, z0) = &s[0];
            let mut st = Ode45::new(m, 0.0, tf, *z0, &opts).expect("set-up");
            let mut last = [0.0; 12];
            let mut sink = |_t: f64, y: &[f64; 12]| last = *y;
            let times = opts.output_times.as_deref().unwrap_or(&[]);
            solve_with(&mut st, OutputMode::Times(times), &mut [], &mut sink).expect("orbit");
            black_box(last)
        })
    });
    g.bench_function("scalar_dop853", |b| {
        b.iter(|| {
            let (m, z0) = &s[0];
            let mut st = Dop853::new(m, 0.0, tf, *z0, &opts).expect("set-up");
            let mut last = [0.0; 12];
            let mut sink = |_t: f64, y: &[f64; 12]| last = *y;
            let times = opts.output_times.as_deref().unwrap_or(&[]);
            solve_with(&mut st, OutputMode::Times(times), &mut [], &mut sink).expect("orbit");
            black_box(last)
        })
    });
    fn each<const L: usize>(
        g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
        s: &[(Generated, [f64; 12])],
        opts: &Options<12>,
        tf: f64,
    ) {
        let models: [Generated; L] = core::array::from_fn(|k| s[k].0);
        let sys = SpacecraftLanes::<L>::from_models(&models);
        let z0: [[f64; 12]; L] = core::array::from_fn(|k| s[k].1);
        g.throughput(Throughput::Elements(L as u64));
        g.bench_function(format!("each_lanes{L}"), |b| {
            b.iter(|| {
                let mut sink = Last([[0.0; 12]; L]);
                let r = ensemble::ode45_each(&sys, 0.0, tf, &z0, [true; L], opts, &mut sink);
                black_box((r, sink.0))
            })
        });
        g.bench_function(format!("dop853_each_lanes{L}"), |b| {
            b.iter(|| {
                let mut sink = Last([[0.0; 12]; L]);
                let r = ensemble::dop853_each(&sys, 0.0, tf, &z0, [true; L], opts, &mut sink);
                black_box((r, sink.0))
            })
        });
        g.bench_function(format!("common_step_lanes{L}"), |b| {
            b.iter(|| {
                let mut sink = Last([[0.0; 12]; L]);
                let r = ensemble::ode45(&sys, 0.0, tf, &z0, [true; L], opts, &mut sink);
                black_box((r, sink.0))
            })
        });
        g.bench_function(format!("common_step_dop853_lanes{L}"), |b| {
            b.iter(|| {
                let mut sink = Last([[0.0; 12]; L]);
                let r = ensemble::dop853(&sys, 0.0, tf, &z0, [true; L], opts, &mut sink);
                black_box((r, sink.0))
            })
        });
    }
    each::<4>(&mut g, &s, &opts, tf);
    each::<8>(&mut g, &s, &opts, tf);
    g.finish();
}

fn campaigns(c: &mut Criterion) {
    const N: usize = 32;
    let tmp = std::env::temp_dir().join(format!("cayley-bench-campaign-{}", std::process::id()));
    let mut g = c.benchmark_group("campaign_32_samples");
    g.sample_size(10);
    g.throughput(Throughput::Elements(N as u64));
    let mut run = 0usize;
    for (threads, lanes) in [(1, 1), (1, 4), (2, 1), (2, 4)] {
        g.bench_function(format!("threads{threads}_lanes{lanes}"), |b| {
            b.iter(|| {
                run += 1;
                let out = tmp.join(format!("c{run}"));
                let r = campaign::run(&args(N, threads, lanes, out.clone())).expect("campaign");
                let _ = std::fs::remove_dir_all(&out);
                black_box(r)
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&tmp);
}

criterion_group!(
    benches,
    lane_kernel,
    wheels_lane_kernel,
    one_orbit,
    campaigns
);
criterion_main!(benches);
