//! The generic, runtime-N reference implementation of the paper's equations (nalgebra).
//!
//! Written straight from the equations of Sinclair, Hurtado & Junkins, "Application of the Cayley
//! Form to General Spacecraft Motion", with the corrections of the project's CONVENTIONS.md. It is
//! the oracle generated code is tested against and the "generic code" it is benchmarked against:
//! clear and correct rather than fast (it allocates freely).
//!
//! # Indices
//! Every index in this API is **0-based**: component `q[j]` is the paper's q_(j+1), and
//! `Chi::get(j, i, k)` is the paper's χ^(j+1)_(i+1)(k+1). Only [`chi_one_based`] uses the paper's
//! 1-based indices (Eq. 3 verbatim).
//!
//! # Map of the paper
//! | paper | here |
//! |---|---|
//! | Eq. (1)–(3), Table 1 | [`Chi`], [`chi_one_based`], [`skew`], [`vec()`], [`dof`], [`n_for_dof`] |
//! | Eq. (4)–(5) | [`cayley()`], [`cayley_inverse`], [`cayley_generic`] |
//! | Eq. (7) | [`omega_from_qdot`] |
//! | Eq. (8), (9), (10) | [`a_matrix_eq8`], [`qdot_from_omega`], [`a_matrix`]; derivatives [`da_dq`], [`a_dot`] |
//! | Eq. (11) | [`Hamel`], [`hamel()`] |
//! | Table 2 (vector, Hamel, Lax forms) | [`gyroscopic`], [`gyroscopic_commutator`], [`Hamel::gyroscopic`], [`lax_ldot`] |
//! | Eqs. (12), (22)–(26) for a model | [`LagrangianModel`], [`t1`], [`momentum`], [`dt1_dq`], [`generalized_force`], [`cayley_mass_matrix`], [`momentum_rate_q`], [`omega_dot`], [`cayley_rhs`], [`CayleyRhs`] |
//! | ordinary Lagrange equations | [`lagrange_qddot`], [`dt_dq`], [`lagrange_momentum_rate`], [`LagrangeRhs`] |
//! | free N-D rigid body, L = ΩΛ + ΛΩ | [`RigidBody`], [`RigidBodyRhs`], [`RigidBodyLax`]; without limit (re-referenced rotation): [`RereferencedRigidBody`] |
//!
//! # Example
//! The paper's one-DOF example (N = 2): a mass m on a line under a constant force f, whose Cayley
//! form is q̇ = ω(1 + q²)/2, ω̇ = 2f/[m(1 + q²)] − ω²q (CONVENTIONS.md).
//! ```
//! use cayley_runtime::reference::{cayley_rhs, LagrangianModel};
//! use nalgebra::{DMatrix, DVector};
//! use num_dual::DualNum;
//!
//! struct PointMass { m: f64, f: f64 }
//!
//! impl LagrangianModel for PointMass {
//!     fn dof(&self) -> usize { 1 }
//!     fn mass_matrix<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DMatrix<D> {
//!         DMatrix::from_element(1, 1, D::from(self.m))
//!     }
//!     fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
//!         DVector::from_element(1, D::from(0.0))
//!     }
//!     fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D { D::from(0.0) }
//!     fn forces(&self, _t: f64, _q: &[f64], _qdot: &[f64]) -> DVector<f64> {
//!         DVector::from_element(1, self.f)
//!     }
//! }
//!
//! let model = PointMass { m: 2.0, f: 0.5 };
//! let (q, w) = (0.3, 1.2);
//! let (qdot, wdot) = cayley_rhs(&model, 0.0, &[q], &[w]).unwrap();
//! assert!((qdot[0] - w * (1.0 + q * q) / 2.0).abs() < 1e-15);
//! assert!((wdot[0] - (2.0 * 0.5 / (2.0 * (1.0 + q * q)) - w * w * q)).abs() < 1e-15);
//! ```

pub mod cayley;
pub mod charts;
pub mod chi;
pub mod eom;
pub mod error;
pub mod hamel;
pub mod kinematics;
pub mod lagrange;
pub mod linalg;
pub mod model;
pub mod rereference;
pub mod rigid_body;

pub use cayley::{cayley, cayley_generic, cayley_inverse};
pub use charts::Charts;
pub use chi::{chi_one_based, dof, exact_n, n_for_dof, skew, vec, Chi, ChiEntry};
pub use eom::{
    cayley_mass_matrix, cayley_rhs, cayley_state, dt1_dq, generalized_force, gyroscopic,
    gyroscopic_commutator, jacobi_integral_omega, lagrange_state, lax_ldot, momentum,
    momentum_rate_q, omega_dot, t1, CayleyRhs,
};
pub use error::ReferenceError;
pub use hamel::{hamel, Hamel};
pub use kinematics::{
    a_dot, a_matrix, a_matrix_eq8, a_matrix_eq8_generic, a_matrix_generic, da_dq, omega_from_qdot,
    qdot_from_omega,
};
pub use lagrange::{dt_dq, lagrange_momentum_rate, lagrange_qddot, LagrangeRhs};
pub use model::{
    checked_forces, energy_terms, jacobi_integral, kinetic_energy, kinetic_energy_generic,
    validate, LagrangianModel, Padded,
};
pub use rereference::RereferencedRigidBody;
pub use rigid_body::{RigidBody, RigidBodyLax, RigidBodyRhs};
