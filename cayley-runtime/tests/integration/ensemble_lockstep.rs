//! The common-step `ode45` and `dop853` of `cayley_runtime::ensemble` against the scalar
//! integrators: L copies of one problem reproduce the scalar run bit for bit (same steps, same
//! outputs, same statistics; with state maps too); lanes with different problems each meet
//! their tolerance (Kepler orbits of different eccentricities, which return exactly to their
//! start after one period 2π); a lane whose right-hand side fails, or which runs into a pole,
//! stops alone. `ode45_each` and `dop853_each` (each lane its own steps): every lane is its
//! scalar run bit for bit, state maps and failures included.

use cayley_runtime::ensemble::{self, LaneSink, LaneSystem, Lanes};
use cayley_runtime::ode::{
    dop853, ode45, Dop853, IntegrationError, Ode45, Options, Solution, Stepper,
};
use cayley_runtime::{OdeSystem, RhsError};
use std::f64::consts::TAU;

/// The Kepler problem (period 2π for every eccentricity); `limit`: the right-hand side fails
/// (a domain error) past that distance from the origin.
#[derive(Clone, Copy)]
struct Kepler {
    limit: f64,
}

impl OdeSystem<4> for Kepler {
    fn rhs(&self, _t: f64, y: &[f64; 4], dydt: &mut [f64; 4]) -> Result<(), RhsError> {
        let r2 = y[0] * y[0] + y[1] * y[1];
        if r2 > self.limit * self.limit {
            return Err(RhsError::Domain("too far"));
        }
        let r3 = r2.powf(1.5);
        *dydt = [y[2], y[3], -y[0] / r3, -y[1] / r3];
        Ok(())
    }
}

/// L problems of one type, the scalar arithmetic lane by lane (and the scalar state map).
struct Each<S, const L: usize>([S; L]);

impl<const D: usize, const L: usize, S: OdeSystem<D>> LaneSystem<D, L> for Each<S, L> {
    fn rhs(
        &self,
        t: Lanes<L>,
        y: &[Lanes<L>; D],
        dydt: &mut [Lanes<L>; D],
    ) -> [Option<RhsError>; L] {
        core::array::from_fn(|k| {
            let mut d = [0.0; D];
            let r = self.0[k]
                .rhs(t.0[k], &ensemble::lane_of(y, k), &mut d)
                .err();
            ensemble::set_lane_of(dydt, k, &d);
            r
        })
    }

    fn map_lane(&self, t: f64, k: usize, y: &mut [f64; D]) -> bool {
        self.0[k].map_state(t, y)
    }
}

fn start(e: f64) -> [f64; 4] {
    [1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()]
}

/// Collects every lane's output points.
struct Collect<const D: usize, const L: usize> {
    t: Vec<f64>,
    y: Vec<[[f64; D]; L]>,
    active: Vec<[bool; L]>,
}

impl<const D: usize, const L: usize> Collect<D, L> {
    fn new() -> Self {
        Collect {
            t: Vec::new(),
            y: Vec::new(),
            active: Vec::new(),
        }
    }
}

impl<const D: usize, const L: usize> LaneSink<D, L> for Collect<D, L> {
    fn output(&mut self, index: usize, t: f64, y: &[Lanes<L>; D], active: &[bool; L]) {
        assert_eq!(index, self.t.len());
        self.t.push(t);
        self.y
            .push(core::array::from_fn(|k| ensemble::lane_of(y, k)));
        self.active.push(*active);
    }
}

fn opts(tol: f64) -> Options<4> {
    let mut o = Options::with_tolerances(tol, tol);
    let n = 40;
    o.output_times = Some(
        (0..=n)
            .map(|i| std::f64::consts::TAU * i as f64 / n as f64)
            .collect(),
    );
    o
}

/// The two common-step integrators, and their scalar counterparts.
#[derive(Clone, Copy, Debug)]
enum Method {
    Ode45,
    Dop853,
}

impl Method {
    fn lanes<const D: usize, const L: usize, S: LaneSystem<D, L>>(
        self,
        sys: &S,
        tf: f64,
        y0: &[[f64; D]; L],
        o: &Options<D>,
    ) -> (Collect<D, L>, [ensemble::LaneOutcome; L]) {
        let mut sink = Collect::new();
        let out = match self {
            Method::Ode45 => ensemble::ode45(sys, 0.0, tf, y0, [true; L], o, &mut sink),
            Method::Dop853 => ensemble::dop853(sys, 0.0, tf, y0, [true; L], o, &mut sink),
        };
        (sink, out)
    }

    fn scalar<const D: usize, S: OdeSystem<D>>(
        self,
        sys: &S,
        tf: f64,
        y0: [f64; D],
        o: &Options<D>,
    ) -> Result<Solution<D>, IntegrationError> {
        match self {
            Method::Ode45 => ode45(sys, 0.0, tf, y0, o),
            Method::Dop853 => dop853(sys, 0.0, tf, y0, o),
        }
    }
}

const METHODS: [Method; 2] = [Method::Ode45, Method::Dop853];

/// Asserts that every lane of `lanes` is the scalar run `scalar` bit for bit: the same output
/// times and states, the same statistics.
fn lanes_are_the_scalar_run<const D: usize, const L: usize>(
    m: Method,
    lanes: &Collect<D, L>,
    out: &[ensemble::LaneOutcome; L],
    scalar: &Solution<D>,
) {
    assert_eq!(lanes.t, scalar.t, "{m:?}");
    for (p, ys) in lanes.y.iter().zip(&scalar.y) {
        for lane in p {
            assert_eq!(lane, ys, "{m:?}");
        }
    }
    for r in out {
        assert_eq!(r.clone().unwrap(), scalar.stats, "{m:?}");
    }
}

#[test]
fn copies_of_one_problem_are_the_scalar_run_bit_for_bit() {
    let k = Kepler { limit: 10.0 };
    let o = opts(1e-10);
    let y0 = start(0.6);
    let tf = std::f64::consts::TAU;
    for m in METHODS {
        let scalar = m.scalar(&k, tf, y0, &o).unwrap();
        let (lanes, out) = m.lanes(&Each([k; 4]), tf, &[y0; 4], &o);
        lanes_are_the_scalar_run(m, &lanes, &out, &scalar);
    }
}

/// y' = 1/y (t ↦ √(y0² + 2t)) with the state map y ↦ y − 1 once y > 2: maps restart the
/// integration part-way, which the copies of the problem follow as the scalar run does.
#[derive(Clone, Copy)]
struct Reset;

impl OdeSystem<1> for Reset {
    fn rhs(&self, _t: f64, y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = 1.0 / y[0];
        Ok(())
    }

    fn map_state(&self, _t: f64, y: &mut [f64; 1]) -> bool {
        if y[0] <= 2.0 {
            return false;
        }
        y[0] -= 1.0;
        true
    }
}

#[test]
fn copies_with_state_maps_are_the_scalar_run_bit_for_bit() {
    let mut o = Options::<1>::with_tolerances(1e-9, 1e-9);
    o.output_times = Some((0..=30).map(|i| 0.25 * i as f64).collect());
    for m in METHODS {
        let scalar = m.scalar(&Reset, 7.5, [1.0], &o).unwrap();
        assert!(scalar.stats.state_maps >= 3, "{m:?}: {:?}", scalar.stats);
        let (lanes, out) = m.lanes(&Each([Reset; 4]), 7.5, &[[1.0]; 4], &o);
        lanes_are_the_scalar_run(m, &lanes, &out, &scalar);
    }
}

/// Each lane meets its own tolerance: after one period it is back at its start to within the
/// error the scalar ode45 run of the same problem makes (times 2: the common step is never
/// longer than the lane's own, so its global error is not larger in kind, but the step
/// sequences differ), and at every output time it agrees with that scalar run to the sum of the
/// two final errors (3× the scalar one; the global errors grow along the orbit).
#[test]
fn different_lanes_each_meet_their_tolerance() {
    let es = [0.1, 0.3, 0.5, 0.7];
    let k = Kepler { limit: 10.0 };
    let tf = std::f64::consts::TAU;
    for (m, tol) in METHODS.into_iter().flat_map(|m| [(m, 1e-8), (m, 1e-10)]) {
        let o = opts(tol);
        let y0 = es.map(start);
        let (lanes, out) = m.lanes(&Each([k; 4]), tf, &y0, &o);
        for (l, e) in es.iter().enumerate() {
            let stats = out[l].clone().unwrap();
            let scalar = m.scalar(&k, tf, y0[l], &o).unwrap();
            assert!(stats.accepted_steps >= scalar.stats.accepted_steps);
            let err = |y: &[f64; 4]| (0..4).map(|i| (y[i] - y0[l][i]).abs()).fold(0.0, f64::max);
            let last = lanes.y.last().unwrap()[l];
            let (e_lane, e_scalar) = (err(&last), err(scalar.y.last().unwrap()));
            eprintln!("{m:?} tol {tol:e} e = {e}: lane {e_lane:e}, scalar {e_scalar:e}");
            assert!(
                e_lane <= 2.0 * e_scalar.max(tol),
                "{m:?} e = {e}: {e_lane:e} vs {e_scalar:e}"
            );
            for (p, ys) in lanes.y.iter().zip(&scalar.y) {
                for i in 0..4 {
                    let d = (p[l][i] - ys[i]).abs();
                    assert!(d <= 3.0 * e_scalar.max(tol), "{m:?} e = {e}: {d:e}");
                }
            }
        }
    }
}

/// A lane whose right-hand side fails is reported with its own error and masked; the others run
/// to the end (and still meet their tolerance).
#[test]
fn a_failing_lane_does_not_stop_the_others() {
    let es = [0.1, 0.7, 0.5, 0.3];
    // Lane 1 (apoapsis 1.7) fails past r = 1.5; the others stay within r ≤ 1.5.
    let sys = Each([
        Kepler { limit: 10.0 },
        Kepler { limit: 1.5 },
        Kepler { limit: 10.0 },
        Kepler { limit: 10.0 },
    ]);
    let o = opts(1e-10);
    let y0 = es.map(start);
    for m in METHODS {
        let (lanes, out) = m.lanes(&sys, std::f64::consts::TAU, &y0, &o);
        assert!(
            matches!(out[1], Err(IntegrationError::Rhs { source: RhsError::Domain(_), t }) if t > 0.5 && t < 3.2),
            "{m:?}: {:?}",
            out[1]
        );
        assert_eq!(lanes.t.len(), 41);
        assert!(lanes.active.first().unwrap()[1] && !lanes.active.last().unwrap()[1]);
        for l in [0, 2, 3] {
            out[l].clone().unwrap();
            let last = lanes.y.last().unwrap()[l];
            let d = (0..4)
                .map(|i| (last[i] - y0[l][i]).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-7, "{m:?} lane {l}: {d:e}");
            assert!(lanes.active.last().unwrap()[l]);
        }
    }
}

/// y' = y² (y0 = 1: y = 1/(1 − t), a pole at t = 1), or the decay y' = −y: a lane running into
/// the pole fails as its scalar run does (the step underflows there), and the decaying lanes
/// that share its steps take the last step that met their tolerance and finish.
#[derive(Clone, Copy)]
struct Pole {
    blows_up: bool,
}

impl OdeSystem<1> for Pole {
    fn rhs(&self, _t: f64, y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = if self.blows_up { y[0] * y[0] } else { -y[0] };
        Ok(())
    }
}

#[test]
fn a_lane_at_a_pole_fails_alone() {
    let sys = Each([false, true, false, false].map(|blows_up| Pole { blows_up }));
    let mut o = Options::<1>::with_tolerances(1e-8, 1e-8);
    o.output_times = Some((0..=20).map(|i| 0.1 * i as f64).collect());
    for m in METHODS {
        let scalar = m.scalar(&sys.0[1], 2.0, [1.0], &o).unwrap_err();
        let (lanes, out) = m.lanes(&sys, 2.0, &[[1.0]; 4], &o);
        let t_fail = |e: &IntegrationError| match *e {
            IntegrationError::StepSizeUnderflow { t, .. } | IntegrationError::NonFinite { t } => t,
            ref e => panic!("{m:?}: {e:?}"),
        };
        let (got, want) = (out[1].clone().unwrap_err(), scalar);
        // The pole lane has the largest error of every attempt, so it drives the common steps:
        // its run up to the failure is its scalar run.
        assert_eq!(got, want, "{m:?}");
        assert!((t_fail(&got) - 1.0).abs() < 1e-6, "{m:?}: {got:?}");
        for l in [0, 2, 3] {
            let stats = out[l].clone().unwrap();
            let y = lanes.y.last().unwrap()[l][0];
            let exact = (-2.0f64).exp();
            assert!((y - exact).abs() < 1e-7, "{m:?} lane {l}: {y} vs {exact}");
            // Every attempt counted once, as accepted or as failed (the attempt the lanes take
            // at the underflow is accepted): the evaluations follow from the attempts. ode45: 1
            // at the start and 6 per attempt; DOP853: 2 at the start (f0 and the `hinit`
            // probe), 11 per attempt, 1 per accepted step, 3 per dense output.
            let (acc, att) = (stats.accepted_steps, stats.attempted_steps());
            let evals = stats.function_evaluations;
            match m {
                Method::Ode45 => assert_eq!(evals, 1 + 6 * att, "{m:?} lane {l}: {stats:?}"),
                Method::Dop853 => {
                    let dense = evals - 2 - 11 * att - acc;
                    assert_eq!(dense % 3, 0, "{m:?} lane {l}: {stats:?}");
                }
            }
        }
        assert_eq!(lanes.t.len(), 21);
    }
}

impl Method {
    /// The each-lane-its-own-steps integrator of the method.
    fn each<const L: usize, S: LaneSystem<D, L>, const D: usize>(
        self,
        sys: &S,
        tf: f64,
        y0: &[[f64; D]; L],
        active: [bool; L],
        o: &Options<D>,
        sink: &mut impl ensemble::EachSink<D>,
    ) -> [ensemble::LaneOutcome; L] {
        match self {
            Method::Ode45 => ensemble::ode45_each(sys, 0.0, tf, y0, active, o, sink),
            Method::Dop853 => ensemble::dop853_each(sys, 0.0, tf, y0, active, o, sink),
        }
    }
}

/// Collects the output points of `ode45_each` and `dop853_each` per lane, and the states
/// reported at failures.
struct PerLane<const D: usize, const L: usize>(
    [Vec<(usize, f64, [f64; D])>; L],
    [Option<(f64, [f64; D])>; L],
);

impl<const D: usize, const L: usize> PerLane<D, L> {
    fn new() -> Self {
        PerLane(core::array::from_fn(|_| Vec::new()), [None; L])
    }
}

impl<const D: usize, const L: usize> ensemble::EachSink<D> for PerLane<D, L> {
    fn output(&mut self, lane: usize, index: usize, t: f64, y: &[f64; D]) {
        self.0[lane].push((index, t, *y));
    }

    fn failed(&mut self, lane: usize, t: f64, y: &[f64; D]) {
        assert!(self.1[lane].is_none(), "lane {lane} reported twice");
        self.1[lane] = Some((t, *y));
    }
}

/// Drives `st` as `solve_with` does at the output times `times`; the stepper's `t()` and `y()`
/// when a `step()` fails (`None`: no failure inside a step).
fn drive_to_failure<St: Stepper<D>, const D: usize>(
    mut st: St,
    times: &[f64],
) -> Option<(f64, [f64; D])> {
    let tdir = (st.t_final() - st.t()).signum();
    let mut next = usize::from(times.first() == Some(&st.t()));
    while !st.is_finished() {
        if st.step().is_err() {
            return Some((st.t(), *st.y()));
        }
        let t_end = st.t();
        while let Some(&t) = times.get(next) {
            if tdir * (t_end - t) < 0.0 {
                break;
            }
            let mut y = [0.0; D];
            if t != t_end && st.interpolate(t, &mut y).is_err() {
                return None;
            }
            next += 1;
        }
        if !st.is_finished() && st.map_state().is_err() {
            return None;
        }
    }
    None
}

/// The scalar stepper's `t()` and `y()` when its `step()` fails, driven as `solve_with` drives
/// it at the output times (`None`: it did not fail inside a step).
fn scalar_failure<S: OdeSystem<D>, const D: usize>(
    m: Method,
    sys: &S,
    tf: f64,
    y0: [f64; D],
    o: &Options<D>,
) -> Option<(f64, [f64; D])> {
    let times = o.output_times.as_deref().unwrap_or(&[]);
    match m {
        Method::Ode45 => drive_to_failure(Ode45::new(sys, 0.0, tf, y0, o).ok()?, times),
        Method::Dop853 => drive_to_failure(Dop853::new(sys, 0.0, tf, y0, o).ok()?, times),
    }
}

/// Runs `ode45_each` or `dop853_each` on `systems` (lanes with `active`) and asserts that
/// every lane is the scalar run of its own problem bit for bit: the same output points, the
/// same statistics, or the same error. Returns the outcomes.
fn each_lane_is_its_scalar_run<S: OdeSystem<D> + Copy, const D: usize, const L: usize>(
    m: Method,
    systems: [S; L],
    y0: &[[f64; D]; L],
    active: [bool; L],
    tf: f64,
    o: &Options<D>,
) -> [ensemble::LaneOutcome; L] {
    let mut sink = PerLane::<D, L>::new();
    let out = m.each(&Each(systems), tf, y0, active, o, &mut sink);
    for l in 0..L {
        if !active[l] {
            assert!(out[l].is_err() && sink.0[l].is_empty(), "{m:?} lane {l}");
            continue;
        }
        // A failure inside a step reports the scalar stepper's state at that failure.
        let want = scalar_failure(m, &systems[l], tf, y0[l], o);
        assert_eq!(sink.1[l], want, "{m:?} lane {l}: the state at the failure");
        match (&out[l], m.scalar(&systems[l], tf, y0[l], o)) {
            (Ok(stats), Ok(sol)) => {
                assert_eq!(*stats, sol.stats, "{m:?} lane {l}");
                assert_eq!(sink.0[l].len(), sol.t.len(), "{m:?} lane {l}");
                for (i, (idx, t, y)) in sink.0[l].iter().enumerate() {
                    assert_eq!((*idx, *t, *y), (i, sol.t[i], sol.y[i]), "{m:?} lane {l}");
                }
            }
            (Err(a), Err(b)) => assert_eq!(*a, b, "{m:?} lane {l}"),
            (a, b) => panic!("{m:?} lane {l}: {a:?} vs {:?}", b.map(|s| s.stats)),
        }
    }
    out
}

/// `ode45_each` and `dop853_each`: every lane — different eccentricities, one lane failing
/// part-way, one lane not integrated — is the scalar run of its own problem bit for bit.
#[test]
fn each_lane_with_its_own_steps_is_the_scalar_run_bit_for_bit() {
    let es = [0.1, 0.7, 0.5, 0.3, 0.6, 0.2, 0.4, 0.05];
    let mut ks = [Kepler { limit: 10.0 }; 8];
    ks[1].limit = 1.5;
    let mut active = [true; 8];
    active[6] = false;
    for m in METHODS {
        let out = each_lane_is_its_scalar_run(m, ks, &es.map(start), active, TAU, &opts(1e-10));
        assert!(out[1].is_err() && out[0].is_ok() && out[7].is_ok(), "{m:?}");
        // The lanes took different numbers of steps (their own).
        let steps: Vec<usize> = [0, 2, 3]
            .map(|l| out[l].clone().unwrap().accepted_steps)
            .into();
        assert!(
            steps[0] != steps[1] && steps[1] != steps[2],
            "{m:?}: {steps:?}"
        );
    }
}

/// `ode45_each` and `dop853_each` backwards in time, from a given initial step, with a step
/// limit that stops the eccentric lanes (`MaxStepsExceeded`) while the others finish: still
/// each lane's scalar run bit for bit.
#[test]
fn each_lane_backwards_with_a_step_limit_is_the_scalar_run() {
    let es = [0.1, 0.8, 0.3, 0.9];
    let ks = [Kepler { limit: 10.0 }; 4];
    let mut o = opts(1e-9);
    o.output_times = o.output_times.map(|ts| ts.iter().map(|t| -t).collect());
    o.initial_step = Some(0.01);
    for m in METHODS {
        // The limit: between the steps of the mildest and of the most eccentric orbit.
        let steps = |e: f64| {
            let sol = m
                .scalar(&Kepler { limit: 10.0 }, -TAU, start(e), &o)
                .unwrap();
            sol.stats.attempted_steps()
        };
        let mut limited = o.clone();
        limited.max_steps = (steps(0.1) + steps(0.9)) / 2;
        let out = each_lane_is_its_scalar_run(m, ks, &es.map(start), [true; 4], -TAU, &limited);
        assert!(out[0].is_ok() && out[2].is_ok(), "{m:?}: {out:?}");
        assert!(
            matches!(out[3], Err(IntegrationError::MaxStepsExceeded { .. })),
            "{m:?}: {:?}",
            out[3]
        );
    }
}

/// Each lane with its own state maps (y' = 1/y restarted at y > 2, from different starts) and
/// a lane running into a pole among decaying ones (y' = y² against y' = −y): each is its
/// scalar run bit for bit, maps and the step-size underflow included.
#[test]
fn each_lane_maps_and_fails_as_its_scalar_run() {
    let mut o = Options::<1>::with_tolerances(1e-9, 1e-9);
    o.output_times = Some((0..=30).map(|i| 0.25 * i as f64).collect());
    let mut pole = o.clone();
    pole.output_times = Some((0..=20).map(|i| 0.1 * i as f64).collect());
    let poles = [false, true, false, false].map(|blows_up| Pole { blows_up });
    for m in METHODS {
        let y0 = [[1.0], [1.4], [0.6], [1.9]];
        let out = each_lane_is_its_scalar_run(m, [Reset; 4], &y0, [true; 4], 7.5, &o);
        for r in &out {
            assert!(r.clone().unwrap().state_maps >= 3, "{m:?}: {r:?}");
        }
        let y0 = [[1.0], [1.0], [0.5], [2.0]];
        let out = each_lane_is_its_scalar_run(m, poles, &y0, [true; 4], 2.0, &pole);
        let e = out[1].clone().unwrap_err();
        assert!(
            matches!(e, IntegrationError::StepSizeUnderflow { t, .. } if (t - 1.0).abs() < 1e-6),
            "{m:?}: {e:?}"
        );
        assert!(out[0].is_ok() && out[2].is_ok() && out[3].is_ok(), "{m:?}");
    }
}

/// The lockstep RK4: each lane (one failing part-way) is the scalar `rk4` run bit for bit.
#[test]
fn rk4_lanes_are_the_scalar_runs_bit_for_bit() {
    use cayley_runtime::ode::Rk4;
    let es = [0.1, 0.7, 0.5, 0.3];
    let mut ks = [Kepler { limit: 10.0 }; 4];
    ks[1].limit = 1.5;
    let sys = Each(ks);
    let y0 = es.map(start);
    let tf = std::f64::consts::TAU;
    let times = opts(1e-3).output_times.unwrap();
    let h = 0.01;
    let mut sink = PerLane::<4, 4>::new();
    let out = ensemble::rk4(&sys, 0.0, tf, &y0, [true; 4], h, &times, &mut sink);
    for l in 0..4 {
        let st = Rk4::new(&ks[l], 0.0, tf, y0[l], h).unwrap();
        assert_eq!(
            sink.1[l],
            drive_to_failure(st, &times),
            "lane {l}: the state at the failure"
        );
        let mut st = Rk4::new(&ks[l], 0.0, tf, y0[l], h).unwrap();
        let mut pts: Vec<(f64, [f64; 4])> = Vec::new();
        let mut s = |t: f64, y: &[f64; 4]| pts.push((t, *y));
        let r = cayley_runtime::ode::solve_with(
            &mut st,
            cayley_runtime::ode::OutputMode::Times(&times),
            &mut [],
            &mut s,
        );
        match (&out[l], r) {
            (Ok(stats), Ok(sum)) => {
                assert_eq!(*stats, sum.stats, "lane {l}");
                let got: Vec<(f64, [f64; 4])> = sink.0[l].iter().map(|p| (p.1, p.2)).collect();
                assert_eq!(got, pts, "lane {l}");
            }
            (Err(a), Err(b)) => assert_eq!((*a).clone(), b, "lane {l}"),
            (a, b) => panic!("lane {l}: {a:?} vs {:?}", b.map(|s| s.stats)),
        }
    }
    assert!(out[1].is_err() && out[0].is_ok());
}
