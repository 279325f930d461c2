//! Ensembles in lockstep: L trajectories of one model (each with its own parameters and initial
//! state) advanced together with one common step, every value a [`Lanes`] of L doubles.
//!
//! - [`Lanes`], [`lane_fma`], [`pivots_positive`], [`check_pivots`] / [`check_pivots_named`],
//!   [`LaneValue`]: what generated lane kernels are written in (`cayley_codegen`'s `RustOptions::lanes`: a model `Foo` gets `FooLanes<L>`
//!   implementing [`LaneSystem`]).
//! - [`LaneSystem`]: the right-hand side of L systems at once, with an error per lane.
//! - [`ode45`]: the lockstep Dormand–Prince 5(4) pair with MATLAB's step control applied to the
//!   ensemble (a step is accepted only when every active lane's error norm is within the
//!   tolerance, so each lane meets its own), lanes that fail are masked and the others go on;
//!   dense output at common output times; allocation-free.
//! - [`dop853`]: the lockstep DOP853 (Hairer's step control applied to the ensemble the same
//!   way: a step is accepted only when every active lane's scaled error is ≤ 1), with its
//!   7th-order dense output at the common output times; allocation-free.
//! - [`ode45_each`]: L lanes each with its own steps (MATLAB's algorithm per lane), the
//!   right-hand side evaluated for all lanes at once: every lane is the scalar `ode45` run of
//!   its problem bit for bit, whatever its companions — what campaigns use, so that a sample's
//!   result depends on nothing but the sample.
//! - [`dop853_each`]: the same for DOP853 (Hairer's algorithm per lane, the dense stages
//!   evaluated for the lanes with an output time in their step): every lane is the scalar
//!   `Dop853` run of its problem bit for bit.
//! - [`rk4`]: the fixed-step RK4 in lockstep (the step sequence is common anyway, so each lane is
//!   its scalar run bit for bit).
//!
//! In the common-step integrators each lane's trajectory is a valid solution of its own problem
//! to the same tolerances, on a step sequence at least as fine as its own; with L copies of one
//! problem it is the scalar [`Ode45`](crate::ode::Ode45) or [`Dop853`](crate::ode::Dop853) run
//! bit for bit (tested). What the two share (the lanes' bookkeeping, the masked evaluation, the
//! output loop) is one driver.

mod common_step;
mod dop853;
mod dop853_each;
mod each;
mod lanes;
mod ode45;
mod rk4;

pub use dop853::dop853;
pub use dop853_each::dop853_each;
pub use each::{ode45_each, EachSink};
pub use lanes::{check_pivots, check_pivots_named, lane_fma, pivots_positive, LaneValue, Lanes};
pub use ode45::ode45;
pub use rk4::rk4;

use crate::ode::{IntegrationError, Options, Stats};
use crate::system::RhsError;

/// How one lane's integration ended.
pub type LaneOutcome = Result<Stats, IntegrationError>;

/// L first-order systems ẏ = F_k(t, y) (k < L) of one model with a state of `D` components,
/// evaluated together in structure-of-arrays form: component i of every lane is `y[i]`.
pub trait LaneSystem<const D: usize, const L: usize> {
    /// Evaluates every lane's ẏ (lane k at time `t[k]`) into `dydt`; lane k's entry of the
    /// result is its error (its `dydt` lane is then unspecified). Must not allocate.
    fn rhs(
        &self,
        t: Lanes<L>,
        y: &[Lanes<L>; D],
        dydt: &mut [Lanes<L>; D],
    ) -> [Option<RhsError>; L];

    /// Lane `k`'s state map (see [`OdeSystem::map_state`](crate::OdeSystem::map_state)): may
    /// replace the lane's state `y` at time `t` by an equivalent one and return `true`. The
    /// default maps nothing.
    fn map_lane(&self, t: f64, k: usize, y: &mut [f64; D]) -> bool {
        let _ = (t, k, y);
        false
    }
}

/// Receives the output points of a lockstep integration.
pub trait LaneSink<const D: usize, const L: usize> {
    /// Output point `index` (of the output times) at time `t`: lane k's state is lane k of `y`,
    /// meaningful where `active[k]` (a lane that failed before `t` is not active).
    fn output(&mut self, index: usize, t: f64, y: &[Lanes<L>; D], active: &[bool; L]);
}

/// Lane `k` of a lane state as a scalar state.
#[inline]
pub fn lane_of<const D: usize, const L: usize>(y: &[Lanes<L>; D], k: usize) -> [f64; D] {
    array_with(|i| y[i].lane(k))
}

/// `core::array::from_fn` for the lane integrators' hot paths: the elements computed by a loop
/// into a default-filled array, all of it inlined. (In the optimized build `from_fn` called its
/// closure out of line, once per element and compiled without the caller's AVX2: 10–15 % of
/// the each-lane integrators' instructions.)
#[inline(always)]
pub(crate) fn array_with<T: Copy + Default, const N: usize>(
    mut f: impl FnMut(usize) -> T,
) -> [T; N] {
    let mut a = [T::default(); N];
    for (i, x) in a.iter_mut().enumerate() {
        *x = f(i);
    }
    a
}

/// Sets lane `k` of a lane state to the scalar state `v`.
pub fn set_lane_of<const D: usize, const L: usize>(y: &mut [Lanes<L>; D], k: usize, v: &[f64; D]) {
    for (x, s) in y.iter_mut().zip(v) {
        x.set_lane(k, s);
    }
}

/// The lanes' start: each lane's error when it does not run (not `active`, or its `opts`
/// or the method's `check` reject it), and the lane state of the initial states, a lane that
/// does not run taking the first running lane's (harmless values to compute with).
pub(crate) fn initial_lanes<const D: usize, const L: usize>(
    (t0, tf): (f64, f64),
    y0: &[[f64; D]; L],
    active: [bool; L],
    opts: &Options<D>,
    check: impl Fn() -> Result<(), IntegrationError>,
) -> ([Option<IntegrationError>; L], [Lanes<L>; D]) {
    let errors: [Option<IntegrationError>; L] = core::array::from_fn(|k| {
        if active[k] {
            opts.validate(t0, tf, &y0[k]).and_then(|()| check()).err()
        } else {
            Some(IntegrationError::InvalidInput("lane not integrated".into()))
        }
    });
    let first = (0..L).find(|&k| errors[k].is_none()).unwrap_or(0);
    let y = core::array::from_fn(|i| {
        Lanes(core::array::from_fn(|k| {
            if errors[k].is_none() {
                y0[k][i]
            } else {
                y0[first][i]
            }
        }))
    });
    (errors, y)
}
