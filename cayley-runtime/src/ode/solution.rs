//! [`Solution`] and [`Stats`]: the collected result of an integration, and the [`Sink`] that
//! collects it.

use super::driver::Sink;
use super::events::EventHit;

/// Work statistics of an integration (MATLAB's `nsteps`, `nfailed`, `nfevals`, plus the number
/// of output points and of state maps).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted_steps: usize,
    /// Rejected step attempts.
    pub failed_steps: usize,
    /// Evaluations of the right-hand side (including the one at `t0`).
    pub function_evaluations: usize,
    /// Points delivered to the output (including `t0` when it is an output point).
    pub output_points: usize,
    /// Accepted steps after which the system's [state map](crate::OdeSystem::map_state) moved
    /// the state to an equivalent description. Each costs one right-hand-side evaluation at the
    /// mapped state (included in `function_evaluations`).
    pub state_maps: usize,
}

impl Stats {
    /// Attempted steps: accepted plus failed.
    pub fn attempted_steps(&self) -> usize {
        self.accepted_steps + self.failed_steps
    }
}

/// The output of an integration collected into vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<const D: usize> {
    /// Output times, in the order produced.
    pub t: Vec<f64>,
    /// The state at each output time.
    pub y: Vec<[f64; D]>,
    /// Work statistics.
    pub stats: Stats,
    /// Event occurrences in the order found.
    pub events: Vec<EventHit<D>>,
    /// Whether a terminal event ended the integration before `tf`.
    pub terminated_by_event: bool,
}

impl<const D: usize> Solution<D> {
    /// The last output time and state, if any output was produced.
    pub fn last(&self) -> Option<(f64, &[f64; D])> {
        Some((*self.t.last()?, self.y.last()?))
    }
}

/// A [`Sink`] that appends every output point and event to vectors; used by the convenience
/// functions that return a [`Solution`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Collector<const D: usize> {
    pub(crate) t: Vec<f64>,
    pub(crate) y: Vec<[f64; D]>,
    pub(crate) events: Vec<EventHit<D>>,
}

impl<const D: usize> Sink<D> for Collector<D> {
    fn output(&mut self, t: f64, y: &[f64; D]) {
        self.t.push(t);
        self.y.push(*y);
    }

    fn event(&mut self, hit: &EventHit<D>) {
        self.events.push(*hit);
    }
}
