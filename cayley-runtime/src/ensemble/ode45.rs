//! The lockstep `ode45`: MATLAB's Dormand–Prince 5(4) step control (see
//! [`Ode45`](crate::ode::Ode45)) applied to L lanes with one common step.
//!
//! The ensemble is stepped as one system whose error norm is the largest of the active lanes'
//! MATLAB norms `absh·‖(f·E) ./ max(max(|y|, |ynew|), threshold)‖∞`: a step is accepted only when
//! every active lane's norm is ≤ RelTol, and the step-size rules (initial step from the largest
//! lane norm of f0, the first-failure shrink, halving, the growth capped at 5) see the worst
//! lane. So each lane is integrated on a step sequence at least as fine as its own `ode45` run's
//! would need, and with every lane equal the run is the scalar one, operation for operation.
//!
//! A lane fails alone — its right-hand side reports an error, a state or derivative is not
//! finite, or the step size it needs falls below `hmin` (MATLAB's 16·eps(t)) — and is masked
//! from then on: its error no longer counts, its outputs are not delivered as active. The step
//! limit `max_steps` ends all lanes still running. Stage arithmetic, the interpolant (`ntrp45`)
//! and the state-map restart (one evaluation at the mapped state) are the scalar stepper's.
//! Nothing is allocated after the start.

#![allow(clippy::needless_range_loop)] // index loops mirror the scalar stepper's

use super::common_step::{drive_wide, CommonStep, Ensemble};
use super::{LaneOutcome, LaneSink, LaneSystem, Lanes};
use crate::ode::dopri5::*;
use crate::ode::{IntegrationError, Options};

/// The lockstep state.
struct Lockstep<'s, const D: usize, const L: usize, S: ?Sized> {
    lanes: Ensemble<'s, D, L, S>,
    tf: f64,
    tdir: f64,
    rtol: f64,
    threshold: [f64; D],
    hmax: f64,
    absh: f64,
    t_old: f64,
    y_old: [Lanes<L>; D],
    tnew: f64,
    ynew: [Lanes<L>; D],
    h: f64,
    k: [[Lanes<L>; D]; 7],
}

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> Lockstep<'_, D, L, S> {
    /// Evaluates the lanes at `(t, ynew)` into stage `stage`.
    #[inline(always)]
    fn eval(&mut self, t: f64, stage: usize) {
        self.lanes
            .eval(Lanes::splat(t), &self.ynew, &mut self.k[stage]);
    }

    /// One attempt of a step of length `h`: stages 2..7, `ynew`, the per-lane error norms
    /// (times `absh`); returns the purified `h`.
    #[inline(always)]
    fn attempt(&mut self, h: f64, absh: f64, done: bool, err: &mut [f64; L]) -> f64 {
        let t = self.t_old;
        let tnew = if done { self.tf } else { t + h };
        // The fields borrowed apart, so that no state is copied to be evaluated (each copy of
        // a [Lanes<L>; D] was a `memcpy` call).
        let Lockstep {
            lanes,
            y_old: y,
            ynew,
            k,
            threshold,
            ..
        } = self;
        let mut eval = |t: f64, ys: &[Lanes<L>; D], out: &mut [Lanes<L>; D]| {
            lanes.eval(Lanes::splat(t), ys, out);
        };
        let mut ys = [Lanes::<L>::ZERO; D];
        for i in 0..D {
            ys[i] = y[i] + h * (B21 * k[0][i]);
        }
        eval(t + h * A2, &ys, &mut k[1]);
        for i in 0..D {
            ys[i] = y[i] + h * (B31 * k[0][i] + B32 * k[1][i]);
        }
        eval(t + h * A3, &ys, &mut k[2]);
        for i in 0..D {
            ys[i] = y[i] + h * (B41 * k[0][i] + B42 * k[1][i] + B43 * k[2][i]);
        }
        eval(t + h * A4, &ys, &mut k[3]);
        for i in 0..D {
            ys[i] = y[i] + h * (B51 * k[0][i] + B52 * k[1][i] + B53 * k[2][i] + B54 * k[3][i]);
        }
        eval(t + h * A5, &ys, &mut k[4]);
        for i in 0..D {
            ys[i] = y[i]
                + h * (B61 * k[0][i]
                    + B62 * k[1][i]
                    + B63 * k[2][i]
                    + B64 * k[3][i]
                    + B65 * k[4][i]);
        }
        eval(t + h, &ys, &mut k[5]);
        let h = tnew - t;
        for i in 0..D {
            ynew[i] = y[i]
                + h * (B71 * k[0][i]
                    + B73 * k[2][i]
                    + B74 * k[3][i]
                    + B75 * k[4][i]
                    + B76 * k[5][i]);
        }
        eval(tnew, ynew, &mut k[6]);
        lanes.count_evals(6);
        let mut nl = Lanes::<L>::ZERO;
        for i in 0..D {
            let fe = k[0][i] * E1
                + k[2][i] * E3
                + k[3][i] * E4
                + k[4][i] * E5
                + k[5][i] * E6
                + k[6][i] * E7;
            let wt = y[i]
                .abs()
                .max(ynew[i].abs())
                .max(Lanes::splat(threshold[i]));
            nl = nl.max((fe / wt).abs());
        }
        let norm = nl.0;
        for l in 0..L {
            err[l] = if lanes.active[l] { absh * norm[l] } else { 0.0 };
        }
        self.tnew = tnew;
        h
    }

    /// One accepted step (MATLAB's loop over attempts); `Ok(done)`. Lanes that cannot meet the
    /// tolerance at `hmin` fail; when the step limit is reached every active lane fails.
    #[inline(always)]
    fn step(&mut self) -> bool {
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
        let mut errs = [0.0; L];
        let err = loop {
            if self.lanes.out_of_steps(t) {
                return true;
            }
            self.lanes.count_attempt();
            let h_pure = self.attempt(h, absh, done, &mut errs);
            let err = errs.iter().fold(0.0f64, |a, &b| a.max(b));
            if !self.lanes.any_active() {
                return true;
            }
            if err > self.rtol {
                if absh <= hmin {
                    // The lanes that need a smaller step fail; the others take this one.
                    for (k, &e) in errs.iter().enumerate() {
                        if e > self.rtol {
                            self.lanes
                                .fail(k, IntegrationError::StepSizeUnderflow { t, h: absh });
                        }
                    }
                    h = h_pure;
                    break errs
                        .iter()
                        .fold(0.0f64, |a, &b| if b > self.rtol { a } else { a.max(b) });
                }
                // A rejection (at hmin the lanes left take the attempt: an accepted step).
                self.lanes.count_failed();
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
        self.lanes.count_accepted();
        self.h = h;
        if nofailed {
            let temp = 1.25 * (err / self.rtol).powf(POW);
            absh = if temp > 0.2 { absh / temp } else { 5.0 * absh };
        }
        self.absh = absh;
        done
    }

    /// The state at `t` inside the last step (MATLAB's `ntrp45`) into `y`.
    #[inline(always)]
    fn interpolate(&self, t: f64, y: &mut [Lanes<L>; D]) {
        if self.h == 0.0 {
            *y = self.ynew;
            return;
        }
        let s = (t - self.t_old) / self.h;
        let s2 = s * s;
        let b = |r: &[f64; 3]| s2 * (r[0] + s * (r[1] + r[2] * s));
        let bs1 = s + b(&BI[0]);
        let [bs3, bs4, bs5, bs6, bs7] = [b(&BI[1]), b(&BI[2]), b(&BI[3]), b(&BI[4]), b(&BI[5])];
        let k = &self.k;
        for i in 0..D {
            y[i] = self.y_old[i]
                + self.h
                    * (k[0][i] * bs1
                        + k[2][i] * bs3
                        + k[3][i] * bs4
                        + k[4][i] * bs5
                        + k[5][i] * bs6
                        + k[6][i] * bs7);
        }
    }

    /// The lanes' state maps after an accepted step (not the last): a lane whose map moved it
    /// restarts there; then f is evaluated once at the (partly) mapped states.
    #[inline(always)]
    fn map_states(&mut self) {
        if self.lanes.map_lanes(self.tnew, &mut self.ynew) {
            self.eval(self.tnew, 6);
            self.lanes.count_evals(1);
            self.h = 0.0;
        }
    }
}

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> CommonStep<D, L>
    for Lockstep<'_, D, L, S>
{
    fn active(&self) -> [bool; L] {
        self.lanes.active
    }

    fn tdir(&self) -> f64 {
        self.tdir
    }

    #[inline(always)]
    fn advance(&mut self) {
        self.t_old = self.tnew;
        self.y_old = self.ynew;
        self.k[0] = self.k[6];
    }

    #[inline(always)]
    fn step(&mut self) -> bool {
        Lockstep::step(self)
    }

    fn end(&self) -> (f64, &[Lanes<L>; D]) {
        (self.tnew, &self.ynew)
    }

    #[inline(always)]
    fn interpolate(&mut self, t: f64, y: &mut [Lanes<L>; D]) {
        Lockstep::interpolate(self, t, y);
    }

    fn map_states(&mut self) {
        Lockstep::map_states(self);
    }

    fn outcomes(self, points: [usize; L]) -> [LaneOutcome; L] {
        self.lanes.outcomes(points)
    }
}

/// Integrates L lanes of `sys` from `t0` (lane k from `y0[k]`, only the lanes with `active[k]`;
/// the others are neither integrated nor reported) to `tf` with the options' tolerances, step
/// limits and output times (required here: every output point goes to `sink` with the lanes
/// active at that time), in lockstep (see the module docs). Returns each lane's outcome: its
/// statistics (the common steps and evaluations while it was active, its output points and
/// state maps) or why it failed; an inactive lane's outcome is `InvalidInput`.
pub fn ode45<const D: usize, const L: usize, S, K>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: &[[f64; D]; L],
    active: [bool; L],
    opts: &Options<D>,
    sink: &mut K,
) -> [LaneOutcome; L]
where
    S: LaneSystem<D, L> + ?Sized,
    K: LaneSink<D, L> + ?Sized,
{
    let run = start(sys, t0, tf, y0, active, opts);
    let times: &[f64] = opts.output_times.as_deref().unwrap_or(&[]);
    drive_wide(run, t0, times, sink)
}

/// Sets up the lockstep run: evaluates f(t0, y0) and chooses MATLAB's initial step for the
/// ensemble (the smallest of the lanes' choices).
fn start<'s, const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &'s S,
    t0: f64,
    tf: f64,
    y0: &[[f64; D]; L],
    active: [bool; L],
    opts: &Options<D>,
) -> Lockstep<'s, D, L, S> {
    let (lanes, y) = Ensemble::new(sys, (t0, tf), y0, active, opts, || Ok(()));
    let tdir = (tf - t0).signum();
    let span = (tf - t0).abs();
    let rtol = opts.rtol.max(100.0 * f64::EPSILON);
    let threshold: [f64; D] = core::array::from_fn(|i| opts.atol.get(i) / rtol);
    let default_hmax = (0.1 * span).max(16.0 * f64::EPSILON * t0.abs().max(tf.abs()));
    let hmax = span.min(opts.max_step.unwrap_or(default_hmax));
    let htspan = opts
        .output_times
        .as_deref()
        .and_then(|ts| ts.iter().find(|&&t| t != t0))
        .map_or(span, |&t| (t - t0).abs());
    let mut run = Lockstep {
        lanes,
        tf,
        tdir,
        rtol,
        threshold,
        hmax,
        absh: 0.0,
        t_old: t0,
        y_old: y,
        tnew: t0,
        ynew: y,
        h: 0.0,
        k: [[Lanes::<L>::ZERO; D]; 7],
    };
    run.eval(t0, 6);
    run.k[0] = run.k[6];
    run.lanes.count_evals(1);
    let hmin = 16.0 * matlab_eps(t0);
    run.absh = match opts.initial_step {
        Some(htry) => hmax.min(hmin.max(htry)),
        None => {
            let mut absh = hmax.min(htspan);
            let mut norm = 0.0f64;
            for k in (0..L).filter(|&k| run.lanes.active[k]) {
                for i in 0..D {
                    norm = norm.max((run.k[0][i].0[k] / y[i].0[k].abs().max(threshold[i])).abs());
                }
            }
            let rh = norm / (0.8 * rtol.powf(POW));
            if absh * rh > 1.0 {
                absh = 1.0 / rh;
            }
            absh.max(hmin)
        }
    };
    run
}
