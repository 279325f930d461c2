//! The free N-dimensional rigid body with constant diagonal inertia Λ = diag(λ_0, …, λ_{N−1}):
//! angular momentum L = ΩΛ + ΛΩ, kinetic energy T1 = ½ ωᵀ p with p = vec(L), and the Lax
//! equation L̇ = [L, Ω] (Table 2 with G = 0).
//!
//! Component-wise, L_ik = (λ_i + λ_k) Ω_ik, so p_j = I_j ω_j with I_j = λ_i + λ_k for the pair
//! (i, k) of component j: T1 = ½ Σ_j I_j ω_j², independent of q. It is provided two ways:
//! - [`RigidBodyRhs`]: the direct Lax-form right-hand side, state [q; ω], q̇ = A(q) ω,
//!   ω̇_j = vec([L, Ω])_j / I_j;
//! - [`RigidBody`] as a [`LagrangianModel`]: T = ½ q̇ᵀ J(q) q̇ with J = Bᵀ diag(I) B, B = A(q)⁻¹,
//!   K = 0, T0 = 0, f = 0, so that the generic Cayley and Lagrange machinery can run it.

use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;

use super::chi::{check_len, Chi};
use super::error::{check_finite, ReferenceError};
use super::kinematics::a_matrix_generic;
use super::linalg;
use super::model::LagrangianModel;
use crate::system::{OdeSystem, RhsError};

/// A free N-dimensional rigid body with constant inertia Λ = diag(λ).
#[derive(Debug, Clone, PartialEq)]
pub struct RigidBody {
    chi: Chi,
    lambda: DVector<f64>,
    /// I_j = λ_i + λ_k for the pair (i, k) of component j.
    inertia: DVector<f64>,
}

impl RigidBody {
    /// A body with Λ = diag(`lambda`), N = `lambda.len()` ≥ 2. Every λ_i + λ_k (i ≠ k) must be
    /// positive and finite, otherwise [`ReferenceError::NotPositiveDefinite`] names the first
    /// failing component j.
    pub fn new(lambda: &[f64]) -> Result<Self, ReferenceError> {
        let chi = Chi::new(lambda.len())?;
        let mut inertia = DVector::zeros(chi.dof());
        for j in 0..chi.dof() {
            let (i, k, _) = chi
                .pair(j)
                .ok_or(ReferenceError::NotTriangular(chi.dof()))?;
            let v = lambda[i] + lambda[k];
            if !(v > 0.0 && v.is_finite()) {
                return Err(ReferenceError::NotPositiveDefinite { pivot: j, value: v });
            }
            inertia[j] = v;
        }
        Ok(Self {
            chi,
            lambda: DVector::from_column_slice(lambda),
            inertia,
        })
    }

    /// N.
    pub fn n(&self) -> usize {
        self.chi.n()
    }

    /// The diagonal of Λ.
    pub fn lambda(&self) -> &DVector<f64> {
        &self.lambda
    }

    /// The principal moments I_j = λ_i + λ_k of the components ω_j.
    pub fn inertia(&self) -> &DVector<f64> {
        &self.inertia
    }

    /// L = ΩΛ + ΛΩ, Ω = skew(ω).
    pub fn angular_momentum(&self, omega: &[f64]) -> Result<DMatrix<f64>, ReferenceError> {
        let om = self.chi.skew(omega)?;
        let lam = DMatrix::from_diagonal(&self.lambda);
        Ok(&om * &lam + &lam * &om)
    }

    /// p = vec(L) = ∂T1/∂ω.
    pub fn momentum(&self, omega: &[f64]) -> Result<DVector<f64>, ReferenceError> {
        self.chi.vec(&self.angular_momentum(omega)?)
    }

    /// The kinetic energy T1 = ½ ωᵀ p = −¼ tr(Ω L).
    pub fn energy(&self, omega: &[f64]) -> Result<f64, ReferenceError> {
        Ok(0.5
            * self
                .momentum(omega)?
                .dot(&DVector::from_column_slice(omega)))
    }

    /// ω̇ from the Lax form L̇ = [L, Ω]: ṗ = vec(LΩ − ΩL), ω̇_j = ṗ_j / I_j.
    pub fn omega_dot(&self, omega: &[f64]) -> Result<DVector<f64>, ReferenceError> {
        check_finite("rigid-body rates", omega)?;
        let om = self.chi.skew(omega)?;
        let l = self.angular_momentum(omega)?;
        let pdot = self.chi.vec(&(&l * &om - &om * &l))?;
        Ok(pdot.component_div(&self.inertia))
    }
}

impl LagrangianModel for RigidBody {
    fn dof(&self) -> usize {
        self.chi.dof()
    }

    fn n(&self) -> usize {
        self.chi.n()
    }

    /// J(q) = Bᵀ diag(I) B with B = A(q)⁻¹ (by a dual-number solve A B = 1).
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let m = self.chi.dof();
        let b = a_matrix_generic(&self.chi, q)
            .and_then(|a| linalg::solve(&a, &DMatrix::<D>::identity(m, m)));
        match b {
            Ok(b) => {
                let d = DMatrix::from_diagonal(&self.inertia.map(D::from));
                b.transpose() * d * b
            }
            // A(q) is invertible for every q (det A = 2^-M (1+…) > 0); a wrong-length q or a
            // numerically singular A yields an empty matrix, which the callers report as a size
            // error.
            Err(_) => DMatrix::from_element(0, 0, D::from(0.0)),
        }
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(self.chi.dof(), D::from(0.0))
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        D::from(0.0)
    }

    fn forces(&self, _t: f64, _q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        DVector::zeros(self.chi.dof())
    }
}

/// The direct Lax-form right-hand side of a free [`RigidBody`], state y = [q; ω] of length
/// `D` = 2M: q̇ = A(q) ω (Eq. 10), ω̇ from L̇ = [L, Ω].
#[derive(Debug, Clone)]
pub struct RigidBodyRhs<const D: usize> {
    body: RigidBody,
}

impl<const D: usize> RigidBodyRhs<D> {
    /// Wraps `body`; fails unless `D` = 2M = N(N−1).
    pub fn new(body: RigidBody) -> Result<Self, ReferenceError> {
        check_len("rigid-body state length 2M", 2 * body.chi.dof(), D)?;
        Ok(Self { body })
    }

    /// The body.
    pub fn body(&self) -> &RigidBody {
        &self.body
    }
}

impl<const D: usize> OdeSystem<D> for RigidBodyRhs<D> {
    fn rhs(&self, _t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        let m = D / 2;
        let (q, omega) = y.split_at(m);
        check_finite("rigid-body attitude", q)?;
        let qdot = a_matrix_generic(&self.body.chi, q)? * DVector::from_column_slice(omega);
        let wdot = self.body.omega_dot(omega)?;
        dydt[..m].copy_from_slice(qdot.as_slice());
        dydt[m..].copy_from_slice(wdot.as_slice());
        Ok(())
    }
}

/// The Lax equation L̇ = [L, Ω] of a free [`RigidBody`] alone, state ω of length `D` = M
/// (the angular velocity evolves independently of the attitude q).
#[derive(Debug, Clone)]
pub struct RigidBodyLax<const D: usize> {
    body: RigidBody,
}

impl<const D: usize> RigidBodyLax<D> {
    /// Wraps `body`; fails unless `D` = M = N(N−1)/2.
    pub fn new(body: RigidBody) -> Result<Self, ReferenceError> {
        check_len("rigid-body rate state length M", body.chi.dof(), D)?;
        Ok(Self { body })
    }

    /// The body.
    pub fn body(&self) -> &RigidBody {
        &self.body
    }
}

impl<const D: usize> OdeSystem<D> for RigidBodyLax<D> {
    fn rhs(&self, _t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        dydt.copy_from_slice(self.body.omega_dot(y)?.as_slice());
        Ok(())
    }
}
