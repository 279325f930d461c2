//! `ode45`: the Dormand–Prince 5(4) pair with MATLAB's step-size control, reproduced step for
//! step from Shampine & Reichelt, "The MATLAB ODE Suite", SIAM J. Sci. Comput. 18 (1997), and
//! MATLAB's `ode45.m` / `ntrp45.m`.
//!
//! The pieces that decide the step sequence follow MATLAB literally:
//! - defaults RelTol = 1e-3, AbsTol = 1e-6; RelTol below 100·eps is raised to 100·eps;
//!   `threshold = AbsTol / RelTol` (per component for a vector AbsTol);
//! - `hmax = min(|tf − t0|, MaxStep)` with MaxStep defaulting to
//!   `max(0.1·|tf − t0|, 16·eps·max(|t0|, |tf|))`;
//! - the initial step from `‖f0 ./ max(|y0|, threshold)‖∞ / (0.8·rtol^(1/5))`, limited by
//!   `htspan` (|tf − t0|, or the distance to the first output time) and `hmax`;
//! - `hmin = 16·eps(t)`, the 10 % stretch onto `tf`, the local error
//!   `absh·‖(f·E) ./ max(max(|y|, |ynew|), threshold)‖∞` accepted when ≤ rtol, the first-failure
//!   shrink `max(0.1, 0.8·(rtol/err)^(1/5))`, halving on later failures, and the growth
//!   `1/(1.25·(err/rtol)^(1/5))` capped at 5 after a step without failures; FSAL.
//!
//! Both norms run over the components chosen by [`Options::error_control`] (all of them by
//! default, as in MATLAB).
//!
//! The continuous extension is MATLAB's `ntrp45` (a 4th-order interpolant through the seven
//! stages), evaluated in the Horner form of `ntrp45split`.
//!
//! Deviation from MATLAB, by design: a NaN/∞ stage or an error from the right-hand side is an
//! [`IntegrationError`] instead of a warning, and the run ends with
//! [`IntegrationError::StepSizeUnderflow`] where MATLAB warns "unable to meet integration
//! tolerances" and returns what it has.

use super::error::{all_finite, eval_rhs, IntegrationError};
use super::options::Options;
use super::solution::Stats;
use super::stepper::{apply_map, finished_error, step_state_accessors, Stepper};
use crate::system::OdeSystem;

/// Stage times (MATLAB's `A`): c2..c5; stages 6 and 7 are at `t + h`.
pub(crate) const A2: f64 = 1.0 / 5.0;
pub(crate) const A3: f64 = 3.0 / 10.0;
pub(crate) const A4: f64 = 4.0 / 5.0;
pub(crate) const A5: f64 = 8.0 / 9.0;

/// Runge–Kutta matrix (MATLAB's `B`, row by stage).
pub(crate) const B21: f64 = 1.0 / 5.0;
pub(crate) const B31: f64 = 3.0 / 40.0;
pub(crate) const B32: f64 = 9.0 / 40.0;
pub(crate) const B41: f64 = 44.0 / 45.0;
pub(crate) const B42: f64 = -56.0 / 15.0;
pub(crate) const B43: f64 = 32.0 / 9.0;
pub(crate) const B51: f64 = 19372.0 / 6561.0;
pub(crate) const B52: f64 = -25360.0 / 2187.0;
pub(crate) const B53: f64 = 64448.0 / 6561.0;
pub(crate) const B54: f64 = -212.0 / 729.0;
pub(crate) const B61: f64 = 9017.0 / 3168.0;
pub(crate) const B62: f64 = -355.0 / 33.0;
pub(crate) const B63: f64 = 46732.0 / 5247.0;
pub(crate) const B64: f64 = 49.0 / 176.0;
pub(crate) const B65: f64 = -5103.0 / 18656.0;
/// 5th-order weights (stage 2 has weight 0).
pub(crate) const B71: f64 = 35.0 / 384.0;
pub(crate) const B73: f64 = 500.0 / 1113.0;
pub(crate) const B74: f64 = 125.0 / 192.0;
pub(crate) const B75: f64 = -2187.0 / 6784.0;
pub(crate) const B76: f64 = 11.0 / 84.0;

/// Error estimate weights `E` (5th minus 4th order; stage 2 has weight 0).
pub(crate) const E1: f64 = 71.0 / 57600.0;
pub(crate) const E3: f64 = -71.0 / 16695.0;
pub(crate) const E4: f64 = 71.0 / 1920.0;
pub(crate) const E5: f64 = -17253.0 / 339200.0;
pub(crate) const E6: f64 = 22.0 / 525.0;
pub(crate) const E7: f64 = -1.0 / 40.0;

/// `ntrp45`'s `BI` matrix, columns 2..4 (coefficients of s², s³, s⁴) of stages 1, 3..7;
/// column 1 is (1, 0, …, 0).
pub(crate) const BI: [[f64; 3]; 6] = [
    [-183.0 / 64.0, 37.0 / 12.0, -145.0 / 128.0],
    [1500.0 / 371.0, -1000.0 / 159.0, 1000.0 / 371.0],
    [-125.0 / 32.0, 125.0 / 12.0, -375.0 / 64.0],
    [9477.0 / 3392.0, -729.0 / 106.0, 25515.0 / 6784.0],
    [-11.0 / 7.0, 11.0 / 3.0, -55.0 / 28.0],
    [3.0 / 2.0, -4.0, 5.0 / 2.0],
];

/// Exponent of the step-size rule, 1/(p + 1) with p = 4.
pub(crate) const POW: f64 = 1.0 / 5.0;

/// MATLAB's `eps(x)`: the distance from |x| to the next larger double (`2^(e − 52)` for
/// 2^e ≤ |x| < 2^(e+1)); for zero and subnormals the smallest subnormal, 2⁻¹⁰⁷⁴.
pub fn matlab_eps(x: f64) -> f64 {
    let biased = (x.abs().to_bits() >> 52) & 0x7ff;
    if biased <= 52 {
        // Result is subnormal (or x itself is zero/subnormal: biased == 0).
        f64::from_bits(1u64 << biased.saturating_sub(1))
    } else {
        f64::from_bits((biased - 52) << 52)
    }
}

/// The `ode45` stepper: Dormand–Prince 5(4) with MATLAB's exact step control.
///
/// Use it directly for allocation-free stepping, or through [`ode45`](super::ode45) /
/// [`solve_with`](super::solve_with).
#[derive(Debug, Clone)]
pub struct Ode45<'s, const D: usize, S: ?Sized> {
    sys: &'s S,
    tf: f64,
    tdir: f64,
    rtol: f64,
    threshold: [f64; D],
    /// Number of leading components the error norm measures ([`Options::error_control`]).
    controlled: usize,
    hmax: f64,
    /// Magnitude of the next step to try.
    absh: f64,
    /// Start of the last accepted step and the state there.
    t_old: f64,
    y_old: [f64; D],
    /// End of the last accepted step and the state there.
    tnew: f64,
    ynew: [f64; D],
    /// Purified length of the last accepted step, `tnew − t`.
    h: f64,
    /// Stages f1..f7 of the last accepted step; `k[0] = f(t, y)`, `k[6] = f(tnew, ynew)`.
    k: [[f64; D]; 7],
    stepped: bool,
    done: bool,
    max_steps: usize,
    stats: Stats,
}

impl<'s, const D: usize, S: OdeSystem<D> + ?Sized> Ode45<'s, D, S> {
    /// Sets up an integration of `sys` from `(t0, y0)` to `tf`: validates the options, evaluates
    /// f(t0, y0) and chooses the initial step exactly as MATLAB's `ode45` does.
    pub fn new(
        sys: &'s S,
        t0: f64,
        tf: f64,
        y0: [f64; D],
        opts: &Options<D>,
    ) -> Result<Self, IntegrationError> {
        opts.validate(t0, tf, &y0)?;
        let tdir = (tf - t0).signum();
        let span = (tf - t0).abs();
        let rtol = opts.rtol.max(100.0 * f64::EPSILON);
        let threshold: [f64; D] = core::array::from_fn(|i| opts.atol.get(i) / rtol);
        let controlled = opts.error_control.len(D);
        let default_hmax = (0.1 * span).max(16.0 * f64::EPSILON * t0.abs().max(tf.abs()));
        let hmax = span.min(opts.max_step.unwrap_or(default_hmax));
        // MATLAB: htspan = |tspan(2) − tspan(1)|, i.e. the distance to the first requested time.
        let htspan = opts
            .output_times
            .as_deref()
            .and_then(|ts| ts.iter().find(|&&t| t != t0))
            .map_or(span, |&t| (t - t0).abs());

        let mut f0 = [0.0; D];
        eval_rhs(sys, t0, &y0, &mut f0)?;
        let hmin = 16.0 * matlab_eps(t0);
        let absh = match opts.initial_step {
            Some(htry) => hmax.min(hmin.max(htry)),
            None => {
                let mut absh = hmax.min(htspan);
                let mut norm = 0.0f64;
                for i in 0..controlled {
                    norm = norm.max((f0[i] / y0[i].abs().max(threshold[i])).abs());
                }
                let rh = norm / (0.8 * rtol.powf(POW));
                if absh * rh > 1.0 {
                    absh = 1.0 / rh;
                }
                absh.max(hmin)
            }
        };
        let mut k = [[0.0; D]; 7];
        k[0] = f0;
        k[6] = f0;
        Ok(Ode45 {
            sys,
            tf,
            tdir,
            rtol,
            threshold,
            controlled,
            hmax,
            absh,
            t_old: t0,
            y_old: y0,
            tnew: t0,
            ynew: y0,
            h: 0.0,
            k,
            stepped: false,
            done: false,
            max_steps: opts.max_steps,
            stats: Stats {
                function_evaluations: 1,
                ..Stats::default()
            },
        })
    }

    /// Magnitude of the step the next [`step`](Stepper::step) will try first (before MATLAB's
    /// clamping to `[hmin, hmax]` and stretching onto `tf`). Before the first step this is the
    /// initial step.
    pub fn next_step_size(&self) -> f64 {
        self.absh
    }

    /// The effective maximum step `hmax`.
    pub fn max_step(&self) -> f64 {
        self.hmax
    }

    /// One attempt of a step of length `h` from `(t, y)`; fills stages 2..7 and `ynew`, returns
    /// the purified `h` and the weighted error. Run through [`crate::fma::wide`]: the stage
    /// loops over the D components (156 for a 12-state system with its STM) use AVX2 vectors
    /// where the CPU has them. Only the vector width changes — Rust forms no multiply-adds —
    /// so the bits are the baseline build's.
    fn attempt(&mut self, h: f64, absh: f64, done: bool) -> Result<(f64, f64), IntegrationError> {
        /// [`Ode45::attempt_body`] as one computation for [`crate::fma::wide`].
        struct Attempt<'a, 's, const D: usize, S: ?Sized> {
            ode: &'a mut Ode45<'s, D, S>,
            h: f64,
            absh: f64,
            done: bool,
        }
        impl<const D: usize, S: OdeSystem<D> + ?Sized> crate::fma::Wide for Attempt<'_, '_, D, S> {
            type Output = Result<(f64, f64), IntegrationError>;
            #[inline(always)]
            fn run(self) -> Self::Output {
                self.ode.attempt_body(self.h, self.absh, self.done)
            }
        }
        crate::fma::wide(Attempt {
            ode: self,
            h,
            absh,
            done,
        })
    }

    /// The body of [`Self::attempt`].
    #[inline(always)]
    fn attempt_body(
        &mut self,
        h: f64,
        absh: f64,
        done: bool,
    ) -> Result<(f64, f64), IntegrationError> {
        let (t, y) = (self.t_old, &self.y_old);
        let k = &mut self.k;
        let mut ys = [0.0; D];
        for i in 0..D {
            ys[i] = y[i] + h * (B21 * k[0][i]);
        }
        eval_rhs(self.sys, t + h * A2, &ys, &mut k[1])?;
        for i in 0..D {
            ys[i] = y[i] + h * (B31 * k[0][i] + B32 * k[1][i]);
        }
        eval_rhs(self.sys, t + h * A3, &ys, &mut k[2])?;
        for i in 0..D {
            ys[i] = y[i] + h * (B41 * k[0][i] + B42 * k[1][i] + B43 * k[2][i]);
        }
        eval_rhs(self.sys, t + h * A4, &ys, &mut k[3])?;
        for i in 0..D {
            ys[i] = y[i] + h * (B51 * k[0][i] + B52 * k[1][i] + B53 * k[2][i] + B54 * k[3][i]);
        }
        eval_rhs(self.sys, t + h * A5, &ys, &mut k[4])?;
        for i in 0..D {
            ys[i] = y[i]
                + h * (B61 * k[0][i]
                    + B62 * k[1][i]
                    + B63 * k[2][i]
                    + B64 * k[3][i]
                    + B65 * k[4][i]);
        }
        eval_rhs(self.sys, t + h, &ys, &mut k[5])?;
        let tnew = if done { self.tf } else { t + h };
        let h = tnew - t; // purify h
        for i in 0..D {
            self.ynew[i] = y[i]
                + h * (B71 * k[0][i]
                    + B73 * k[2][i]
                    + B74 * k[3][i]
                    + B75 * k[4][i]
                    + B76 * k[5][i]);
        }
        if !all_finite(&self.ynew) {
            return Err(IntegrationError::NonFinite { t: tnew });
        }
        eval_rhs(self.sys, tnew, &self.ynew, &mut k[6])?;
        self.stats.function_evaluations += 6;
        let mut norm = 0.0f64;
        for i in 0..self.controlled {
            let fe = k[0][i] * E1
                + k[2][i] * E3
                + k[3][i] * E4
                + k[4][i] * E5
                + k[5][i] * E6
                + k[6][i] * E7;
            let wt = y[i].abs().max(self.ynew[i].abs()).max(self.threshold[i]);
            norm = norm.max((fe / wt).abs());
        }
        self.tnew = tnew;
        Ok((h, absh * norm))
    }
}

impl<const D: usize, S: OdeSystem<D> + ?Sized> Stepper<D> for Ode45<'_, D, S> {
    step_state_accessors!();

    fn is_finished(&self) -> bool {
        self.done
    }

    fn step(&mut self) -> Result<(), IntegrationError> {
        if self.done {
            return Err(finished_error());
        }
        if self.stepped {
            // Advance to the end of the previous step (FSAL: f1 = f7).
            self.t_old = self.tnew;
            self.y_old = self.ynew;
            self.k[0] = self.k[6];
        }
        let t = self.t_old;
        let hmin = 16.0 * matlab_eps(t);
        let mut absh = self.hmax.min(hmin.max(self.absh));
        let mut h = self.tdir * absh;
        let mut done = false;
        if 1.1 * absh >= (self.tf - t).abs() {
            h = self.tf - t;
            absh = h.abs();
            done = true;
        }
        let mut nofailed = true;
        let err = loop {
            if self.stats.attempted_steps() >= self.max_steps {
                return Err(IntegrationError::MaxStepsExceeded {
                    t,
                    steps: self.stats.attempted_steps(),
                });
            }
            let (h_pure, err) = self.attempt(h, absh, done)?;
            if err > self.rtol {
                self.stats.failed_steps += 1;
                if absh <= hmin {
                    return Err(IntegrationError::StepSizeUnderflow { t, h: absh });
                }
                absh = if nofailed {
                    nofailed = false;
                    hmin.max(absh * 0.1f64.max(0.8 * (self.rtol / err).powf(POW)))
                } else {
                    hmin.max(0.5 * absh)
                };
                h = self.tdir * absh;
                done = false;
            } else {
                h = h_pure;
                break err;
            }
        };
        self.stats.accepted_steps += 1;
        self.h = h;
        self.done = done;
        self.stepped = true;
        if nofailed {
            // Note that absh may shrink by 0.8, and that err may be 0.
            let temp = 1.25 * (err / self.rtol).powf(POW);
            absh = if temp > 0.2 { absh / temp } else { 5.0 * absh };
        }
        self.absh = absh;
        Ok(())
    }

    fn interpolate(&mut self, t: f64, y: &mut [f64; D]) -> Result<(), IntegrationError> {
        if self.h == 0.0 {
            *y = self.ynew;
            return Ok(());
        }
        let s = (t - self.t_old) / self.h;
        let s2 = s * s;
        let b = |r: &[f64; 3]| s2 * (r[0] + s * (r[1] + r[2] * s));
        let bs1 = s + b(&BI[0]);
        let [bs3, bs4, bs5, bs6, bs7] = [b(&BI[1]), b(&BI[2]), b(&BI[3]), b(&BI[4]), b(&BI[5])];
        /// The interpolant's loop over the D components for [`crate::fma::wide`] (AVX2 vectors
        /// where the CPU has them, same bits).
        struct Dense<'a, const D: usize> {
            k: &'a [[f64; D]; 7],
            y_old: &'a [f64; D],
            h: f64,
            b: [f64; 6],
            y: &'a mut [f64; D],
        }
        impl<const D: usize> crate::fma::Wide for Dense<'_, D> {
            type Output = ();
            #[inline(always)]
            // One index over seven arrays reads as the formula does.
            #[allow(clippy::needless_range_loop)]
            fn run(self) {
                let (k, [bs1, bs3, bs4, bs5, bs6, bs7]) = (self.k, self.b);
                for i in 0..D {
                    self.y[i] = self.y_old[i]
                        + self.h
                            * (k[0][i] * bs1
                                + k[2][i] * bs3
                                + k[3][i] * bs4
                                + k[4][i] * bs5
                                + k[5][i] * bs6
                                + k[6][i] * bs7);
                }
            }
        }
        crate::fma::wide(Dense {
            k: &self.k,
            y_old: &self.y_old,
            h: self.h,
            b: [bs1, bs3, bs4, bs5, bs6, bs7],
            y,
        });
        Ok(())
    }

    fn stats(&self) -> Stats {
        self.stats
    }

    fn map_state(&mut self) -> Result<bool, IntegrationError> {
        if !apply_map(self.sys, self.tnew, &mut self.ynew, &mut self.k[6])? {
            return Ok(false);
        }
        self.stats.function_evaluations += 1;
        self.stats.state_maps += 1;
        // Restart: the finished step's stages describe the old chart.
        self.t_old = self.tnew;
        self.y_old = self.ynew;
        self.k[0] = self.k[6];
        self.h = 0.0;
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_systems::{attitude_error, ConstantRateMrp};
    use super::*;

    /// The restart after a state map matters: a step from the mapped state that reuses the FSAL
    /// stage of the old chart (what skipping the recomputation would do) is far off the exact
    /// attitude and far outside the tolerance; the clean restart's step of the same size is not.
    /// (In a run, step rejections would hide part of the damage at the cost of extra steps.)
    #[test]
    fn a_stale_fsal_stage_after_a_map_gives_a_wrong_step() {
        let sys = ConstantRateMrp {
            w: [0.6, -0.9, 1.1],
        };
        let s0 = [0.1, 0.2, -0.3];
        let opts = Options::with_tolerances(1e-10, 1e-12);
        let mut st = Ode45::new(&sys, 0.0, 10.0, s0, &opts).unwrap();
        let mut probe = st.ynew;
        while !sys.map_state(st.tnew, &mut probe) {
            st.step().unwrap();
            probe = st.ynew;
        }
        let mut stale = st.clone();
        let evals = st.stats.function_evaluations;
        assert!(st.map_state().unwrap());
        assert_eq!(st.ynew, probe);
        assert_eq!(st.stats.function_evaluations, evals + 1);
        assert_eq!(st.stats.state_maps, 1);
        // The stale variant: same mapped state, FSAL stage left from the old chart.
        stale.t_old = stale.tnew;
        stale.y_old = probe;
        stale.k[0] = stale.k[6];
        let h = st.absh;
        let (_, err_good) = st.attempt(h, h, false).unwrap();
        let (_, err_bad) = stale.attempt(h, h, false).unwrap();
        let t = st.t_old + h;
        let good = attitude_error(&sys, &s0, t, &st.ynew);
        let bad = attitude_error(&sys, &s0, t, &stale.ynew);
        assert!(
            err_good <= st.rtol && good < 1e-9,
            "clean: {err_good:e}, {good:e}"
        );
        eprintln!("ode45 h = {h:e}: clean {err_good:e}/{good:e}, stale {err_bad:e}/{bad:e}");
        assert!(err_bad > 1e3 * st.rtol, "stale error estimate {err_bad:e}");
        assert!(
            bad > 1e4 * good && bad > 1e-6,
            "stale {bad:e} vs clean {good:e}"
        );
    }

    #[test]
    fn eps_matches_matlab_definition() {
        assert_eq!(matlab_eps(1.0), f64::EPSILON);
        assert_eq!(matlab_eps(-1.0), f64::EPSILON);
        assert_eq!(matlab_eps(1.5), f64::EPSILON);
        assert_eq!(matlab_eps(2.0), 2.0 * f64::EPSILON);
        assert_eq!(matlab_eps(0.0), f64::from_bits(1));
        assert_eq!(matlab_eps(f64::MIN_POSITIVE), f64::from_bits(1));
        assert_eq!(matlab_eps(1e300), 1e300f64.next_up() - 1e300);
        for x in [3.7e-310, 1e-320, 2.2e-308, 1e-300, 0.1, 7.0, 123456.789] {
            assert_eq!(matlab_eps(x), x.next_up() - x, "x = {x:e}");
        }
    }
}
