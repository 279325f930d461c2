//! The driver shared by all integrators: it runs a [`Stepper`] to the end, produces output
//! points (refined steps or user-given times, MATLAB's two output modes) from the dense output,
//! locates [events](super::events) and stops on terminal ones, and hands everything to a
//! [`Sink`]. It allocates nothing; the convenience functions that return a
//! [`Solution`](super::Solution) use a collecting sink.

use super::error::IntegrationError;
use super::events::{find_root, Event, EventHit};
use super::options::validate_output_times;
use super::solution::Stats;
use super::stepper::Stepper;

/// Where output points go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputMode<'a> {
    /// The initial point, then per accepted step `n − 1` points evenly spaced inside the step
    /// (from the dense output) followed by the step's end: MATLAB's `Refine = n` (n ≥ 1).
    Refine(usize),
    /// Exactly these times (strictly monotone, inside `[t0, tf]`); a time equal to a step's end
    /// takes the step's state, others come from the dense output.
    Times(&'a [f64]),
}

/// Receives output points and event occurrences.
///
/// Within one step, its events are reported before its output points. Closures
/// `FnMut(f64, &[f64; D])` are sinks that ignore events.
pub trait Sink<const D: usize> {
    /// One output point.
    fn output(&mut self, t: f64, y: &[f64; D]);
    /// One event occurrence (default: ignored).
    fn event(&mut self, hit: &EventHit<D>) {
        let _ = hit;
    }
}

impl<const D: usize, F: FnMut(f64, &[f64; D])> Sink<D> for F {
    fn output(&mut self, t: f64, y: &[f64; D]) {
        self(t, y)
    }
}

/// How a driven integration ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// Work statistics, including the number of output points.
    pub stats: Stats,
    /// Whether a terminal event stopped the run before `tf`.
    pub terminated_by_event: bool,
    /// The time the run ended at (`tf`, or the terminal event's time).
    pub t_end: f64,
}

/// Runs `stepper` from its initial point to its final time (or a terminal event), sending output
/// points and event occurrences to `sink`. No heap allocation happens here.
///
/// The stepper must not have taken a step yet. Event functions are evaluated at the initial
/// point first; a zero there is not an event.
///
/// # State maps
/// After each accepted step except the last, once that step's events and output points have
/// been produced from its own continuous extension (so in the chart it was computed in, its end
/// point included), the driver calls [`Stepper::map_state`]. If the system's
/// [map](crate::OdeSystem::map_state) changed the state, the stepper restarts there and every
/// event function is re-evaluated at the mapped state as if it were a new initial point, so a
/// jump of a chart-dependent event function across the map is not a crossing. A terminal event
/// ends the run before any map; the initial state is never mapped.
pub fn solve_with<const D: usize, St, K>(
    stepper: &mut St,
    mode: OutputMode<'_>,
    events: &mut [Event<'_, D>],
    sink: &mut K,
) -> Result<RunSummary, IntegrationError>
where
    St: Stepper<D> + ?Sized,
    K: Sink<D> + ?Sized,
{
    let t0 = stepper.t();
    let tf = stepper.t_final();
    let tdir = (tf - t0).signum();
    if stepper.stats().accepted_steps > 0 || stepper.is_finished() {
        return Err(IntegrationError::InvalidInput(
            "solve_with needs a stepper that has not taken a step yet".into(),
        ));
    }
    let mut out = Output {
        sink,
        points: 0,
        next: 0,
    };
    match mode {
        OutputMode::Refine(0) => {
            return Err(IntegrationError::InvalidInput("refine must be >= 1".into()));
        }
        OutputMode::Refine(_) => out.emit(t0, stepper.y()),
        OutputMode::Times(times) => {
            validate_output_times(t0, tf, times)?;
            if times.first() == Some(&t0) {
                out.emit(t0, stepper.y());
                out.next = 1;
            }
        }
    }
    for event in events.iter_mut() {
        event.init(t0, stepper.y())?;
    }

    let mut scratch = [0.0; D];
    while !stepper.is_finished() {
        stepper.step()?;
        let t_lo = stepper.t_prev();
        let stop = locate_events(stepper, events, out.sink)?;
        let (t_end, y_end) = match stop {
            Some((t, y)) => (t, y),
            None => (stepper.t(), *stepper.y()),
        };
        match mode {
            OutputMode::Refine(r) => {
                for i in 1..r {
                    let t = t_lo + (t_end - t_lo) * (i as f64 / r as f64);
                    stepper.interpolate(t, &mut scratch)?;
                    out.emit(t, &scratch);
                }
                out.emit(t_end, &y_end);
            }
            OutputMode::Times(times) => {
                while let Some(&t) = times.get(out.next) {
                    if tdir * (t_end - t) < 0.0 {
                        break;
                    }
                    if t == t_end {
                        out.emit(t, &y_end);
                    } else {
                        stepper.interpolate(t, &mut scratch)?;
                        out.emit(t, &scratch);
                    }
                    out.next += 1;
                }
                let already = out.next > 0 && times[out.next - 1] == t_end;
                if stop.is_some() && !already {
                    out.emit(t_end, &y_end);
                }
            }
        }
        if stop.is_some() {
            return Ok(out.summary(stepper.stats(), true, t_end));
        }
        // The step is fully reported in its own chart; now the system may change chart.
        if !stepper.is_finished() && stepper.map_state()? {
            let (t, y) = (stepper.t(), *stepper.y());
            for event in events.iter_mut() {
                event.init(t, &y)?;
            }
        }
    }
    Ok(out.summary(stepper.stats(), false, stepper.t()))
}

/// Output bookkeeping of one run.
struct Output<'k, K: ?Sized> {
    sink: &'k mut K,
    points: usize,
    /// Next index into the output times.
    next: usize,
}

impl<K: ?Sized> Output<'_, K> {
    fn emit<const D: usize>(&mut self, t: f64, y: &[f64; D])
    where
        K: Sink<D>,
    {
        self.sink.output(t, y);
        self.points += 1;
    }

    fn summary(&self, mut stats: Stats, terminated_by_event: bool, t_end: f64) -> RunSummary {
        stats.output_points = self.points;
        RunSummary {
            stats,
            terminated_by_event,
            t_end,
        }
    }
}

/// Checks every event on the last step, reports the occurrences in time order up to the first
/// terminal one, and returns that terminal occurrence's time and state if there is one.
fn locate_events<const D: usize, St, K>(
    stepper: &mut St,
    events: &mut [Event<'_, D>],
    sink: &mut K,
) -> Result<Option<(f64, [f64; D])>, IntegrationError>
where
    St: Stepper<D> + ?Sized,
    K: Sink<D> + ?Sized,
{
    if events.is_empty() {
        return Ok(None);
    }
    let (t_lo, t_hi) = (stepper.t_prev(), stepper.t());
    let tdir = (t_hi - t_lo).signum();
    let y_hi = *stepper.y();
    let mut scratch = [0.0; D];
    // Earliest terminal zero in this step.
    let mut t_stop: Option<f64> = None;
    for event in events.iter_mut() {
        let g_hi = event.eval(t_hi, &y_hi)?;
        if !event.observe(g_hi) {
            continue;
        }
        let g_lo = event.g_old();
        let te = find_root(
            |t| {
                stepper.interpolate(t, &mut scratch)?;
                event.eval(t, &scratch)
            },
            t_lo,
            g_lo,
            t_hi,
            g_hi,
        )?;
        event.set_pending(te);
        if event.is_terminal() && t_stop.is_none_or(|ts| tdir * (te - ts) < 0.0) {
            t_stop = Some(te);
        }
    }
    // Report in time order: repeatedly take the earliest pending zero.
    let mut stop = None;
    loop {
        let earliest = events
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.pending().map(|t| (i, t)))
            .filter(|&(_, t)| t_stop.is_none_or(|ts| tdir * (t - ts) <= 0.0))
            .min_by(|a, b| (tdir * a.1).total_cmp(&(tdir * b.1)));
        let Some((index, t)) = earliest else { break };
        events[index].take_pending();
        let y = if t == t_hi {
            y_hi
        } else {
            stepper.interpolate(t, &mut scratch)?;
            scratch
        };
        sink.event(&EventHit { index, t, y });
        if events[index].is_terminal() && stop.is_none() {
            stop = Some((t, y));
        }
    }
    for event in events.iter_mut() {
        event.commit();
    }
    Ok(stop)
}
