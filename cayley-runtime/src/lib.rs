//! # cayley-runtime
//!
//! What generated Cayley-form code needs at run time, and nothing of the code generator:
//!
//! - [`system`]: the [`OdeSystem`] trait every right-hand side implements (fixed state length `D`,
//!   output written into a caller's buffer, typed errors instead of NaN).
//! - [`ode`]: integrators (fixed-step RK4, MATLAB-compatible `ode45`, DOP853), dense output and
//!   event location, all free of heap allocation per step.
//! - [`reference`](mod@reference): the generic, runtime-N nalgebra implementation of the paper's equations
//!   (χ tensor, Cayley transform, A(q), Hamel coefficients, Table 2). It is the oracle the generated
//!   code is tested against and the "generic code" it is benchmarked against.
//! - [`maps`]: the changes of chart behind [`OdeSystem::map_state`] (angle wrapping, MRP shadow
//!   sets, re-centred cyclic coordinates) that keep the coordinates of long runs bounded.
//! - [`fma`]: fused multiply-add dispatch for generated kernels (hardware FMA when the CPU has it).
//! - [`ensemble`]: L trajectories in lockstep over lane kernels ([`ensemble::Lanes`],
//!   [`ensemble::LaneSystem`], the lockstep [`ensemble::ode45`] and [`ensemble::dop853`]).
//! - [`variational`]: the [`OdeJacobian`] trait and the generic [`Variational`] system that
//!   propagates the state transition matrix Φ(t, t0) with the state.

pub mod ensemble;
pub mod fma;
pub mod maps;
pub mod ode;
pub mod reference;
pub mod system;
pub mod variational;

pub use system::{FnSystem, OdeSystem, RhsError, Unmapped};
pub use variational::{OdeJacobian, Variational};
