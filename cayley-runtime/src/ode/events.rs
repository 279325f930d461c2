//! Event location: zeros of user functions g(t, y) found on the dense output.
//!
//! After every accepted step the driver evaluates each event function at the step's end and
//! compares its sign with the value at the step's start. A sign change in the requested
//! [`Direction`] is bracketed on the step and located by the Illinois variant of regula falsi
//! (Dowell & Jarratt 1971) with bisection safeguards, applied to s ↦ g(s, ŷ(s)) where ŷ is the
//! method's continuous extension. The bracket is shrunk to a few ulps of t, so the event time is
//! as accurate as the interpolant (the root finder itself contributes far less than 1e-12).
//! The reported time is the bracket end on the far side of the crossing, so g has already
//! changed sign there (as in MATLAB's `odezero`). Like every sign-change detector, an even number
//! of zeros inside one step goes unnoticed; limit `max_step` if that matters.

use core::fmt;

use super::error::IntegrationError;

/// Which zero crossings of an event function count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Direction {
    /// g goes from negative to zero or positive.
    Rising,
    /// g goes from positive to zero or negative.
    Falling,
    /// Either direction.
    #[default]
    Either,
}

/// One occurrence of an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventHit<const D: usize> {
    /// Index of the event in the slice passed to the integrator.
    pub index: usize,
    /// Time of the zero.
    pub t: f64,
    /// State at that time, from the dense output.
    pub y: [f64; D],
}

/// A boxed event function g(t, y).
type EventFn<'a, const D: usize> = Box<dyn FnMut(f64, &[f64; D]) -> f64 + 'a>;

/// An event function g(t, y) with its direction filter and terminal flag.
///
/// The function is boxed once when the event is built (set-up); locating events afterwards does
/// not allocate.
///
/// ```
/// use cayley_runtime::ode::{Direction, Event};
/// // Stop when the first component falls through zero.
/// let ev = Event::<2>::new(|_t, y| y[0]).direction(Direction::Falling).terminal(true);
/// assert!(ev.is_terminal());
/// ```
pub struct Event<'a, const D: usize> {
    g: EventFn<'a, D>,
    direction: Direction,
    terminal: bool,
    /// g at the start of the current step.
    g_old: f64,
    /// g at the end of the current step (committed into `g_old` after the step is processed).
    g_new: f64,
    /// Located zero in the current step, if any.
    pending: Option<f64>,
}

impl<const D: usize> fmt::Debug for Event<'_, D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Event")
            .field("direction", &self.direction)
            .field("terminal", &self.terminal)
            .field("g_old", &self.g_old)
            .finish_non_exhaustive()
    }
}

impl<'a, const D: usize> Event<'a, D> {
    /// A non-terminal event reacting to crossings in either direction.
    pub fn new(g: impl FnMut(f64, &[f64; D]) -> f64 + 'a) -> Self {
        Event {
            g: Box::new(g),
            direction: Direction::Either,
            terminal: false,
            g_old: f64::NAN,
            g_new: f64::NAN,
            pending: None,
        }
    }

    /// Sets the direction filter.
    pub fn direction(mut self, direction: Direction) -> Self {
        self.direction = direction;
        self
    }

    /// Sets whether an occurrence stops the integration.
    pub fn terminal(mut self, terminal: bool) -> Self {
        self.terminal = terminal;
        self
    }

    /// Whether an occurrence stops the integration.
    pub fn is_terminal(&self) -> bool {
        self.terminal
    }

    /// The direction filter.
    pub fn get_direction(&self) -> Direction {
        self.direction
    }

    /// Evaluates g, rejecting a non-finite value.
    pub(crate) fn eval(&mut self, t: f64, y: &[f64; D]) -> Result<f64, IntegrationError> {
        let g = (self.g)(t, y);
        if g.is_finite() {
            Ok(g)
        } else {
            Err(IntegrationError::NonFinite { t })
        }
    }

    /// Starts tracking at the initial point. A zero at `t0` itself is not an event.
    pub(crate) fn init(&mut self, t0: f64, y0: &[f64; D]) -> Result<(), IntegrationError> {
        self.g_old = self.eval(t0, y0)?;
        self.g_new = self.g_old;
        self.pending = None;
        Ok(())
    }

    /// Records g at the end of the current step; returns whether the step holds a crossing that
    /// passes the direction filter.
    pub(crate) fn observe(&mut self, g_new: f64) -> bool {
        self.g_new = g_new;
        self.pending = None;
        let rising = self.g_old < 0.0 && g_new >= 0.0;
        let falling = self.g_old > 0.0 && g_new <= 0.0;
        match self.direction {
            Direction::Rising => rising,
            Direction::Falling => falling,
            Direction::Either => rising || falling,
        }
    }

    /// g at the start of the current step.
    pub(crate) fn g_old(&self) -> f64 {
        self.g_old
    }

    /// Marks the located zero of the current step.
    pub(crate) fn set_pending(&mut self, t: f64) {
        self.pending = Some(t);
    }

    /// Takes the located zero of the current step.
    pub(crate) fn take_pending(&mut self) -> Option<f64> {
        self.pending.take()
    }

    /// The located zero of the current step, if not yet taken.
    pub(crate) fn pending(&self) -> Option<f64> {
        self.pending
    }

    /// Moves on to the next step: the end value becomes the start value.
    pub(crate) fn commit(&mut self) {
        self.g_old = self.g_new;
        self.pending = None;
    }
}

/// Finds a zero of `f` in the bracket `(lo, hi]`, where `f(lo) = f_lo` and `f(hi) = f_hi` have
/// opposite signs (or `f_hi == 0`). Returns a point within a few ulps of the zero on the `hi`
/// side of it (where f has the sign of `f_hi`, or is zero).
///
/// Illinois regula falsi; a bisection is forced whenever two consecutive iterations fail to
/// halve the bracket, so the cost is at most three evaluations per halving of the bracket
/// (≈ 3·53 from a bracket of the size of t).
pub(crate) fn find_root(
    mut f: impl FnMut(f64) -> Result<f64, IntegrationError>,
    mut lo: f64,
    mut f_lo: f64,
    mut hi: f64,
    mut f_hi: f64,
) -> Result<f64, IntegrationError> {
    if f_hi == 0.0 {
        return Ok(hi);
    }
    let tol = 4.0 * f64::EPSILON * lo.abs().max(hi.abs()).max((hi - lo).abs());
    // Which end was retained last (+1: lo moved, −1: hi moved), for the Illinois halving.
    let mut side = 0i8;
    let mut width_before = (hi - lo).abs();
    let mut slow = 0u8;
    for _ in 0..400 {
        if (hi - lo).abs() <= tol {
            break;
        }
        let secant = hi - f_hi * (hi - lo) / (f_hi - f_lo);
        let inside = secant.is_finite() && (secant - lo) * (secant - hi) < 0.0;
        let t = if inside && slow < 2 {
            secant
        } else {
            slow = 0;
            0.5 * (lo + hi)
        };
        if t == lo || t == hi {
            break;
        }
        let ft = f(t)?;
        if ft == 0.0 {
            return Ok(t);
        }
        if (ft < 0.0) == (f_hi < 0.0) {
            hi = t;
            f_hi = ft;
            if side == -1 {
                f_lo *= 0.5;
            }
            side = -1;
        } else {
            lo = t;
            f_lo = ft;
            if side == 1 {
                f_hi *= 0.5;
            }
            side = 1;
        }
        let width = (hi - lo).abs();
        if width > 0.5 * width_before {
            slow += 1;
        } else {
            slow = 0;
            width_before = width;
        }
    }
    Ok(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_of_cosine_to_ulps() {
        let mut evals = 0;
        let r = find_root(
            |t| {
                evals += 1;
                Ok(t.cos())
            },
            1.0,
            1f64.cos(),
            2.0,
            2f64.cos(),
        )
        .unwrap();
        assert!((r - core::f64::consts::FRAC_PI_2).abs() <= 4.0 * f64::EPSILON * 2.0);
        assert!(r.cos() <= 0.0, "reported point must lie past the crossing");
        assert!(evals < 60, "{evals} evaluations");
    }

    #[test]
    fn root_of_steep_function_converges() {
        // Regula falsi stagnates on this without the Illinois modification.
        let f = |t: f64| Ok((t - 0.3).powi(3) + 1e-3 * (t - 0.3));
        let r = find_root(f, 0.0, f(0.0).unwrap(), 1.0, f(1.0).unwrap()).unwrap();
        assert!((r - 0.3).abs() < 1e-15);
    }

    /// (root, evaluations) of `f` on `[lo, hi]`.
    fn solve(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, usize) {
        let mut evals = 0;
        let r = find_root(
            |t| {
                evals += 1;
                Ok(f(t))
            },
            lo,
            f(lo),
            hi,
            f(hi),
        )
        .unwrap();
        (r, evals)
    }

    /// Regula falsi is exact on a linear function: the first secant step is the root.
    #[test]
    fn a_linear_function_takes_one_evaluation() {
        // The bracket straddles 0, where a test of "inside" by ratios to lo would fail.
        let (r, n) = solve(|t| t - 0.7, -1.0, 2.0);
        assert_eq!((r, n), (0.7, 1));
    }

    /// Smooth simple roots: Illinois converges superlinearly (order ≈ 1.44 per evaluation), so
    /// from these brackets (width ≤ 8) to the 4-ulp tolerance a dozen evaluations suffice, where
    /// plain regula falsi stalls on one end and bisection needs about 55.
    #[test]
    fn smooth_simple_roots_take_a_dozen_evaluations() {
        /// (name, f, bracket, root).
        type Case = (&'static str, fn(f64) -> f64, f64, f64, f64);
        let cases: [Case; 4] = [
            ("cos", |t| t.cos(), 1.0, 2.0, core::f64::consts::FRAC_PI_2),
            ("cubic", |t| t.powi(3) - 0.5, 0.0, 1.0, 0.5f64.cbrt()),
            ("exp", |t| t.exp() - 10.0, -3.0, 5.0, 10f64.ln()),
            ("tanh", |t| (50.0 * (t - 0.3)).tanh(), -1.0, 2.0, 0.3),
        ];
        for (name, f, lo, hi, root) in cases {
            let (r, n) = solve(f, lo, hi);
            let tol = 4.0 * f64::EPSILON * lo.abs().max(hi.abs()).max(hi - lo);
            assert!((r - root).abs() <= tol, "{name}: {r} vs {root}");
            assert!(n <= 15, "{name}: {n} evaluations");
        }
    }

    /// A root of multiplicity 9, where the secant creeps: the forced bisections (after two
    /// iterations that do not halve the bracket) keep the cost within three evaluations per
    /// halving, and the root is found to the tolerance.
    #[test]
    fn a_flat_root_is_found_within_three_evaluations_per_halving() {
        let (lo, hi) = (-1.0, 2.0);
        let (r, n) = solve(|t| (t - 0.3).powi(9), lo, hi);
        let tol = 4.0 * f64::EPSILON * 3.0;
        assert!((r - 0.3).abs() <= tol, "{r}");
        let halvings = ((hi - lo) / tol).log2().ceil() as usize;
        assert!(
            n <= 3 * halvings + 3,
            "{n} evaluations for {halvings} halvings"
        );
    }

    #[test]
    fn crossing_filters() {
        let mut e = Event::<1>::new(|_, y| y[0]).direction(Direction::Rising);
        e.init(0.0, &[-1.0]).unwrap();
        assert!(e.observe(1.0));
        e.commit();
        assert!(!e.observe(-1.0), "falling crossing must be filtered out");
        e.commit();
        assert!(!e.observe(-0.5), "no sign change");
    }
}
