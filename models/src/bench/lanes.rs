//! `cayley bench --campaign SCENARIO`: one-orbit samples of a spacecraft campaign integrated
//! one at a time and on L = 4 lanes, measured interleaved in one process like the right-hand
//! sides (round-robin batches, median over rounds), so that the per-sample speed-ups of the
//! lane integrators (issue 13's lockstep target) are same-run ratios that this machine's drift
//! moves together.
//!
//! The samples are the campaign's first four (its dispersions, integrator tolerances, duration
//! and output times). Measured per sample: the scalar `ode45` and DOP853 steppers through the
//! driver (`solve_with`, what a campaign runs one sample at a time), `ode45_each` and
//! `dop853_each` (each lane its own steps, what campaigns on lanes run) and the common-step
//! `ode45` (one step for all lanes). Every run keeps only the last output point, so the output
//! path costs the same in all of them.

use std::hint::black_box;
use std::path::PathBuf;

use cayley_runtime::ensemble::{self, lane_of, EachSink, LaneSink, Lanes};
use cayley_runtime::ode::{solve_with, Dop853, Ode45, Options, OutputMode, Stepper};
use serde_json::json;

use super::{machine, measure, Bench, Runs as Orbits};
use crate::campaign::dispersions::draw_sample;
use crate::campaign::{self, lockstep, CampaignArgs, CampaignError};
use crate::generated::spacecraft::Spacecraft as Generated;
use crate::generated::spacecraft_lanes::SpacecraftLanes;
use crate::run::initial_states;
use crate::spacecraft::Spacecraft;

/// The lanes measured.
const L: usize = 4;

/// The variants, in report order.
const NAMES: [&str; 5] = [
    "scalar ode45",
    "ode45_each, L = 4",
    "common-step ode45, L = 4",
    "scalar DOP853",
    "dop853_each, L = 4",
];

/// What `cayley bench --campaign` measured: µs per sample of each variant (median over rounds)
/// and the spread of its batches.
#[derive(Debug, Clone, PartialEq)]
pub struct LanesReport {
    /// The scenario.
    pub scenario: String,
    /// µs per sample and spread, in [`NAMES`] order.
    pub per_sample: [(f64, f64); 5],
    /// The seconds each variant was measured for.
    pub seconds: f64,
    /// The CPU.
    pub machine: String,
}

impl LanesReport {
    /// The speed-ups per sample of the lane integrators over the scalar stepper of their
    /// method: `ode45_each`, common-step `ode45` (both ÷ scalar `ode45`), `dop853_each`
    /// (÷ scalar DOP853).
    pub fn speedups(&self) -> [f64; 3] {
        let p = &self.per_sample;
        [p[0].0 / p[1].0, p[0].0 / p[2].0, p[3].0 / p[4].0]
    }

    /// One JSON object: `{"scenario", "lanes", "us_per_sample": {…}, "speedup": {…},
    /// "spread": {…}, "seconds", "machine"}`.
    pub fn to_json(&self) -> String {
        let keys = [
            "scalar_ode45",
            "ode45_each",
            "common_step_ode45",
            "scalar_dop853",
            "dop853_each",
        ];
        let map = |f: &dyn Fn(usize) -> f64| -> serde_json::Map<String, serde_json::Value> {
            keys.iter()
                .enumerate()
                .map(|(i, k)| (k.to_string(), json!(f(i))))
                .collect()
        };
        let s = self.speedups();
        json!({
            "scenario": self.scenario,
            "lanes": L,
            "us_per_sample": map(&|i| self.per_sample[i].0),
            "spread": map(&|i| self.per_sample[i].1),
            "speedup": { "ode45_each": s[0], "common_step_ode45": s[1], "dop853_each": s[2] },
            "seconds": self.seconds,
            "machine": self.machine,
        })
        .to_string()
    }

    /// The table `cayley bench --campaign` prints.
    pub fn to_table(&self) -> String {
        let s = self.speedups();
        let speedup = [None, Some(s[0]), Some(s[1]), None, Some(s[2])];
        let mut t = format!(
            "one-orbit samples of {} (µs per sample, median of interleaved rounds, {} s each; {})\n",
            self.scenario, self.seconds, self.machine
        );
        for (i, name) in NAMES.iter().enumerate() {
            let (us, spread) = self.per_sample[i];
            t += &format!("  {name:<26} {us:>9.1} µs ±{:>4.1} %", 100.0 * spread);
            if let Some(x) = speedup[i] {
                t += &format!("  {x:.2}× faster per sample than its scalar stepper");
            }
            t.push('\n');
        }
        t
    }
}

/// The last output point of every lane.
struct Last([[f64; 12]; L]);

impl EachSink<12> for Last {
    fn output(&mut self, lane: usize, _i: usize, _t: f64, y: &[f64; 12]) {
        self.0[lane] = *y;
    }
}

impl LaneSink<12, L> for Last {
    fn output(&mut self, _i: usize, _t: f64, y: &[Lanes<L>; 12], _a: &[bool; L]) {
        self.0 = core::array::from_fn(|k| lane_of(y, k));
    }
}

/// Runs the scalar stepper of each sample to its end through the driver.
fn scalar<S: Stepper<12>>(runs: impl Iterator<Item = S>, times: &[f64]) {
    for mut st in runs {
        let mut last = [0.0; 12];
        let mut sink = |_t: f64, y: &[f64; 12]| last = *y;
        let r = solve_with(&mut st, OutputMode::Times(times), &mut [], &mut sink);
        black_box((r.is_ok(), last));
    }
}

/// Measures the first four samples of the campaign `scenario` (a spacecraft campaign) for
/// `seconds` per variant.
pub fn run(scenario: &str, seconds: f64) -> Result<LanesReport, CampaignError> {
    let args = CampaignArgs {
        scenario: scenario.to_string(),
        samples: Some(L),
        threads: Some(1),
        lanes: Some(L),
        out: PathBuf::new(),
        resume: false,
        shard: None,
        stop_after: None,
        progress: false,
    };
    let (job, _) = campaign::load(&args)?;
    if !lockstep::supported(&job) {
        return Err(CampaignError {
            message: format!("--campaign: {scenario} is not a spacecraft campaign (the model with a lane kernel)"),
            code: 2,
        });
    }
    let mut models = Vec::with_capacity(L);
    let mut z0 = [[0.0; 12]; L];
    for (k, start) in z0.iter_mut().enumerate() {
        let d = draw_sample(&job.base, &job.spec, k);
        let m = Spacecraft::new(&d.scenario.spacecraft).map_err(|e| CampaignError {
            message: format!("--campaign: sample {k}: {e}"),
            code: 2,
        })?;
        let (_, z) = initial_states(&m).map_err(|e| CampaignError {
            message: format!("--campaign: sample {k}: {e}"),
            code: 2,
        })?;
        models.push(m.generated());
        *start = z;
    }
    let models: [Generated; L] = core::array::from_fn(|k| models[k]);
    let sys = SpacecraftLanes::<L>::from_models(&models);
    let it = &job.base.integrator;
    let mut opts = Options::with_tolerances(it.rtol, it.atol);
    opts.output_times = job.base.output.times.clone();
    let (tf, times) = (
        job.base.duration,
        job.base.output.times.clone().unwrap_or_default(),
    );
    let set_up = |e| CampaignError {
        message: format!("--campaign: {e}"),
        code: 2,
    };
    // Every sample's steppers are set up once here, so that a bad set-up is an error (the
    // measured runs below skip none).
    for (m, z) in models.iter().zip(z0) {
        Ode45::new(m, 0.0, tf, z, &opts).map_err(set_up)?;
        Dop853::new(m, 0.0, tf, z, &opts).map_err(set_up)?;
    }
    let new_ode45 = |k: usize| Ode45::new(&models[k], 0.0, tf, z0[k], &opts).ok();
    let new_dop853 = |k: usize| Dop853::new(&models[k], 0.0, tf, z0[k], &opts).ok();
    let scalar_ode45 = || scalar((0..L).filter_map(new_ode45), &times);
    let scalar_dop853 = || scalar((0..L).filter_map(new_dop853), &times);
    let lanes = |f: &dyn Fn(&mut Last)| {
        let mut sink = Last([[0.0; 12]; L]);
        f(&mut sink);
        black_box(sink.0);
    };
    let each = || {
        lanes(&|s| {
            drop(black_box(ensemble::ode45_each(
                &sys, 0.0, tf, &z0, [true; L], &opts, s,
            )))
        })
    };
    let common = || {
        lanes(&|s| {
            drop(black_box(ensemble::ode45(
                &sys, 0.0, tf, &z0, [true; L], &opts, s,
            )))
        })
    };
    let dop_each = || {
        lanes(&|s| {
            drop(black_box(ensemble::dop853_each(
                &sys, 0.0, tf, &z0, [true; L], &opts, s,
            )))
        })
    };
    let cases: [&dyn Bench; 5] = [
        &Orbits(&scalar_ode45),
        &Orbits(&each),
        &Orbits(&common),
        &Orbits(&scalar_dop853),
        &Orbits(&dop_each),
    ];
    let ns = measure(&cases, seconds);
    Ok(LanesReport {
        scenario: scenario.to_string(),
        per_sample: core::array::from_fn(|i| (ns[i].0 / L as f64 / 1e3, ns[i].1)),
        seconds,
        machine: machine(),
    })
}
