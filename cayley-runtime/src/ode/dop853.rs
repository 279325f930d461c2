//! DOP853: the explicit Runge–Kutta method of order 8 with embedded 5th- and 3rd-order error
//! estimates and a 7th-order continuous extension (Dormand & Prince; Hairer, Nørsett & Wanner,
//! *Solving Ordinary Differential Equations I*, 2nd ed. 1993, §II.10), with the step-size control
//! of Hairer's Fortran code `dop853.f`:
//!
//! - error `err = |h|·err5²/√(n·(err5² + 0.01·err3²))`, where err5, err3 are the RMS norms of the
//!   two estimates weighted by `atol_i + rtol·max(|y_i|, |y_new,i|)`; accepted when err ≤ 1
//!   (n and the norms, in `hinit` too, over the components chosen by
//!   [`Options::error_control`], all of them by default);
//! - new step `h/fac`, `fac = max(1/fac2, min(1/fac1, err^(1/8 − 0.2β)/(facold^β·safe)))` with
//!   safe = 0.9, fac1 = 0.333, fac2 = 6, β = 0 (Lund stabilization off), after a rejection the
//!   next step may not grow, and |h| ≤ hmax;
//! - a step stretched onto `tf` when `t + 1.01·h` would pass it; the initial step from `hinit`
//!   (explicit Euler probe of the second derivative, order 8);
//! - step-size underflow when `0.1·|h| ≤ uround·|t|` (uround = 2.3e-16).
//!
//! The three extra stages of the dense output are only evaluated for steps in which the driver
//! actually interpolates (an output time or an event inside the step). Hairer's stiffness
//! detection, which only prints a warning, is omitted; `failed_steps` counts every rejection
//! (Hairer's NREJCT skips those before the first accepted step), and `function_evaluations`
//! counts actual evaluations (Hairer's NFCN adds 2 at set-up even without `hinit`).

use super::dop853_coefficients::{A, A_DENSE, B, BHH, C, C_DENSE, D_DENSE, ER};
use super::error::{all_finite, eval_rhs, IntegrationError};
use super::options::Options;
use super::solution::Stats;
use super::stepper::{apply_map, finished_error, step_state_accessors, Stepper};
use crate::system::OdeSystem;

/// Unit round-off used by Hairer's code.
pub(crate) const UROUND: f64 = 2.3e-16;
/// Safety factor.
const SAFE: f64 = 0.9;
/// Lower bound of hnew/h.
const FAC1: f64 = 0.333;
/// Upper bound of hnew/h.
const FAC2: f64 = 6.0;
/// Lund stabilization parameter β.
const BETA: f64 = 0.0;
/// Order used by `hinit`.
const ORDER: f64 = 8.0;

/// The DOP853 stepper.
///
/// Use it directly for allocation-free stepping, or through [`dop853`](super::dop853) /
/// [`solve_with`](super::solve_with).
#[derive(Debug, Clone)]
pub struct Dop853<'s, const D: usize, S: ?Sized> {
    sys: &'s S,
    tf: f64,
    posneg: f64,
    rtol: f64,
    atol: [f64; D],
    /// Number of leading components the error norms measure ([`Options::error_control`]).
    controlled: usize,
    hmax: f64,
    /// Signed step to try next.
    h_next: f64,
    facold: f64,
    reject: bool,
    /// Start of the last accepted step and the state there.
    t_old: f64,
    y_old: [f64; D],
    /// End of the last accepted step and the state there.
    tnew: f64,
    ynew: [f64; D],
    /// Signed length of the last accepted step (as used in its stages).
    h: f64,
    /// Stages 1..16 of the last step (0-based); 12 is f(tnew, ynew), 13..15 are the dense stages.
    k: [[f64; D]; 16],
    /// The dense-output polynomial of the last step, valid when `dense_ready`.
    rcont: [[f64; D]; 8],
    dense_ready: bool,
    stepped: bool,
    done: bool,
    max_steps: usize,
    stats: Stats,
}

impl<'s, const D: usize, S: OdeSystem<D> + ?Sized> Dop853<'s, D, S> {
    /// Sets up an integration of `sys` from `(t0, y0)` to `tf`: validates the options
    /// (rtol must exceed 10·uround as in Hairer's code), evaluates f(t0, y0) and, unless
    /// `initial_step` is given, chooses the first step with Hairer's `hinit`.
    ///
    /// `max_step` defaults to |tf − t0|; a given `initial_step` is limited to it; `refine` is
    /// ignored (one output point per step).
    pub fn new(
        sys: &'s S,
        t0: f64,
        tf: f64,
        y0: [f64; D],
        opts: &Options<D>,
    ) -> Result<Self, IntegrationError> {
        opts.validate(t0, tf, &y0)?;
        check_rtol(opts.rtol)?;
        let posneg = (tf - t0).signum();
        let hmax = opts.max_step.unwrap_or((tf - t0).abs());
        let mut st = Dop853 {
            sys,
            tf,
            posneg,
            rtol: opts.rtol,
            atol: opts.atol.to_array(),
            controlled: opts.error_control.len(D),
            hmax,
            h_next: 0.0,
            facold: 1e-4,
            reject: false,
            t_old: t0,
            y_old: y0,
            tnew: t0,
            ynew: y0,
            h: 0.0,
            k: [[0.0; D]; 16],
            rcont: [[0.0; D]; 8],
            dense_ready: false,
            stepped: false,
            done: false,
            max_steps: opts.max_steps,
            stats: Stats::default(),
        };
        let mut f0 = [0.0; D];
        eval_rhs(sys, t0, &y0, &mut f0)?;
        st.stats.function_evaluations = 1;
        st.k[0] = f0;
        st.k[12] = f0;
        st.h_next = match opts.initial_step {
            Some(h) => posneg * h.min(hmax),
            None => st.hinit()?,
        };
        Ok(st)
    }

    /// Signed step the next [`step`](Stepper::step) will try first. Before the first step this
    /// is the initial step.
    pub fn next_step_size(&self) -> f64 {
        self.h_next
    }

    /// Hairer's `hinit` (see [`hinit_probe`], [`hinit_step`]).
    fn hinit(&mut self) -> Result<f64, IntegrationError> {
        let (t, y, f0) = (self.t_old, self.y_old, self.k[0]);
        let tol = self.tolerances();
        let (h, dnf) = hinit_probe(&tol, &y, &f0);
        let y1: [f64; D] = core::array::from_fn(|i| y[i] + h * f0[i]);
        let mut f1 = [0.0; D];
        let probe = eval_rhs(self.sys, t + h, &y1, &mut f1);
        let h = hinit_step(&tol, &y, &f0, &f1, h, dnf);
        probe?;
        self.stats.function_evaluations += 1;
        Ok(h)
    }

    fn tolerances(&self) -> Tolerances<'_, D> {
        Tolerances {
            rtol: self.rtol,
            atol: &self.atol,
            controlled: self.controlled,
            posneg: self.posneg,
            hmax: self.hmax,
        }
    }

    /// Evaluates stage `s` (0-based) of the current step at `t + c·h` from its coefficient row.
    #[inline(always)]
    fn stage(
        &mut self,
        s: usize,
        c: f64,
        row: &[(usize, f64)],
        h: f64,
    ) -> Result<(), IntegrationError> {
        let acc = combine(&self.k, 0.0, row);
        let ys: [f64; D] = core::array::from_fn(|i| self.y_old[i] + h * acc[i]);
        eval_rhs(self.sys, self.t_old + c * h, &ys, &mut self.k[s])
    }

    /// One attempt of a step of signed length `h`; fills stages 2..12 and `ynew` and returns the
    /// scaled error (accept when ≤ 1). Run through [`crate::fma::wide`] like `Ode45`'s: the
    /// loops over the D components use AVX2 vectors where the CPU has them, same bits.
    fn attempt(&mut self, h: f64) -> Result<f64, IntegrationError> {
        /// [`Dop853::attempt_body`] as one computation for [`crate::fma::wide`].
        struct Attempt<'a, 's, const D: usize, S: ?Sized> {
            ode: &'a mut Dop853<'s, D, S>,
            h: f64,
        }
        impl<const D: usize, S: OdeSystem<D> + ?Sized> crate::fma::Wide for Attempt<'_, '_, D, S> {
            type Output = Result<f64, IntegrationError>;
            #[inline(always)]
            fn run(self) -> Self::Output {
                self.ode.attempt_body(self.h)
            }
        }
        crate::fma::wide(Attempt { ode: self, h })
    }

    /// The body of [`Self::attempt`].
    #[inline(always)]
    fn attempt_body(&mut self, h: f64) -> Result<f64, IntegrationError> {
        for (s, (&c, row)) in C.iter().zip(A.iter()).enumerate() {
            self.stage(s + 1, c, row, h)?;
        }
        self.stats.function_evaluations += 11;
        let inc = combine(&self.k, -0.0, &B);
        let e5 = combine(&self.k, -0.0, &ER);
        // e3 = inc − Σ bhh_j k_j, subtracted term by term.
        let mut e3 = inc;
        for &(j, b) in &BHH {
            for (e, k) in e3.iter_mut().zip(&self.k[j]) {
                *e -= b * k;
            }
        }
        let (mut err5, mut err3) = (0.0, 0.0);
        for i in 0..D {
            self.ynew[i] = self.y_old[i] + h * inc[i];
            let sk = self.atol[i] + self.rtol * self.y_old[i].abs().max(self.ynew[i].abs());
            if i < self.controlled {
                err3 += (e3[i] / sk).powi(2);
                err5 += (e5[i] / sk).powi(2);
            }
        }
        if !all_finite(&self.ynew) {
            return Err(IntegrationError::NonFinite { t: self.t_old + h });
        }
        Ok(scaled_error(h, err5, err3, self.controlled))
    }

    /// Computes the three extra stages and the coefficients of the 7th-order dense output of the
    /// last accepted step.
    // One index runs over the components of eight arrays at once; iterators would obscure it.
    #[allow(clippy::needless_range_loop)]
    fn prepare_dense(&mut self) -> Result<(), IntegrationError> {
        let h = self.h;
        for (s, (&c, row)) in C_DENSE.iter().zip(A_DENSE.iter()).enumerate() {
            self.stage(13 + s, c, row, h)?;
        }
        self.stats.function_evaluations += 3;
        let k = &self.k;
        for i in 0..D {
            let ydiff = self.ynew[i] - self.y_old[i];
            let bspl = h * k[0][i] - ydiff;
            self.rcont[0][i] = self.y_old[i];
            self.rcont[1][i] = ydiff;
            self.rcont[2][i] = bspl;
            self.rcont[3][i] = ydiff - h * k[12][i] - bspl;
        }
        for (r, d) in D_DENSE.iter().enumerate() {
            let sum = combine(k, -0.0, d);
            for (c, v) in self.rcont[4 + r].iter_mut().zip(sum) {
                *c = h * v;
            }
        }
        self.dense_ready = true;
        Ok(())
    }
}

/// `start + Σ_j c_j·k_j` of every component, the terms added in the order of `terms` (`start`
/// −0.0 is where `f64`'s `Sum` starts). The components' sums are interleaved, so that their
/// chains of additions run side by side; each component's sum is the same. `T` is `f64` here
/// and [`Lanes`](crate::ensemble::Lanes) in the lockstep DOP853.
#[inline(always)]
pub(crate) fn combine<T, const D: usize>(
    k: &[[T; D]; 16],
    start: T,
    terms: &[(usize, f64)],
) -> [T; D]
where
    T: Copy + core::ops::Add<Output = T>,
    f64: core::ops::Mul<T, Output = T>,
{
    let mut acc = [start; D];
    for &(j, c) in terms {
        for (a, &kj) in acc.iter_mut().zip(&k[j]) {
            *a = *a + c * kj;
        }
    }
    acc
}

/// Hairer's lower limit of the relative tolerance: rtol > 10·uround.
pub(crate) fn check_rtol(rtol: f64) -> Result<(), IntegrationError> {
    if rtol <= 10.0 * UROUND {
        return Err(IntegrationError::InvalidInput(format!(
            "DOP853 needs rtol > 10·uround = {:e}, got {:e}",
            10.0 * UROUND,
            rtol
        )));
    }
    Ok(())
}

/// What Hairer's `hinit` and error norms read of the options.
pub(crate) struct Tolerances<'a, const D: usize> {
    pub(crate) rtol: f64,
    pub(crate) atol: &'a [f64; D],
    /// The leading components the norms measure.
    pub(crate) controlled: usize,
    pub(crate) posneg: f64,
    pub(crate) hmax: f64,
}

/// The first half of Hairer's `hinit`: a first guess h (signed) from ‖y0‖ and ‖f0‖, and
/// ‖f0‖² (weighted by `atol_i + rtol·|y0_i|`). The caller evaluates f1 = f(t0 + h, y0 + h·f0).
pub(crate) fn hinit_probe<const D: usize>(
    tol: &Tolerances<'_, D>,
    y: &[f64; D],
    f0: &[f64; D],
) -> (f64, f64) {
    let (mut dnf, mut dny) = (0.0, 0.0);
    for i in 0..tol.controlled {
        let sk = tol.atol[i] + tol.rtol * y[i].abs();
        dnf += (f0[i] / sk).powi(2);
        dny += (y[i] / sk).powi(2);
    }
    let h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    (tol.posneg * h.min(tol.hmax), dnf)
}

/// The second half of Hairer's `hinit`: from the Euler probe's f1 the second derivative, and
/// the step h with h⁸·max(‖f0‖, ‖y''‖) = 0.01 (at most 100 times the guess and `hmax`).
pub(crate) fn hinit_step<const D: usize>(
    tol: &Tolerances<'_, D>,
    y: &[f64; D],
    f0: &[f64; D],
    f1: &[f64; D],
    h: f64,
    dnf: f64,
) -> f64 {
    let mut der2 = 0.0;
    for i in 0..tol.controlled {
        let sk = tol.atol[i] + tol.rtol * y[i].abs();
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    let der2 = der2.sqrt() / h;
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        1e-6f64.max(h.abs() * 1e-3)
    } else {
        (0.01 / der12).powf(1.0 / ORDER)
    };
    tol.posneg * (100.0 * h.abs()).min(h1).min(tol.hmax)
}

/// Hairer's scaled error `|h|·err5/√(n·(err5 + 0.01·err3))` of the squared norms `err5`,
/// `err3` over `n` components.
pub(crate) fn scaled_error(h: f64, err5: f64, err3: f64, n: usize) -> f64 {
    let mut deno = err5 + 0.01 * err3;
    if deno <= 0.0 {
        deno = 1.0;
    }
    h.abs() * err5 * (1.0 / (n as f64 * deno)).sqrt()
}

/// Whether the signed step `h` at `t` is below Hairer's limit (`0.1·|h| ≤ uround·|t|`, or
/// too small to move t).
pub(crate) fn underflows(t: f64, h: f64) -> bool {
    0.1 * h.abs() <= t.abs() * UROUND || t + h == t
}

/// The controller after an attempt of `h` with error `err`: `(err^(1/8 − 0.2β), h/fac)`.
pub(crate) fn proposal(err: f64, h: f64, facold: f64) -> (f64, f64) {
    let expo1 = 1.0 / 8.0 - BETA * 0.2;
    let fac11 = err.powf(expo1);
    let fac = (fac11 / facold.powf(BETA) / SAFE).clamp(1.0 / FAC2, 1.0 / FAC1);
    (fac11, h / fac)
}

/// The step after an accepted one of `h`: the proposal `hnew` limited to `hmax`, and not longer
/// than `h` right after a rejection.
pub(crate) fn next_after_acceptance(
    hnew: f64,
    h: f64,
    hmax: f64,
    posneg: f64,
    reject: bool,
) -> f64 {
    let mut hnew = hnew;
    if hnew.abs() > hmax {
        hnew = posneg * hmax;
    }
    if reject {
        hnew = posneg * hnew.abs().min(h.abs());
    }
    hnew
}

/// The step retried after a rejected attempt of `h`.
pub(crate) fn after_rejection(h: f64, fac11: f64) -> f64 {
    h / (1.0 / FAC1).min(fac11 / SAFE)
}

impl<const D: usize, S: OdeSystem<D> + ?Sized> Stepper<D> for Dop853<'_, D, S> {
    step_state_accessors!();

    fn is_finished(&self) -> bool {
        self.done
    }

    fn step(&mut self) -> Result<(), IntegrationError> {
        if self.done {
            return Err(finished_error());
        }
        if self.stepped {
            self.t_old = self.tnew;
            self.y_old = self.ynew;
            self.k[0] = self.k[12];
        }
        self.dense_ready = false;
        let t = self.t_old;
        let mut h = self.h_next;
        loop {
            if self.stats.attempted_steps() >= self.max_steps {
                return Err(IntegrationError::MaxStepsExceeded {
                    t,
                    steps: self.stats.attempted_steps(),
                });
            }
            if underflows(t, h) {
                return Err(IntegrationError::StepSizeUnderflow { t, h: h.abs() });
            }
            let mut last = false;
            if (t + 1.01 * h - self.tf) * self.posneg > 0.0 {
                h = self.tf - t;
                last = true;
            }
            let err = self.attempt(h)?;
            let (fac11, hnew) = proposal(err, h, self.facold);
            if err <= 1.0 {
                self.facold = err.max(1e-4);
                let tnew = if last { self.tf } else { t + h };
                eval_rhs(self.sys, tnew, &self.ynew, &mut self.k[12])?;
                self.stats.function_evaluations += 1;
                self.stats.accepted_steps += 1;
                self.h_next = next_after_acceptance(hnew, h, self.hmax, self.posneg, self.reject);
                self.reject = false;
                self.tnew = tnew;
                self.h = h;
                self.done = last;
                self.stepped = true;
                return Ok(());
            }
            self.stats.failed_steps += 1;
            self.reject = true;
            h = after_rejection(h, fac11);
        }
    }

    fn interpolate(&mut self, t: f64, y: &mut [f64; D]) -> Result<(), IntegrationError> {
        // Before the first step, and after a state map (the step was dropped): a point.
        if !self.stepped || self.h == 0.0 {
            *y = self.ynew;
            return Ok(());
        }
        if !self.dense_ready {
            self.prepare_dense()?;
        }
        let s = (t - self.t_old) / self.h;
        let s1 = 1.0 - s;
        let r = &self.rcont;
        for i in 0..D {
            let conpar = r[4][i] + s * (r[5][i] + s1 * (r[6][i] + s * r[7][i]));
            y[i] = r[0][i] + s * (r[1][i] + s1 * (r[2][i] + s * (r[3][i] + s1 * conpar)));
        }
        Ok(())
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    fn map_state(&mut self) -> Result<bool, IntegrationError> {
        if !apply_map(self.sys, self.tnew, &mut self.ynew, &mut self.k[12])? {
            return Ok(false);
        }
        self.stats.function_evaluations += 1;
        self.stats.state_maps += 1;
        // Restart: the finished step's stages and dense output describe the old chart.
        self.t_old = self.tnew;
        self.y_old = self.ynew;
        self.k[0] = self.k[12];
        self.h = 0.0;
        self.dense_ready = false;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::super::dop853_coefficients::{A, A_DENSE, B, BHH, C, C_DENSE, ER};
    use super::super::test_systems::{attitude_error, ConstantRateMrp};
    use super::super::{IntegrationError, Options, Stepper};
    use super::Dop853;
    use crate::{OdeSystem, RhsError};

    /// y' = λ ∘ y + μ t (componentwise): linear, non-autonomous, every term of Hairer's formulas
    /// nonzero.
    #[derive(Clone)]
    struct Linear<const D: usize> {
        lambda: [f64; D],
        mu: [f64; D],
    }

    impl<const D: usize> OdeSystem<D> for Linear<D> {
        fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
            for i in 0..D {
                dydt[i] = self.lambda[i] * y[i] + self.mu[i] * t;
            }
            Ok(())
        }
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs()
    }

    /// Hairer's `hinit` in closed form for the scalar y' = λy + μt at (t0, y0), sk = atol +
    /// rtol·|y0|: h0 = 0.01·|y0|/|f0|; the Euler probe gives f1 − f0 = h0 (λ f0 + μ), so
    /// ‖y''‖ = |λ f0 + μ|/sk; h1 = (0.01/max(‖y''‖, ‖f0‖))^(1/8); h = min(100 h0, h1). Two
    /// starts: one where h1 is the smaller, one (|y0| ≪ |f0|) where 100·h0 is.
    #[test]
    fn the_initial_step_is_hairers_hinit() {
        let (lambda, mu, t0) = (-3.0, 2.5, 1.0);
        let (rtol, atol) = (1e-7, 1e-9);
        let sys = Linear {
            lambda: [lambda],
            mu: [mu],
        };
        let opts = Options::with_tolerances(rtol, atol);
        let mut binding = Vec::new();
        for y0 in [0.75, 1e-4] {
            let st = Dop853::new(&sys, t0, 5.0, [y0], &opts).unwrap();
            let sk = atol + rtol * y0.abs();
            let f0 = lambda * y0 + mu * t0;
            let h0 = 0.01 * y0.abs() / f0.abs();
            let der12 = ((lambda * f0 + mu).abs() / sk).max(f0.abs() / sk);
            let h1 = (0.01 / der12).powf(1.0 / 8.0);
            let want = (100.0 * h0).min(h1);
            binding.push(100.0 * h0 < h1);
            let h = st.next_step_size();
            assert!(close(h, want, 1e-13), "y0 = {y0}: {h} vs {want}");
            // Backwards in time the same step, negative.
            let back = Dop853::new(&sys, t0, -5.0, [y0], &opts).unwrap();
            assert!(
                close(-back.next_step_size(), want, 1e-13),
                "y0 = {y0} backwards"
            );
        }
        assert_eq!(binding, [false, true], "both limits of hinit are exercised");
    }

    /// One attempt against Hairer's formulas written out from the tableau: the 12 stages at
    /// t + cᵢh, y_new = y + h Σ bⱼkⱼ, sk = atol + rtol·max(|y|, |y_new|), err5 = Σ (Σ erⱼkⱼ/sk)²,
    /// err3 = Σ ((Σ bⱼkⱼ − Σ bhhⱼkⱼ)/sk)², err = |h|·err5/√(n·(err5 + 0.01·err3)).
    #[test]
    fn an_attempt_is_hairers_error_estimate() {
        let sys = Linear {
            lambda: [-2.0, 0.7],
            mu: [1.5, -4.0],
        };
        let (t0, y0, h) = (0.3, [1.25, -0.4], 0.21);
        let (rtol, atol) = (1e-6, 1e-8);
        let mut st = Dop853::new(&sys, t0, 2.0, y0, &Options::with_tolerances(rtol, atol)).unwrap();
        let err = st.attempt(h).unwrap();
        let f = |t: f64, y: &[f64; 2]| {
            let mut d = [0.0; 2];
            sys.rhs(t, y, &mut d).unwrap();
            d
        };
        let mut k = vec![f(t0, &y0)];
        for (row, &c) in A.iter().zip(C.iter()) {
            let y: [f64; 2] = std::array::from_fn(|i| {
                y0[i] + h * row.iter().map(|&(j, a)| a * k[j][i]).sum::<f64>()
            });
            k.push(f(t0 + c * h, &y));
        }
        let (mut err5, mut err3) = (0.0, 0.0);
        for i in 0..2 {
            let inc: f64 = B.iter().map(|&(j, b)| b * k[j][i]).sum();
            let ynew = y0[i] + h * inc;
            assert!(close(st.ynew[i], ynew, 1e-15), "y_new[{i}]");
            let sk = atol + rtol * y0[i].abs().max(ynew.abs());
            let e5: f64 = ER.iter().map(|&(j, e)| e * k[j][i]).sum();
            let e3 = inc - BHH.iter().map(|&(j, b)| b * k[j][i]).sum::<f64>();
            err5 += (e5 / sk).powi(2);
            err3 += (e3 / sk).powi(2);
        }
        let want = h * err5 / (2.0 * (err5 + 0.01 * err3)).sqrt();
        assert!(close(err, want, 1e-12), "{err:e} vs {want:e}");
    }

    /// Every step against Hairer's controller (SAFE = 0.9, FAC1 = 0.333, FAC2 = 6, β = 0),
    /// given the error estimate of each attempt: an accepted step proposes h/fac with
    /// fac = clamp(err^(1/8)/0.9, 1/6, 1/0.333), not more than the last rejected h after a
    /// rejection; a rejected one retries with h / min(1/0.333, err^(1/8)/0.9). The run, [0, 0.5],
    /// is short enough that the last step is stretched onto tf (t + 1.01 h > tf).
    #[test]
    fn every_step_follows_hairers_controller() {
        let sys = Linear {
            lambda: [-40.0, -0.5],
            mu: [30.0, 1.0],
        };
        let tf = 0.5;
        let opts = Options::with_tolerances(1e-9, 1e-11);
        let mut st = Dop853::new(&sys, 0.0, tf, [1.0, -1.0], &opts).unwrap();
        let (mut rejections, mut steps, mut reject) = (0, 0, false);
        while !st.is_finished() {
            let t = st.tnew;
            let mut h = st.h_next;
            let (h_acc, h_next) = loop {
                let last = t + 1.01 * h > tf;
                if last {
                    h = tf - t;
                }
                let mut probe = st.clone();
                probe.t_old = st.tnew;
                probe.y_old = st.ynew;
                probe.k[0] = st.k[12];
                let err = probe.attempt(h).unwrap();
                let fac11 = err.powf(1.0 / 8.0);
                if err <= 1.0 {
                    let fac = (fac11 / 0.9).clamp(1.0 / 6.0, 1.0 / 0.333);
                    let mut hnew = (h / fac).min(tf);
                    if reject {
                        hnew = hnew.min(h);
                    }
                    reject = false;
                    break (h, hnew);
                }
                rejections += 1;
                reject = true;
                h /= (1.0 / 0.333f64).min(fac11 / 0.9);
            };
            st.step().unwrap();
            steps += 1;
            assert!(
                close(st.h, h_acc, 1e-15),
                "step {steps}: h {} vs {h_acc}",
                st.h
            );
            if !st.is_finished() {
                assert!(
                    close(st.h_next, h_next, 1e-15),
                    "step {steps}: next {} vs {h_next}",
                    st.h_next
                );
            }
        }
        assert_eq!(st.tnew, tf);
        assert_eq!(st.stats.failed_steps, rejections);
        assert!(
            steps >= 10 && rejections > 0,
            "{steps} steps, {rejections} rejections"
        );
    }

    /// A step below 10·|t|·uround is an underflow even where t + h ≠ t (Hairer's test).
    #[test]
    fn a_step_below_ten_uround_of_t_is_an_underflow() {
        let sys = Linear {
            lambda: [-1.0],
            mu: [0.0],
        };
        let opts = Options {
            initial_step: Some(5e-16),
            ..Options::with_tolerances(1e-8, 1e-10)
        };
        // (1 + 5e-16 ≠ 1: the ulp of 1 is 2.2e-16, so only the 10·uround test can catch it.)
        let mut st = Dop853::new(&sys, 1.0, 2.0, [1.0], &opts).unwrap();
        match st.step() {
            Err(IntegrationError::StepSizeUnderflow { t, .. }) => assert_eq!(t, 1.0),
            other => panic!("expected an underflow, got {other:?}"),
        }
    }

    /// As for `ode45`: reusing the old chart's FSAL stage after a map gives a wrong step, where
    /// the clean restart's step of the same size is accurate.
    #[test]
    fn a_stale_fsal_stage_after_a_map_gives_a_wrong_step() {
        let sys = ConstantRateMrp {
            w: [0.6, -0.9, 1.1],
        };
        let s0 = [0.1, 0.2, -0.3];
        let opts = Options::with_tolerances(1e-12, 1e-14);
        let mut st = Dop853::new(&sys, 0.0, 10.0, s0, &opts).unwrap();
        let mut probe = st.ynew;
        while !sys.map_state(st.tnew, &mut probe) {
            st.step().unwrap();
            probe = st.ynew;
        }
        let mut stale = st.clone();
        assert!(st.map_state().unwrap());
        stale.t_old = stale.tnew;
        stale.y_old = probe;
        stale.k[0] = stale.k[12];
        // A step the clean restart accepts (the old proposal need not be, in the new chart).
        let mut h = st.h_next;
        while st.clone().attempt(h).unwrap() > 1.0 {
            h *= 0.5;
        }
        let err_good = st.attempt(h).unwrap();
        let err_bad = stale.attempt(h).unwrap();
        let t = st.t_old + h;
        let good = attitude_error(&sys, &s0, t, &st.ynew);
        let bad = attitude_error(&sys, &s0, t, &stale.ynew);
        assert!(
            err_good <= 1.0 && good < 1e-11,
            "clean: {err_good:e}, {good:e}"
        );
        eprintln!("DOP853 h = {h:e}: clean {err_good:e}/{good:e}, stale {err_bad:e}/{bad:e}");
        assert!(err_bad > 1e3, "stale error estimate {err_bad:e}");
        assert!(
            bad > 1e4 * good && bad > 1e-6,
            "stale {bad:e} vs clean {good:e}"
        );
    }

    fn row_sum(row: &[(usize, f64)]) -> f64 {
        row.iter().map(|&(_, a)| a).sum()
    }

    /// Σ_j a_ij = c_i for every stage (catches transcription errors in A and C).
    #[test]
    fn rows_sum_to_nodes() {
        for (row, &c) in A.iter().zip(C.iter()) {
            assert!((row_sum(row) - c).abs() < 1e-14, "{} vs {c}", row_sum(row));
        }
        for (row, &c) in A_DENSE.iter().zip(C_DENSE.iter()) {
            assert!((row_sum(row) - c).abs() < 1e-14, "{} vs {c}", row_sum(row));
        }
    }

    /// The quadrature conditions Σ b_i c_i^q = 1/(q + 1), q = 0..7, of an order-8 method.
    #[test]
    fn weights_integrate_polynomials_to_degree_seven() {
        let node = |j: usize| if j == 0 { 0.0 } else { C[j - 1] };
        for q in 0..8 {
            let s: f64 = B.iter().map(|&(j, b)| b * node(j).powi(q)).sum();
            assert!((s - 1.0 / (q as f64 + 1.0)).abs() < 1e-14, "q = {q}: {s}");
        }
    }
}
