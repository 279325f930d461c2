//! One campaign sample: draw its inputs, integrate it (the generated Cayley form, through the same
//! driver as `cayley simulate`, at the campaign's output times), and reduce it to its metrics.
//!
//! [`run_batch`] takes a batch of sample indices: with [`Job::lanes`] > 1 and a model that has a
//! lane kernel (the spacecraft with `ode45` or RK4) it integrates them L at a time on lanes
//! ([`super::lockstep`]), otherwise one after the other. Either way each sample's result is the
//! scalar integration's bit for bit (the lanes run `cayley_runtime::ensemble::ode45_each`, each
//! lane with its own steps), so it depends on the job and the sample's index alone.

use nalgebra::Vector3;

use crate::kinematics::{crp_angle, mrp_angle};
use cayley_runtime::ode::Stats;

use crate::run::{simulate_into, CayleyImpl, Control, Formulation, Point, PointSink, RunError};
use crate::scenario::{ModelKind, Scenario};
use crate::wheels::Attitude;

use super::dispersions::{draw_sample, CampaignSpec};

/// What a model's campaign follows: the names of its traditional state's components and how its
/// attitude angle is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelInfo {
    /// The traditional state's component names (samples.csv `final_<name>`, metric names).
    pub state_names: &'static [&'static str; 12],
    /// What `angle` is.
    pub angle_label: &'static str,
    /// The attitude's chart: MRPs (true) or CRPs.
    mrp: bool,
}

impl ModelInfo {
    /// The info of a scenario's model (`None`: the translation, which has no campaign).
    pub fn of(sc: &Scenario) -> Option<Self> {
        match (sc.model, sc.wheels.attitude) {
            (ModelKind::Spacecraft, _) => Some(Self {
                state_names: &[
                    "s1", "s2", "s3", "w1", "w2", "w3", "x1", "x2", "x3", "v1", "v2", "v3",
                ],
                angle_label: "angle from LVLH (deg)",
                mrp: true,
            }),
            (ModelKind::Wheels, a) => Some(Self {
                state_names: if a == Attitude::Mrp {
                    &WHEEL_NAMES_MRP
                } else {
                    &WHEEL_NAMES_CRP
                },
                angle_label: "attitude angle (deg)",
                mrp: a == Attitude::Mrp,
            }),
            (ModelKind::Translation, _) => None,
        }
    }

    /// The attitude angle (deg) of a traditional state: the principal angle of its first three
    /// components (for the spacecraft, the angle of the body from LVLH).
    pub fn angle_deg(&self, y: &[f64]) -> f64 {
        let p = Vector3::new(y[0], y[1], y[2]);
        if self.mrp {
            mrp_angle(&p).to_degrees()
        } else {
            crp_angle(&p).to_degrees()
        }
    }

    /// The quantity named `name`, or an error listing the names.
    pub fn quantity(&self, name: &str) -> Result<Quantity, String> {
        match name {
            "angle" => Ok(Quantity::Angle),
            "energy_change" => Ok(Quantity::EnergyChange),
            _ => self
                .state_names
                .iter()
                .position(|n| *n == name)
                .map(Quantity::State)
                .ok_or_else(|| {
                    format!(
                        "unknown quantity `{name}` (one of: angle, energy_change, {})",
                        self.state_names.join(", ")
                    )
                }),
        }
    }
}

const WHEEL_NAMES_CRP: [&str; 12] = [
    "q1",
    "q2",
    "q3",
    "w1",
    "w2",
    "w3",
    "theta1",
    "theta2",
    "theta3",
    "theta_dot1",
    "theta_dot2",
    "theta_dot3",
];
const WHEEL_NAMES_MRP: [&str; 12] = [
    "s1",
    "s2",
    "s3",
    "w1",
    "w2",
    "w3",
    "theta1",
    "theta2",
    "theta3",
    "theta_dot1",
    "theta_dot2",
    "theta_dot3",
];

/// A quantity followed at every output time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// The attitude angle, deg ([`ModelInfo::angle_deg`]).
    Angle,
    /// The energy minus its value at the first output time, J.
    EnergyChange,
    /// A component of the traditional state.
    State(usize),
}

/// The metrics of a sample that ran to the end.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// The largest attitude angle over the output times, deg.
    pub max_angle_deg: f64,
    /// Its time, s.
    pub max_angle_time: f64,
    /// The traditional state at the last output time.
    pub final_state: Vec<f64>,
    /// Energy at the last output time minus at the first, J.
    pub energy_change: f64,
    /// Accepted steps.
    pub accepted_steps: usize,
    /// Rejected step attempts.
    pub failed_steps: usize,
    /// Right-hand-side evaluations.
    pub evaluations: usize,
}

/// How a sample ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// It ran to the end.
    Ok(Metrics),
    /// Its integration failed (the reason, one line).
    Failed(String),
    /// Its inputs were invalid in every draw (the reason).
    Rejected(String),
}

/// One finished sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleResult {
    /// Its index in the campaign.
    pub index: usize,
    /// Draws its inputs took.
    pub draws: usize,
    /// Its drawn inputs ([`CampaignSpec::input_columns`]).
    pub inputs: Vec<f64>,
    /// Its outcome.
    pub outcome: Outcome,
    /// The metrics at every output time, metric by metric (empty unless it ran to the end).
    pub series: Vec<f64>,
}

/// What every sample of a campaign shares.
#[derive(Debug, Clone)]
pub struct Job {
    /// The nominal scenario, with the campaign's output times.
    pub base: Scenario,
    /// The campaign.
    pub spec: CampaignSpec,
    /// The model.
    pub info: ModelInfo,
    /// The followed quantities (from `spec.metrics`).
    pub quantities: Vec<Quantity>,
    /// Samples integrated together on lanes (1, 4 or 8; `--lanes`); 1 for models without a lane
    /// kernel.
    pub lanes: usize,
}

impl Job {
    /// The number of output times.
    pub fn times(&self) -> usize {
        self.base.output.times.as_ref().map_or(0, Vec::len)
    }
}

/// Collects a sample's metrics from its output points.
pub(super) struct SampleSink<'a> {
    job: &'a Job,
    /// `series[m][k]`.
    series: Vec<Vec<f64>>,
    e0: Option<f64>,
    energy: f64,
    max_angle: (f64, f64),
    last: Vec<f64>,
}

impl<'a> SampleSink<'a> {
    /// An empty sink.
    pub(super) fn new(job: &'a Job) -> Self {
        SampleSink {
            job,
            series: vec![Vec::with_capacity(job.times()); job.quantities.len()],
            e0: None,
            energy: 0.0,
            max_angle: (0.0, 0.0),
            last: Vec::new(),
        }
    }

    /// One output point: time, traditional state, energy.
    pub(super) fn add(&mut self, t: f64, traditional: &[f64], energy: f64) {
        let e0 = *self.e0.get_or_insert(energy);
        let angle = self.job.info.angle_deg(traditional);
        if self.last.is_empty() || angle > self.max_angle.0 {
            self.max_angle = (angle, t);
        }
        for (m, q) in self.job.quantities.iter().enumerate() {
            self.series[m].push(match q {
                Quantity::Angle => angle,
                Quantity::EnergyChange => energy - e0,
                Quantity::State(i) => traditional[*i],
            });
        }
        self.energy = energy;
        self.last.clear();
        self.last.extend_from_slice(traditional);
    }

    /// The outcome of the integration that fed this sink, into `result`.
    pub(super) fn finish(self, run: Result<Stats, RunError>, result: &mut SampleResult) {
        let times = self.job.times();
        result.outcome = match run {
            Err(e) => Outcome::Failed(one_line(&e.to_string())),
            Ok(stats) if stats.output_points != times => Outcome::Failed(format!(
                "delivered {} of {} output points",
                stats.output_points, times
            )),
            Ok(stats) => {
                result.series = self.series.concat();
                Outcome::Ok(Metrics {
                    max_angle_deg: self.max_angle.0,
                    max_angle_time: self.max_angle.1,
                    final_state: self.last,
                    energy_change: self.energy - self.e0.unwrap_or(self.energy),
                    accepted_steps: stats.accepted_steps,
                    failed_steps: stats.failed_steps,
                    evaluations: stats.function_evaluations,
                })
            }
        };
    }
}

impl PointSink for SampleSink<'_> {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        self.add(p.t, p.traditional, p.energy);
        Ok(())
    }
}

/// Sample `index`'s drawn inputs and its result so far (`Rejected` when no draw was valid),
/// with the drawn scenario when it is to be integrated.
pub(super) fn draw(job: &Job, index: usize) -> (SampleResult, Option<Scenario>) {
    let drawn = draw_sample(&job.base, &job.spec, index);
    let mut result = SampleResult {
        index,
        draws: drawn.draws,
        inputs: drawn.inputs,
        outcome: Outcome::Rejected(String::new()),
        series: Vec::new(),
    };
    if let Some(reason) = drawn.rejected {
        result.outcome = Outcome::Rejected(reason);
        return (result, None);
    }
    (result, Some(drawn.scenario))
}

/// Runs one sample with drawn inputs.
fn run_one(job: &Job, index: usize) -> SampleResult {
    let (mut result, scenario) = draw(job, index);
    let Some(scenario) = scenario else {
        return result;
    };
    let mut sink = SampleSink::new(job);
    let run = simulate_into(
        &scenario,
        Formulation::Cayley,
        CayleyImpl::Generated,
        &mut sink,
        Control::default(),
    );
    sink.finish(run, &mut result);
    result
}

/// A message on one line.
pub(super) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Runs a batch of samples and returns their results in the batch's order. Each sample's result
/// depends on the job and its index alone.
pub fn run_batch(job: &Job, indices: &[usize]) -> Vec<SampleResult> {
    match job.lanes {
        4 if super::lockstep::supported(job) => super::lockstep::run_batch::<4>(job, indices),
        8 if super::lockstep::supported(job) => super::lockstep::run_batch::<8>(job, indices),
        _ => indices.iter().map(|&i| run_one(job, i)).collect(),
    }
}
