//! The lockstep DOP853: Hairer's `dop853.f` step control (see [`Dop853`](crate::ode::Dop853))
//! applied to L lanes with one common step.
//!
//! Each lane's error is Hairer's scaled error of its own state (`err ≤ 1` accepts it). The
//! ensemble's error is the largest of the active lanes' errors, and the controller sees that
//! worst lane: the proposal with its growth and shrink limits, no growth right after a
//! rejection, `hmax`. The first step is the smallest of the lanes' `hinit` choices (each lane
//! probes at its own guess, the lanes' times differing in that one evaluation). So every lane
//! meets its own tolerance on a step sequence at least as fine as its own run would take. With
//! every lane equal, the run is the scalar [`Dop853`](crate::ode::Dop853) run, operation for
//! operation (tested).
//!
//! A lane fails alone: its right-hand side reports an error, or a state or derivative is not
//! finite. When the common step falls below Hairer's underflow limit (`0.1·|h| ≤ uround·|t|`),
//! the lanes whose error rejected the last attempt fail with `StepSizeUnderflow`; the others
//! take that attempt's step, which met their tolerance. (If the step a lane was given is already
//! below the limit before any attempt, every lane fails.) The step limit `max_steps` ends all
//! lanes still running. The dense output (three extra stages and the 7th-order polynomial) is
//! computed once in each step that holds an output time. Nothing is allocated after the start.

#![allow(clippy::needless_range_loop)] // index loops mirror the scalar stepper's

use super::common_step::{drive_wide, CommonStep, Ensemble};
use super::{lane_of, set_lane_of, LaneOutcome, LaneSink, LaneSystem, Lanes};
use crate::ode::dop853::{
    after_rejection, check_rtol, combine, hinit_probe, hinit_step, next_after_acceptance, proposal,
    scaled_error, underflows, Tolerances,
};
use crate::ode::dop853_coefficients::{A, A_DENSE, B, BHH, C, C_DENSE, D_DENSE, ER};
use crate::ode::{IntegrationError, Options};

/// The lockstep state (the scalar stepper's fields, every state a lane state).
struct Lockstep<'s, const D: usize, const L: usize, S: ?Sized> {
    lanes: Ensemble<'s, D, L, S>,
    tf: f64,
    posneg: f64,
    rtol: f64,
    atol: [f64; D],
    controlled: usize,
    hmax: f64,
    h_next: f64,
    facold: f64,
    reject: bool,
    t_old: f64,
    y_old: [Lanes<L>; D],
    tnew: f64,
    ynew: [Lanes<L>; D],
    h: f64,
    /// Stages 1..16 (0-based); 12 is f(tnew, ynew), 13..15 the dense stages.
    k: [[Lanes<L>; D]; 16],
    rcont: [[Lanes<L>; D]; 8],
    dense_ready: bool,
}

/// −0.0 in every lane: the start of a sum as `f64`'s `Sum` starts it.
const NEG_ZERO: f64 = -0.0;

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> Lockstep<'_, D, L, S> {
    /// Lane k's `hinit`, each lane probing at its own guess; the smallest step of the lanes.
    fn hinit(&mut self) -> f64 {
        let tol = Tolerances {
            rtol: self.rtol,
            atol: &self.atol,
            controlled: self.controlled,
            posneg: self.posneg,
            hmax: self.hmax,
        };
        let t = self.t_old;
        let mut probes = [(0.0, 0.0); L];
        let mut y1 = self.y_old;
        let mut t1 = Lanes::splat(t);
        for k in (0..L).filter(|&k| self.lanes.active[k]) {
            let (y, f0) = (lane_of(&self.y_old, k), lane_of(&self.k[0], k));
            let (h, dnf) = hinit_probe(&tol, &y, &f0);
            probes[k] = (h, dnf);
            set_lane_of(&mut y1, k, &super::array_with(|i| y[i] + h * f0[i]));
            t1.0[k] = t + h;
        }
        let mut f1 = [Lanes::<L>::ZERO; D];
        self.lanes.eval(t1, &y1, &mut f1);
        self.lanes.count_evals(1);
        let mut h = self.hmax;
        for k in (0..L).filter(|&k| self.lanes.active[k]) {
            let (y, f0) = (lane_of(&self.y_old, k), lane_of(&self.k[0], k));
            let (hk, dnf) = probes[k];
            h = h.min(hinit_step(&tol, &y, &f0, &lane_of(&f1, k), hk, dnf).abs());
        }
        self.posneg * h
    }

    /// Evaluates stage `s` (0-based) of the current step at `t + c·h` from its coefficient row.
    #[inline(always)]
    fn stage(&mut self, s: usize, c: f64, row: &[(usize, f64)], h: f64) {
        let acc = combine(&self.k, Lanes::ZERO, row);
        let ys = super::array_with(|i| self.y_old[i] + h * acc[i]);
        let t = Lanes::splat(self.t_old + c * h);
        self.lanes.eval(t, &ys, &mut self.k[s]);
    }

    /// One attempt of a step of signed length `h`: stages 2..12, `ynew` and each lane's scaled
    /// error (0 for a lane not running).
    #[inline(always)]
    fn attempt(&mut self, h: f64) -> [f64; L] {
        for (s, (&c, row)) in C.iter().zip(A.iter()).enumerate() {
            self.stage(s + 1, c, row, h);
        }
        self.lanes.count_evals(11);
        let tol = (&self.atol, self.rtol, self.controlled);
        let (err5, err3) = estimate(&self.k, &self.y_old, Lanes::splat(h), tol, &mut self.ynew);
        let fin = Lanes::finite(&self.ynew);
        let t = self.t_old + h;
        for k in 0..L {
            if !fin[k] {
                self.lanes.fail(k, IntegrationError::NonFinite { t });
            }
        }
        super::array_with(|k| {
            if self.lanes.active[k] {
                scaled_error(h, err5.0[k], err3.0[k], self.controlled)
            } else {
                0.0
            }
        })
    }

    /// The largest error of the active lanes.
    #[inline(always)]
    fn worst(&self, errs: &[f64; L]) -> f64 {
        (0..L)
            .filter(|&k| self.lanes.active[k])
            .fold(0.0, |a, k| a.max(errs[k]))
    }

    /// Accepts the attempt of `h` (in `ynew` and the stages) with the ensemble error `err`.
    #[inline(always)]
    fn accept(&mut self, h: f64, last: bool, err: f64) -> bool {
        let (_, hnew) = proposal(err, h, self.facold);
        self.facold = err.max(1e-4);
        let tnew = if last { self.tf } else { self.t_old + h };
        self.lanes
            .eval(Lanes::splat(tnew), &self.ynew, &mut self.k[12]);
        self.lanes.count_evals(1);
        self.lanes.count_accepted();
        self.h_next = next_after_acceptance(hnew, h, self.hmax, self.posneg, self.reject);
        self.reject = false;
        self.tnew = tnew;
        self.h = h;
        last
    }

    /// One accepted step (Hairer's loop over attempts); whether it was the last.
    #[inline(always)]
    fn step(&mut self) -> bool {
        self.dense_ready = false;
        let t = self.t_old;
        let mut h = self.h_next;
        // The errors, step and `last` of the step's previous (rejected) attempt.
        let mut previous: Option<([f64; L], f64, bool)> = None;
        loop {
            if self.lanes.out_of_steps(t) {
                return true;
            }
            if underflows(t, h) {
                let Some((errs, hp, last)) = previous else {
                    for k in 0..L {
                        let e = IntegrationError::StepSizeUnderflow { t, h: h.abs() };
                        self.lanes.fail(k, e);
                    }
                    return true;
                };
                for k in 0..L {
                    if errs[k] > 1.0 {
                        let e = IntegrationError::StepSizeUnderflow { t, h: h.abs() };
                        self.lanes.fail(k, e);
                    }
                }
                if !self.lanes.any_active() {
                    return true;
                }
                // The lanes left take the rejected attempt: an accepted step, not a failed one.
                self.lanes.uncount_failed();
                let err = self.worst(&errs);
                return self.accept(hp, last, err);
            }
            self.lanes.count_attempt();
            let mut last = false;
            if (t + 1.01 * h - self.tf) * self.posneg > 0.0 {
                h = self.tf - t;
                last = true;
            }
            let errs = self.attempt(h);
            if !self.lanes.any_active() {
                return true;
            }
            let err = self.worst(&errs);
            if err <= 1.0 {
                return self.accept(h, last, err);
            }
            self.lanes.count_failed();
            self.reject = true;
            let (fac11, _) = proposal(err, h, self.facold);
            previous = Some((errs, h, last));
            h = after_rejection(h, fac11);
        }
    }

    /// The three extra stages and the coefficients of the 7th-order dense output of the last
    /// step.
    #[inline(always)]
    fn prepare_dense(&mut self) {
        let h = self.h;
        for (s, (&c, row)) in C_DENSE.iter().zip(A_DENSE.iter()).enumerate() {
            self.stage(13 + s, c, row, h);
        }
        self.lanes.count_evals(3);
        let h = Lanes::splat(h);
        dense_coefficients(&self.k, &self.y_old, &self.ynew, h, &mut self.rcont);
        self.dense_ready = true;
    }
}

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> CommonStep<D, L>
    for Lockstep<'_, D, L, S>
{
    fn active(&self) -> [bool; L] {
        self.lanes.active
    }

    fn tdir(&self) -> f64 {
        self.posneg
    }

    #[inline(always)]
    fn advance(&mut self) {
        self.t_old = self.tnew;
        self.y_old = self.ynew;
        self.k[0] = self.k[12];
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
        if self.h == 0.0 {
            *y = self.ynew;
            return;
        }
        if !self.dense_ready {
            self.prepare_dense();
        }
        let s = (t - self.t_old) / self.h;
        *y = dense_at(&self.rcont, Lanes::splat(s));
    }

    /// A lane whose map moved it restarts there; f is evaluated once at the (partly) mapped
    /// states, and the finished step's dense output is dropped.
    #[inline(always)]
    fn map_states(&mut self) {
        if self.lanes.map_lanes(self.tnew, &mut self.ynew) {
            self.lanes
                .eval(Lanes::splat(self.tnew), &self.ynew, &mut self.k[12]);
            self.lanes.count_evals(1);
            self.t_old = self.tnew;
            self.y_old = self.ynew;
            self.k[0] = self.k[12];
            self.h = 0.0;
            self.dense_ready = false;
        }
    }

    fn outcomes(self, points: [usize; L]) -> [LaneOutcome; L] {
        self.lanes.outcomes(points)
    }
}

/// Integrates L lanes of `sys` from `t0` (lane k from `y0[k]`, only the lanes with `active[k]`)
/// to `tf` with DOP853 in lockstep (see the module docs), taking from `opts` what the scalar
/// [`Dop853`](crate::ode::Dop853) takes (tolerances, `error_control`, `max_step`,
/// `initial_step`, `max_steps`) and the output times: every output point goes to `sink` with
/// the lanes active at that time. Returns each lane's outcome: its statistics (the common steps
/// and evaluations while it was active, its output points and state maps) or why it failed; a
/// lane not asked to run gets `InvalidInput`.
pub fn dop853<const D: usize, const L: usize, S, K>(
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
    let (lanes, y) = Ensemble::new(sys, (t0, tf), y0, active, opts, || check_rtol(opts.rtol));
    let posneg = (tf - t0).signum();
    let hmax = opts.max_step.unwrap_or((tf - t0).abs());
    let mut run = Lockstep {
        lanes,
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
        y_old: y,
        tnew: t0,
        ynew: y,
        h: 0.0,
        k: [[Lanes::<L>::ZERO; D]; 16],
        rcont: [[Lanes::<L>::ZERO; D]; 8],
        dense_ready: false,
    };
    run.lanes.eval(Lanes::splat(t0), &y, &mut run.k[0]);
    run.lanes.count_evals(1);
    run.k[12] = run.k[0];
    run.h_next = match opts.initial_step {
        Some(h) => posneg * h.min(hmax),
        None => run.hinit(),
    };
    let times: &[f64] = opts.output_times.as_deref().unwrap_or(&[]);
    drive_wide(run, t0, times, sink)
}

/// The end of an attempt of every lane's step `h` from `y_old` with the stages `k` filled:
/// the new states (written to `ynew`) and each lane's squared error norms (err5, err3) over the
/// `controlled` leading components — the scalar stepper's arithmetic lane by lane.
#[inline(always)]
pub(super) fn estimate<const D: usize, const L: usize>(
    k: &[[Lanes<L>; D]; 16],
    y_old: &[Lanes<L>; D],
    h: Lanes<L>,
    (atol, rtol, controlled): (&[f64; D], f64, usize),
    ynew: &mut [Lanes<L>; D],
) -> (Lanes<L>, Lanes<L>) {
    let inc = combine(k, Lanes::splat(NEG_ZERO), &B);
    let e5 = combine(k, Lanes::splat(NEG_ZERO), &ER);
    // e3 = inc − Σ bhh_j k_j, subtracted term by term.
    let mut e3 = inc;
    for &(j, b) in &BHH {
        for i in 0..D {
            e3[i] = e3[i] - b * k[j][i];
        }
    }
    let (mut err5, mut err3) = (Lanes::<L>::ZERO, Lanes::<L>::ZERO);
    let sq = |x: Lanes<L>| x.map(|v| v.powi(2));
    for i in 0..D {
        ynew[i] = y_old[i] + h * inc[i];
        let sk = atol[i] + rtol * y_old[i].abs().max(ynew[i].abs());
        if i < controlled {
            err3 = err3 + sq(e3[i] / sk);
            err5 = err5 + sq(e5[i] / sk);
        }
    }
    (err5, err3)
}

/// The coefficients of the 7th-order dense output of every lane's step `h` from `y_old` to
/// `ynew`, its 16 stages in `k` (the scalar stepper's arithmetic lane by lane).
#[inline(always)]
pub(super) fn dense_coefficients<const D: usize, const L: usize>(
    k: &[[Lanes<L>; D]; 16],
    y_old: &[Lanes<L>; D],
    ynew: &[Lanes<L>; D],
    h: Lanes<L>,
    rcont: &mut [[Lanes<L>; D]; 8],
) {
    for i in 0..D {
        let ydiff = ynew[i] - y_old[i];
        let bspl = h * k[0][i] - ydiff;
        rcont[0][i] = y_old[i];
        rcont[1][i] = ydiff;
        rcont[2][i] = bspl;
        rcont[3][i] = ydiff - h * k[12][i] - bspl;
    }
    for (r, d) in D_DENSE.iter().enumerate() {
        let sum = combine(k, Lanes::splat(NEG_ZERO), d);
        for i in 0..D {
            rcont[4 + r][i] = h * sum[i];
        }
    }
}

/// The dense output of every lane at its own fraction `s` of its step.
#[inline(always)]
pub(super) fn dense_at<const D: usize, const L: usize>(
    rcont: &[[Lanes<L>; D]; 8],
    s: Lanes<L>,
) -> [Lanes<L>; D] {
    let s1 = 1.0 - s;
    let r = rcont;
    super::array_with(|i| {
        let conpar = r[4][i] + s * (r[5][i] + s1 * (r[6][i] + s * r[7][i]));
        r[0][i] + s * (r[1][i] + s1 * (r[2][i] + s * (r[3][i] + s1 * conpar)))
    })
}
