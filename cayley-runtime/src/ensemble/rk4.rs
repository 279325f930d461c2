//! The classical RK4 on L lanes in lockstep: the fixed step sequence of
//! [`Rk4`](crate::ode::Rk4) (step n ends at `t0 + n·h`, the last at `tf`) is the same for every
//! lane, so a common step costs nothing and each lane's output points, statistics and failure
//! are the scalar run's bit for bit (tested). Dense output is the scalar stepper's cubic Hermite
//! interpolant; a lane that fails is masked; state maps as the scalar stepper's (one evaluation
//! at the mapped state). Nothing is allocated after the start.

#![allow(clippy::needless_range_loop)] // index loops mirror the scalar stepper's

use super::{lane_of, set_lane_of, EachSink, LaneOutcome, LaneSystem, Lanes};
use crate::ode::{IntegrationError, Stats};

/// Integrates lane k of `sys` from `(t0, y0[k])` to `tf` (the lanes with `active[k]`) with the
/// fixed step `h` in lockstep, delivering the points at `times` (strictly monotone inside
/// `[t0, tf]`, as [`Options::output_times`](crate::ode::Options::output_times)) to `sink`.
/// Returns each lane's outcome, the scalar [`Rk4`](crate::ode::Rk4) run's (an inactive lane's:
/// `InvalidInput`).
#[allow(clippy::too_many_arguments)]
pub fn rk4<const D: usize, const L: usize, S, K>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: &[[f64; D]; L],
    active: [bool; L],
    h: f64,
    times: &[f64],
    sink: &mut K,
) -> [LaneOutcome; L]
where
    S: LaneSystem<D, L> + ?Sized,
    K: EachSink<D> + ?Sized,
{
    let mut errors: [Option<IntegrationError>; L] = core::array::from_fn(|_| None);
    let mut run = active;
    let mut stats = [Stats::default(); L];
    let invalid = |m: String| IntegrationError::InvalidInput(m);
    let steps = ((tf - t0).abs() / h * (1.0 - 1e-9)).ceil().max(1.0);
    let bad_h = if !(h.is_finite() && h > 0.0) {
        Some(format!("rk4 step must be finite and > 0, got {h}"))
    } else if steps > usize::MAX as f64 / 2.0 {
        Some(format!(
            "rk4 step {h} is too small for the interval [{t0}, {tf}]"
        ))
    } else {
        None
    };
    for k in 0..L {
        let check = crate::ode::Options::<D>::default().validate(t0, tf, &y0[k]);
        errors[k] = match (active[k], check, &bad_h) {
            (false, _, _) => Some(invalid("lane not integrated".into())),
            (true, Err(e), _) => Some(e),
            (true, Ok(()), Some(m)) => Some(invalid(m.clone())),
            (true, Ok(()), None) => None,
        };
        run[k] = errors[k].is_none();
    }
    let n_steps = steps as usize;
    let hs = (tf - t0).signum() * h;
    let first = (0..L).find(|&k| run[k]).unwrap_or(0);
    let mut y: [Lanes<L>; D] =
        super::array_with(|i| Lanes(super::array_with(|k| y0[if run[k] { k } else { first }][i])));
    let mut f = [Lanes::<L>::ZERO; D];
    let eval = |t: f64,
                y: &[Lanes<L>; D],
                out: &mut [Lanes<L>; D],
                run: &mut [bool; L],
                errors: &mut [Option<IntegrationError>; L]| {
        eval_lanes(sys, t, y, out, run, errors)
    };
    eval(t0, &y, &mut f, &mut run, &mut errors);
    let mut emit = |k: usize, i: usize, t: f64, v: &[f64; D], stats: &mut [Stats; L]| {
        sink.output(k, i, t, v);
        stats[k].output_points += 1;
    };
    for k in (0..L).filter(|&k| run[k]) {
        stats[k].function_evaluations = 1;
    }
    let mut next = 0;
    if times.first() == Some(&t0) {
        for k in (0..L).filter(|&k| run[k]) {
            emit(k, 0, t0, &y0[k], &mut stats);
        }
        next = 1;
    }
    let tdir = (tf - t0).signum();
    let mut t_old = t0;
    // Each lane's state at a failure inside a step (`EachSink::failed`).
    let mut failed = super::each::Failures::<D, L>::new();
    failed.watch = true;
    let (mut k2, mut k3, mut k4, mut fnew) = (
        [Lanes::<L>::ZERO; D],
        [Lanes::<L>::ZERO; D],
        [Lanes::<L>::ZERO; D],
        [Lanes::<L>::ZERO; D],
    );
    for n in 1..=n_steps {
        if !run.iter().any(|&r| r) {
            break;
        }
        let tnew = if n == n_steps { tf } else { t0 + n as f64 * hs };
        let h = tnew - t_old;
        let was = run;
        let mut ys: [Lanes<L>; D] = super::array_with(|i| y[i] + 0.5 * h * f[i]);
        eval(t_old + 0.5 * h, &ys, &mut k2, &mut run, &mut errors);
        ys = super::array_with(|i| y[i] + 0.5 * h * k2[i]);
        eval(t_old + 0.5 * h, &ys, &mut k3, &mut run, &mut errors);
        ys = super::array_with(|i| y[i] + h * k3[i]);
        eval(tnew, &ys, &mut k4, &mut run, &mut errors);
        // A lane failing in a stage leaves the scalar stepper at its last state (`y()` is the
        // step's start, `t()` the previous step's end), one failing at the new state there.
        for k in (0..L).filter(|&k| was[k] && !run[k]) {
            failed.record(k, t_old, &y);
        }
        let was = run;
        let ynew: [Lanes<L>; D] =
            super::array_with(|i| y[i] + h / 6.0 * (f[i] + 2.0 * (k2[i] + k3[i]) + k4[i]));
        eval(tnew, &ynew, &mut fnew, &mut run, &mut errors);
        for k in (0..L).filter(|&k| was[k] && !run[k]) {
            failed.record(k, t_old, &ynew);
        }
        for k in (0..L).filter(|&k| run[k]) {
            stats[k].function_evaluations += 4;
            stats[k].accepted_steps += 1;
        }
        while let Some(&t) = times.get(next) {
            if tdir * (tnew - t) < 0.0 {
                break;
            }
            let v = if t == tnew {
                ynew
            } else {
                hermite(t, t_old, tnew, &y, &f, &ynew, &fnew)
            };
            for k in (0..L).filter(|&k| run[k]) {
                emit(k, next, t, &lane_of(&v, k), &mut stats);
            }
            next += 1;
        }
        (y, f, t_old) = (ynew, fnew, tnew);
        if n < n_steps {
            map_lanes(sys, tnew, &mut y, &mut f, &mut run, &mut errors, &mut stats);
        }
    }
    failed.report(sink);
    core::array::from_fn(|k| match errors[k].take() {
        Some(e) => Err(e),
        None => Ok(stats[k]),
    })
}

/// The scalar stepper's cubic Hermite interpolant at `t` on `[t_old, tnew]`, every lane.
fn hermite<const D: usize, const L: usize>(
    t: f64,
    t_old: f64,
    tnew: f64,
    y: &[Lanes<L>; D],
    f: &[Lanes<L>; D],
    ynew: &[Lanes<L>; D],
    fnew: &[Lanes<L>; D],
) -> [Lanes<L>; D] {
    let h = tnew - t_old;
    if h == 0.0 {
        return *ynew;
    }
    let s = (t - t_old) / h;
    let s1 = s - 1.0;
    let h00 = (1.0 + 2.0 * s) * s1 * s1;
    let h10 = s * s1 * s1;
    let h01 = s * s * (3.0 - 2.0 * s);
    let h11 = s * s * s1;
    super::array_with(|i| h00 * y[i] + h10 * h * f[i] + h01 * ynew[i] + h11 * h * fnew[i])
}

/// Evaluates every lane at `(t, y)` into `out`; running lanes with a non-finite state, an error
/// or a non-finite derivative fail (the scalar `eval_rhs`).
fn eval_lanes<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &S,
    t: f64,
    y: &[Lanes<L>; D],
    out: &mut [Lanes<L>; D],
    run: &mut [bool; L],
    errors: &mut [Option<IntegrationError>; L],
) {
    for k in 0..L {
        if run[k] && y.iter().any(|v| !v.0[k].is_finite()) {
            run[k] = false;
            errors[k] = Some(IntegrationError::NonFinite { t });
        }
    }
    let e = sys.rhs(Lanes::splat(t), y, out);
    for (k, e) in e.into_iter().enumerate() {
        if !run[k] {
            continue;
        }
        if let Some(source) = e {
            run[k] = false;
            errors[k] = Some(IntegrationError::Rhs { t, source });
        } else if out.iter().any(|v| !v.0[k].is_finite()) {
            run[k] = false;
            errors[k] = Some(IntegrationError::NonFinite { t });
        }
    }
}

/// The running lanes' state maps at `t` (the scalar stepper's `map_state`: a mapped lane gets
/// f at its image, one evaluation).
fn map_lanes<const D: usize, const L: usize, S: LaneSystem<D, L> + ?Sized>(
    sys: &S,
    t: f64,
    y: &mut [Lanes<L>; D],
    f: &mut [Lanes<L>; D],
    run: &mut [bool; L],
    errors: &mut [Option<IntegrationError>; L],
    stats: &mut [Stats; L],
) {
    for k in 0..L {
        if !run[k] {
            continue;
        }
        let mut v = lane_of(y, k);
        if !sys.map_lane(t, k, &mut v) {
            continue;
        }
        set_lane_of(y, k, &v);
        let mut fm = [Lanes::<L>::ZERO; D];
        let mut solo = [false; L];
        solo[k] = true;
        let mut err: [Option<IntegrationError>; L] = core::array::from_fn(|_| None);
        eval_lanes(sys, t, y, &mut fm, &mut solo, &mut err);
        if let Some(e) = err[k].take() {
            run[k] = false;
            errors[k] = Some(e);
            continue;
        }
        set_lane_of(f, k, &lane_of(&fm, k));
        stats[k].function_evaluations += 1;
        stats[k].state_maps += 1;
    }
}
