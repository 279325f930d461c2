//! What the common-step integrators ([`ode45`](super::ode45) and [`dop853`](super::dop853))
//! share: the lanes' bookkeeping ([`Ensemble`]: which lanes are still running, why a lane
//! failed, each lane's statistics, the common step limit), the evaluation that masks a failing
//! lane, the lanes' state maps, and the driver ([`drive`]) that takes the steps of a
//! [`CommonStep`] method, delivers the output points and collects each lane's outcome.

use super::{lane_of, set_lane_of, LaneOutcome, LaneSink, LaneSystem, Lanes};
use crate::ode::{IntegrationError, Options, Stats};

/// The lanes of a common-step run.
pub(super) struct Ensemble<'s, const D: usize, const L: usize, S: ?Sized> {
    pub(super) sys: &'s S,
    /// The lanes still running.
    pub(super) active: [bool; L],
    errors: [Option<IntegrationError>; L],
    stats: [Stats; L],
    /// Attempted steps of the ensemble (the step limit is common).
    attempted: usize,
    max_steps: usize,
}

impl<'s, const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized> Ensemble<'s, D, L, S> {
    /// The lanes `active` of `sys` with initial states `y0`, each lane's problem validated by
    /// `opts` and by the method's own `check` (an invalid lane does not run); and the packed
    /// initial state, where a lane that does not run holds a copy of the first running lane's
    /// state (harmless values in its slots).
    pub(super) fn new(
        sys: &'s S,
        (t0, tf): (f64, f64),
        y0: &[[f64; D]; L],
        active: [bool; L],
        opts: &Options<D>,
        check: impl Fn() -> Result<(), IntegrationError>,
    ) -> (Self, [Lanes<L>; D]) {
        let (errors, y) = super::initial_lanes((t0, tf), y0, active, opts, check);
        let act = core::array::from_fn(|k| errors[k].is_none());
        let lanes = Ensemble {
            sys,
            active: act,
            errors,
            stats: [Stats::default(); L],
            attempted: 0,
            max_steps: opts.max_steps,
        };
        (lanes, y)
    }

    /// Masks lane `k` with the error `e` (the first error of a lane is the one kept).
    pub(super) fn fail(&mut self, k: usize, e: IntegrationError) {
        if self.active[k] {
            self.active[k] = false;
            self.errors[k] = Some(e);
        }
    }

    pub(super) fn any_active(&self) -> bool {
        self.active.iter().any(|&a| a)
    }

    /// Adds `n` to the evaluations of the active lanes.
    pub(super) fn count_evals(&mut self, n: usize) {
        self.count(|s| s.function_evaluations += n);
    }

    /// Counts a rejected attempt for the active lanes.
    pub(super) fn count_failed(&mut self) {
        self.count(|s| s.failed_steps += 1);
    }

    /// Takes back the last rejection of the active lanes (they take that attempt after all).
    pub(super) fn uncount_failed(&mut self) {
        self.count(|s| s.failed_steps -= 1);
    }

    /// Counts an accepted step for the active lanes.
    pub(super) fn count_accepted(&mut self) {
        self.count(|s| s.accepted_steps += 1);
    }

    fn count(&mut self, f: impl Fn(&mut Stats)) {
        for (s, _) in self.stats.iter_mut().zip(self.active).filter(|(_, a)| *a) {
            f(s);
        }
    }

    /// Whether the common step limit is reached: then (`max_steps` attempts made) every active
    /// lane fails with `MaxStepsExceeded` at `t`.
    pub(super) fn out_of_steps(&mut self, t: f64) -> bool {
        if self.attempted < self.max_steps {
            return false;
        }
        for k in 0..L {
            let steps = self.stats[k].attempted_steps();
            self.fail(k, IntegrationError::MaxStepsExceeded { t, steps });
        }
        true
    }

    /// Counts an attempt against the common step limit.
    pub(super) fn count_attempt(&mut self) {
        self.attempted += 1;
    }

    /// Evaluates the lanes at `(t, y)` (lane k at `t[k]`) into `out`, as the scalar integrators'
    /// `eval_rhs` does lane by lane: a lane whose state is not finite, whose right-hand side
    /// reports an error or whose derivative is not finite fails.
    #[inline(always)]
    pub(super) fn eval(&mut self, t: Lanes<L>, y: &[Lanes<L>; D], out: &mut [Lanes<L>; D]) {
        let fin_y = Lanes::finite(y);
        let errs = self.sys.rhs(t, y, out);
        let fin = Lanes::finite(out);
        if fin_y.iter().chain(&fin).all(|&f| f) && errs.iter().all(Option::is_none) {
            return;
        }
        // A failing lane (the first error of a lane is kept, in the scalar order).
        for (k, e) in errs.into_iter().enumerate() {
            if !fin_y[k] {
                self.fail(k, IntegrationError::NonFinite { t: t.0[k] });
            } else if let Some(source) = e {
                self.fail(k, IntegrationError::Rhs { t: t.0[k], source });
            } else if !fin[k] {
                self.fail(k, IntegrationError::NonFinite { t: t.0[k] });
            }
        }
    }

    /// Offers each active lane's state in `y` at `t` to its state map; a lane whose map moved
    /// it is replaced in `y` and counts a map. Returns whether any lane moved.
    pub(super) fn map_lanes(&mut self, t: f64, y: &mut [Lanes<L>; D]) -> bool {
        let mut mapped = false;
        for k in 0..L {
            if !self.active[k] {
                continue;
            }
            let mut v = lane_of(y, k);
            if self.sys.map_lane(t, k, &mut v) {
                set_lane_of(y, k, &v);
                self.stats[k].state_maps += 1;
                mapped = true;
            }
        }
        mapped
    }

    /// Each lane's outcome: its statistics with its `points` output points, or its error.
    pub(super) fn outcomes(mut self, points: [usize; L]) -> [LaneOutcome; L] {
        core::array::from_fn(|k| match self.errors[k].take() {
            Some(e) => Err(e),
            None => Ok(Stats {
                output_points: points[k],
                ..self.stats[k]
            }),
        })
    }
}

/// A common-step method over L lanes, as [`drive`] runs it.
pub(super) trait CommonStep<const D: usize, const L: usize> {
    /// The lanes still running.
    fn active(&self) -> [bool; L];
    /// The direction of integration (±1).
    fn tdir(&self) -> f64;
    /// Starts the next step where the last accepted one ended.
    fn advance(&mut self);
    /// Takes one accepted step (retrying rejected attempts); whether it was the last.
    fn step(&mut self) -> bool;
    /// The end of the last accepted step and the state there.
    fn end(&self) -> (f64, &[Lanes<L>; D]);
    /// The state at `t` inside the last accepted step into `y`.
    fn interpolate(&mut self, t: f64, y: &mut [Lanes<L>; D]);
    /// The lanes' state maps after an accepted step (not the last).
    fn map_states(&mut self);
    /// Each lane's outcome, with its number of output points.
    fn outcomes(self, points: [usize; L]) -> [LaneOutcome; L];
}

/// [`drive`] compiled for AVX2 or AVX-512F where the CPU has it ([`crate::fma::wide`]; the same
/// results).
pub(super) fn drive_wide<const D: usize, const L: usize, M, K>(
    run: M,
    t0: f64,
    times: &[f64],
    sink: &mut K,
) -> [LaneOutcome; L]
where
    M: CommonStep<D, L>,
    K: LaneSink<D, L> + ?Sized,
{
    /// The run as one computation for `wide`.
    struct Drive<'a, const D: usize, const L: usize, M, K: ?Sized> {
        run: M,
        t0: f64,
        times: &'a [f64],
        sink: &'a mut K,
    }
    impl<const D: usize, const L: usize, M, K> crate::fma::Wide for Drive<'_, D, L, M, K>
    where
        M: CommonStep<D, L>,
        K: LaneSink<D, L> + ?Sized,
    {
        type Output = [LaneOutcome; L];
        #[inline(always)]
        fn run(self) -> [LaneOutcome; L] {
            drive(self.run, self.t0, self.times, self.sink)
        }
    }
    crate::fma::wide(Drive::<D, L, M, K> {
        run,
        t0,
        times,
        sink,
    })
}

/// Runs `run` (set up at `t0`) to its end: steps while any lane is running, delivers the points
/// at the output times `times` to `sink` (a time equal to a step's end gets that step's state,
/// others the method's interpolant), maps the states after each step but the last, and
/// returns each lane's outcome.
#[inline(always)]
pub(super) fn drive<const D: usize, const L: usize, M, K>(
    mut run: M,
    t0: f64,
    times: &[f64],
    sink: &mut K,
) -> [LaneOutcome; L]
where
    M: CommonStep<D, L>,
    K: LaneSink<D, L> + ?Sized,
{
    let any = |run: &M| run.active().iter().any(|&a| a);
    let mut ybuf = [Lanes::<L>::ZERO; D];
    let mut next = 0;
    let mut points = [0usize; L];
    let mut emit = |index: usize, t: f64, y: &[Lanes<L>; D], active: &[bool; L]| {
        sink.output(index, t, y, active);
        for (p, _) in points.iter_mut().zip(active).filter(|(_, a)| **a) {
            *p += 1;
        }
    };
    if times.first() == Some(&t0) && any(&run) {
        emit(0, t0, run.end().1, &run.active());
        next = 1;
    }
    let mut stepped = false;
    while any(&run) {
        if stepped {
            run.advance();
        }
        let done = run.step();
        stepped = true;
        if !any(&run) {
            break;
        }
        let t_end = run.end().0;
        while let Some(&t) = times.get(next) {
            if run.tdir() * (t_end - t) < 0.0 {
                break;
            }
            if t == t_end {
                emit(next, t, run.end().1, &run.active());
            } else {
                run.interpolate(t, &mut ybuf);
                emit(next, t, &ybuf, &run.active());
            }
            next += 1;
        }
        if done {
            break;
        }
        run.map_states();
    }
    run.outcomes(points)
}
