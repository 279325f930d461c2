//! Behaviour of `ode45` that MATLAB documents or that follows from ode45.m, checked by
//! re-deriving it independently: output counts with Refine, the initial-step formula, the MaxStep
//! default, the 10 % stretch onto tf, the step-size growth/shrink bounds, the rtol floor and the
//! work statistics.

use cayley_runtime::ode::{matlab_eps, ode45, Ode45, Options, Stepper, Tolerance};
use cayley_runtime::{FnSystem, OdeSystem, RhsError};

/// Kepler problem, eccentricity 0.6.
struct Kepler;

impl OdeSystem<4> for Kepler {
    fn rhs(&self, _t: f64, y: &[f64; 4], dydt: &mut [f64; 4]) -> Result<(), RhsError> {
        let r3 = (y[0] * y[0] + y[1] * y[1]).powf(1.5);
        *dydt = [y[2], y[3], -y[0] / r3, -y[1] / r3];
        Ok(())
    }
}

fn kepler_start() -> [f64; 4] {
    [0.4, 0.0, 0.0, 2.0]
}

/// y' = 0: every step has zero error, so the step size is limited only by MaxStep.
struct Still;

impl OdeSystem<1> for Still {
    fn rhs(&self, _t: f64, _y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = 0.0;
        Ok(())
    }
}

#[test]
fn output_count_is_one_plus_refine_times_steps() {
    for refine in [1, 2, 4, 7] {
        let opts = Options {
            refine,
            ..Options::with_tolerances(1e-6, 1e-9)
        };
        let sol = ode45(&Kepler, 0.0, 6.0, kepler_start(), &opts).unwrap();
        assert_eq!(sol.t.len(), 1 + refine * sol.stats.accepted_steps);
        assert_eq!(sol.stats.output_points, sol.t.len());
        assert!(sol.t.windows(2).all(|w| w[1] > w[0]));
        assert_eq!(sol.t[0], 0.0);
        assert_eq!(*sol.t.last().unwrap(), 6.0);
    }
}

#[test]
fn initial_step_follows_matlabs_formula() {
    // Oscillator from (1, 0.5) on [0, 10] with the defaults: f0 = (0.5, −1), threshold = 1e-3,
    // hmax = 1, htspan = 10. rh = ‖f0 ./ max(|y0|, thr)‖∞ / (0.8·rtol^(1/5)) = 2/(0.8·1e-3^0.2).
    let osc = FnSystem(|_t: f64, y: &[f64; 2], dy: &mut [f64; 2]| {
        *dy = [y[1], -y[0]];
        Ok(())
    });
    let rh = (0.5f64 / 1.0).max(1.0 / 0.5) / (0.8 * 1e-3f64.powf(0.2));
    let expected = 1.0 / rh; // min(hmax, htspan) = 1 and 1·rh > 1
    let mut st = Ode45::new(&osc, 0.0, 10.0, [1.0, 0.5], &Options::default()).unwrap();
    assert!(
        (st.next_step_size() - expected).abs() <= 1e-16,
        "{}",
        st.next_step_size()
    );
    assert_eq!(st.max_step(), 1.0);
    st.step().unwrap();
    assert_eq!(st.stats().failed_steps, 0);
    assert_eq!(
        st.t(),
        expected,
        "the first step is taken with exactly that size"
    );

    // Vector AbsTol: thresholds (1e-5, 10) from rtol 1e-3; y0 = (0, 1), f0 = (1, 0) on [0, 100]:
    // rh = (1/1e-5)/(0.8·1e-3^0.2), absh = 1/rh.
    let drift = FnSystem(|_t: f64, _y: &[f64; 2], dy: &mut [f64; 2]| {
        *dy = [1.0, 0.0];
        Ok(())
    });
    let opts = Options {
        atol: Tolerance::Vector([1e-8, 1e-2]),
        ..Options::default()
    };
    let st = Ode45::new(&drift, 0.0, 100.0, [0.0, 1.0], &opts).unwrap();
    let rh = (1.0 / 1e-5) / (0.8 * 1e-3f64.powf(0.2));
    assert!((st.next_step_size() - 1.0 / rh).abs() <= 1e-16 * (1.0 / rh));

    // No derivative: absh = min(hmax, htspan) = hmax.
    assert_eq!(
        Ode45::new(&Still, 0.0, 100.0, [1.0], &Options::default())
            .unwrap()
            .next_step_size(),
        10.0
    );

    // Given InitialStep: min(hmax, max(hmin, htry)).
    let given = |h: f64, t0: f64| {
        let opts = Options {
            initial_step: Some(h),
            ..Options::default()
        };
        Ode45::new(&Still, t0, t0 + 10.0, [1.0], &opts)
            .unwrap()
            .next_step_size()
    };
    assert_eq!(given(0.25, 0.0), 0.25);
    assert_eq!(given(5.0, 0.0), 1.0);
    assert_eq!(given(1e-300, 1e6), 16.0 * matlab_eps(1e6));
}

/// Step ends produced by MATLAB's rule for a zero-error problem: absh = hmax each step, and
/// the step is stretched onto tf when 1.1·hmax ≥ tf − t.
fn zero_error_step_ends(tf: f64, hmax: f64) -> Vec<f64> {
    let mut t = 0.0;
    let mut ends = Vec::new();
    loop {
        if 1.1 * hmax >= tf - t {
            ends.push(tf);
            return ends;
        }
        t += hmax;
        ends.push(t);
    }
}

#[test]
fn max_step_default_and_stretch_rule() {
    for (tf, max_step) in [
        (100.0, None),
        (100.0, Some(3.0)),
        (10.5, Some(1.0)),
        (10.05, Some(1.0)),
    ] {
        let opts = Options {
            max_step,
            refine: 1,
            ..Options::default()
        };
        let sol = ode45(&Still, 0.0, tf, [1.0], &opts).unwrap();
        let hmax = max_step.unwrap_or(0.1 * tf);
        let expected = zero_error_step_ends(tf, hmax);
        assert_eq!(
            sol.t[1..],
            expected[..],
            "tf = {tf}, max_step = {max_step:?}"
        );
        assert_eq!(sol.stats.accepted_steps, expected.len());
    }
    // A MaxStep larger than the interval is cut to |tf − t0|.
    let opts = Options {
        max_step: Some(1e3),
        ..Options::default()
    };
    assert_eq!(
        Ode45::new(&Still, 0.0, 2.0, [1.0], &opts)
            .unwrap()
            .max_step(),
        2.0
    );
}

#[test]
fn step_size_changes_obey_matlabs_bounds() {
    // After a step without failures the size may grow at most 5×; after a step that needed
    // retries it may not grow at all (MATLAB only updates absh when `nofailed`). Only the final
    // step may be stretched by up to 10 %.
    let opts = Options::with_tolerances(1e-7, 1e-9);
    let mut st = Ode45::new(&Kepler, 0.0, 12.0, kepler_start(), &opts).unwrap();
    let mut prev: Option<(f64, bool)> = None;
    let mut retried_steps = 0;
    let mut max_growth = 0.0f64;
    while !st.is_finished() {
        let failed_before = st.stats().failed_steps;
        st.step().unwrap();
        let h = st.t() - st.t_prev();
        let retried = st.stats().failed_steps > failed_before;
        retried_steps += retried as usize;
        if let Some((h_prev, retried_prev)) = prev {
            let slack = if st.is_finished() { 1.1 } else { 1.0 + 1e-12 };
            let growth = h / h_prev;
            max_growth = max_growth.max(growth);
            assert!(growth <= 5.0 * slack, "growth {growth}");
            if retried_prev || retried {
                assert!(growth <= slack, "grew {growth} after a failure");
            }
        }
        prev = Some((h, retried));
    }
    assert!(
        retried_steps > 0,
        "the eccentric orbit must cause rejections"
    );
    assert!(max_growth > 1.0);
}

#[test]
fn stiff_problem_counts_failed_steps_and_evaluations() {
    // y' = −1000 (y − cos t): ode45 is stability-limited and keeps failing steps. The system
    // counts its own evaluations, independently of the integrator's statistics.
    let calls = std::cell::Cell::new(0usize);
    let stiff = FnSystem(|t: f64, y: &[f64; 1], dy: &mut [f64; 1]| {
        calls.set(calls.get() + 1);
        dy[0] = -1000.0 * (y[0] - t.cos());
        Ok(())
    });
    let sol = ode45(&stiff, 0.0, 1.0, [0.0], &Options::default()).unwrap();
    let s = sol.stats;
    assert!(s.failed_steps > 0, "{s:?}");
    assert!(s.accepted_steps > 300, "stability needs h ≲ 3.3e-3: {s:?}");
    assert_eq!(s.function_evaluations, calls.get());
    // MATLAB: nfevals = 1 + 6·(nsteps + nfailed), so the failures are counted exactly.
    assert_eq!(calls.get(), 1 + 6 * (s.accepted_steps + s.failed_steps));
    // The solution tracks cos t closely after the transient.
    let (t, y) = sol.last().unwrap();
    assert!(
        (y[0] - (1000.0 * (1000.0 * t.cos() + t.sin())) / (1000.0f64.powi(2) + 1.0)).abs() < 1e-3
    );
}

#[test]
fn rtol_below_100_eps_is_raised_to_100_eps() {
    let solve = |rtol: f64| {
        let opts = Options::<4>::with_tolerances(rtol, 1e-14);
        ode45(&Kepler, 0.0, 0.3, kepler_start(), &opts).unwrap()
    };
    let floor = solve(100.0 * f64::EPSILON);
    let below = solve(1e-20);
    assert_eq!(floor, below);
    assert_ne!(solve(1e-12).stats, floor.stats);
}

/// For a pure quadrature y' = K·t⁴ both embedded formulas integrate cubics exactly, so MATLAB's
/// error estimate of a step of size h is exactly `h·|K·h⁴·Σ E_i c_i⁴| / max(|y|, |ynew|, thr)`
/// wherever the step starts, and ynew = y(t + h) (the 5th-order formula is exact for quartics).
/// Running ode45's step-size rules (Shampine & Reichelt 1997) on that closed-form error predicts
/// the step sizes and failures; the stepper must agree. (Only the first steps are compared: later
/// the stages' rounding in the cancelling sum Σ E_i f_i would blur the comparison.)
#[test]
fn step_sequence_matches_matlabs_rules_on_a_quadrature() {
    const K: f64 = 100.0;
    let quartic = FnSystem(|t: f64, _y: &[f64; 1], dy: &mut [f64; 1]| {
        dy[0] = K * t.powi(4);
        Ok(())
    });
    let exact = |t: f64| 1.0 + K * t.powi(5) / 5.0;
    // Dormand–Prince nodes and error weights (E = b5 − b4), stages 1..7.
    let c: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
    let e = [
        71.0 / 57600.0,
        0.0,
        -71.0 / 16695.0,
        71.0 / 1920.0,
        -17253.0 / 339200.0,
        22.0 / 525.0,
        -1.0 / 40.0,
    ];
    let sum_e_c4: f64 = (0..7).map(|i| e[i] * c[i].powi(4)).sum();
    let (rtol, atol, tf): (f64, f64, f64) = (1e-10, 1e-12, 3.0);
    let (threshold, hmax) = (atol / rtol, 0.1 * tf);
    let err_of = |t: f64, h: f64| {
        let wt = exact(t).abs().max(exact(t + h).abs()).max(threshold);
        h * (K * h.powi(4) * sum_e_c4).abs() / wt
    };

    // MATLAB's controller on the closed-form error, from InitialStep = hmax (no stretching
    // happens in the first steps).
    let mut predicted = Vec::new(); // (step size, failed attempts)
    let (mut t, mut absh) = (0.0f64, hmax);
    for _ in 0..8 {
        absh = absh.min(hmax);
        let (mut nofailed, mut failures) = (true, 0);
        let err = loop {
            let err = err_of(t, absh);
            if err <= rtol {
                break err;
            }
            failures += 1;
            absh = if nofailed {
                nofailed = false;
                absh * 0.1f64.max(0.8 * (rtol / err).powf(0.2))
            } else {
                0.5 * absh
            };
        };
        predicted.push((absh, failures));
        t += absh;
        if nofailed {
            let temp = 1.25 * (err / rtol).powf(0.2);
            absh = if temp > 0.2 { absh / temp } else { 5.0 * absh };
        }
    }
    assert!(
        predicted[0].1 >= 2,
        "want a double failure first: {predicted:?}"
    );
    assert!(
        predicted.iter().any(|&(_, f)| f == 0),
        "want steps without failure: {predicted:?}"
    );

    let opts = Options {
        initial_step: Some(hmax),
        ..Options::with_tolerances(rtol, atol)
    };
    let mut st = Ode45::new(&quartic, 0.0, tf, [1.0], &opts).unwrap();
    for (k, &(h, failures)) in predicted.iter().enumerate() {
        let failed_before = st.stats().failed_steps;
        st.step().unwrap();
        let taken = st.t() - st.t_prev();
        assert!((taken - h).abs() <= 1e-9 * h, "step {k}: {taken} vs {h}");
        assert_eq!(
            st.stats().failed_steps - failed_before,
            failures,
            "step {k}"
        );
        assert!((st.y()[0] - exact(st.t())).abs() < 1e-13 * exact(st.t()));
    }
}

/// The quadrature y' = K·t⁴ of [`step_sequence_matches_matlabs_rules_on_a_quadrature`] with its
/// closed-form error estimate: `(system, exact solution, err(t, h))` for the given tolerances.
struct Quartic {
    rtol: f64,
    atol: f64,
}

const QK: f64 = 100.0;

impl Quartic {
    fn exact(t: f64) -> f64 {
        1.0 + QK * t.powi(5) / 5.0
    }

    /// MATLAB's weighted error of a step of size h from t: h·|K h⁴ Σ E_i c_i⁴| / max(|y|, |ynew|,
    /// AbsTol/RelTol) (the embedded pair integrates cubics exactly; Dormand–Prince nodes and
    /// error weights E = b5 − b4 from their 1980 paper).
    fn err(&self, t: f64, h: f64) -> f64 {
        let c: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
        let e = [
            71.0 / 57600.0,
            0.0,
            -71.0 / 16695.0,
            71.0 / 1920.0,
            -17253.0 / 339200.0,
            22.0 / 525.0,
            -1.0 / 40.0,
        ];
        let sum_e_c4: f64 = (0..7).map(|i| e[i] * c[i].powi(4)).sum();
        let wt = Self::exact(t)
            .abs()
            .max(Self::exact(t + h).abs())
            .max(self.atol / self.rtol);
        h * (QK * h.powi(4) * sum_e_c4).abs() / wt
    }

    /// MATLAB's controller (ode45.m: the first failure shrinks by max(0.1, 0.8·(rtol/err)^(1/5)),
    /// later ones halve; after a step without failure the size grows by
    /// 1/(1.25·(err/rtol)^(1/5)), at most 5×) on the closed-form error, from InitialStep `h0`:
    /// `(step size, failed attempts, growth factor applied after it)` of the first `n` steps.
    fn predict(&self, h0: f64, hmax: f64, n: usize) -> Vec<(f64, usize, f64)> {
        let (mut t, mut absh) = (0.0f64, h0);
        let mut out = Vec::new();
        for _ in 0..n {
            absh = absh.min(hmax);
            let (mut nofailed, mut failures) = (true, 0);
            let err = loop {
                let err = self.err(t, absh);
                if err <= self.rtol {
                    break err;
                }
                failures += 1;
                absh *= if nofailed {
                    nofailed = false;
                    0.1f64.max(0.8 * (self.rtol / err).powf(0.2))
                } else {
                    0.5
                };
            };
            t += absh;
            let growth = if nofailed {
                let temp = 1.25 * (err / self.rtol).powf(0.2);
                if temp > 0.2 {
                    1.0 / temp
                } else {
                    5.0
                }
            } else {
                1.0
            };
            out.push((absh, failures, growth));
            absh *= growth;
        }
        out
    }

    /// Runs ode45 on the quadrature from InitialStep `h0` and checks every step against
    /// `predicted` (size to 1e-9, failures exactly).
    fn check(&self, h0: f64, tf: f64, predicted: &[(f64, usize, f64)]) {
        let sys = FnSystem(|t: f64, _y: &[f64; 1], dy: &mut [f64; 1]| {
            dy[0] = QK * t.powi(4);
            Ok(())
        });
        let opts = Options {
            initial_step: Some(h0),
            ..Options::with_tolerances(self.rtol, self.atol)
        };
        let mut st = Ode45::new(&sys, 0.0, tf, [1.0], &opts).unwrap();
        for (k, &(h, failures, _)) in predicted.iter().enumerate() {
            let failed_before = st.stats().failed_steps;
            st.step().unwrap();
            let taken = st.t() - st.t_prev();
            assert!((taken - h).abs() <= 1e-9 * h, "step {k}: {taken} vs {h}");
            assert_eq!(
                st.stats().failed_steps - failed_before,
                failures,
                "step {k}"
            );
        }
    }
}

#[test]
fn the_growth_limit_of_five_binds_on_small_errors() {
    // From a tiny first step the error is ~1e-21, far below rtol, so MATLAB's growth
    // 1/(1.25·(err/rtol)^(1/5)) would be ~100×: the limit 5 must bind step after step, until
    // the error catches up and the formula takes over. (A limit of 4 fails here; the
    // "at most 5×" bound of `step_size_changes_obey_matlabs_bounds` does not see it.)
    let q = Quartic {
        rtol: 1e-10,
        atol: 1e-12,
    };
    let (h0, tf) = (1e-6, 3.0);
    let predicted = q.predict(h0, 0.1 * tf, 10);
    let capped = predicted.iter().take_while(|p| p.2 == 5.0).count();
    assert!(capped >= 4, "want several capped steps: {predicted:?}");
    assert!(
        predicted[capped..].iter().any(|p| p.2 < 5.0 && p.2 > 1.0),
        "want the formula to take over: {predicted:?}"
    );
    assert!(predicted.iter().all(|p| p.1 == 0));
    for w in predicted[..=capped].windows(2) {
        assert_eq!(
            w[1].0,
            5.0 * w[0].0,
            "independent prediction grows by exactly 5"
        );
    }
    q.check(h0, tf, &predicted);
}

#[test]
fn the_first_retry_shrinks_by_matlabs_formula_above_the_floor() {
    // A first step whose error is 30·rtol fails once; MATLAB retries with
    // h·max(0.1, 0.8·(rtol/err)^(1/5)) = 0.405·h (above the 0.1 floor), which then passes with
    // err = 0.8⁵·30·rtol/30 ≈ 0.33·rtol; after a step with a failure the size does not grow.
    let q = Quartic {
        rtol: 1e-10,
        atol: 1e-12,
    };
    let tf = 3.0;
    // h0 with err(0, h0) = 30·rtol (err ∝ h⁵ while |y| ≈ 1).
    let h1 = 1e-3;
    let h0 = h1 * (30.0 * q.rtol / q.err(0.0, h1)).powf(0.2);
    let ratio = q.err(0.0, h0) / q.rtol;
    assert!((ratio - 30.0).abs() < 1e-4, "{ratio}");
    let factor = 0.8 * (1.0 / ratio).powf(0.2);
    assert!(factor > 0.1 && factor < 0.5, "{factor}");
    let predicted = q.predict(h0, 0.1 * tf, 4);
    assert_eq!(predicted[0].1, 1, "{predicted:?}");
    assert!((predicted[0].0 - factor * h0).abs() <= 1e-15 * h0);
    assert_eq!(predicted[0].2, 1.0, "no growth after a failed step");
    assert_eq!(predicted[1].0, predicted[0].0);
    q.check(h0, tf, &predicted);
}
