//! Campaign samples on lanes: L spacecraft samples integrated together by
//! `cayley_runtime::ensemble::ode45_each`, `ensemble::dop853_each` (or `ensemble::rk4`) over the
//! generated lane kernel ([`SpacecraftLanes`]), each lane with its own steps (MATLAB's, or
//! Hairer's for DOP853), so every sample's output points,
//! statistics and failure are those of its scalar run ([`super::sample::run_batch`] with
//! lanes = 1) bit for bit.
//!
//! Per output point only what the campaign reads is computed — the traditional state, the
//! energy, the angle (the scalar path's [`crate::run`] driver also builds q̇ and the conserved
//! quantities for its general output). The scalar driver's singularity check (|s| past
//! [`CHART_LIMIT`] after an accepted step) is kept: after every accepted step but the last
//! (where the state maps are applied) and at the final output point; and so is its other
//! branch, an integrator failure while |s| is past [`NEAR_CHART_LIMIT`] reported as the
//! singularity (`EachSink::failed` gives the stepper's state at the failure).

use std::cell::Cell;

use cayley_runtime::ensemble::{self, EachSink, LaneSystem, Lanes};
use cayley_runtime::ode::{Options, Tolerance};
use cayley_runtime::RhsError;

use crate::generated::spacecraft::Spacecraft as Generated;
use crate::generated::spacecraft_lanes::SpacecraftLanes;
use crate::run::{initial_states, ChartLimit, RunError, CHART_LIMIT, NEAR_CHART_LIMIT};
use crate::scenario::{Method, ModelKind};
use crate::spacecraft::Spacecraft;

use super::sample::{draw, Job, SampleResult, SampleSink};

/// Whether a job's samples can run on lanes: the spacecraft (the model with a lane kernel),
/// whatever its integrator (`ode45`, DOP853, RK4).
pub fn supported(job: &Job) -> bool {
    job.base.model == ModelKind::Spacecraft
}

/// The lane system: the lane kernel, each lane's generated model (for its state map) and the
/// singularity check.
struct Sys<const L: usize> {
    lanes: SpacecraftLanes<L>,
    models: [Generated; L],
    maps: bool,
    /// Lane k's singularity message, once reached.
    singular: [Cell<Option<String>>; L],
}

impl<const L: usize> Sys<L> {
    /// The scalar driver's singularity check of lane k's Cayley state `z` at `t`.
    fn check(&self, k: usize, t: f64, z: &[f64; 12]) -> bool {
        let size = ChartLimit::MRP.size(z);
        if size > CHART_LIMIT {
            self.singular[k].set(Some(ChartLimit::MRP.message(size, t)));
            return false;
        }
        true
    }
}

impl<const L: usize> LaneSystem<12, L> for Sys<L> {
    fn rhs(
        &self,
        t: Lanes<L>,
        y: &[Lanes<L>; 12],
        dydt: &mut [Lanes<L>; 12],
    ) -> [Option<RhsError>; L] {
        self.lanes.rhs_lanes(t, y, dydt)
    }

    fn map_lane(&self, t: f64, k: usize, y: &mut [f64; 12]) -> bool {
        if !self.check(k, t, y) {
            // A non-finite image ends the lane; the campaign reports the singularity.
            *y = [f64::NAN; 12];
            return true;
        }
        self.maps && self.models.get(k).is_some_and(|m| m.map_state(t, y))
    }
}

/// The lanes' metric sinks (`None`: an inactive lane).
struct Sinks<'a, const L: usize> {
    sinks: [Option<SampleSink<'a>>; L],
    models: &'a [Option<Spacecraft>; L],
    sys: &'a Sys<L>,
    tf: f64,
}

impl<const L: usize> EachSink<12> for Sinks<'_, L> {
    fn output(&mut self, lane: usize, _index: usize, t: f64, z: &[f64; 12]) {
        if let (Some(sink), Some(m)) = (&mut self.sinks[lane], &self.models[lane]) {
            if t == self.tf && !self.sys.check(lane, t, z) {
                return;
            }
            let trad = m.from_cayley(z);
            sink.add(t, &trad, m.energy(&trad));
        }
    }

    /// The other branch of the scalar driver's singularity check: an integrator failure while
    /// the MRPs are past [`NEAR_CHART_LIMIT`] is reported as the singularity (at the stepper's
    /// state and time when its step failed).
    fn failed(&mut self, lane: usize, t: f64, z: &[f64; 12]) {
        let size = ChartLimit::MRP.size(z);
        if size > NEAR_CHART_LIMIT {
            self.sys.singular[lane].set(Some(ChartLimit::MRP.message(size, t)));
        }
    }
}

/// Runs `indices` in groups of L lanes; results in the order of `indices`.
pub fn run_batch<const L: usize>(job: &Job, indices: &[usize]) -> Vec<SampleResult> {
    let mut out = Vec::with_capacity(indices.len());
    for chunk in indices.chunks(L) {
        run_group::<L>(job, chunk, &mut out);
    }
    out
}

/// One group of at most L samples.
fn run_group<const L: usize>(job: &Job, chunk: &[usize], out: &mut Vec<SampleResult>) {
    let mut results: Vec<SampleResult> = Vec::with_capacity(L);
    let mut models: [Option<Spacecraft>; L] = core::array::from_fn(|_| None);
    let mut z0 = [[0.0; 12]; L];
    for (k, &index) in chunk.iter().enumerate() {
        let (mut result, scenario) = draw(job, index);
        if let Some(sc) = scenario {
            let m = Spacecraft::new(&sc.spacecraft)
                .map_err(RunError::from)
                .and_then(|m| Ok((initial_states(&m).map_err(RunError::from)?.1, m)));
            match m {
                Ok((z, m)) => {
                    z0[k] = z;
                    models[k] = Some(m);
                }
                Err(e) => SampleSink::new(job).finish(Err(e), &mut result),
            }
        }
        results.push(result);
    }
    let active: [bool; L] = core::array::from_fn(|k| models[k].is_some());
    // An inactive lane computes with the first active lane's model (harmless values).
    let first = models.iter().flatten().next().map(Spacecraft::generated);
    let generated: [Generated; L] = core::array::from_fn(|k| {
        models[k]
            .as_ref()
            .map(Spacecraft::generated)
            .or(first)
            .unwrap_or_default()
    });
    let sys = Sys {
        lanes: SpacecraftLanes::from_models(&generated),
        models: generated,
        maps: job.base.integrator.state_maps,
        singular: core::array::from_fn(|_| Cell::new(None)),
    };
    let it = &job.base.integrator;
    let mut opts = Options::<12>::with_tolerances(it.rtol, it.atol);
    opts.atol = Tolerance::Scalar(it.atol);
    opts.refine = it.refine;
    opts.max_steps = it.max_steps;
    opts.output_times = job.base.output.times.clone();
    let tf = job.base.duration;
    let mut sinks = Sinks {
        sinks: core::array::from_fn(|k| active[k].then(|| SampleSink::new(job))),
        models: &models,
        sys: &sys,
        tf,
    };
    let outcomes = match it.method {
        Method::Rk4 => {
            let times = opts.output_times.as_deref().unwrap_or(&[]);
            ensemble::rk4(&sys, 0.0, tf, &z0, active, it.step, times, &mut sinks)
        }
        Method::Ode45 => ensemble::ode45_each(&sys, 0.0, tf, &z0, active, &opts, &mut sinks),
        Method::Dop853 => ensemble::dop853_each(&sys, 0.0, tf, &z0, active, &opts, &mut sinks),
    };
    for (k, (outcome, result)) in outcomes.into_iter().zip(&mut results).enumerate() {
        let Some(sink) = sinks.sinks[k].take() else {
            continue;
        };
        let run = match (sys.singular[k].take(), outcome) {
            (Some(message), _) => Err(RunError::Singularity(message)),
            (None, Ok(stats)) => Ok(stats),
            (None, Err(e)) => Err(RunError::Integration(e)),
        };
        sink.finish(run, result);
    }
    out.extend(results);
}
