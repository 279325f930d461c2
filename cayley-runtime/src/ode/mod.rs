//! Integrators: fixed-step RK4, MATLAB-compatible `ode45` (Dormand–Prince 5(4)) and DOP853, with
//! dense output and event location.
//!
//! # Layers
//! - **Steppers** ([`Rk4`], [`Ode45`], [`Dop853`]) implement [`Stepper`]: one accepted step per
//!   call, the step's continuous extension through [`Stepper::interpolate`], every work array
//!   inline — no heap allocation after construction.
//! - **The driver** [`solve_with`] runs any stepper to the end, producing output points
//!   ([`OutputMode::Refine`] or [`OutputMode::Times`]) and locating [`Event`]s on the dense
//!   output, and hands them to a [`Sink`] (any `FnMut(f64, &[f64; D])`). It allocates nothing,
//!   so a whole adaptive integration runs allocation-free.
//! - **Convenience functions** ([`ode45`], [`dop853`], [`rk4`] and their `_with_events`
//!   variants) collect a [`Solution`]; they allocate only its vectors.
//!
//! # Methods
//! - [`ode45`] reproduces MATLAB's `ode45` step for step (Shampine & Reichelt, "The MATLAB ODE
//!   Suite", SIAM J. Sci. Comput. 18(1), 1997): same initial step, error norm, step-size rules,
//!   `Refine` output and statistics. See [`Ode45`] for the details.
//! - [`dop853`] is Hairer's DOP853 (Hairer, Nørsett & Wanner, *Solving Ordinary Differential
//!   Equations I*, 2nd ed., 1993) with its own step control and 7th-order dense output, for
//!   high-accuracy reference runs.
//! - [`rk4`] is the classical fixed-step method.
//!
//! # State maps
//! A system may change the chart of its state during a run
//! ([`OdeSystem::map_state`]: wrap an angle, switch MRPs to their
//! shadow set, re-reference a rotation). [`solve_with`] offers the state to the map after every
//! accepted step except the last, after that step's events and output points (end point
//! included) have been produced from its own dense output, in the old chart; a terminal event
//! ends the run first, and the initial state is never mapped. On a change the stepper restarts
//! at the mapped state ([`Stepper::map_state`]): the derivative there is evaluated afresh (the
//! FSAL stage of `ode45` and DOP853, the end slope of RK4; one evaluation, counted), the
//! finished step's dense output is dropped (`t_prev() == t()`), the step-size proposal is kept,
//! the events are re-initialized at the mapped state (a jump of a chart-dependent event function
//! is not a crossing) and [`Stats::state_maps`] counts the map. Output after the map is in the
//! new chart. [`Unmapped`](crate::Unmapped) turns a system's map off.
//!
//! # Errors
//! Failures are [`IntegrationError`]s carrying the time: a NaN/∞ state, stage or derivative
//! (`NonFinite`), step-size underflow, the step limit, an [`RhsError`](crate::RhsError) from the
//! system, or invalid input (non-finite `t0`, `tf` or `y0`; `t0 == tf`, rejected as MATLAB does;
//! non-positive tolerances or steps; `refine == 0`; unordered output times).
//!
//! ```
//! use cayley_runtime::ode::{ode45, Options};
//! use cayley_runtime::FnSystem;
//! // Harmonic oscillator y'' = −y.
//! let sys = FnSystem(|_t: f64, y: &[f64; 2], dy: &mut [f64; 2]| {
//!     dy[0] = y[1];
//!     dy[1] = -y[0];
//!     Ok(())
//! });
//! let sol = ode45(&sys, 0.0, 1.0, [1.0, 0.0], &Options::with_tolerances(1e-8, 1e-10)).unwrap();
//! assert_eq!(sol.t.len(), 1 + 4 * sol.stats.accepted_steps);
//! assert!((sol.y.last().unwrap()[0] - 1f64.cos()).abs() < 1e-7);
//! ```

pub(crate) mod dop853;
pub(crate) mod dop853_coefficients;
pub(crate) mod dopri5;
mod driver;
mod error;
mod events;
mod options;
mod rk4;
mod solution;
mod stepper;
#[cfg(test)]
mod test_systems;

pub use dop853::Dop853;
pub use dopri5::{matlab_eps, Ode45};
pub use driver::{solve_with, OutputMode, RunSummary, Sink};
pub use error::IntegrationError;
pub use events::{Direction, Event, EventHit};
pub use options::{ErrorControl, Options, Tolerance};
pub use rk4::Rk4;
pub use solution::{Solution, Stats};
pub use stepper::Stepper;

use crate::system::OdeSystem;
use solution::Collector;

/// Runs `stepper` to the end with [`solve_with`] and collects the output into a [`Solution`].
pub fn solve<const D: usize, St: Stepper<D> + ?Sized>(
    stepper: &mut St,
    mode: OutputMode<'_>,
    events: &mut [Event<'_, D>],
) -> Result<Solution<D>, IntegrationError> {
    let mut collector = Collector::default();
    let summary = solve_with(stepper, mode, events, &mut collector)?;
    Ok(Solution {
        t: collector.t,
        y: collector.y,
        stats: summary.stats,
        events: collector.events,
        terminated_by_event: summary.terminated_by_event,
    })
}

/// MATLAB's `ode45` on `[t0, tf]`: Dormand–Prince 5(4) with MATLAB's step control and output
/// (`1 + refine·steps` points, or exactly `opts.output_times`).
pub fn ode45<const D: usize, S: OdeSystem<D> + ?Sized>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: [f64; D],
    opts: &Options<D>,
) -> Result<Solution<D>, IntegrationError> {
    ode45_with_events(sys, t0, tf, y0, opts, &mut [])
}

/// [`ode45`] with event location; a terminal event ends the run at the event.
pub fn ode45_with_events<const D: usize, S: OdeSystem<D> + ?Sized>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: [f64; D],
    opts: &Options<D>,
    events: &mut [Event<'_, D>],
) -> Result<Solution<D>, IntegrationError> {
    let mut stepper = Ode45::new(sys, t0, tf, y0, opts)?;
    solve(&mut stepper, opts.output_mode(), events)
}

/// Hairer's DOP853 on `[t0, tf]`: output at every step (`opts.refine` is ignored) or exactly at
/// `opts.output_times`.
pub fn dop853<const D: usize, S: OdeSystem<D> + ?Sized>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: [f64; D],
    opts: &Options<D>,
) -> Result<Solution<D>, IntegrationError> {
    dop853_with_events(sys, t0, tf, y0, opts, &mut [])
}

/// [`dop853`] with event location; a terminal event ends the run at the event.
pub fn dop853_with_events<const D: usize, S: OdeSystem<D> + ?Sized>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: [f64; D],
    opts: &Options<D>,
    events: &mut [Event<'_, D>],
) -> Result<Solution<D>, IntegrationError> {
    let mut stepper = Dop853::new(sys, t0, tf, y0, opts)?;
    let mode = match &opts.output_times {
        Some(times) => OutputMode::Times(times),
        None => OutputMode::Refine(1),
    };
    solve(&mut stepper, mode, events)
}

/// Classical RK4 with fixed step magnitude `h` on `[t0, tf]` (last step shortened to land on
/// `tf`); output at `t0` and every step.
pub fn rk4<const D: usize, S: OdeSystem<D> + ?Sized>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: [f64; D],
    h: f64,
) -> Result<Solution<D>, IntegrationError> {
    let mut stepper = Rk4::new(sys, t0, tf, y0, h)?;
    solve(&mut stepper, OutputMode::Refine(1), &mut [])
}
