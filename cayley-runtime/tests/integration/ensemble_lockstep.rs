//! The lockstep `ode45` of `cayley_runtime::ensemble` against the scalar `ode45`: L copies of one
//! problem reproduce the scalar run bit for bit (same steps, same outputs, same statistics);
//! lanes with different problems each meet their tolerance (Kepler orbits of different
//! eccentricities, which return exactly to their start after one period 2π); a failing lane
//! stops alone. `ode45_each` (each lane its own steps): every lane is its scalar run bit for
//! bit, failure included.

use cayley_runtime::ensemble::{self, LaneSink, LaneSystem, Lanes};
use cayley_runtime::ode::{ode45, IntegrationError, Options};
use cayley_runtime::{OdeSystem, RhsError};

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

/// L Kepler problems, the same arithmetic lane by lane.
struct KeplerLanes<const L: usize>([Kepler; L]);

impl<const L: usize> LaneSystem<4, L> for KeplerLanes<L> {
    fn rhs(
        &self,
        t: Lanes<L>,
        y: &[Lanes<L>; 4],
        dydt: &mut [Lanes<L>; 4],
    ) -> [Option<RhsError>; L] {
        core::array::from_fn(|k| {
            let mut d = [0.0; 4];
            let r = self.0[k]
                .rhs(t.0[k], &ensemble::lane_of(y, k), &mut d)
                .err();
            ensemble::set_lane_of(dydt, k, &d);
            r
        })
    }
}

fn start(e: f64) -> [f64; 4] {
    [1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()]
}

/// Collects every lane's output points.
struct Collect<const L: usize> {
    t: Vec<f64>,
    y: Vec<[[f64; 4]; L]>,
    active: Vec<[bool; L]>,
}

impl<const L: usize> LaneSink<4, L> for Collect<L> {
    fn output(&mut self, index: usize, t: f64, y: &[Lanes<L>; 4], active: &[bool; L]) {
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

fn lockstep<const L: usize>(
    sys: &KeplerLanes<L>,
    y0: &[[f64; 4]; L],
    o: &Options<4>,
) -> (Collect<L>, [ensemble::LaneOutcome; L]) {
    let mut sink = Collect {
        t: Vec::new(),
        y: Vec::new(),
        active: Vec::new(),
    };
    let tf = std::f64::consts::TAU;
    let out = ensemble::ode45(sys, 0.0, tf, y0, [true; L], o, &mut sink);
    (sink, out)
}

#[test]
fn copies_of_one_problem_are_the_scalar_run_bit_for_bit() {
    let k = Kepler { limit: 10.0 };
    let o = opts(1e-10);
    let y0 = start(0.6);
    let scalar = ode45(&k, 0.0, std::f64::consts::TAU, y0, &o).unwrap();
    let (lanes, out) = lockstep(&KeplerLanes([k; 4]), &[y0; 4], &o);
    assert_eq!(lanes.t, scalar.t);
    for (p, ys) in lanes.y.iter().zip(&scalar.y) {
        for lane in p {
            assert_eq!(lane, ys);
        }
    }
    for r in out {
        assert_eq!(r.unwrap(), scalar.stats);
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
    for tol in [1e-8, 1e-10] {
        let o = opts(tol);
        let y0 = es.map(start);
        let (lanes, out) = lockstep(&KeplerLanes([k; 4]), &y0, &o);
        for (l, e) in es.iter().enumerate() {
            let stats = out[l].clone().unwrap();
            let scalar = ode45(&k, 0.0, std::f64::consts::TAU, y0[l], &o).unwrap();
            assert!(stats.accepted_steps >= scalar.stats.accepted_steps);
            let err = |y: &[f64; 4]| (0..4).map(|i| (y[i] - y0[l][i]).abs()).fold(0.0, f64::max);
            let last = lanes.y.last().unwrap()[l];
            let (e_lane, e_scalar) = (err(&last), err(scalar.y.last().unwrap()));
            eprintln!("tol {tol:e} e = {e}: lane {e_lane:e}, scalar {e_scalar:e}");
            assert!(
                e_lane <= 2.0 * e_scalar.max(tol),
                "e = {e}: {e_lane:e} vs {e_scalar:e}"
            );
            for (p, ys) in lanes.y.iter().zip(&scalar.y) {
                for i in 0..4 {
                    let d = (p[l][i] - ys[i]).abs();
                    assert!(d <= 3.0 * e_scalar.max(tol), "e = {e}: {d:e}");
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
    let sys = KeplerLanes([
        Kepler { limit: 10.0 },
        Kepler { limit: 1.5 },
        Kepler { limit: 10.0 },
        Kepler { limit: 10.0 },
    ]);
    let o = opts(1e-10);
    let y0 = es.map(start);
    let (lanes, out) = lockstep(&sys, &y0, &o);
    assert!(
        matches!(out[1], Err(IntegrationError::Rhs { source: RhsError::Domain(_), t }) if t > 0.5 && t < 3.2),
        "{:?}",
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
        assert!(d < 1e-7, "lane {l}: {d:e}");
        assert!(lanes.active.last().unwrap()[l]);
    }
}

/// Collects `ode45_each`'s output points per lane.
struct PerLane<const L: usize>([Vec<(usize, f64, [f64; 4])>; L]);

impl<const L: usize> ensemble::EachSink<4> for PerLane<L> {
    fn output(&mut self, lane: usize, index: usize, t: f64, y: &[f64; 4]) {
        self.0[lane].push((index, t, *y));
    }
}

/// `ode45_each`: every lane — different eccentricities, one lane failing part-way, one lane not
/// integrated — is the scalar `ode45` run of its own problem bit for bit: the same output
/// points, the same statistics, the same error.
#[test]
fn each_lane_with_its_own_steps_is_the_scalar_run_bit_for_bit() {
    let es = [0.1, 0.7, 0.5, 0.3, 0.6, 0.2, 0.4, 0.05];
    let mut ks = [Kepler { limit: 10.0 }; 8];
    ks[1].limit = 1.5;
    let sys = KeplerLanes(ks);
    let o = opts(1e-10);
    let y0 = es.map(start);
    let mut active = [true; 8];
    active[6] = false;
    let mut sink = PerLane::<8>(core::array::from_fn(|_| Vec::new()));
    let tf = std::f64::consts::TAU;
    let out = ensemble::ode45_each(&sys, 0.0, tf, &y0, active, &o, &mut sink);
    for l in 0..8 {
        if !active[l] {
            assert!(out[l].is_err() && sink.0[l].is_empty());
            continue;
        }
        let scalar = ode45(&ks[l], 0.0, tf, y0[l], &o);
        match (&out[l], scalar) {
            (Ok(stats), Ok(sol)) => {
                assert_eq!(*stats, sol.stats, "lane {l}");
                assert_eq!(sink.0[l].len(), sol.t.len());
                for (i, (idx, t, y)) in sink.0[l].iter().enumerate() {
                    assert_eq!((*idx, *t, *y), (i, sol.t[i], sol.y[i]), "lane {l}");
                }
            }
            (Err(a), Err(b)) => {
                assert_eq!(*a, b, "lane {l}");
                assert_eq!(l, 1);
            }
            (a, b) => panic!("lane {l}: {a:?} vs {:?}", b.map(|s| s.stats)),
        }
    }
}

/// The lockstep RK4: each lane (one failing part-way) is the scalar `rk4` run bit for bit.
#[test]
fn rk4_lanes_are_the_scalar_runs_bit_for_bit() {
    use cayley_runtime::ode::Rk4;
    let es = [0.1, 0.7, 0.5, 0.3];
    let mut ks = [Kepler { limit: 10.0 }; 4];
    ks[1].limit = 1.5;
    let sys = KeplerLanes(ks);
    let y0 = es.map(start);
    let tf = std::f64::consts::TAU;
    let times = opts(1e-3).output_times.unwrap();
    let h = 0.01;
    let mut sink = PerLane::<4>(core::array::from_fn(|_| Vec::new()));
    let out = ensemble::rk4(&sys, 0.0, tf, &y0, [true; 4], h, &times, &mut sink);
    for l in 0..4 {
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
