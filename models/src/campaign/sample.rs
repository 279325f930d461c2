//! One campaign sample: draw its inputs, integrate it (the generated Cayley form, through the same
//! driver as `cayley simulate`, at the campaign's output times), and reduce it to its metrics.
//!
//! [`run_batch`] takes a batch of sample indices: today it integrates them one after the other
//! (lanes = 1); a lockstep integrator over L lanes can replace its body without touching the
//! callers.

use nalgebra::Vector3;

use crate::kinematics::{crp_angle, mrp_angle};
use crate::run::{simulate_into, CayleyImpl, Control, Formulation, Point, PointSink};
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
}

impl Job {
    /// The number of output times.
    pub fn times(&self) -> usize {
        self.base.output.times.as_ref().map_or(0, Vec::len)
    }
}

/// Collects a sample's metrics from its output points.
struct SampleSink<'a> {
    job: &'a Job,
    /// `series[m][k]`.
    series: Vec<Vec<f64>>,
    e0: Option<f64>,
    energy: f64,
    max_angle: (f64, f64),
    last: Vec<f64>,
}

impl PointSink for SampleSink<'_> {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        let e0 = *self.e0.get_or_insert(p.energy);
        let angle = self.job.info.angle_deg(p.traditional);
        if self.last.is_empty() || angle > self.max_angle.0 {
            self.max_angle = (angle, p.t);
        }
        for (m, q) in self.job.quantities.iter().enumerate() {
            self.series[m].push(match q {
                Quantity::Angle => angle,
                Quantity::EnergyChange => p.energy - e0,
                Quantity::State(i) => p.traditional[*i],
            });
        }
        self.energy = p.energy;
        self.last.clear();
        self.last.extend_from_slice(p.traditional);
        Ok(())
    }
}

/// Runs one sample with drawn inputs.
fn run_one(job: &Job, index: usize) -> SampleResult {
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
        return result;
    }
    let mut sink = SampleSink {
        job,
        series: vec![Vec::with_capacity(job.times()); job.quantities.len()],
        e0: None,
        energy: 0.0,
        max_angle: (0.0, 0.0),
        last: Vec::new(),
    };
    let run = simulate_into(
        &drawn.scenario,
        Formulation::Cayley,
        CayleyImpl::Generated,
        &mut sink,
        Control::default(),
    );
    result.outcome = match run {
        Err(e) => Outcome::Failed(one_line(&e.to_string())),
        Ok(stats) if stats.output_points != job.times() => Outcome::Failed(format!(
            "delivered {} of {} output points",
            stats.output_points,
            job.times()
        )),
        Ok(stats) => {
            result.series = sink.series.concat();
            Outcome::Ok(Metrics {
                max_angle_deg: sink.max_angle.0,
                max_angle_time: sink.max_angle.1,
                final_state: sink.last,
                energy_change: sink.energy - sink.e0.unwrap_or(sink.energy),
                accepted_steps: stats.accepted_steps,
                failed_steps: stats.failed_steps,
                evaluations: stats.function_evaluations,
            })
        }
    };
    result
}

/// A message on one line.
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Runs a batch of samples and returns their results in the batch's order. Each sample's result
/// depends on the job and its index alone.
pub fn run_batch(job: &Job, indices: &[usize]) -> Vec<SampleResult> {
    indices.iter().map(|&i| run_one(job, i)).collect()
}
