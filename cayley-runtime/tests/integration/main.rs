//! The runtime's integration tests, in one test binary (one link, one copy of the generic
//! numerics; rust-analyzer's rule). The counting-allocator test `ode_alloc` stays a binary of
//! its own: its `#[global_allocator]` would count every other test's allocations.
//!
//! - `ensemble_lockstep`: the lockstep ensemble integrator against the scalar one;
//! - `ode_*`: the integrators (orders of convergence, MATLAB compatibility, events, errors,
//!   state maps, the paper's spacecraft integrated);
//! - `reference_*`: the generic nalgebra/num-dual reference of the Cayley form (χ, kinematics,
//!   Table 2, the equations of motion, integrated systems, re-referenced rigid bodies), each
//!   against an independent computation.

mod reference_support;

mod ensemble_lockstep;
mod ode_convergence;
mod ode_errors;
mod ode_events;
mod ode_maps;
mod ode_matlab;
mod ode_paper_spacecraft;
mod reference_chi;
mod reference_eom;
mod reference_integrated;
mod reference_kinematics;
mod reference_rereference;
mod reference_rigid_body;
mod reference_table2;
mod variational;
