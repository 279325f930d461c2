//! State maps in the integrators (`OdeSystem::map_state`): a pendulum going over the top with its
//! angle wrapped into (−π, π], a rigid body at a constant rate with MRP shadow switching (the
//! derivative jumps across the switch), events across maps, and the edge cases (initial state,
//! terminal events, a non-finite image). Every comparison is with an unmapped run of the same
//! system, a closed form or a conservation law.

use std::cell::Cell;
use std::f64::consts::{PI, TAU};

use cayley_runtime::maps::{recentre, wrap_angle};
use cayley_runtime::ode::{
    dop853_with_events, ode45_with_events, solve, Direction, Event, IntegrationError, Options,
    OutputMode, Rk4, Solution,
};
use cayley_runtime::{OdeSystem, RhsError, Unmapped};

/// The integrators under test; RK4 with its fixed step.
#[derive(Debug, Clone, Copy)]
enum Method {
    Ode45,
    Dop853,
    Rk4(f64),
}

const METHODS: [Method; 3] = [Method::Ode45, Method::Dop853, Method::Rk4(1e-2)];

/// Runs `method` on [0, tf] with output exactly at `times` (empty: the method's own output).
fn run<const D: usize, S: OdeSystem<D>>(
    method: Method,
    sys: &S,
    tf: f64,
    y0: [f64; D],
    opts: &Options<D>,
    events: &mut [Event<'_, D>],
) -> Result<Solution<D>, IntegrationError> {
    match method {
        Method::Ode45 => ode45_with_events(sys, 0.0, tf, y0, opts, events),
        Method::Dop853 => dop853_with_events(sys, 0.0, tf, y0, opts, events),
        Method::Rk4(h) => {
            let mut st = Rk4::new(sys, 0.0, tf, y0, h)?;
            let mode = match &opts.output_times {
                Some(times) => OutputMode::Times(times),
                None => OutputMode::Refine(1),
            };
            solve(&mut st, mode, events)
        }
    }
}

fn linspace(tf: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|i| tf * i as f64 / n as f64).collect()
}

/// `x` reduced modulo 2π into [−π, π).
fn mod_tau(x: f64) -> f64 {
    x - TAU * (x / TAU).round()
}

/// θ̈ = −sin θ as [θ, θ̇], θ wrapped into (−π, π] by the map; counts its evaluations.
#[derive(Default)]
struct Pendulum {
    evals: Cell<usize>,
}

impl OdeSystem<2> for Pendulum {
    fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) -> Result<(), RhsError> {
        self.evals.set(self.evals.get() + 1);
        *dy = [y[1], -y[0].sin()];
        Ok(())
    }

    fn map_state(&self, _t: f64, y: &mut [f64; 2]) -> bool {
        wrap_angle(&mut y[0])
    }
}

/// Over the top: E = ½θ̇² − cos θ = 2.125 > 1, θ̇ between 1.5 and 2.5; about 20 turns by TF.
const Y0: [f64; 2] = [0.0, 2.5];
const TF: f64 = 60.0;
const MAX_STEP: f64 = 0.25;

fn energy(y: &[f64; 2]) -> f64 {
    0.5 * y[1] * y[1] - y[0].cos()
}

fn pendulum_opts(times: &[f64]) -> Options<2> {
    Options {
        output_times: Some(times.to_vec()),
        max_step: Some(MAX_STEP),
        ..Options::with_tolerances(1e-11, 1e-12)
    }
}

/// Mapped and unmapped runs agree modulo 2π at every output time, the mapped angle stays in its
/// chart (up to the last step's advance, which is reported before the map), the maps are exactly
/// the wraps counted on the unmapped run, and the evaluation count has one extra per map.
#[test]
fn wrapped_pendulum_matches_the_unwrapped_run() {
    let times = linspace(TF, 1200);
    let opts = pendulum_opts(&times);
    for method in METHODS {
        let (mapped, plain) = (Pendulum::default(), Unmapped(Pendulum::default()));
        let a = run(method, &mapped, TF, Y0, &opts, &mut []).unwrap();
        let b = run(method, &plain, TF, Y0, &opts, &mut []).unwrap();
        assert_eq!((a.t.len(), b.t.len()), (times.len(), times.len()));
        let (mut dtheta, mut drate, mut denergy) = (0.0f64, 0.0f64, 0.0f64);
        for (ya, yb) in a.y.iter().zip(&b.y) {
            dtheta = dtheta.max(mod_tau(ya[0] - yb[0]).abs());
            drate = drate.max((ya[1] - yb[1]).abs());
            denergy = denergy.max((energy(ya) - energy(&Y0)).abs());
            // In the chart, but for the advance of the step that is reported before its map.
            assert!(
                ya[0] > -PI && ya[0] <= PI + MAX_STEP * 2.5,
                "{method:?}: θ = {}",
                ya[0]
            );
        }
        // Wraps counted independently: crossings of odd multiples of π by the unwrapped angle
        // (monotone, from θ = 0). The end is kept clear of one so that the last step, whose
        // end is never mapped, cannot hold one.
        let last = b.y.last().unwrap()[0];
        let wraps = (0..times.len() - 1)
            .filter(|&i| ((b.y[i + 1][0] + PI) / TAU).floor() > ((b.y[i][0] + PI) / TAU).floor())
            .count();
        assert!(
            (mod_tau(last) - 0.0).abs() < 2.0,
            "θ(tf) = {last} too close to an odd π"
        );
        assert!(wraps >= 15);
        assert_eq!(a.stats.state_maps, wraps, "{method:?}");
        assert_eq!(b.stats.state_maps, 0);
        let tol = match method {
            Method::Rk4(_) => 1e-6,
            _ => 1e-8,
        };
        eprintln!(
            "{method:?}: {wraps} wraps; |Δθ mod 2π| {dtheta:.2e}, |Δθ̇| {drate:.2e}, \
             |ΔE| {denergy:.2e}; steps {} / {}",
            a.stats.accepted_steps, b.stats.accepted_steps
        );
        assert!(dtheta < tol && drate < tol && denergy < tol, "{method:?}");
        // Honest counts, one evaluation per map more than the unmapped count would suggest.
        assert_eq!(a.stats.function_evaluations, mapped.evals.get());
        assert_eq!(b.stats.function_evaluations, plain.0.evals.get());
        if let Method::Rk4(_) = method {
            let steps = a.stats.accepted_steps;
            assert_eq!(a.stats.function_evaluations, 1 + 4 * steps + wraps);
            assert_eq!(b.stats.function_evaluations, 1 + 4 * steps);
        }
    }
}

/// Stepping by hand as the driver does: after every map the state is inside (−π, π], the
/// previous step is dropped (t_prev = t) and the interpolant is the mapped point.
#[test]
fn after_a_map_the_stepper_restarts_at_the_image() {
    use cayley_runtime::ode::{Ode45, Stepper};
    let sys = Pendulum::default();
    let opts = pendulum_opts(&[0.0, TF]);
    let mut st = Ode45::new(&sys, 0.0, TF, Y0, &opts).unwrap();
    let mut maps = 0;
    while !st.is_finished() {
        st.step().unwrap();
        if st.is_finished() {
            break;
        }
        let before = *st.y();
        if st.map_state().unwrap() {
            maps += 1;
            let y = *st.y();
            assert!(y[0] > -PI && y[0] <= PI);
            assert!((mod_tau(y[0] - before[0])).abs() < 1e-12 && y[1] == before[1]);
            assert_eq!((st.t_prev(), *st.y_prev()), (st.t(), y));
            let mut mid = [0.0; 2];
            st.interpolate(st.t(), &mut mid).unwrap();
            assert_eq!(mid, y);
            assert!(!st.map_state().unwrap(), "mapping twice must do nothing");
        } else {
            assert_eq!(*st.y(), before);
        }
        assert!(st.y()[0] > -PI && st.y()[0] <= PI);
    }
    assert!(maps >= 15 && maps == st.stats().state_maps);
}

/// A chart-independent event (cos θ = 0) is found as often, and at the same times, with and
/// without the map; a chart-dependent one (θ = 3) fires once per turn with the map, always as a
/// rising crossing at θ = 3, and never at the jump of θ − 3 across a wrap.
#[test]
fn events_across_maps() {
    let times = [0.0, TF];
    let opts = pendulum_opts(&times);
    for method in METHODS {
        let events = || {
            [
                Event::new(|_t, y: &[f64; 2]| y[0].cos()),
                Event::new(|_t, y: &[f64; 2]| y[0] - 3.0),
            ]
        };
        let (mut ea, mut eb) = (events(), events());
        let a = run(method, &Pendulum::default(), TF, Y0, &opts, &mut ea).unwrap();
        let b = run(
            method,
            &Unmapped(Pendulum::default()),
            TF,
            Y0,
            &opts,
            &mut eb,
        )
        .unwrap();
        let hits = |s: &Solution<2>, i: usize| {
            s.events
                .iter()
                .filter(|h| h.index == i)
                .copied()
                .collect::<Vec<_>>()
        };
        let last = b.y.last().unwrap()[0];
        // Independent counts from the unwrapped angle θ(tf) (θ rises monotonically from 0).
        let quarter = ((last - PI / 2.0) / PI).floor() as usize + 1;
        let at3 = ((last - 3.0) / TAU).floor() as usize + 1;
        let (ca, cb) = (hits(&a, 0), hits(&b, 0));
        assert_eq!(
            (ca.len(), cb.len()),
            (quarter, quarter),
            "{method:?} cos θ = 0"
        );
        let tol = match method {
            Method::Rk4(_) => 1e-6,
            _ => 1e-8,
        };
        for (ha, hb) in ca.iter().zip(&cb) {
            assert!(
                (ha.t - hb.t).abs() < tol,
                "{method:?}: {} vs {}",
                ha.t,
                hb.t
            );
        }
        let (ta, tb) = (hits(&a, 1), hits(&b, 1));
        assert_eq!(tb.len(), 1);
        assert_eq!(ta.len(), at3, "{method:?} θ = 3 with the map");
        for h in &ta {
            assert!(
                (h.y[0] - 3.0).abs() < 1e-9 && h.y[1] > 0.0,
                "{method:?}: {h:?}"
            );
        }
        eprintln!(
            "{method:?}: cos θ = 0 {} times, θ = 3 {} times, {} maps",
            ca.len(),
            ta.len(),
            a.stats.state_maps
        );
    }
}

/// The initial state is not mapped; a terminal event ends the run before the map of its step.
#[test]
fn initial_state_and_terminal_events_are_not_mapped() {
    let opts = Options::<2>::default();
    for method in METHODS {
        let sol = run(
            method,
            &Pendulum::default(),
            1.0,
            [4.0, 2.5],
            &opts,
            &mut [],
        )
        .unwrap();
        assert_eq!(sol.y[0], [4.0, 2.5], "{method:?}");
        assert!(sol.stats.state_maps >= 1);
        assert!(sol.y.last().unwrap()[0] <= PI);
    }
    // RK4 steps of 0.5 from θ = 0 end at θ ≈ 1.20, 2.19, 2.99, 3.76: the fourth step holds the
    // zero of θ − 3 and ends past π.
    let mut ev = [Event::new(|_t, y: &[f64; 2]| y[0] - 3.0)
        .direction(Direction::Rising)
        .terminal(true)];
    let sol = run(
        Method::Rk4(0.5),
        &Pendulum::default(),
        5.0,
        Y0,
        &opts,
        &mut ev,
    )
    .unwrap();
    assert!(sol.terminated_by_event && sol.stats.accepted_steps == 4);
    assert_eq!(sol.stats.state_maps, 0);
    assert!((sol.y.last().unwrap()[0] - 3.0).abs() < 1e-9);
    let free = run(
        Method::Rk4(0.5),
        &Pendulum::default(),
        5.0,
        Y0,
        &opts,
        &mut [],
    )
    .unwrap();
    assert!(free.y[4][0] > PI && free.stats.state_maps >= 1);
}

/// A map whose image is not finite is the usual NonFinite error at the step's end.
#[test]
fn a_non_finite_image_is_an_error() {
    struct Broken;
    impl OdeSystem<1> for Broken {
        fn rhs(&self, _t: f64, _y: &[f64; 1], dy: &mut [f64; 1]) -> Result<(), RhsError> {
            dy[0] = 1.0;
            Ok(())
        }
        fn map_state(&self, _t: f64, y: &mut [f64; 1]) -> bool {
            if y[0] > 0.5 {
                y[0] = f64::NAN;
                return true;
            }
            false
        }
    }
    let opts = Options {
        max_step: Some(0.1),
        ..Options::default()
    };
    for method in [Method::Ode45, Method::Dop853, Method::Rk4(0.1)] {
        match run(method, &Broken, 2.0, [0.0], &opts, &mut []) {
            Err(IntegrationError::NonFinite { t }) => assert!(t > 0.5 && t < 0.7, "{t}"),
            other => panic!("{method:?}: {other:?}"),
        }
    }
}

type Mat3 = [[f64; 3]; 3];

fn mul3(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn cross_matrix(v: &[f64; 3]) -> Mat3 {
    [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]
}

/// The DCM of MRPs s (Schaub & Junkins, Eq. 3.153).
fn mrp_dcm(s: &[f64; 3]) -> Mat3 {
    let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let sk = cross_matrix(s);
    let sk2 = mul3(&sk, &sk);
    let d = (1.0 + n) * (1.0 + n);
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let eye = if i == j { 1.0 } else { 0.0 };
            eye + (8.0 * sk2[i][j] - 4.0 * (1.0 - n) * sk[i][j]) / d
        })
    })
}

/// A body turning at the constant body rate W: ṡ = ¼((1 − s·s)I + 2[s×] + 2ssᵀ)ω, the map
/// switching s to its shadow set −s/|s|² when |s| > 1 (by hand: ω is no state here, so there is
/// no rate to map). ṡ at s and at the shadow set differ, so a stale stage would be wrong.
#[derive(Default)]
struct SpinningMrp {
    evals: Cell<usize>,
}

const W: [f64; 3] = [0.6, -0.9, 1.1];
const S0: [f64; 3] = [0.1, 0.2, -0.3];

impl OdeSystem<3> for SpinningMrp {
    fn rhs(&self, _t: f64, s: &[f64; 3], ds: &mut [f64; 3]) -> Result<(), RhsError> {
        self.evals.set(self.evals.get() + 1);
        let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        let sw = s[0] * W[0] + s[1] * W[1] + s[2] * W[2];
        let cross = [
            s[1] * W[2] - s[2] * W[1],
            s[2] * W[0] - s[0] * W[2],
            s[0] * W[1] - s[1] * W[0],
        ];
        for i in 0..3 {
            ds[i] = 0.25 * ((1.0 - ss) * W[i] + 2.0 * cross[i] + 2.0 * s[i] * sw);
        }
        Ok(())
    }

    fn map_state(&self, _t: f64, s: &mut [f64; 3]) -> bool {
        let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        if n <= 1.0 {
            return false;
        }
        s.iter_mut().for_each(|v| *v /= -n);
        true
    }
}

/// The closed form C(t) = exp(−[ω×]t) C(s0) (Rodrigues' formula), max-abs difference from the DCM
/// of `s`.
fn attitude_error(t: f64, s: &[f64; 3]) -> f64 {
    let norm = (W[0] * W[0] + W[1] * W[1] + W[2] * W[2]).sqrt();
    let n = cross_matrix(&[W[0] / norm, W[1] / norm, W[2] / norm]);
    let n2 = mul3(&n, &n);
    let phi = norm * t;
    let r: Mat3 = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let eye = if i == j { 1.0 } else { 0.0 };
            eye - phi.sin() * n[i][j] + (1.0 - phi.cos()) * n2[i][j]
        })
    });
    let (exact, got) = (mul3(&r, &mrp_dcm(&S0)), mrp_dcm(s));
    (0..9)
        .map(|k| (exact[k / 3][k % 3] - got[k / 3][k % 3]).abs())
        .fold(0.0, f64::max)
}

const MRP_TF: f64 = 40.0;

/// The attitude through ≈ 10 shadow switches matches the closed form at every output time (dense
/// output right after a switch included) for all three methods, and each switch costs exactly
/// one evaluation.
#[test]
fn mrp_shadow_switching_follows_the_closed_form() {
    let times = linspace(MRP_TF, 4000);
    let opts = Options {
        output_times: Some(times.clone()),
        ..Options::with_tolerances(1e-12, 1e-14)
    };
    // Shadow switches at principal angles π, 3π, …: one per 2π/|ω| after the first.
    let norm = (W[0] * W[0] + W[1] * W[1] + W[2] * W[2]).sqrt();
    for method in [Method::Ode45, Method::Dop853, Method::Rk4(1e-3)] {
        let sys = SpinningMrp::default();
        let sol = run(method, &sys, MRP_TF, S0, &opts, &mut []).unwrap();
        assert_eq!(sol.t, times);
        let worst = sol
            .t
            .iter()
            .zip(&sol.y)
            .map(|(&t, s)| attitude_error(t, s))
            .fold(0.0, f64::max);
        let maps = sol.stats.state_maps;
        eprintln!(
            "{method:?}: {maps} shadow switches, {} steps, DCM error {worst:.2e}",
            sol.stats.accepted_steps
        );
        assert!(worst < 1e-10, "{method:?}: {worst:e}");
        assert!(
            maps + 1 >= (norm * MRP_TF / TAU) as usize && maps >= 9,
            "{maps}"
        );
        assert_eq!(sol.stats.function_evaluations, sys.evals.get());
    }
    // Evaluation counts without dense-output stages (DOP853 computes those only on demand).
    let opts = Options::with_tolerances(1e-12, 1e-14);
    for method in [Method::Ode45, Method::Dop853, Method::Rk4(1e-3)] {
        let sys = SpinningMrp::default();
        let st = run(method, &sys, MRP_TF, S0, &opts, &mut []).unwrap().stats;
        let base = match method {
            Method::Ode45 => 1 + 6 * st.attempted_steps(),
            // f(t0), Hairer's hinit probe, 11 stages per attempt, the FSAL stage per step.
            Method::Dop853 => 2 + 11 * st.attempted_steps() + st.accepted_steps,
            Method::Rk4(_) => 1 + 4 * st.accepted_steps,
        };
        assert!(st.state_maps >= 9);
        assert_eq!(st.function_evaluations, base + st.state_maps, "{method:?}");
        assert_eq!(st.function_evaluations, sys.evals.get());
    }
}

/// A ball rolling along a free direction x with linear drag on its speed only, state
/// [x, v, offset]: the dynamics does not depend on x (cyclic), so x is re-centred into the offset
/// whenever |x| > 1. The physical position x + offset must follow the closed form
/// x(t) = x0 + v0 (1 − e^(−ct))/c at every output time, with the maps counted.
#[test]
fn recentred_cyclic_coordinate_keeps_the_physical_position() {
    const C: f64 = 0.05;
    struct Rolling;
    impl OdeSystem<3> for Rolling {
        fn rhs(&self, _t: f64, y: &[f64; 3], dydt: &mut [f64; 3]) -> Result<(), RhsError> {
            *dydt = [y[1], -C * y[1], 0.0];
            Ok(())
        }
        fn map_state(&self, _t: f64, y: &mut [f64; 3]) -> bool {
            let [x, _, offset] = y;
            recentre(x, offset, 1.0)
        }
    }
    let (x0, v0, tf) = (0.3, 2.0, 40.0);
    let times = linspace(tf, 401);
    let mut opts = Options::with_tolerances(1e-12, 1e-12);
    opts.output_times = Some(times.clone());
    // Steps of at most 0.25 s move x by at most 0.5 (|v| ≤ 2): re-centred, |x| ≤ 1.5.
    opts.max_step = Some(0.25);
    for method in METHODS {
        let sol = run(method, &Rolling, tf, [x0, v0, 0.0], &opts, &mut []).unwrap();
        // The distance travelled is v0 (1 − e^(−40c))/c ≈ 34.6, in pieces of at most 1.5.
        assert!(
            sol.stats.state_maps >= 23,
            "{method:?}: {} maps",
            sol.stats.state_maps
        );
        for (t, y) in sol.t.iter().zip(&sol.y) {
            let exact = x0 + v0 * (1.0 - (-C * t).exp()) / C;
            let err = (y[0] + y[2] - exact).abs();
            assert!(
                err <= 1e-10 * exact.abs(),
                "{method:?} at t = {t}: error {err:e}"
            );
            assert!(y[0].abs() <= 1.5, "{method:?}: x = {} not re-centred", y[0]);
        }
    }
}
