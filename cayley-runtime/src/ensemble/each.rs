//! `ode45` on L lanes, each lane with its own step: every lane runs MATLAB's algorithm of
//! [`Ode45`](crate::ode::Ode45) on its own problem — own time, step size, accepted and rejected
//! steps, errors — while the right-hand side is evaluated for all lanes at once (one lane-kernel
//! call per stage, each lane at its own stage time).
//!
//! Every lane's arithmetic is the scalar stepper's, operation for operation, so each lane's
//! output points, statistics and failure are those of the scalar `ode45` run of its sample bit
//! for bit (under the same FMA policy; tested): the result of a sample does not depend on the
//! other lanes, on how samples are grouped into lanes, or on L. A lane that has finished or
//! failed idles (its slot is evaluated at its last state with a zero step) until the last lane
//! is done. Nothing is allocated after the start.

#![allow(clippy::needless_range_loop)] // index loops mirror the scalar stepper's

use super::{lane_of, set_lane_of, LaneOutcome, LaneSystem, Lanes};
use crate::ode::dopri5::*;
use crate::ode::{IntegrationError, Options, Stats};

/// Receives the output points of [`ode45_each`] and [`dop853_each`](super::dop853_each), lane
/// by lane.
pub trait EachSink<const D: usize> {
    /// Lane `lane`'s output point `index` (of the output times) at time `t`, state `y`.
    fn output(&mut self, lane: usize, index: usize, t: f64, y: &[f64; D]);

    /// Lane `lane` failed in a step: `t` and `y` are what the scalar stepper's
    /// [`t()`](crate::ode::Stepper::t) and [`y()`](crate::ode::Stepper::y) return when its
    /// `step()` returns that error (`y` may be the failed attempt's state), for a driver that
    /// inspects the state after every step, as a singularity guard does. Not called for a
    /// failure at the start, in a state map or in the dense output, which are not inside
    /// `step()`. Called once, after the last lane is done, before the outcomes are returned.
    /// The default ignores it.
    fn failed(&mut self, lane: usize, t: f64, y: &[f64; D]) {
        let _ = (lane, t, y);
    }
}

/// What the scalar stepper's `t()` and `y()` were at each lane's failure inside a step, while
/// `watch` is on (see [`EachSink::failed`]).
pub(super) struct Failures<const D: usize, const L: usize> {
    pub(super) watch: bool,
    pub(super) at: [Option<(f64, [f64; D])>; L],
}

impl<const D: usize, const L: usize> Failures<D, L> {
    pub(super) fn new() -> Self {
        Failures {
            watch: false,
            at: [None; L],
        }
    }

    /// Lane k just failed with the stepper at `t` and the lane state `ynew`.
    #[inline(always)]
    pub(super) fn record(&mut self, k: usize, t: f64, ynew: &[Lanes<L>; D]) {
        if self.watch {
            self.at[k] = Some((t, lane_of(ynew, k)));
        }
    }

    /// Reports the recorded failures to `sink`.
    pub(super) fn report<K: EachSink<D> + ?Sized>(&self, sink: &mut K) {
        for (k, at) in self.at.iter().enumerate() {
            if let Some((t, y)) = at {
                sink.failed(k, *t, y);
            }
        }
    }
}

/// Per-lane scalars of the run.
struct Lane {
    t_old: f64,
    tnew: f64,
    /// The purified length of the last accepted step (0 after a restart).
    h_acc: f64,
    /// The next step magnitude (MATLAB's `absh` between steps).
    absh: f64,
    /// The current attempt: signed step, magnitude, whether it lands on `tf`, `hmin`.
    h: f64,
    try_absh: f64,
    done: bool,
    hmin: f64,
    nofailed: bool,
    running: bool,
    next: usize,
    stats: Stats,
    error: Option<IntegrationError>,
}

struct Each<'s, const D: usize, const L: usize, S: ?Sized> {
    sys: &'s S,
    tf: f64,
    tdir: f64,
    rtol: f64,
    threshold: [f64; D],
    hmax: f64,
    max_steps: usize,
    y_old: [Lanes<L>; D],
    ynew: [Lanes<L>; D],
    k: [[Lanes<L>; D]; 7],
    lanes: [Lane; L],
    failures: Failures<D, L>,
}

impl<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> Each<'_, D, L, S> {
    fn fail(&mut self, k: usize, e: IntegrationError) {
        let l = &mut self.lanes[k];
        if l.running {
            l.running = false;
            l.error = Some(e);
            self.failures.record(k, l.tnew, &self.ynew);
        }
    }

    /// Evaluates every lane at its own time `t[k]` into stage `stage`; running lanes with a
    /// non-finite state, an error or a non-finite derivative fail (the scalar `eval_rhs`).
    #[inline(always)]
    fn eval(&mut self, t: Lanes<L>, y: &[Lanes<L>; D], stage: usize) {
        self.eval_at(t, Some(y), stage);
    }

    /// [`Self::eval`] at `y`, or at `ynew` for `None`: the fields borrowed apart, so that
    /// neither the state nor the stage is copied to be evaluated (each copy was a `memcpy`).
    #[inline(always)]
    fn eval_at(&mut self, t: Lanes<L>, y: Option<&[Lanes<L>; D]>, stage: usize) {
        let (lanes, failures, ynew) = (&mut self.lanes, &mut self.failures, &self.ynew);
        let running = super::array_with(|k| lanes[k].running);
        let y = y.unwrap_or(ynew);
        eval_lanes(self.sys, &running, t, y, &mut self.k[stage], |k, e| {
            let l = &mut lanes[k];
            if l.running {
                l.running = false;
                l.error = Some(e);
                failures.record(k, l.tnew, ynew);
            }
        });
    }

    /// Starts lane k's next step from its last accepted state (FSAL) with MATLAB's clamping and
    /// stretch onto `tf`.
    #[inline(always)]
    fn begin(&mut self, k: usize, fsal: bool) {
        if fsal {
            for i in 0..D {
                self.y_old[i].0[k] = self.ynew[i].0[k];
                self.k[0][i].0[k] = self.k[6][i].0[k];
            }
            self.lanes[k].t_old = self.lanes[k].tnew;
        }
        let (tf, tdir, hmax) = (self.tf, self.tdir, self.hmax);
        let l = &mut self.lanes[k];
        let t = l.t_old;
        l.hmin = 16.0 * matlab_eps(t);
        let mut absh = hmax.min(l.hmin.max(l.absh));
        let mut h = tdir * absh;
        let mut done = false;
        if 1.1 * absh >= (tf - t).abs() {
            h = tf - t;
            absh = h.abs();
            done = true;
        }
        (l.h, l.try_absh, l.done, l.nofailed) = (h, absh, done, true);
    }

    /// One attempt of every running lane's current step: stages, `ynew`, the error norms.
    #[inline(always)]
    fn attempt(&mut self) -> [f64; L] {
        let h = Lanes(super::array_with(|k| {
            if self.lanes[k].running {
                self.lanes[k].h
            } else {
                0.0
            }
        }));
        let t = Lanes(super::array_with(|k| self.lanes[k].t_old));
        let mut ys = [Lanes::<L>::ZERO; D];
        let (y, k) = (&self.y_old, &self.k);
        for i in 0..D {
            ys[i] = y[i] + h * (B21 * k[0][i]);
        }
        self.eval(t + h * A2, &ys, 1);
        let (y, k) = (&self.y_old, &self.k);
        for i in 0..D {
            ys[i] = y[i] + h * (B31 * k[0][i] + B32 * k[1][i]);
        }
        self.eval(t + h * A3, &ys, 2);
        let (y, k) = (&self.y_old, &self.k);
        for i in 0..D {
            ys[i] = y[i] + h * (B41 * k[0][i] + B42 * k[1][i] + B43 * k[2][i]);
        }
        self.eval(t + h * A4, &ys, 3);
        let (y, k) = (&self.y_old, &self.k);
        for i in 0..D {
            ys[i] = y[i] + h * (B51 * k[0][i] + B52 * k[1][i] + B53 * k[2][i] + B54 * k[3][i]);
        }
        self.eval(t + h * A5, &ys, 4);
        let (y, k) = (&self.y_old, &self.k);
        for i in 0..D {
            ys[i] = y[i]
                + h * (B61 * k[0][i]
                    + B62 * k[1][i]
                    + B63 * k[2][i]
                    + B64 * k[3][i]
                    + B65 * k[4][i]);
        }
        self.eval(t + h, &ys, 5);
        let tnew = Lanes(super::array_with(|k| {
            if self.lanes[k].done {
                self.tf
            } else {
                t.0[k] + h.0[k]
            }
        }));
        let hp = tnew - t;
        let (y, k) = (&self.y_old, &self.k);
        for i in 0..D {
            self.ynew[i] = y[i]
                + hp * (B71 * k[0][i]
                    + B73 * k[2][i]
                    + B74 * k[3][i]
                    + B75 * k[4][i]
                    + B76 * k[5][i]);
        }
        self.eval_at(tnew, None, 6);
        let mut nl = Lanes::<L>::ZERO;
        let (y, k) = (&self.y_old, &self.k);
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
        let mut norm = nl.0;
        for l in 0..L {
            let lane = &mut self.lanes[l];
            if lane.running {
                lane.stats.function_evaluations += 6;
                lane.tnew = tnew.0[l];
                lane.h = hp.0[l];
            }
            norm[l] *= lane.try_absh;
        }
        norm
    }

    /// Every lane's state at its own time `t[k]` inside its last step (`ntrp45`, the scalar
    /// stepper's arithmetic lane by lane; a lane restarted by its map, `h_acc` 0, gets its
    /// state `ynew`).
    #[inline(always)]
    fn interpolate(&self, t: Lanes<L>) -> [Lanes<L>; D] {
        let t_old = Lanes(super::array_with(|k| self.lanes[k].t_old));
        let h = Lanes(super::array_with(|k| self.lanes[k].h_acc));
        let s = (t - t_old) / h;
        let s2 = s * s;
        let b = |r: &[f64; 3]| s2 * (r[0] + s * (r[1] + r[2] * s));
        let bs1 = s + b(&BI[0]);
        let [bs3, bs4, bs5, bs6, bs7] = [b(&BI[1]), b(&BI[2]), b(&BI[3]), b(&BI[4]), b(&BI[5])];
        let k = &self.k;
        let mut y: [Lanes<L>; D] = super::array_with(|i| {
            self.y_old[i]
                + h * (k[0][i] * bs1
                    + k[2][i] * bs3
                    + k[3][i] * bs4
                    + k[4][i] * bs5
                    + k[5][i] * bs6
                    + k[6][i] * bs7)
        });
        for (l, lane) in self.lanes.iter().enumerate() {
            if lane.h_acc == 0.0 {
                for (yi, yn) in y.iter_mut().zip(&self.ynew) {
                    yi.0[l] = yn.0[l];
                }
            }
        }
        y
    }

    /// The output points of the lanes whose step was accepted (`accepted[k]` is `Some`), each
    /// lane's in order: the points of all lanes at their next output times are interpolated
    /// together, until no lane has one left in its step (a time equal to the step's end gets
    /// the step's end state).
    #[inline(always)]
    fn deliver<K: EachSink<D> + ?Sized>(
        &mut self,
        accepted: &[Option<bool>; L],
        times: &[f64],
        sink: &mut K,
    ) {
        loop {
            let mut pending = [false; L];
            let mut t = Lanes(super::array_with(|k| self.lanes[k].t_old));
            for k in 0..L {
                let l = &self.lanes[k];
                if let (Some(_), Some(&tk)) = (accepted[k], times.get(l.next)) {
                    if self.tdir * (l.tnew - tk) >= 0.0 {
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

    /// MATLAB's decision on lane k's attempt with error `err`: retry smaller, fail at `hmin`, or
    /// accept (then `Some(done)`).
    #[inline(always)]
    fn decide(&mut self, k: usize, err: f64) -> Option<bool> {
        let (rtol, tdir) = (self.rtol, self.tdir);
        if err > rtol {
            self.lanes[k].stats.failed_steps += 1;
            let l = &self.lanes[k];
            if l.try_absh <= l.hmin {
                let (t, h) = (l.t_old, l.try_absh);
                self.fail(k, IntegrationError::StepSizeUnderflow { t, h });
                return None;
            }
            let l = &mut self.lanes[k];
            l.try_absh = if l.nofailed {
                l.nofailed = false;
                l.hmin
                    .max(l.try_absh * 0.1f64.max(0.8 * (rtol / err).powf(POW)))
            } else {
                l.hmin.max(0.5 * l.try_absh)
            };
            l.h = tdir * l.try_absh;
            l.done = false;
            return None;
        }
        let l = &mut self.lanes[k];
        l.stats.accepted_steps += 1;
        l.h_acc = l.h;
        let mut absh = l.try_absh;
        if l.nofailed {
            let temp = 1.25 * (err / rtol).powf(POW);
            absh = if temp > 0.2 { absh / temp } else { 5.0 * absh };
        }
        l.absh = absh;
        Some(l.done)
    }

    /// Lane k's state map after an accepted step (not the last), as the scalar stepper's
    /// `map_state`: one evaluation at the mapped state, a restart without the old stages.
    #[inline(always)]
    fn map_lane(&mut self, k: usize) {
        let t = Lanes(super::array_with(|j| self.lanes[j].tnew));
        // Not inside the scalar `step()`: no failure state recorded.
        self.failures.watch = false;
        let mapped = map_lane_state(self.sys, t, k, &mut self.ynew, &mut self.k[6]);
        self.failures.watch = true;
        match mapped {
            Ok(false) => {}
            Ok(true) => {
                let l = &mut self.lanes[k];
                l.stats.function_evaluations += 1;
                l.stats.state_maps += 1;
                l.h_acc = 0.0;
            }
            Err(e) => self.fail(k, e),
        }
    }
}

/// Evaluates every lane of `sys` at its own time `t[k]` into `out`, and reports to `fail` the
/// error of each lane in `counted` as the scalar `eval_rhs` finds it: a non-finite state, then
/// the system's error, then a non-finite derivative.
#[inline(always)]
pub(super) fn eval_lanes<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &S,
    counted: &[bool; L],
    t: Lanes<L>,
    y: &[Lanes<L>; D],
    out: &mut [Lanes<L>; D],
    mut fail: impl FnMut(usize, IntegrationError),
) {
    let fin_y = Lanes::finite(y);
    let errs = sys.rhs(t, y, out);
    let fin = Lanes::finite(out);
    if fin_y.iter().chain(&fin).all(|&f| f) && errs.iter().all(Option::is_none) {
        return;
    }
    for (k, e) in errs.into_iter().enumerate() {
        if !counted[k] {
            continue;
        }
        let t = t.0[k];
        if !fin_y[k] {
            fail(k, IntegrationError::NonFinite { t });
        } else if let Some(source) = e {
            fail(k, IntegrationError::Rhs { t, source });
        } else if !fin[k] {
            fail(k, IntegrationError::NonFinite { t });
        }
    }
}

/// Lane k's state map at its time `t[k]`, as the scalar `apply_map`: `Ok(true)` when the map
/// moved the state (then `y` holds the image and `f` its derivative in lane k, from one
/// evaluation of all lanes at `t`), an error when the image or its derivative is not finite or
/// the system fails there.
#[inline(always)]
pub(super) fn map_lane_state<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &S,
    t: Lanes<L>,
    k: usize,
    y: &mut [Lanes<L>; D],
    f: &mut [Lanes<L>; D],
) -> Result<bool, IntegrationError> {
    let tk = t.0[k];
    let mut v = lane_of(y, k);
    if !sys.map_lane(tk, k, &mut v) {
        return Ok(false);
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(IntegrationError::NonFinite { t: tk });
    }
    set_lane_of(y, k, &v);
    let mut out = [Lanes::<L>::ZERO; D];
    let e = sys.rhs(t, y, &mut out);
    if let Some(source) = e.into_iter().nth(k).flatten() {
        return Err(IntegrationError::Rhs { t: tk, source });
    }
    let fk = lane_of(&out, k);
    if fk.iter().any(|x| !x.is_finite()) {
        return Err(IntegrationError::NonFinite { t: tk });
    }
    set_lane_of(f, k, &fk);
    Ok(true)
}

/// Integrates lane k of `sys` from `(t0, y0[k])` to `tf` (the lanes with `active[k]`) with the
/// options (output times required for output), each lane with its own steps (see the module
/// docs); every output point goes to `sink`. Returns each lane's outcome, the scalar `ode45`'s
/// (an inactive lane's: `InvalidInput`).
pub fn ode45_each<const D: usize, const L: usize, S, K>(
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
    let run = start(sys, t0, tf, y0, active, opts);
    let times: &[f64] = opts.output_times.as_deref().unwrap_or(&[]);
    /// The lanes' loop as one computation for [`crate::fma::wide`].
    struct Steps<'a, 's, const D: usize, const L: usize, S: ?Sized, K: ?Sized> {
        run: Each<'s, D, L, S>,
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
            steps(self.run, self.t0, self.y0, self.times, self.sink)
        }
    }
    crate::fma::wide(Steps {
        run,
        t0,
        y0,
        times,
        sink,
    })
}

/// The loop of [`ode45_each`]: every running lane attempts a step, each lane decides on its
/// own, delivers its output points, maps its state and begins its next step.
#[inline(always)]
fn steps<const D: usize, const L: usize, S, K>(
    mut run: Each<'_, D, L, S>,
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
        if run.lanes[k].running {
            if times.first() == Some(&t0) {
                sink.output(k, 0, t0, &y0[k]);
                run.lanes[k].stats.output_points += 1;
                run.lanes[k].next = 1;
            }
            run.begin(k, false);
        }
    }
    // From here on a failure is inside the scalar `step()`.
    run.failures.watch = true;
    while run.lanes.iter().any(|l| l.running) {
        for k in 0..L {
            let l = &run.lanes[k];
            if l.running && l.stats.attempted_steps() >= run.max_steps {
                let (t, steps) = (l.t_old, l.stats.attempted_steps());
                run.fail(k, IntegrationError::MaxStepsExceeded { t, steps });
            }
        }
        let was: [bool; L] = super::array_with(|k| run.lanes[k].running);
        let err = run.attempt();
        // Each lane's decision: `Some(done)` when its step was accepted.
        let mut accepted = [None; L];
        for k in 0..L {
            if was[k] && run.lanes[k].running {
                accepted[k] = run.decide(k, err[k]);
            }
        }
        run.deliver(&accepted, times, sink);
        for (k, done) in accepted.into_iter().enumerate() {
            let Some(done) = done else {
                continue;
            };
            if done {
                run.lanes[k].running = false;
            } else {
                run.map_lane(k);
            }
            // The next step (a finished lane idles at its final state).
            if run.lanes[k].running || run.lanes[k].error.is_none() {
                run.begin(k, true);
            }
        }
    }
    run.failures.report(sink);
    core::array::from_fn(|k| match run.lanes[k].error.take() {
        Some(e) => Err(e),
        None => Ok(run.lanes[k].stats),
    })
}

/// Validates every lane, evaluates f(t0, y0) and picks each lane's MATLAB initial step.
fn start<'s, const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &'s S,
    t0: f64,
    tf: f64,
    y0: &[[f64; D]; L],
    active: [bool; L],
    opts: &Options<D>,
) -> Each<'s, D, L, S> {
    let span = (tf - t0).abs();
    let rtol = opts.rtol.max(100.0 * f64::EPSILON);
    let threshold: [f64; D] = super::array_with(|i| opts.atol.get(i) / rtol);
    let default_hmax = (0.1 * span).max(16.0 * f64::EPSILON * t0.abs().max(tf.abs()));
    let hmax = span.min(opts.max_step.unwrap_or(default_hmax));
    let htspan = opts
        .output_times
        .as_deref()
        .and_then(|ts| ts.iter().find(|&&t| t != t0))
        .map_or(span, |&t| (t - t0).abs());
    let (mut errors, y) = super::initial_lanes((t0, tf), y0, active, opts, || Ok(()));
    let lanes: [Lane; L] = core::array::from_fn(|k| {
        let error = errors[k].take();
        let running = error.is_none();
        Lane {
            t_old: t0,
            tnew: t0,
            h_acc: 0.0,
            absh: 0.0,
            h: 0.0,
            try_absh: 0.0,
            done: false,
            hmin: 0.0,
            nofailed: true,
            running,
            next: 0,
            stats: Stats::default(),
            error,
        }
    });
    let mut run = Each {
        sys,
        tf,
        tdir: (tf - t0).signum(),
        rtol,
        threshold,
        hmax,
        max_steps: opts.max_steps,
        y_old: y,
        ynew: y,
        k: [[Lanes::<L>::ZERO; D]; 7],
        lanes,
        failures: Failures::new(),
    };
    run.eval(Lanes::splat(t0), &y, 6);
    run.k[0] = run.k[6];
    let hmin = 16.0 * matlab_eps(t0);
    for k in 0..L {
        let l = &mut run.lanes[k];
        l.stats.function_evaluations = 1;
        l.absh = match opts.initial_step {
            Some(htry) => hmax.min(hmin.max(htry)),
            None => {
                let mut absh = hmax.min(htspan);
                let mut norm = 0.0f64;
                for i in 0..D {
                    norm = norm.max((run.k[0][i].0[k] / y[i].0[k].abs().max(threshold[i])).abs());
                }
                let rh = norm / (0.8 * rtol.powf(POW));
                if absh * rh > 1.0 {
                    absh = 1.0 / rh;
                }
                absh.max(hmin)
            }
        };
    }
    run
}
