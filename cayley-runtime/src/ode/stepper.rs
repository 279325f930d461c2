//! The [`Stepper`] trait: one accepted step at a time, with the continuous extension of the last
//! step. It is the allocation-free core every integrator implements and the
//! [driver](super::solve_with) consumes.

use super::error::{all_finite, eval_rhs, IntegrationError};
use super::solution::Stats;
use crate::system::OdeSystem;

/// A one-step integrator advancing from `t0` towards `t_final()` one accepted step per call.
///
/// After a successful [`step`](Stepper::step) the last step spans `[t_prev(), t()]` and
/// [`interpolate`](Stepper::interpolate) evaluates its continuous extension (dense output)
/// anywhere in that interval. Before the first step, `t_prev() == t() == t0`.
/// Implementations hold all their work arrays inline: stepping never touches the heap.
///
/// ```
/// use cayley_runtime::ode::{Ode45, Options, Stepper};
/// use cayley_runtime::FnSystem;
/// let sys = FnSystem(|_t: f64, y: &[f64; 1], dy: &mut [f64; 1]| {
///     dy[0] = -y[0];
///     Ok(())
/// });
/// let mut st = Ode45::new(&sys, 0.0, 1.0, [1.0], &Options::default()).unwrap();
/// while !st.is_finished() {
///     st.step().unwrap();
///     let mut mid = [0.0];
///     st.interpolate(0.5 * (st.t_prev() + st.t()), &mut mid).unwrap();
/// }
/// assert!((st.y()[0] - (-1.0f64).exp()).abs() < 1e-4);
/// ```
pub trait Stepper<const D: usize> {
    /// End of the last accepted step (the current time).
    fn t(&self) -> f64;
    /// State at [`t`](Stepper::t).
    fn y(&self) -> &[f64; D];
    /// Start of the last accepted step.
    fn t_prev(&self) -> f64;
    /// State at [`t_prev`](Stepper::t_prev).
    fn y_prev(&self) -> &[f64; D];
    /// The final time of the integration.
    fn t_final(&self) -> f64;
    /// Whether the last accepted step reached `t_final()`.
    fn is_finished(&self) -> bool;
    /// Takes one accepted step (retrying rejected attempts internally).
    ///
    /// Calling it after the integration finished returns [`IntegrationError::InvalidInput`].
    /// After any error the stepper's state is unspecified and it should not be stepped again.
    fn step(&mut self) -> Result<(), IntegrationError>;
    /// Evaluates the continuous extension of the last step at `t` (meant for `t` in
    /// `[t_prev(), t()]`). Methods whose extension needs extra stages (DOP853) compute them on
    /// the first call per step, which is why this takes `&mut self` and can fail.
    fn interpolate(&mut self, t: f64, y: &mut [f64; D]) -> Result<(), IntegrationError>;
    /// Work statistics so far (`output_points` is left to the driver and is 0 here).
    fn stats(&self) -> Stats;
    /// Offers the state at [`t`](Stepper::t) to the system's
    /// [state map](crate::OdeSystem::map_state) and returns whether it changed it.
    ///
    /// When it did, the stepper restarts cleanly at the mapped state: the derivative stored for
    /// the next step (the FSAL stage of `ode45`/DOP853, the end slope of RK4) is recomputed
    /// there (one right-hand-side evaluation, counted in `function_evaluations`), the finished
    /// step's continuous extension is dropped (`t_prev() == t()`, `y_prev() == y()`, and
    /// [`interpolate`](Stepper::interpolate) returns `y()`), the step-size proposal is kept and
    /// `state_maps` grows by one. A mapped state that is not finite is
    /// [`IntegrationError::NonFinite`]; an unchanged state costs nothing.
    ///
    /// The [driver](super::solve_with) calls it after every accepted step but the last, once the
    /// step's events and output points are produced. There is no default on purpose: a wrapping
    /// stepper must forward it, or the maps of the system it drives would silently stop.
    fn map_state(&mut self) -> Result<bool, IntegrationError>;
}

/// The five state accessors of [`Stepper`] (`t`, `y`, `t_prev`, `y_prev`, `t_final`), for a
/// stepper that keeps the last step in the fields `t_old`, `y_old`, `tnew`, `ynew` and its final
/// time in `tf` (every integrator of this module does). Expands inside an `impl Stepper<D>`.
macro_rules! step_state_accessors {
    () => {
        fn t(&self) -> f64 {
            self.tnew
        }

        fn y(&self) -> &[f64; D] {
            &self.ynew
        }

        fn t_prev(&self) -> f64 {
            self.t_old
        }

        fn y_prev(&self) -> &[f64; D] {
            &self.y_old
        }

        fn t_final(&self) -> f64 {
            self.tf
        }
    };
}
pub(crate) use step_state_accessors;

/// Applies `sys`'s state map to `y` at `t` on a copy; on a change writes the image back, checks it
/// is finite and evaluates the derivative there into `f`. Returns whether the state changed. The
/// caller resets its step bookkeeping and counts the evaluation and the map.
pub(crate) fn apply_map<const D: usize, S: OdeSystem<D> + ?Sized>(
    sys: &S,
    t: f64,
    y: &mut [f64; D],
    f: &mut [f64; D],
) -> Result<bool, IntegrationError> {
    let mut image = *y;
    if !sys.map_state(t, &mut image) {
        return Ok(false);
    }
    if !all_finite(&image) {
        return Err(IntegrationError::NonFinite { t });
    }
    *y = image;
    eval_rhs(sys, t, y, f)?;
    Ok(true)
}

/// The error returned by [`Stepper::step`] once the integration has finished.
pub(crate) fn finished_error() -> IntegrationError {
    IntegrationError::InvalidInput("step() called after the integration reached t_final".into())
}
