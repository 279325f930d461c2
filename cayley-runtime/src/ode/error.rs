//! [`IntegrationError`]: why an integration stopped before reaching its final time.
//!
//! The integrators never panic and never return a silent NaN: every failure is one of these
//! variants, carrying the time at which it happened.

use thiserror::Error;

use crate::system::RhsError;

/// Why an integration could not be completed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IntegrationError {
    /// A state, stage value or derivative became NaN or infinite at time `t`.
    #[error("non-finite state or derivative at t = {t:e}")]
    NonFinite {
        /// Time of the offending evaluation.
        t: f64,
    },
    /// The step size needed to meet the tolerance fell below the smallest step the method allows
    /// (for `ode45`: 16·eps(t), as in MATLAB; for DOP853: 10·uround·|t|, as in Hairer's code).
    #[error("step size underflow at t = {t:e} (|h| = {h:e})")]
    StepSizeUnderflow {
        /// Time at which the step was attempted.
        t: f64,
        /// The step size magnitude that was rejected.
        h: f64,
    },
    /// The limit `Options::max_steps` on attempted (accepted + rejected) steps was reached.
    #[error("maximum number of steps ({steps}) exceeded at t = {t:e}")]
    MaxStepsExceeded {
        /// Time reached.
        t: f64,
        /// Number of step attempts made.
        steps: usize,
    },
    /// The right-hand side reported an error at time `t`.
    #[error("right-hand side failed at t = {t:e}: {source}")]
    Rhs {
        /// Time of the failing evaluation.
        t: f64,
        /// The error reported by the system.
        source: RhsError,
    },
    /// The arguments or options are invalid (NaN inputs, non-positive tolerances, …).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

/// Evaluates `sys` at `(t, y)` into `dydt`, turning an [`RhsError`] or a non-finite derivative
/// into the matching [`IntegrationError`]. Every integrator evaluates its system through this.
#[inline]
pub(crate) fn eval_rhs<const D: usize, S: crate::system::OdeSystem<D> + ?Sized>(
    sys: &S,
    t: f64,
    y: &[f64; D],
    dydt: &mut [f64; D],
) -> Result<(), IntegrationError> {
    if !all_finite(y) {
        return Err(IntegrationError::NonFinite { t });
    }
    sys.rhs(t, y, dydt)
        .map_err(|source| IntegrationError::Rhs { t, source })?;
    if all_finite(dydt) {
        Ok(())
    } else {
        Err(IntegrationError::NonFinite { t })
    }
}

/// Whether every component of `v` is finite.
#[inline]
pub(crate) fn all_finite<const D: usize>(v: &[f64; D]) -> bool {
    v.iter().all(|x| x.is_finite())
}
