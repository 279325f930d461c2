//! The classical 4th-order Runge–Kutta method with a fixed step, the last step shortened to land
//! exactly on `tf`. Its dense output is the cubic Hermite interpolant through the step's end
//! points and slopes (3rd order, C¹ across steps); the slope at the end is the next step's first
//! stage, so it costs nothing extra.

use super::error::{all_finite, eval_rhs, IntegrationError};
use super::options::validate_interval;
use super::solution::Stats;
use super::stepper::{apply_map, finished_error, step_state_accessors, Stepper};
use crate::system::OdeSystem;

/// The fixed-step RK4 stepper.
///
/// Step `n` ends at `t0 + n·h` (computed by multiplication, so rounding does not accumulate)
/// except the last, which ends at `tf`; the number of steps is ⌈|tf − t0|/h⌉, where a remainder
/// below 1e-9·h is absorbed into the previous step instead of producing a sliver step.
#[derive(Debug, Clone)]
pub struct Rk4<'s, const D: usize, S: ?Sized> {
    sys: &'s S,
    t0: f64,
    tf: f64,
    /// Signed step.
    h: f64,
    n_steps: usize,
    t_old: f64,
    y_old: [f64; D],
    tnew: f64,
    ynew: [f64; D],
    /// f(t, y) and f(tnew, ynew).
    f: [f64; D],
    fnew: [f64; D],
    stepped: bool,
    stats: Stats,
}

impl<'s, const D: usize, S: OdeSystem<D> + ?Sized> Rk4<'s, D, S> {
    /// Sets up an integration from `(t0, y0)` to `tf` with step magnitude `h` (the sign is taken
    /// from `tf − t0`). Evaluates f(t0, y0).
    pub fn new(
        sys: &'s S,
        t0: f64,
        tf: f64,
        y0: [f64; D],
        h: f64,
    ) -> Result<Self, IntegrationError> {
        validate_interval(t0, tf, &y0)?;
        if !(h.is_finite() && h > 0.0) {
            return Err(IntegrationError::InvalidInput(format!(
                "rk4 step must be finite and > 0, got {h}"
            )));
        }
        let steps = ((tf - t0).abs() / h * (1.0 - 1e-9)).ceil().max(1.0);
        if steps > usize::MAX as f64 / 2.0 {
            return Err(IntegrationError::InvalidInput(format!(
                "rk4 step {h} is too small for the interval [{t0}, {tf}]"
            )));
        }
        let mut f = [0.0; D];
        eval_rhs(sys, t0, &y0, &mut f)?;
        Ok(Rk4 {
            sys,
            t0,
            tf,
            h: (tf - t0).signum() * h,
            n_steps: steps as usize,
            t_old: t0,
            y_old: y0,
            tnew: t0,
            ynew: y0,
            f,
            fnew: f,
            stepped: false,
            stats: Stats {
                function_evaluations: 1,
                ..Stats::default()
            },
        })
    }

    /// The number of steps the integration takes.
    pub fn n_steps(&self) -> usize {
        self.n_steps
    }
}

impl<const D: usize, S: OdeSystem<D> + ?Sized> Stepper<D> for Rk4<'_, D, S> {
    step_state_accessors!();

    fn is_finished(&self) -> bool {
        self.stats.accepted_steps == self.n_steps
    }

    fn step(&mut self) -> Result<(), IntegrationError> {
        if self.is_finished() {
            return Err(finished_error());
        }
        if self.stepped {
            self.t_old = self.tnew;
            self.y_old = self.ynew;
            self.f = self.fnew;
        }
        let n = self.stats.accepted_steps + 1;
        let t = self.t_old;
        let tnew = if n == self.n_steps {
            self.tf
        } else {
            self.t0 + n as f64 * self.h
        };
        let h = tnew - t;
        let (y, k1) = (&self.y_old, &self.f);
        let mut k2 = [0.0; D];
        let mut k3 = [0.0; D];
        let mut k4 = [0.0; D];
        let mut ys: [f64; D] = core::array::from_fn(|i| y[i] + 0.5 * h * k1[i]);
        eval_rhs(self.sys, t + 0.5 * h, &ys, &mut k2)?;
        ys = core::array::from_fn(|i| y[i] + 0.5 * h * k2[i]);
        eval_rhs(self.sys, t + 0.5 * h, &ys, &mut k3)?;
        ys = core::array::from_fn(|i| y[i] + h * k3[i]);
        eval_rhs(self.sys, tnew, &ys, &mut k4)?;
        self.ynew =
            core::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]));
        if !all_finite(&self.ynew) {
            return Err(IntegrationError::NonFinite { t: tnew });
        }
        eval_rhs(self.sys, tnew, &self.ynew, &mut self.fnew)?;
        self.stats.function_evaluations += 4;
        self.stats.accepted_steps += 1;
        self.tnew = tnew;
        self.stepped = true;
        Ok(())
    }

    fn interpolate(&mut self, t: f64, y: &mut [f64; D]) -> Result<(), IntegrationError> {
        let h = self.tnew - self.t_old;
        if h == 0.0 {
            *y = self.ynew;
            return Ok(());
        }
        let s = (t - self.t_old) / h;
        let s1 = s - 1.0;
        // Hermite basis on [0, 1].
        let h00 = (1.0 + 2.0 * s) * s1 * s1;
        let h10 = s * s1 * s1;
        let h01 = s * s * (3.0 - 2.0 * s);
        let h11 = s * s * s1;
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = h00 * self.y_old[i]
                + h10 * h * self.f[i]
                + h01 * self.ynew[i]
                + h11 * h * self.fnew[i];
        }
        Ok(())
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    fn map_state(&mut self) -> Result<bool, IntegrationError> {
        if !apply_map(self.sys, self.tnew, &mut self.ynew, &mut self.fnew)? {
            return Ok(false);
        }
        self.stats.function_evaluations += 1;
        self.stats.state_maps += 1;
        // Restart: t_prev = t makes the step empty, so interpolate returns the mapped state.
        self.t_old = self.tnew;
        self.y_old = self.ynew;
        self.f = self.fnew;
        Ok(true)
    }
}
