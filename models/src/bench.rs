//! `cayley bench`: nanoseconds per evaluation of the generated, generic and traditional right-hand
//! sides of one model at a fixed realistic state, measured interleaved in one process (round-robin
//! batches of about 1 ms, median over rounds) so that the ratios are robust to frequency changes
//! and noise. Each variant is measured for at least the given time (1 s by default; a 0.14 s
//! measurement gave 334 and 224 ns for the same code back to back), and the spread of its batches
//! (interquartile range over median) is reported with it.
//!
//! The generated Jacobian `rhs_jacobian` (∂ẏ/∂y, issue 12) is measured in the same rounds, so
//! its ratio to the generated right-hand side is of the same run.
//!
//! The state is the paper's default case 30 min into the orbit (spacecraft) or 5 s into the run
//! (wheels), obtained by integrating the traditional equations; the Cayley implementations are
//! evaluated at the same physical state converted to [q, ω].
//!
//! With `--campaign SCENARIO` it measures instead one-orbit samples of a spacecraft campaign,
//! one at a time and on lanes, in the same interleaved rounds ([`lanes`]).

pub mod lanes;
pub mod stm;

use std::hint::black_box;
use std::time::Instant;

use cayley_runtime::ode::{ode45, Options};
use cayley_runtime::{OdeSystem, RhsError};
use serde_json::json;

use cayley_runtime::fma::{self, FmaPolicy};

use crate::generated::ops::{
    SPACECRAFT_RHS_FLOPS, SPACECRAFT_RHS_FMA_INSTRUCTIONS, WHEELS_RHS_FLOPS,
    WHEELS_RHS_FMA_INSTRUCTIONS,
};
use crate::generated::{spacecraft::Spacecraft as GenSpacecraft, wheels::Wheels as GenWheels};
use crate::run::{PaperModel, RunError};
use crate::spacecraft::{Spacecraft, SpacecraftParams};
use crate::wheels::{Wheels, WheelsParams};

/// Which model `cayley bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchModel {
    /// The spacecraft (orbit + attitude, N = 4).
    Spacecraft,
    /// The satellite with three momentum wheels (N = 4).
    Wheels,
}

impl BenchModel {
    /// The model's name.
    pub fn name(self) -> &'static str {
        match self {
            BenchModel::Spacecraft => "spacecraft",
            BenchModel::Wheels => "wheels",
        }
    }
}

/// Measured ns per evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchReport {
    /// The model.
    pub model: BenchModel,
    /// Generated Cayley-form RHS (fast route), with hardware FMA when the CPU has it.
    pub generated: f64,
    /// The same generated RHS with `FmaPolicy::Never` (no fused multiply-adds).
    pub generated_unfused: f64,
    /// Whether `generated` ran with fused multiply-adds (`cayley_runtime::fma::fused()`).
    pub fma: bool,
    /// Generic runtime-N Cayley-form RHS (automatic differentiation).
    pub generic: f64,
    /// Hand-written traditional equations.
    pub traditional: f64,
    /// The generated Jacobian `rhs_jacobian` of the fast route (∂ẏ/∂y, 12 × 12).
    pub jacobian: f64,
    /// Floating-point operations of the generated `rhs_jacobian`.
    pub jacobian_flops: usize,
    /// Floating-point operations of the generated RHS, counted from its straight-line program.
    pub generated_flops: usize,
    /// Its floating-point instructions with fused multiply-adds (a multiply-add counts 1).
    pub generated_fma_instructions: usize,
    /// The CPU model (from /proc/cpuinfo).
    pub machine: String,
    /// Spread of the batches, (q3 − q1)/median, of generated, generated without FMA, generic,
    /// traditional, jacobian.
    pub spread: [f64; 5],
    /// Seconds of measurement per variant.
    pub seconds: f64,
}

/// The CPU's model name from /proc/cpuinfo, or "unknown".
pub fn machine() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".to_string())
}

/// Times `n` evaluations of `sys` at `y`; returns ns per evaluation.
fn batch<const D: usize, S: OdeSystem<D>>(sys: &S, y: &[f64; D], n: usize) -> f64 {
    let mut dy = [0.0; D];
    let start = Instant::now();
    for _ in 0..n {
        // An error cannot occur at the benchmark state; its result is consumed by black_box.
        let r = sys.rhs(0.0, black_box(y), black_box(&mut dy));
        black_box(&r);
    }
    start.elapsed().as_nanos() as f64 / n as f64
}

/// Evaluations per batch so that one batch takes about `target_ns`.
fn calibrate<const D: usize, S: OdeSystem<D>>(sys: &S, y: &[f64; D], target_ns: f64) -> usize {
    let mut n = 1;
    loop {
        let per = batch(sys, y, n);
        if per * n as f64 > 0.2 * target_ns || n > 1 << 24 {
            return ((target_ns / per.max(0.1)) as usize).max(1);
        }
        n *= 4;
    }
}

/// The median of samples and their spread, (q3 − q1)/median.
fn median_spread(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let med = v[n / 2];
    let (q1, q3) = (v[n / 4], v[(3 * n) / 4]);
    (med, if med > 0.0 { (q3 - q1) / med } else { 0.0 })
}

/// A right-hand side to measure, behind a uniform interface.
trait Bench {
    fn calibrate(&self, target_ns: f64) -> usize;
    fn batch(&self, n: usize) -> f64;
}

struct Case<'a, const D: usize, S> {
    sys: &'a S,
    y: [f64; D],
}

impl<const D: usize, S: OdeSystem<D>> Bench for Case<'_, D, S> {
    fn calibrate(&self, target_ns: f64) -> usize {
        calibrate(self.sys, &self.y, target_ns)
    }
    fn batch(&self, n: usize) -> f64 {
        batch(self.sys, &self.y, n)
    }
}

/// The generated Jacobian of a model: `rhs_jacobian(0, y, jac)`.
type JacobianFn<'a> = &'a dyn Fn(&[f64; 12], &mut [[f64; 12]; 12]) -> Result<(), RhsError>;

/// A Jacobian to measure at `y`.
struct JacobianCase<'a> {
    jac: JacobianFn<'a>,
    y: [f64; 12],
}

impl JacobianCase<'_> {
    fn time(&self, n: usize) -> f64 {
        let mut out = [[0.0; 12]; 12];
        let start = Instant::now();
        for _ in 0..n {
            // An error cannot occur at the benchmark state; consumed by black_box.
            let r = (self.jac)(black_box(&self.y), black_box(&mut out));
            black_box(&r);
        }
        start.elapsed().as_nanos() as f64 / n as f64
    }
}

impl Bench for JacobianCase<'_> {
    fn calibrate(&self, target_ns: f64) -> usize {
        let mut n = 1;
        loop {
            let per = self.time(n);
            if per * n as f64 > 0.2 * target_ns || n > 1 << 24 {
                return ((target_ns / per.max(0.1)) as usize).max(1);
            }
            n *= 4;
        }
    }
    fn batch(&self, n: usize) -> f64 {
        self.time(n)
    }
}

/// A whole run to measure (an orbit, a set of samples): one repetition is one call.
struct Runs<'a>(&'a dyn Fn());

impl Bench for Runs<'_> {
    fn calibrate(&self, target_ns: f64) -> usize {
        ((target_ns / self.batch(1).max(1.0)) as usize).max(1)
    }
    fn batch(&self, n: usize) -> f64 {
        let start = Instant::now();
        for _ in 0..n {
            (self.0)();
        }
        start.elapsed().as_nanos() as f64 / n as f64
    }
}

/// A case measured with [`FmaPolicy::Never`] (the policy is restored after each batch).
struct Unfused<'a>(&'a dyn Bench);

impl Bench for Unfused<'_> {
    fn calibrate(&self, target_ns: f64) -> usize {
        fma::set_policy(FmaPolicy::Never);
        let n = self.0.calibrate(target_ns);
        fma::set_policy(FmaPolicy::Auto);
        n
    }
    fn batch(&self, n: usize) -> f64 {
        fma::set_policy(FmaPolicy::Never);
        let t = self.0.batch(n);
        fma::set_policy(FmaPolicy::Auto);
        t
    }
}

/// Fewest rounds of a measurement.
const MIN_ROUNDS: usize = 21;

/// Measures the cases round-robin, one batch of each per round, until every case has been
/// measured for `seconds` (batches of about 1 ms, shorter for short measurements so that there
/// are at least [`MIN_ROUNDS`] rounds): `(median ns, spread)` per case. Each batch's size is set
/// from the case's previous batch, so a batch slowed down by another process does not leave the
/// case with tiny batches (and the other cases waiting through many more rounds).
fn measure(cases: &[&dyn Bench], seconds: f64) -> Vec<(f64, f64)> {
    let target_ns = (seconds * 1e9 / MIN_ROUNDS as f64).min(1e6);
    let mut sizes: Vec<usize> = cases.iter().map(|c| c.calibrate(target_ns)).collect();
    let mut samples = vec![Vec::new(); cases.len()];
    let mut spent = vec![0.0f64; cases.len()];
    let mut rounds = 0;
    while rounds < MIN_ROUNDS || spent.iter().any(|&s| s < seconds * 1e9) {
        for (k, c) in cases.iter().enumerate() {
            let per = c.batch(sizes[k]);
            spent[k] += per * sizes[k] as f64;
            samples[k].push(per);
            let median_so_far = {
                let mut recent: Vec<f64> = samples[k].iter().rev().take(9).copied().collect();
                recent.sort_by(f64::total_cmp);
                recent[recent.len() / 2]
            };
            sizes[k] = ((target_ns / median_so_far.max(0.1)) as usize).clamp(1, 1 << 24);
        }
        rounds += 1;
    }
    samples.into_iter().map(median_spread).collect()
}

/// The traditional state of a model's default case after integrating to `t`.
fn state_at<S: OdeSystem<12>>(sys: &S, y0: [f64; 12], t: f64) -> Result<[f64; 12], RunError> {
    let sol = ode45(sys, 0.0, t, y0, &Options::with_tolerances(1e-10, 1e-12))?;
    Ok(*sol.y.last().unwrap_or(&y0))
}

/// Measures one model's generated (with and without FMA), generic and traditional right-hand
/// sides and its generated Jacobian `jac` at its traditional state after `t` seconds: ns per
/// evaluation in that order.
fn measure_model<M: PaperModel<12>>(
    m: &M,
    jac: JacobianFn<'_>,
    t: f64,
    seconds: f64,
) -> Result<[(f64, f64); 5], RunError> {
    let y = state_at(m, m.initial_state(), t)?;
    let (generated, generic) = (m.generated_rhs(), m.generic_rhs()?);
    let z = m.cayley_state(&y);
    let gen = Case {
        sys: &generated,
        y: z,
    };
    let cases: [&dyn Bench; 5] = [
        &gen,
        &Unfused(&gen),
        &Case {
            sys: &generic,
            y: z,
        },
        &Case { sys: m, y },
        &JacobianCase { jac, y: z },
    ];
    let ns = measure(&cases, seconds);
    Ok([ns[0], ns[1], ns[2], ns[3], ns[4]])
}

/// Runs the benchmark of one model, measuring each variant for `seconds`.
pub fn run(model: BenchModel, seconds: f64) -> Result<BenchReport, RunError> {
    let (ns, flops, fma_instructions, jacobian_flops) = match model {
        BenchModel::Spacecraft => {
            let m = Spacecraft::new(&SpacecraftParams::default())?;
            let g = m.generated();
            let jac = |y: &[f64; 12], out: &mut [[f64; 12]; 12]| g.rhs_jacobian(0.0, y, out);
            (
                measure_model(&m, &jac, 1800.0, seconds)?,
                SPACECRAFT_RHS_FLOPS,
                SPACECRAFT_RHS_FMA_INSTRUCTIONS,
                GenSpacecraft::RHS_JACOBIAN_FLOPS,
            )
        }
        BenchModel::Wheels => {
            let m = Wheels::new(&WheelsParams::default())?;
            let g = m.generated();
            let jac = |y: &[f64; 12], out: &mut [[f64; 12]; 12]| g.rhs_jacobian(0.0, y, out);
            (
                measure_model(&m, &jac, 5.0, seconds)?,
                WHEELS_RHS_FLOPS,
                WHEELS_RHS_FMA_INSTRUCTIONS,
                GenWheels::RHS_JACOBIAN_FLOPS,
            )
        }
    };
    let [generated, generated_unfused, generic, traditional, jacobian] = ns;
    Ok(BenchReport {
        model,
        generated: generated.0,
        generated_unfused: generated_unfused.0,
        fma: fma::fused(),
        generic: generic.0,
        traditional: traditional.0,
        jacobian: jacobian.0,
        jacobian_flops,
        spread: [
            generated.1,
            generated_unfused.1,
            generic.1,
            traditional.1,
            jacobian.1,
        ],
        seconds,
        generated_flops: flops,
        generated_fma_instructions: fma_instructions,
        machine: machine(),
    })
}

impl BenchReport {
    /// `{"model", "ns_per_eval": {"generated", "generic", "traditional", "generated_unfused",
    /// "jacobian"}, "spread": {same keys}, "seconds_per_variant", "flops": {"generated",
    /// "jacobian"},
    /// "fma": {"used", "instructions"}, "machine"}`.
    pub fn to_json(&self) -> String {
        json!({
            "model": self.model.name(),
            "ns_per_eval": {
                "generated": self.generated,
                "generic": self.generic,
                "traditional": self.traditional,
                "generated_unfused": self.generated_unfused,
                "jacobian": self.jacobian,
            },
            "spread": {
                "generated": self.spread[0],
                "generated_unfused": self.spread[1],
                "generic": self.spread[2],
                "traditional": self.spread[3],
                "jacobian": self.spread[4],
            },
            "seconds_per_variant": self.seconds,
            "flops": { "generated": self.generated_flops, "jacobian": self.jacobian_flops },
            "fma": { "used": self.fma, "instructions": self.generated_fma_instructions },
            "machine": self.machine,
        })
        .to_string()
    }

    /// A small table with the ratios.
    pub fn to_table(&self) -> String {
        format!(
            "{} right-hand side, ns per evaluation (median of interleaved batches, {} s each; \
             ± spread = interquartile range / median) on {}\n\
             \x20 generated   {:>12.1} ±{:>4.1} %  ({} flops; {})\n\
             \x20 generic     {:>12.1} ±{:>4.1} %  ({:.0}x the generated)\n\
             \x20 traditional {:>12.1} ±{:>4.1} %  (generated = {:.2}x this)\n\
             \x20 generated without FMA {:>6.1} ±{:>4.1} %  ({} flops as {} instructions)\n\
             \x20 jacobian    {:>12.1} ±{:>4.1} %  (rhs_jacobian, {} flops; {:.2}x the generated)\n",
            self.model.name(),
            self.seconds,
            self.machine,
            self.generated,
            100.0 * self.spread[0],
            self.generated_flops,
            if self.fma {
                format!(
                    "{} instructions with hardware FMA",
                    self.generated_fma_instructions
                )
            } else {
                "no hardware FMA on this CPU".to_string()
            },
            self.generic,
            100.0 * self.spread[2],
            self.generic / self.generated,
            self.traditional,
            100.0 * self.spread[3],
            self.generated / self.traditional,
            self.generated_unfused,
            100.0 * self.spread[1],
            self.generated_flops,
            self.generated_flops,
            self.jacobian,
            100.0 * self.spread[4],
            self.jacobian_flops,
            self.jacobian / self.generated,
        )
    }
}
