//! DOP853 on L lanes, each lane with its own step: every lane runs Hairer's algorithm of
//! [`Dop853`](crate::ode::Dop853) on its own problem (own time, step size, controller memory,
//! accepted and rejected steps, errors), while the right-hand side is evaluated for all lanes at
//! once: one lane-kernel call per stage, each lane at its own stage time.
//!
//! Every lane's arithmetic is the scalar stepper's, operation for operation, and its output
//! points are those of the scalar driver ([`solve_with`](crate::ode::solve_with) with the output
//! times: a time equal to a step's end gets the step's end state, the others the 7th-order dense
//! output), so each lane's output points, statistics and failure are those of the scalar
//! DOP853 run of its sample bit for bit (under the same FMA policy; tested): a sample's result
//! does not depend on the other lanes, on how samples are grouped into lanes, or on L. This is
//! the DOP853 counterpart of [`ode45_each`](super::ode45_each), what campaigns use.
//!
//! One round of the loop is one attempt of every running lane (11 stage evaluations), one
//! evaluation of the new derivative for the lanes that accepted, and, when any of those lanes
//! has an output time inside its step, the three dense-output stages (for those lanes). A lane
//! that has finished or failed idles (its slot is evaluated at its last state with a zero step)
//! until the last lane is done; in the evaluations a lane does not need, its errors are ignored.
//! Nothing is allocated after the start.

#![allow(clippy::needless_range_loop)] // index loops mirror the scalar stepper's

use super::dop853::{dense_at, dense_coefficients, estimate};
use super::each::{eval_lanes, map_lane_state, EachSink, Failures};
use super::{lane_of, set_lane_of, LaneOutcome, LaneSystem, Lanes};
use crate::ode::dop853::{
    after_rejection, check_rtol, combine, hinit_probe, hinit_step, next_after_acceptance, proposal,
    scaled_error, underflows, Tolerances,
};
use crate::ode::dop853_coefficients::{A, A_DENSE, C, C_DENSE};
use crate::ode::{IntegrationError, Options, Stats};

/// Per-lane scalars of the run (the scalar stepper's fields).
struct Lane {
    /// Start of the current step.
    t_old: f64,
    /// End of the last accepted step.
    tnew: f64,
    /// What the scalar stepper's `t()` returns: `tnew` once the step's new derivative was
    /// evaluated (for [`EachSink::failed`]).
    t_step: f64,
    /// Signed length of the last accepted step (0 after a restart by a state map).
    h_acc: f64,
    /// The current attempt's signed step, and whether it lands on `tf`.
    h: f64,
    last: bool,
    /// The signed step to try first in the next step.
    h_next: f64,
    facold: f64,
    reject: bool,
    running: bool,
    /// Next index into the output times.
    next: usize,
    stats: Stats,
    error: Option<IntegrationError>,
}

impl Lane {
    /// Fails the lane if it is running; whether it did.
    fn fail(&mut self, e: IntegrationError) -> bool {
        if self.running {
            self.running = false;
            self.error = Some(e);
            return true;
        }
        false
    }
}

struct Each<'s, const D: usize, const L: usize, S: ?Sized> {
    sys: &'s S,
    tf: f64,
    posneg: f64,
    rtol: f64,
    atol: [f64; D],
    controlled: usize,
    y_old: [Lanes<L>; D],
    ynew: [Lanes<L>; D],
    /// Stages 1..16 (0-based); 12 is f(tnew, ynew), 13..15 the dense stages.
    k: [[Lanes<L>; D]; 16],
    rcont: [[Lanes<L>; D]; 8],
    max_steps: usize,
    lanes: [Lane; L],
    failures: Failures<D, L>,
}

/// [`Each::eval`] on the fields it needs, borrowed apart from the stages: evaluates every lane
/// at its own time into `out`; the lanes in `counted` that are running fail on an error (the
/// scalar `eval_rhs`), their failure recorded with `ynew`.
#[inline(always)]
fn eval_running<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &S,
    (lanes, failures, ynew): (&mut [Lane; L], &mut Failures<D, L>, &[Lanes<L>; D]),
    counted: [bool; L],
    t: Lanes<L>,
    y: &[Lanes<L>; D],
    out: &mut [Lanes<L>; D],
) {
    let counted = super::array_with(|k| counted[k] && lanes[k].running);
    eval_lanes(sys, &counted, t, y, out, |k, e| {
        if lanes[k].fail(e) {
            failures.record(k, lanes[k].t_step, ynew);
        }
    });
}

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> Each<'_, D, L, S> {
    /// Evaluates every lane at its own time into `out`; the lanes in `counted` that are running
    /// fail on an error (the scalar `eval_rhs`).
    #[inline(always)]
    fn eval(
        &mut self,
        counted: [bool; L],
        t: Lanes<L>,
        y: &[Lanes<L>; D],
        out: &mut [Lanes<L>; D],
    ) {
        let (lanes, failures) = (&mut self.lanes, &mut self.failures);
        eval_running(self.sys, (lanes, failures, &self.ynew), counted, t, y, out);
    }

    fn running(&self) -> [bool; L] {
        super::array_with(|k| self.lanes[k].running)
    }

    /// Every running lane's `hinit`, each probing at its own guess (one evaluation).
    fn hinit(&mut self, hmax: f64) {
        let atol = self.atol;
        let tol = Tolerances {
            rtol: self.rtol,
            atol: &atol,
            controlled: self.controlled,
            posneg: self.posneg,
            hmax,
        };
        let mut probes = [(0.0, 0.0); L];
        let mut y1 = self.y_old;
        let mut t1 = Lanes(super::array_with(|k| self.lanes[k].t_old));
        for k in (0..L).filter(|&k| self.lanes[k].running) {
            let (y, f0) = (lane_of(&self.y_old, k), lane_of(&self.k[0], k));
            let (h, dnf) = hinit_probe(&tol, &y, &f0);
            probes[k] = (h, dnf);
            set_lane_of(&mut y1, k, &super::array_with(|i| y[i] + h * f0[i]));
            t1.0[k] += h;
        }
        let mut f1 = [Lanes::<L>::ZERO; D];
        self.eval(self.running(), t1, &y1, &mut f1);
        for k in 0..L {
            if !self.lanes[k].running {
                continue;
            }
            let (y, f0) = (lane_of(&self.y_old, k), lane_of(&self.k[0], k));
            let (h, dnf) = probes[k];
            let l = &mut self.lanes[k];
            l.h_next = hinit_step(&tol, &y, &f0, &lane_of(&f1, k), h, dnf);
            l.stats.function_evaluations += 1;
        }
    }

    /// The lanes' current attempts as lane values: the step (0 for an idle lane) and the start.
    #[inline(always)]
    fn steps(&self) -> (Lanes<L>, Lanes<L>) {
        let h = Lanes(super::array_with(|k| {
            if self.lanes[k].running {
                self.lanes[k].h
            } else {
                0.0
            }
        }));
        (h, Lanes(super::array_with(|k| self.lanes[k].t_old)))
    }

    /// Evaluates stage `s` (0-based) of every lane's current step (`h`, from `t`) at
    /// `t + c·h` from its coefficient row.
    #[inline(always)]
    fn stage(
        &mut self,
        counted: [bool; L],
        s: usize,
        c: f64,
        row: &[(usize, f64)],
        h: Lanes<L>,
        t: Lanes<L>,
    ) {
        let acc = combine(&self.k, Lanes::ZERO, row);
        let ys = super::array_with(|i| self.y_old[i] + h * acc[i]);
        // Into the stage itself (through a local `out`, each stage was a `memcpy`).
        let (lanes, failures) = (&mut self.lanes, &mut self.failures);
        let out = &mut self.k[s];
        eval_running(
            self.sys,
            (lanes, failures, &self.ynew),
            counted,
            t + c * h,
            &ys,
            out,
        );
    }

    /// One attempt of every running lane's current step: stages 2..12, `ynew` and each lane's
    /// scaled error (0 for a lane not running).
    #[inline(always)]
    fn attempt(&mut self) -> [f64; L] {
        let (h, t) = self.steps();
        let running = self.running();
        for (s, (&c, row)) in C.iter().zip(A.iter()).enumerate() {
            self.stage(running, s + 1, c, row, h, t);
        }
        let tol = (&self.atol, self.rtol, self.controlled);
        let (err5, err3) = estimate(&self.k, &self.y_old, h, tol, &mut self.ynew);
        let fin = Lanes::finite(&self.ynew);
        for k in 0..L {
            let l = &mut self.lanes[k];
            if l.running {
                l.stats.function_evaluations += 11;
                if !fin[k] && l.fail(IntegrationError::NonFinite { t: l.t_old + l.h }) {
                    self.failures.record(k, l.t_step, &self.ynew);
                }
            }
        }
        super::array_with(|k| {
            if self.lanes[k].running {
                scaled_error(self.lanes[k].h, err5.0[k], err3.0[k], self.controlled)
            } else {
                0.0
            }
        })
    }

    /// Hairer's decision on lane k's attempt with error `err`: accept (then `true`; the new
    /// derivative is evaluated by the caller) or retry smaller.
    #[inline(always)]
    fn decide(&mut self, k: usize, err: f64, hmax: f64) -> bool {
        let posneg = self.posneg;
        let tf = self.tf;
        let l = &mut self.lanes[k];
        let (fac11, hnew) = proposal(err, l.h, l.facold);
        if err <= 1.0 {
            l.facold = err.max(1e-4);
            l.tnew = if l.last { tf } else { l.t_old + l.h };
            l.stats.accepted_steps += 1;
            l.h_next = next_after_acceptance(hnew, l.h, hmax, posneg, l.reject);
            l.reject = false;
            l.h_acc = l.h;
            return true;
        }
        l.stats.failed_steps += 1;
        l.reject = true;
        l.h = after_rejection(l.h, fac11);
        false
    }

    /// Lane k's next attempt from `h` (Hairer's checks at the top of his loop): the step limit,
    /// the step-size underflow, the stretch onto `tf`.
    #[inline(always)]
    fn prepare(&mut self, k: usize) {
        let (tf, posneg, max_steps) = (self.tf, self.posneg, self.max_steps);
        let l = &mut self.lanes[k];
        let t = l.t_old;
        let e = if l.stats.attempted_steps() >= max_steps {
            let steps = l.stats.attempted_steps();
            IntegrationError::MaxStepsExceeded { t, steps }
        } else if underflows(t, l.h) {
            let h = l.h.abs();
            IntegrationError::StepSizeUnderflow { t, h }
        } else {
            l.last = false;
            if (t + 1.01 * l.h - tf) * posneg > 0.0 {
                l.h = tf - t;
                l.last = true;
            }
            return;
        };
        if l.fail(e) {
            self.failures.record(k, l.t_step, &self.ynew);
        }
    }

    /// The three extra stages and the dense-output coefficients of the lanes in `dense` (the
    /// others' coefficients are not used).
    #[inline(always)]
    fn prepare_dense(&mut self, dense: [bool; L]) {
        let h = Lanes(super::array_with(|k| {
            if dense[k] {
                self.lanes[k].h_acc
            } else {
                0.0
            }
        }));
        let t = Lanes(super::array_with(|k| self.lanes[k].t_old));
        for (s, (&c, row)) in C_DENSE.iter().zip(A_DENSE.iter()).enumerate() {
            self.stage(dense, 13 + s, c, row, h, t);
        }
        for (l, _) in self
            .lanes
            .iter_mut()
            .zip(dense)
            .filter(|(l, d)| *d && l.running)
        {
            l.stats.function_evaluations += 3;
        }
        dense_coefficients(&self.k, &self.y_old, &self.ynew, h, &mut self.rcont);
    }

    /// Every lane's dense output at its own time `t[k]` (the lanes with coefficients).
    #[inline(always)]
    fn interpolate(&self, t: Lanes<L>) -> [Lanes<L>; D] {
        let t_old = Lanes(super::array_with(|k| self.lanes[k].t_old));
        let h = Lanes(super::array_with(|k| self.lanes[k].h_acc));
        dense_at(&self.rcont, (t - t_old) / h)
    }

    /// Whether lane k's next output time lies inside its step (the driver interpolates it).
    fn wants_dense(&self, k: usize, times: &[f64]) -> bool {
        let l = &self.lanes[k];
        times
            .get(l.next)
            .is_some_and(|&t| self.posneg * (l.tnew - t) >= 0.0 && t != l.tnew)
    }

    /// The output points of the lanes in `accepted`, each lane's in order (the scalar driver's
    /// output times: a time equal to the step's end gets the end state, the others the dense
    /// output); the points of all lanes are interpolated together.
    #[inline(always)]
    fn deliver<K: EachSink<D> + ?Sized>(
        &mut self,
        accepted: &[bool; L],
        times: &[f64],
        sink: &mut K,
    ) {
        let dense: [bool; L] = super::array_with(|k| {
            accepted[k] && self.lanes[k].running && self.wants_dense(k, times)
        });
        if dense.contains(&true) {
            // The driver's interpolation, not inside the scalar `step()`.
            self.failures.watch = false;
            self.prepare_dense(dense);
            self.failures.watch = true;
        }
        loop {
            let mut pending = [false; L];
            let mut t = Lanes(super::array_with(|k| self.lanes[k].t_old));
            for k in 0..L {
                let l = &self.lanes[k];
                if let (true, true, Some(&tk)) = (accepted[k], l.running, times.get(l.next)) {
                    if self.posneg * (l.tnew - tk) >= 0.0 {
                        pending[k] = true;
                        t.0[k] = tk;
                    }
                }
            }
            if !pending.contains(&true) {
                return;
            }
            let y = self.interpolate(t);
            for k in (0..L).filter(|&k| pending[k]) {
                let (tk, l) = (t.0[k], &mut self.lanes[k]);
                let v = if tk == l.tnew {
                    lane_of(&self.ynew, k)
                } else {
                    lane_of(&y, k)
                };
                sink.output(k, l.next, tk, &v);
                l.stats.output_points += 1;
                l.next += 1;
            }
        }
    }
}

/// Integrates lane k of `sys` from `(t0, y0[k])` to `tf` (the lanes with `active[k]`) with
/// DOP853, taking from `opts` what the scalar [`Dop853`](crate::ode::Dop853) takes (tolerances,
/// `error_control`, `max_step`, `initial_step`, `max_steps`) and the output times (required for
/// output), each lane with its own steps (see the module docs); every output point goes to
/// `sink`. Returns each lane's outcome, the scalar DOP853 run's through the driver (an inactive
/// lane's: `InvalidInput`).
pub fn dop853_each<const D: usize, const L: usize, S, K>(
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
    K: EachSink<D> + ?Sized,
{
    let times: &[f64] = opts.output_times.as_deref().unwrap_or(&[]);
    let hmax = opts.max_step.unwrap_or((tf - t0).abs());
    let run = start(sys, t0, tf, y0, active, opts, hmax);
    /// The lanes' loop as one computation for [`crate::fma::wide`].
    struct Steps<'a, 's, const D: usize, const L: usize, S: ?Sized, K: ?Sized> {
        run: Each<'s, D, L, S>,
        hmax: f64,
        t0: f64,
        y0: &'a [[f64; D]; L],
        times: &'a [f64],
        sink: &'a mut K,
    }
    impl<const D: usize, const L: usize, S, K> crate::fma::Wide for Steps<'_, '_, D, L, S, K>
    where
        S: LaneSystem<D, L> + ?Sized,
        K: EachSink<D> + ?Sized,
    {
        type Output = [LaneOutcome; L];
        #[inline(always)]
        fn run(self) -> [LaneOutcome; L] {
            steps(self.run, self.hmax, self.t0, self.y0, self.times, self.sink)
        }
    }
    crate::fma::wide(Steps {
        run,
        hmax,
        t0,
        y0,
        times,
        sink,
    })
}

/// The loop of [`dop853_each`]: every running lane attempts its step, each lane decides on its
/// own; the lanes that accepted get their new derivative, deliver their output points, map
/// their state and begin their next step.
#[inline(always)]
fn steps<const D: usize, const L: usize, S, K>(
    mut run: Each<'_, D, L, S>,
    hmax: f64,
    t0: f64,
    y0: &[[f64; D]; L],
    times: &[f64],
    sink: &mut K,
) -> [LaneOutcome; L]
where
    S: LaneSystem<D, L> + ?Sized,
    K: EachSink<D> + ?Sized,
{
    for k in 0..L {
        let l = &mut run.lanes[k];
        if l.running {
            if times.first() == Some(&t0) {
                sink.output(k, 0, t0, &y0[k]);
                l.stats.output_points += 1;
                l.next = 1;
            }
            l.h = l.h_next;
        }
    }
    // From here on a failure is inside the scalar `step()`.
    run.failures.watch = true;
    while run.lanes.iter().any(|l| l.running) {
        for k in 0..L {
            if run.lanes[k].running {
                run.prepare(k);
            }
        }
        let was = run.running();
        let err = run.attempt();
        let mut accepted = [false; L];
        for k in 0..L {
            if was[k] && run.lanes[k].running {
                accepted[k] = run.decide(k, err[k], hmax);
            }
        }
        if !accepted.contains(&true) {
            continue;
        }
        // The new derivative of the lanes that accepted (the others' slots at their start).
        let t = Lanes(super::array_with(|k| {
            let l = &run.lanes[k];
            if accepted[k] {
                l.tnew
            } else {
                l.t_old
            }
        }));
        let y: [Lanes<L>; D] = super::array_with(|i| {
            Lanes(super::array_with(|k| {
                if accepted[k] {
                    run.ynew[i].0[k]
                } else {
                    run.y_old[i].0[k]
                }
            }))
        });
        let mut f = [Lanes::<L>::ZERO; D];
        run.eval(accepted, t, &y, &mut f);
        for k in 0..L {
            if accepted[k] && run.lanes[k].running {
                set_lane_of(&mut run.k[12], k, &lane_of(&f, k));
                run.lanes[k].t_step = run.lanes[k].tnew;
                run.lanes[k].stats.function_evaluations += 1;
            }
        }
        run.deliver(&accepted, times, sink);
        for k in (0..L).filter(|&k| accepted[k]) {
            if !run.lanes[k].running {
                // Failed in its new derivative or its dense output: idles where it started.
                continue;
            }
            if run.lanes[k].last {
                run.lanes[k].running = false;
            } else {
                map(&mut run, k);
            }
            // The next step from the end of this one (a finished lane idles there).
            if run.lanes[k].error.is_none() {
                for i in 0..D {
                    run.y_old[i].0[k] = run.ynew[i].0[k];
                    run.k[0][i].0[k] = run.k[12][i].0[k];
                }
                let l = &mut run.lanes[k];
                l.t_old = l.tnew;
                l.h = l.h_next;
            }
        }
    }
    run.failures.report(sink);
    core::array::from_fn(|k| match run.lanes[k].error.take() {
        Some(e) => Err(e),
        None => Ok(run.lanes[k].stats),
    })
}

/// Lane k's state map after an accepted step (not the last), as the scalar stepper's
/// `map_state`: one evaluation at the mapped state, a restart without the old stages.
#[inline(always)]
fn map<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    run: &mut Each<'_, D, L, S>,
    k: usize,
) {
    let t = Lanes(super::array_with(|j| run.lanes[j].tnew));
    // Not inside the scalar `step()`: no failure state recorded.
    run.failures.watch = false;
    let mapped = map_lane_state(run.sys, t, k, &mut run.ynew, &mut run.k[12]);
    run.failures.watch = true;
    match mapped {
        Ok(false) => {}
        Ok(true) => {
            let l = &mut run.lanes[k];
            l.stats.function_evaluations += 1;
            l.stats.state_maps += 1;
            l.h_acc = 0.0;
        }
        Err(e) => {
            run.lanes[k].fail(e);
        }
    }
}

/// Validates every lane, evaluates f(t0, y0) and picks each lane's first step (Hairer's
/// `hinit`, or the given `initial_step`).
fn start<'s, const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &'s S,
    t0: f64,
    tf: f64,
    y0: &[[f64; D]; L],
    active: [bool; L],
    opts: &Options<D>,
    hmax: f64,
) -> Each<'s, D, L, S> {
    let (mut errors, y) =
        super::initial_lanes((t0, tf), y0, active, opts, || check_rtol(opts.rtol));
    let lanes: [Lane; L] = core::array::from_fn(|k| {
        let error = errors[k].take();
        let running = error.is_none();
        Lane {
            t_old: t0,
            tnew: t0,
            t_step: t0,
            h_acc: 0.0,
            h: 0.0,
            last: false,
            h_next: 0.0,
            facold: 1e-4,
            reject: false,
            running,
            next: 0,
            stats: Stats::default(),
            error,
        }
    });
    let mut run = Each {
        sys,
        tf,
        posneg: (tf - t0).signum(),
        rtol: opts.rtol,
        atol: opts.atol.to_array(),
        controlled: opts.error_control.len(D),
        y_old: y,
        ynew: y,
        k: [[Lanes::<L>::ZERO; D]; 16],
        rcont: [[Lanes::<L>::ZERO; D]; 8],
        max_steps: opts.max_steps,
        lanes,
        failures: Failures::new(),
    };
    let running = run.running();
    let mut f0 = [Lanes::<L>::ZERO; D];
    run.eval(running, Lanes::splat(t0), &y, &mut f0);
    run.k[0] = f0;
    run.k[12] = f0;
    for l in run.lanes.iter_mut() {
        l.stats.function_evaluations = 1;
    }
    match opts.initial_step {
        Some(h) => {
            for l in run.lanes.iter_mut() {
                l.h_next = run.posneg * h.min(hmax);
            }
        }
        None => run.hinit(hmax),
    }
    run
}
