//! The [`OdeSystem`] trait: a first-order system ẏ = F(t, y) with a state of compile-time length
//! `D`, the interface between right-hand sides (generated or hand-written) and the integrators.

use thiserror::Error;

/// Why a right-hand side could not be evaluated. Returned instead of producing NaN.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RhsError {
    /// The mass matrix (J, or AᵀJA in the Cayley form) is not positive definite at this state:
    /// the pivot `pivot` (0-based, in elimination order) of its Cholesky/LDLᵀ factorization was
    /// `value` ≤ 0 or not finite.
    #[error(
        "mass matrix is not positive definite{}: pivot {pivot} is {value:e}",
        coordinate_text(.coordinate)
    )]
    NotPositiveDefinite {
        /// 0-based index of the failing pivot, in the factorization's elimination order.
        pivot: usize,
        /// The pivot's value.
        value: f64,
        /// What the failing pivot belongs to, when the system knows it: for a generated model's
        /// `rhs` (scalar and lane kernels), `lagrange_rhs` and Jacobians (which factor J) the
        /// model's name of the
        /// coordinate whose pivot failed (e.g. `"th3"`; a fictitious coordinate of a padded
        /// model is `"q<i> (fictitious)"`), for `rhs_table2` (which factors AᵀJA, the mass
        /// matrix of the quasi velocities) the quasi velocity `"w<i>"`; `None` for the runtime's
        /// reference systems.
        coordinate: Option<&'static str>,
    },
    /// The state lies outside the model's domain (for example a zero orbit radius).
    #[error("state outside the model's domain: {0}")]
    Domain(&'static str),
}

/// ` at coordinate `name`` of a [`RhsError::NotPositiveDefinite`] message (empty without a name).
fn coordinate_text(coordinate: &Option<&'static str>) -> String {
    coordinate.map_or_else(String::new, |c| format!(" at coordinate `{c}`"))
}

/// A first-order ODE system ẏ = F(t, y) with a state of `D` components.
///
/// Implementations write the derivative into `dydt` (every component must be written) and must not
/// allocate on the heap: the integrators call `rhs` in their inner loop.
pub trait OdeSystem<const D: usize> {
    /// Evaluates ẏ = F(t, y) into `dydt`.
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError>;

    /// The system's **state map**: after each accepted step the integrators offer the state
    /// `y` at time `t`, and the system may replace it by an equivalent description of the same
    /// physical motion — wrap an angle into (−π, π], switch a block of modified Rodrigues
    /// parameters to its shadow set, re-reference a rotation. Returns whether `y` changed.
    ///
    /// When it happens ([`solve_with`](crate::ode::solve_with), so every `ode45`, DOP853 and
    /// RK4 run): after every accepted step except the last, once the step's events and output
    /// points (its end point included) have been produced in the old chart; never at the
    /// initial state, never after a terminal event. `y` is a copy of the step's end state.
    ///
    /// What restarts when it returns `true`: the integrator evaluates the derivative at the
    /// mapped state (one extra evaluation, no stale FSAL stage), forgets the finished step's
    /// continuous extension, keeps its step-size proposal, re-initializes the event functions
    /// at the mapped state and counts the map in
    /// [`Stats::state_maps`](crate::ode::Stats::state_maps). A non-finite image is
    /// [`IntegrationError::NonFinite`](crate::ode::IntegrationError::NonFinite). When it returns
    /// `false`, whatever it wrote into `y` is discarded.
    ///
    /// The map must be a function of the state alone, describe the same motion (the right-hand
    /// side is just as valid at the image), must not allocate, and should only move a state that
    /// left its preferred chart (so that mapping again does nothing). The default maps nothing;
    /// [`Unmapped`] turns a system's map off.
    fn map_state(&self, t: f64, y: &mut [f64; D]) -> bool {
        let _ = (t, y);
        false
    }
}

impl<const D: usize, S: OdeSystem<D> + ?Sized> OdeSystem<D> for &S {
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        (**self).rhs(t, y, dydt)
    }

    fn map_state(&self, t: f64, y: &mut [f64; D]) -> bool {
        (**self).map_state(t, y)
    }
}

/// Adapts a closure `|t, y, dydt| -> Result<(), RhsError>` into an [`OdeSystem`].
#[derive(Debug, Clone, Copy)]
pub struct FnSystem<F>(pub F);

impl<const D: usize, F> OdeSystem<D> for FnSystem<F>
where
    F: Fn(f64, &[f64; D], &mut [f64; D]) -> Result<(), RhsError>,
{
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        (self.0)(t, y, dydt)
    }
}

/// A system with its [state map](OdeSystem::map_state) turned off: the same right-hand side,
/// no map. For comparing a mapped run with the unmapped one.
///
/// ```
/// use cayley_runtime::maps::wrap_angle;
/// use cayley_runtime::{OdeSystem, RhsError, Unmapped};
/// struct Spin;
/// impl OdeSystem<1> for Spin {
///     fn rhs(&self, _t: f64, _y: &[f64; 1], dy: &mut [f64; 1]) -> Result<(), RhsError> {
///         dy[0] = 1.0;
///         Ok(())
///     }
///     fn map_state(&self, _t: f64, y: &mut [f64; 1]) -> bool {
///         wrap_angle(&mut y[0])
///     }
/// }
/// let mut y = [4.0];
/// assert!(Spin.map_state(0.0, &mut y.clone()));
/// assert!(!Unmapped(Spin).map_state(0.0, &mut y));
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Unmapped<S>(pub S);

impl<const D: usize, S: OdeSystem<D>> OdeSystem<D> for Unmapped<S> {
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        self.0.rhs(t, y, dydt)
    }
}
