//! [`Options`], [`Tolerance`] and [`ErrorControl`]: the settings shared by the adaptive
//! integrators, with MATLAB's `odeset` defaults, and their validation.

use super::driver::OutputMode;
use super::error::IntegrationError;

/// An absolute error tolerance: one value for all components, or one per component
/// (MATLAB's scalar or vector `AbsTol`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance<const D: usize> {
    /// The same tolerance for every component.
    Scalar(f64),
    /// One tolerance per component.
    Vector([f64; D]),
}

impl<const D: usize> Tolerance<D> {
    /// The tolerance of component `i`.
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Tolerance::Scalar(a) => *a,
            Tolerance::Vector(v) => v[i],
        }
    }

    /// The tolerance as one value per component.
    pub fn to_array(&self) -> [f64; D] {
        core::array::from_fn(|i| self.get(i))
    }
}

impl<const D: usize> Default for Tolerance<D> {
    fn default() -> Self {
        Tolerance::Scalar(1e-6)
    }
}

/// The components of the state whose local error estimate the step-size control measures
/// (in the error norm and in the automatic initial step) in `ode45` and DOP853. RK4 has no error
/// control and ignores it.
///
/// The default is [`ErrorControl::All`], as MATLAB, which always controls every component.
/// [`ErrorControl::First`] measures only the first `n`: for a variational system on
/// [y; vec(Φ)] (see [`Variational`](crate::Variational)), `First(D)` controls the state alone,
/// so the state part takes exactly the steps of the state-only run (bit-identical) and Φ is
/// propagated along them without influencing them. The other components are still integrated,
/// checked for finiteness and written to the output.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ErrorControl {
    /// Every component (the default).
    #[default]
    All,
    /// Components `0..n` only; `n` must be in `1..=D` (checked by [`Options::validate`]).
    First(usize),
}

impl ErrorControl {
    /// The number of measured components of a state of length `d` (`n` clamped to `d`; the
    /// unclamped value is rejected by [`Options::validate`]).
    #[inline]
    pub fn len(self, d: usize) -> usize {
        match self {
            ErrorControl::All => d,
            ErrorControl::First(n) => n.min(d),
        }
    }
}

/// Settings of the adaptive integrators ([`ode45`](super::ode45), [`dop853`](super::dop853)).
///
/// The defaults are MATLAB's (`RelTol = 1e-3`, `AbsTol = 1e-6`, `Refine = 4`, `MaxStep =
/// 0.1·|tf − t0|`, automatic initial step).
#[derive(Debug, Clone, PartialEq)]
pub struct Options<const D: usize> {
    /// Relative tolerance (> 0). `ode45` raises values below 100·eps to 100·eps as MATLAB does;
    /// DOP853 rejects values ≤ 10·uround as Hairer's code does.
    pub rtol: f64,
    /// Absolute tolerance (every component > 0).
    pub atol: Tolerance<D>,
    /// Largest step magnitude; `None` means MATLAB's default 0.1·|tf − t0| for `ode45` and
    /// |tf − t0| (Hairer's default) for DOP853.
    pub max_step: Option<f64>,
    /// Magnitude of the first trial step; `None` selects it automatically (MATLAB's formula for
    /// `ode45`, Hairer's `hinit` for DOP853).
    pub initial_step: Option<f64>,
    /// `ode45` output points per step (MATLAB's `Refine`, ≥ 1): `refine − 1` interpolated points
    /// inside each step, then the step's end. Ignored by DOP853 (one point per step) and when
    /// `output_times` is set.
    pub refine: usize,
    /// Limit on attempted (accepted + rejected) steps (default 1 000 000).
    pub max_steps: usize,
    /// If set, output exactly at these times (strictly monotone in the direction of
    /// integration, inside `[t0, tf]`), evaluated from the dense output; step control is unchanged.
    /// This is MATLAB's behaviour for a `tspan` with more than two entries.
    pub output_times: Option<Vec<f64>>,
    /// The components the step-size control measures (default [`ErrorControl::All`], as
    /// MATLAB); [`ErrorControl::First`]`(n)` with `n` in `1..=D` measures only the first `n`.
    pub error_control: ErrorControl,
}

impl<const D: usize> Default for Options<D> {
    fn default() -> Self {
        Options {
            rtol: 1e-3,
            atol: Tolerance::Scalar(1e-6),
            max_step: None,
            initial_step: None,
            refine: 4,
            max_steps: 1_000_000,
            output_times: None,
            error_control: ErrorControl::All,
        }
    }
}

impl<const D: usize> Options<D> {
    /// Options with the given relative and (scalar) absolute tolerances, other fields default.
    pub fn with_tolerances(rtol: f64, atol: f64) -> Self {
        Options {
            rtol,
            atol: Tolerance::Scalar(atol),
            ..Options::default()
        }
    }

    /// The output mode these options request from the [driver](super::solve_with):
    /// the `output_times` if set, otherwise `refine` points per step.
    pub fn output_mode(&self) -> OutputMode<'_> {
        match &self.output_times {
            Some(times) => OutputMode::Times(times),
            None => OutputMode::Refine(self.refine),
        }
    }

    /// Checks the options together with the integration interval and initial state.
    ///
    /// `t0 == tf` is rejected (as MATLAB does: the endpoints must be distinct).
    pub fn validate(&self, t0: f64, tf: f64, y0: &[f64; D]) -> Result<(), IntegrationError> {
        validate_interval(t0, tf, y0)?;
        if !(self.rtol.is_finite() && self.rtol > 0.0) {
            return Err(invalid(format!(
                "rtol must be finite and > 0, got {}",
                self.rtol
            )));
        }
        if let Some(i) = (0..D).find(|&i| !(self.atol.get(i).is_finite() && self.atol.get(i) > 0.0))
        {
            return Err(invalid(format!(
                "atol[{i}] must be finite and > 0, got {}",
                self.atol.get(i)
            )));
        }
        for (name, value) in [
            ("max_step", self.max_step),
            ("initial_step", self.initial_step),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0) {
                    return Err(invalid(format!("{name} must be finite and > 0, got {v}")));
                }
            }
        }
        if self.refine == 0 {
            return Err(invalid("refine must be >= 1".into()));
        }
        if self.max_steps == 0 {
            return Err(invalid("max_steps must be >= 1".into()));
        }
        if let ErrorControl::First(n) = self.error_control {
            if n == 0 || n > D {
                return Err(invalid(format!(
                    "error_control: First({n}) must measure 1..={D} components"
                )));
            }
        }
        if let Some(times) = &self.output_times {
            validate_output_times(t0, tf, times)?;
        }
        Ok(())
    }
}

/// Checks that `t0`, `tf` and `y0` are finite and `t0 != tf`.
pub(crate) fn validate_interval<const D: usize>(
    t0: f64,
    tf: f64,
    y0: &[f64; D],
) -> Result<(), IntegrationError> {
    if !(t0.is_finite() && tf.is_finite()) {
        return Err(invalid(format!(
            "t0 and tf must be finite, got {t0} and {tf}"
        )));
    }
    if t0 == tf {
        return Err(invalid(format!("t0 and tf must differ, both are {t0}")));
    }
    if let Some(i) = y0.iter().position(|v| !v.is_finite()) {
        return Err(invalid(format!("y0[{i}] is not finite: {}", y0[i])));
    }
    Ok(())
}

/// Checks that output times are finite, strictly monotone in the direction of `tf − t0`, and lie
/// in `[t0, tf]`. Allocates only when reporting an error.
pub(crate) fn validate_output_times(
    t0: f64,
    tf: f64,
    times: &[f64],
) -> Result<(), IntegrationError> {
    let dir = (tf - t0).signum();
    let mut prev: Option<f64> = None;
    for (i, &t) in times.iter().enumerate() {
        if !t.is_finite() || dir * (t - t0) < 0.0 || dir * (tf - t) < 0.0 {
            return Err(invalid(format!(
                "output_times[{i}] = {t} is not finite or outside [{t0}, {tf}]"
            )));
        }
        if let Some(p) = prev {
            if dir * (t - p) <= 0.0 {
                return Err(invalid(format!(
                    "output_times must be strictly monotone from t0 to tf (entry {i})"
                )));
            }
        }
        prev = Some(t);
    }
    Ok(())
}

fn invalid(msg: String) -> IntegrationError {
    IntegrationError::InvalidInput(msg)
}
