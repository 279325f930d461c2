//! Observed orders of convergence (RK4 → 4, DP5 → 5, DOP853 → 8), dense-output accuracy and
//! tolerance proportionality, all against closed-form solutions.

use cayley_runtime::ode::{
    dop853, ode45, rk4, solve_with, Dop853, Ode45, Options, OutputMode, Rk4, Solution, Stepper,
    Tolerance,
};
use cayley_runtime::{OdeSystem, RhsError};

/// y' = y·cos t, y(0) = 1: y(t) = exp(sin t). Non-autonomous, oscillating.
struct Periodic;

impl OdeSystem<1> for Periodic {
    fn rhs(&self, t: f64, y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = y[0] * t.cos();
        Ok(())
    }
}

fn exact(t: f64) -> f64 {
    t.sin().exp()
}

/// Kepler two-body problem with eccentricity e, period 2π:
/// x(0) = 1 − e, y(0) = 0, ẋ(0) = 0, ẏ(0) = √((1 + e)/(1 − e)).
struct Kepler;

impl OdeSystem<4> for Kepler {
    fn rhs(&self, _t: f64, y: &[f64; 4], dydt: &mut [f64; 4]) -> Result<(), RhsError> {
        let r3 = (y[0] * y[0] + y[1] * y[1]).powf(1.5);
        *dydt = [y[2], y[3], -y[0] / r3, -y[1] / r3];
        Ok(())
    }
}

fn kepler_start(e: f64) -> [f64; 4] {
    [1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()]
}

/// Least-squares slope of log(err) against log(x).
fn slope(x: &[f64], err: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let le: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let mx = lx.iter().sum::<f64>() / n;
    let me = le.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&le).map(|(a, b)| (a - mx) * (b - me)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx).powi(2)).sum();
    sxy / sxx
}

/// Options that make an adaptive method take the fixed step `h`: every step accepted (huge
/// tolerances), the step pinned by `initial_step = max_step = h`.
fn fixed_step(h: f64) -> Options<1> {
    Options {
        rtol: 1e10,
        atol: Tolerance::Scalar(1e10),
        max_step: Some(h),
        initial_step: Some(h),
        ..Options::default()
    }
}

const TF: f64 = 10.0;

/// Maximum global error over the output points of a run.
fn max_error(sol: &Solution<1>) -> f64 {
    sol.t
        .iter()
        .zip(&sol.y)
        .map(|(&t, y)| (y[0] - exact(t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn rk4_converges_with_order_4() {
    let ns = [40usize, 80, 160, 320];
    let hs: Vec<f64> = ns.iter().map(|&n| TF / n as f64).collect();
    let errs: Vec<f64> = hs
        .iter()
        .map(|&h| max_error(&rk4(&Periodic, 0.0, TF, [1.0], h).unwrap()))
        .collect();
    let p = slope(&hs, &errs);
    assert!(
        (p - 4.0).abs() <= 0.3,
        "RK4 observed order {p}, errors {errs:?}"
    );
}

#[test]
fn rk4_lands_on_tf_with_the_requested_number_of_steps() {
    let sol = rk4(&Periodic, 0.0, 2.0, [1.0], 0.3).unwrap();
    // ⌈2/0.3⌉ = 7 steps, the last one shortened.
    assert_eq!(sol.stats.accepted_steps, 7);
    assert_eq!(sol.t.len(), 8);
    assert_eq!(*sol.t.last().unwrap(), 2.0);
    assert!((sol.t[6] - 1.8).abs() < 1e-15);
    assert_eq!(sol.stats.function_evaluations, 1 + 4 * 7);
    // An exact multiple gives no sliver step despite rounding of 2/0.1.
    assert_eq!(
        rk4(&Periodic, 0.0, 2.0, [1.0], 0.1)
            .unwrap()
            .stats
            .accepted_steps,
        20
    );
}

#[test]
fn dp5_with_fixed_step_converges_with_order_5() {
    let ns = [40usize, 80, 160, 320];
    let hs: Vec<f64> = ns.iter().map(|&n| TF / n as f64).collect();
    let mut errs = Vec::new();
    for (&n, &h) in ns.iter().zip(&hs) {
        let sol = ode45(&Periodic, 0.0, TF, [1.0], &fixed_step(h)).unwrap();
        assert_eq!(sol.stats.accepted_steps, n, "step not fixed");
        assert_eq!(sol.stats.failed_steps, 0);
        errs.push(max_error(&sol));
    }
    let p = slope(&hs, &errs);
    assert!(
        (p - 5.0).abs() <= 0.3,
        "DP5 observed order {p}, errors {errs:?}"
    );
}

#[test]
fn dop853_with_fixed_step_converges_with_order_8() {
    let ns = [28usize, 40, 56, 80];
    let hs: Vec<f64> = ns.iter().map(|&n| TF / n as f64).collect();
    let mut errs = Vec::new();
    for (&n, &h) in ns.iter().zip(&hs) {
        let sol = dop853(&Periodic, 0.0, TF, [1.0], &fixed_step(h)).unwrap();
        assert_eq!(sol.stats.accepted_steps, n, "step not fixed");
        errs.push(max_error(&sol));
    }
    let p = slope(&hs, &errs);
    assert!(
        (p - 8.0).abs() <= 0.3,
        "DOP853 observed order {p}, errors {errs:?}"
    );
}

/// Maximum error of the dense output at the points (0.2, 0.5, 0.7) of every step, for a run of
/// `stepper` on the periodic problem.
fn dense_error<St: Stepper<1>>(stepper: &mut St) -> f64 {
    let mut max_err = 0.0f64;
    let mut y = [0.0];
    while !stepper.is_finished() {
        stepper.step().unwrap();
        let (a, b) = (stepper.t_prev(), stepper.t());
        // The interpolant matches the step's end points.
        stepper.interpolate(a, &mut y).unwrap();
        assert!((y[0] - stepper.y_prev()[0]).abs() <= 1e-15);
        stepper.interpolate(b, &mut y).unwrap();
        assert!((y[0] - stepper.y()[0]).abs() <= 1e-14);
        for theta in [0.2, 0.5, 0.7] {
            let t = a + theta * (b - a);
            stepper.interpolate(t, &mut y).unwrap();
            max_err = max_err.max((y[0] - exact(t)).abs());
        }
    }
    max_err
}

fn dense_order(make: impl Fn(f64) -> f64, ns: &[usize]) -> f64 {
    let hs: Vec<f64> = ns.iter().map(|&n| TF / n as f64).collect();
    let errs: Vec<f64> = hs.iter().map(|&h| make(h)).collect();
    slope(&hs, &errs)
}

#[test]
fn ode45_dense_output_has_local_order_5() {
    // ntrp45 is a 4th-order continuous extension: its error is O(h⁵), like the step's.
    let p = dense_order(
        |h| dense_error(&mut Ode45::new(&Periodic, 0.0, TF, [1.0], &fixed_step(h)).unwrap()),
        &[40, 80, 160, 320],
    );
    assert!((p - 5.0).abs() <= 0.3, "ntrp45 observed order {p}");
}

#[test]
fn dop853_dense_output_has_order_8() {
    // The 7th-order continuous extension: O(h⁸) error between the steps.
    let p = dense_order(
        |h| dense_error(&mut Dop853::new(&Periodic, 0.0, TF, [1.0], &fixed_step(h)).unwrap()),
        &[28, 40, 56, 80],
    );
    assert!(
        (p - 8.0).abs() <= 0.3,
        "DOP853 dense output observed order {p}"
    );
}

#[test]
fn rk4_hermite_dense_output_has_order_4() {
    let p = dense_order(
        |h| dense_error(&mut Rk4::new(&Periodic, 0.0, TF, [1.0], h).unwrap()),
        &[40, 80, 160, 320],
    );
    assert!((p - 4.0).abs() <= 0.3, "Hermite observed order {p}");
}

/// Position error after one Kepler period (the orbit closes exactly).
fn kepler_error(y: &[f64; 4], e: f64) -> f64 {
    let y0 = kepler_start(e);
    (0..4).map(|i| (y[i] - y0[i]).abs()).fold(0.0, f64::max)
}

#[test]
fn ode45_global_error_is_proportional_to_rtol() {
    let e = 0.5;
    let rtols = [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
    let errs: Vec<f64> = rtols
        .iter()
        .map(|&rtol| {
            let opts = Options::<4>::with_tolerances(rtol, rtol * 1e-3);
            let sol = ode45(
                &Kepler,
                0.0,
                2.0 * std::f64::consts::PI,
                kepler_start(e),
                &opts,
            )
            .unwrap();
            kepler_error(sol.y.last().unwrap(), e)
        })
        .collect();
    let p = slope(&rtols, &errs);
    assert!((p - 1.0).abs() <= 0.2, "error ∝ rtol^{p}, errors {errs:?}");
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "error must shrink with rtol: {errs:?}");
    }
}

#[test]
fn dop853_global_error_shrinks_with_rtol_down_to_1e_13() {
    let e = 0.5;
    let rtols = [1e-7, 1e-9, 1e-11, 1e-13];
    let errs: Vec<f64> = rtols
        .iter()
        .map(|&rtol| {
            let opts = Options::<4>::with_tolerances(rtol, rtol);
            let sol = dop853(
                &Kepler,
                0.0,
                2.0 * std::f64::consts::PI,
                kepler_start(e),
                &opts,
            )
            .unwrap();
            kepler_error(sol.y.last().unwrap(), e)
        })
        .collect();
    let p = slope(&rtols, &errs);
    assert!((p - 1.0).abs() <= 0.3, "error ∝ rtol^{p}, errors {errs:?}");
    assert!(errs[3] < 1e-11, "rtol 1e-13 gives {:e}", errs[3]);
}

#[test]
fn output_times_are_hit_exactly_and_accurately() {
    let times: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
    let opts = Options {
        output_times: Some(times.clone()),
        ..Options::with_tolerances(1e-10, 1e-12)
    };
    // ode45's initial step is limited by MATLAB's htspan = the first output time (0.1).
    let h0 = Ode45::new(&Periodic, 0.0, TF, [1.0], &opts)
        .unwrap()
        .next_step_size();
    assert!(h0 <= 0.1);
    // Reference runs without output times, on the same step sequence (same first step). The
    // interpolated outputs carry the global error at the step points plus the interpolant's
    // local error, which the step control keeps at the level of the tolerance (≈ rtol·|y|,
    // max |y| = e).
    let steps_only = Options::<1> {
        refine: 1,
        ..Options::with_tolerances(1e-10, 1e-12)
    };
    let ode45_steps = Options::<1> {
        initial_step: Some(h0),
        ..steps_only.clone()
    };
    let runs = [
        (
            ode45(&Periodic, 0.0, TF, [1.0], &opts).unwrap(),
            ode45(&Periodic, 0.0, TF, [1.0], &ode45_steps).unwrap(),
        ),
        (
            dop853(&Periodic, 0.0, TF, [1.0], &opts).unwrap(),
            dop853(&Periodic, 0.0, TF, [1.0], &steps_only).unwrap(),
        ),
    ];
    for (sol, reference) in runs {
        assert_eq!(sol.t, times);
        assert_eq!(sol.stats.output_points, times.len());
        // Step control is unchanged by output times.
        assert_eq!(sol.stats.accepted_steps, reference.stats.accepted_steps);
        assert_eq!(sol.stats.failed_steps, reference.stats.failed_steps);
        let bound = max_error(&reference) + 10.0 * 1e-10 * std::f64::consts::E;
        assert!(max_error(&reference) < 1e-9);
        assert!(
            max_error(&sol) <= bound,
            "{:e} > {bound:e}",
            max_error(&sol)
        );
    }
}

#[test]
fn backward_integration_works() {
    // From t = 2 back to t = 0.
    let opts = Options::<1>::with_tolerances(1e-10, 1e-12);
    let y2 = exact(TF);
    let a = ode45(&Periodic, TF, 0.0, [y2], &opts).unwrap();
    let b = dop853(&Periodic, TF, 0.0, [y2], &opts).unwrap();
    let c = rk4(&Periodic, TF, 0.0, [y2], 0.01).unwrap();
    for sol in [a, b, c] {
        assert_eq!(*sol.t.last().unwrap(), 0.0);
        assert!(sol.t.windows(2).all(|w| w[1] < w[0]));
        assert!((sol.y.last().unwrap()[0] - 1.0).abs() < 1e-8);
    }
}

#[test]
fn driver_reports_output_count_for_refine_modes() {
    let mut st = Ode45::new(&Periodic, 0.0, TF, [1.0], &Options::default()).unwrap();
    let mut n = 0usize;
    let summary = solve_with(
        &mut st,
        OutputMode::Refine(3),
        &mut [],
        &mut |_t: f64, _y: &[f64; 1]| n += 1,
    )
    .unwrap();
    assert_eq!(n, 1 + 3 * summary.stats.accepted_steps);
    assert_eq!(summary.stats.output_points, n);
    assert_eq!(summary.t_end, TF);
}

/// A run from t0 < 0 to tf > 0 (the direction of integration is the sign of tf − t0, not of
/// tf/t0): every output time is produced, on exp(sin t), with both adaptive methods.
#[test]
fn a_run_across_t_zero_gives_every_output_time() {
    let (t0, tf) = (-1.5, 2.0);
    let times = vec![-1.5, -1.0, -0.25, 0.0, 0.5, 1.25, 2.0];
    let opts = Options {
        output_times: Some(times.clone()),
        ..Options::with_tolerances(1e-10, 1e-12)
    };
    let y0 = [exact(t0)];
    for (name, sol) in [
        ("ode45", ode45(&Periodic, t0, tf, y0, &opts).unwrap()),
        ("dop853", dop853(&Periodic, t0, tf, y0, &opts).unwrap()),
    ] {
        assert_eq!(sol.t, times, "{name}");
        for (t, y) in sol.t.iter().zip(&sol.y) {
            assert!((y[0] - exact(*t)).abs() < 1e-8, "{name} at {t}: {}", y[0]);
        }
    }
}
