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

use super::{lane_of, set_lane_of, LaneSink, LaneSystem, Lanes};
use crate::ode::dopri5::*;
use crate::ode::{IntegrationError, Options, Stats};

/// How one lane's integration ended.
pub type LaneOutcome = Result<Stats, IntegrationError>;

/// The lockstep state.
struct Lockstep<'s, const D: usize, const L: usize, S: ?Sized> {
    sys: &'s S,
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
    active: [bool; L],
    errors: [Option<IntegrationError>; L],
    stats: [Stats; L],
    attempted: usize,
    max_steps: usize,
}

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> Lockstep<'_, D, L, S> {
    fn fail(&mut self, k: usize, e: IntegrationError) {
        if self.active[k] {
            self.active[k] = false;
            self.errors[k] = Some(e);
        }
    }

    fn any_active(&self) -> bool {
        self.active.iter().any(|&a| a)
    }

    /// Adds `n` to the evaluations of the active lanes.
    fn count_evals(&mut self, n: usize) {
        for (s, _) in self.stats.iter_mut().zip(self.active).filter(|(_, a)| *a) {
            s.function_evaluations += n;
        }
    }

    /// Evaluates the lanes at `(t, y)` into stage `stage`; lanes with a non-finite state, an
    /// error or a non-finite derivative fail.
    fn eval(&mut self, t: f64, y: &[Lanes<L>; D], stage: usize) {
        let fin = Lanes::finite(y);
        for k in 0..L {
            if self.active[k] && !fin[k] {
                self.fail(k, IntegrationError::NonFinite { t });
            }
        }
        let errs = self.sys.rhs(Lanes::splat(t), y, &mut self.k[stage]);
        let fin = Lanes::finite(&self.k[stage]);
        for (k, e) in errs.into_iter().enumerate() {
            if let Some(source) = e {
                self.fail(k, IntegrationError::Rhs { t, source });
            } else if !fin[k] {
                self.fail(k, IntegrationError::NonFinite { t });
            }
        }
    }

    /// One attempt of a step of length `h`: stages 2..7, `ynew`, the per-lane error norms
    /// (times `absh`); returns the purified `h`.
    fn attempt(&mut self, h: f64, absh: f64, done: bool, err: &mut [f64; L]) -> f64 {
        let t = self.t_old;
        let y = self.y_old;
        let mut ys = [Lanes::<L>::ZERO; D];
        let k = &self.k;
        for i in 0..D {
            ys[i] = y[i] + h * (B21 * k[0][i]);
        }
        self.eval(t + h * A2, &ys, 1);
        let k = &self.k;
        for i in 0..D {
            ys[i] = y[i] + h * (B31 * k[0][i] + B32 * k[1][i]);
        }
        self.eval(t + h * A3, &ys, 2);
        let k = &self.k;
        for i in 0..D {
            ys[i] = y[i] + h * (B41 * k[0][i] + B42 * k[1][i] + B43 * k[2][i]);
        }
        self.eval(t + h * A4, &ys, 3);
        let k = &self.k;
        for i in 0..D {
            ys[i] = y[i] + h * (B51 * k[0][i] + B52 * k[1][i] + B53 * k[2][i] + B54 * k[3][i]);
        }
        self.eval(t + h * A5, &ys, 4);
        let k = &self.k;
        for i in 0..D {
            ys[i] = y[i]
                + h * (B61 * k[0][i]
                    + B62 * k[1][i]
                    + B63 * k[2][i]
                    + B64 * k[3][i]
                    + B65 * k[4][i]);
        }
        self.eval(t + h, &ys, 5);
        let tnew = if done { self.tf } else { t + h };
        let h = tnew - t;
        let k = &self.k;
        for i in 0..D {
            self.ynew[i] = y[i]
                + h * (B71 * k[0][i]
                    + B73 * k[2][i]
                    + B74 * k[3][i]
                    + B75 * k[4][i]
                    + B76 * k[5][i]);
        }
        let ynew = self.ynew;
        self.eval(tnew, &ynew, 6);
        self.count_evals(6);
        let k = &self.k;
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
                .max(self.ynew[i].abs())
                .max(Lanes::splat(self.threshold[i]));
            nl = nl.max((fe / wt).abs());
        }
        let norm = nl.0;
        for l in 0..L {
            err[l] = if self.active[l] { absh * norm[l] } else { 0.0 };
        }
        self.tnew = tnew;
        h
    }

    /// One accepted step (MATLAB's loop over attempts); `Ok(done)`. Lanes that cannot meet the
    /// tolerance at `hmin` fail; when the step limit is reached every active lane fails.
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
            if self.attempted >= self.max_steps {
                for k in 0..L {
                    let steps = self.stats[k].attempted_steps();
                    self.fail(k, IntegrationError::MaxStepsExceeded { t, steps });
                }
                return true;
            }
            self.attempted += 1;
            let h_pure = self.attempt(h, absh, done, &mut errs);
            let err = errs.iter().fold(0.0f64, |a, &b| a.max(b));
            if !self.any_active() {
                return true;
            }
            if err > self.rtol {
                for s in self.stats.iter_mut().zip(self.active).filter(|p| p.1) {
                    s.0.failed_steps += 1;
                }
                if absh <= hmin {
                    // The lanes that need a smaller step fail; the others take this one.
                    for (k, &e) in errs.iter().enumerate() {
                        if e > self.rtol {
                            self.fail(k, IntegrationError::StepSizeUnderflow { t, h: absh });
                        }
                    }
                    h = h_pure;
                    break errs
                        .iter()
                        .fold(0.0f64, |a, &b| if b > self.rtol { a } else { a.max(b) });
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
        for s in self.stats.iter_mut().zip(self.active).filter(|p| p.1) {
            s.0.accepted_steps += 1;
        }
        self.h = h;
        if nofailed {
            let temp = 1.25 * (err / self.rtol).powf(POW);
            absh = if temp > 0.2 { absh / temp } else { 5.0 * absh };
        }
        self.absh = absh;
        done
    }

    /// The state at `t` inside the last step (MATLAB's `ntrp45`) into `y`.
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
    fn map_states(&mut self) {
        let mut mapped = false;
        for k in 0..L {
            if !self.active[k] {
                continue;
            }
            let mut v = lane_of(&self.ynew, k);
            if self.sys.map_lane(self.tnew, k, &mut v) {
                set_lane_of(&mut self.ynew, k, &v);
                self.stats[k].state_maps += 1;
                mapped = true;
            }
        }
        if mapped {
            let (t, y) = (self.tnew, self.ynew);
            self.eval(t, &y, 6);
            self.count_evals(1);
            self.h = 0.0;
        }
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
    let inactive = || IntegrationError::InvalidInput("lane not integrated".into());
    let mut errors: [Option<IntegrationError>; L] = core::array::from_fn(|_| None);
    let mut act = active;
    for k in 0..L {
        if !act[k] {
            errors[k] = Some(inactive());
        } else if let Err(e) = opts.validate(t0, tf, &y0[k]) {
            act[k] = false;
            errors[k] = Some(e);
        }
    }
    let times: &[f64] = opts.output_times.as_deref().unwrap_or(&[]);
    let mut run = start(sys, t0, tf, y0, act, errors, opts);
    let mut ybuf = [Lanes::<L>::ZERO; D];
    let mut next = 0;
    let mut points = [0usize; L];
    let mut emit = |index: usize, t: f64, y: &[Lanes<L>; D], active: &[bool; L]| {
        sink.output(index, t, y, active);
        for (p, _) in points.iter_mut().zip(active).filter(|(_, a)| **a) {
            *p += 1;
        }
    };
    if times.first() == Some(&t0) && run.any_active() {
        emit(0, t0, &run.ynew, &run.active);
        next = 1;
    }
    let mut stepped = false;
    while run.any_active() {
        if stepped {
            run.t_old = run.tnew;
            run.y_old = run.ynew;
            run.k[0] = run.k[6];
        }
        let done = run.step();
        stepped = true;
        if !run.any_active() {
            break;
        }
        let t_end = run.tnew;
        while let Some(&t) = times.get(next) {
            if run.tdir * (t_end - t) < 0.0 {
                break;
            }
            if t == t_end {
                emit(next, t, &run.ynew, &run.active);
            } else {
                run.interpolate(t, &mut ybuf);
                emit(next, t, &ybuf, &run.active);
            }
            next += 1;
        }
        if done {
            break;
        }
        run.map_states();
    }
    let mut out: [LaneOutcome; L] = core::array::from_fn(|_| Err(inactive()));
    for k in 0..L {
        out[k] = match run.errors[k].take() {
            Some(e) => Err(e),
            None => Ok(Stats {
                output_points: points[k],
                ..run.stats[k]
            }),
        };
    }
    out
}

/// Sets up the lockstep run: evaluates f(t0, y0) and chooses MATLAB's initial step for the
/// ensemble (the smallest of the lanes' choices).
fn start<'s, const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &'s S,
    t0: f64,
    tf: f64,
    y0: &[[f64; D]; L],
    active: [bool; L],
    errors: [Option<IntegrationError>; L],
    opts: &Options<D>,
) -> Lockstep<'s, D, L, S> {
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
    // Inactive lanes hold a copy of an active lane's state (harmless values in their slots).
    let first = (0..L).find(|&k| active[k]).unwrap_or(0);
    let y: [Lanes<L>; D] = core::array::from_fn(|i| {
        Lanes(core::array::from_fn(|k| {
            if active[k] {
                y0[k][i]
            } else {
                y0[first][i]
            }
        }))
    });
    let mut run = Lockstep {
        sys,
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
        active,
        errors,
        stats: [Stats::default(); L],
        attempted: 0,
        max_steps: opts.max_steps,
    };
    run.eval(t0, &y, 6);
    run.k[0] = run.k[6];
    run.count_evals(1);
    let hmin = 16.0 * matlab_eps(t0);
    run.absh = match opts.initial_step {
        Some(htry) => hmax.min(hmin.max(htry)),
        None => {
            let mut absh = hmax.min(htspan);
            let mut norm = 0.0f64;
            for k in (0..L).filter(|&k| run.active[k]) {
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
