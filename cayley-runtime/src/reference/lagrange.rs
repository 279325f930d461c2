//! The ordinary Lagrange equations of a [`LagrangianModel`], state (q, q̇): the independent
//! formulation the Cayley form is checked against.
//!
//! With π = ∂T/∂q̇ = J q̇ + K, Lagrange's equations d/dt(∂T/∂q̇) − ∂T/∂q = f give
//!
//! J q̈ = f + ∂T/∂q|_q̇ − (J̇ q̇ + K̇),   J̇ q̇ + K̇ = (∂π/∂q) q̇,
//!
//! where ∂T/∂q_r = ½ q̇ᵀ (∂J/∂q_r) q̇ + q̇ᵀ ∂K/∂q_r + ∂T0/∂q_r is taken at fixed q̇. Both
//! q-derivatives come from forward-mode AD (`Dual64`): one evaluation per coordinate for ∂T/∂q,
//! one evaluation seeded with q̇ for (∂π/∂q) q̇.

use nalgebra::DVector;
use num_dual::Dual64;

use super::chi::check_len;
use super::error::{check_finite, ReferenceError};
use super::linalg::cholesky_solve;
use super::model::{checked_forces, energy_terms, kinetic_energy_generic, LagrangianModel};
use crate::system::{OdeSystem, RhsError};

/// ∂T/∂q_r at fixed q̇, for r = 0..M.
pub fn dt_dq<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    qdot: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let m = model.dof();
    check_len("q", m, q.len())?;
    check_len("qdot", m, qdot.len())?;
    let vd: Vec<Dual64> = qdot.iter().map(|&v| Dual64::from(v)).collect();
    let mut g = DVector::zeros(m);
    for r in 0..m {
        let qd = seeded(q, |s| if s == r { 1.0 } else { 0.0 });
        g[r] = kinetic_energy_generic(model, &qd, &vd)?.eps;
    }
    Ok(g)
}

/// J̇ q̇ + K̇ = (∂(J q̇ + K)/∂q) q̇ at fixed q̇: the part of d/dt(∂T/∂q̇) not involving q̈.
pub fn lagrange_momentum_rate<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    qdot: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    check_len("qdot", model.dof(), qdot.len())?;
    let qd = seeded(q, |s| qdot[s]);
    let (j, k, _) = energy_terms(model, &qd)?;
    let vd = DVector::from_iterator(qdot.len(), qdot.iter().map(|&v| Dual64::from(v)));
    Ok((j * vd + k).map(|x| x.eps))
}

/// q̈ from the Lagrange equations J q̈ = f + ∂T/∂q − (J̇ q̇ + K̇), solved by Cholesky
/// ([`ReferenceError::NotPositiveDefinite`] if J is not positive definite,
/// [`ReferenceError::NonFinite`] for a non-finite state or result).
pub fn lagrange_qddot<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    t: f64,
    q: &[f64],
    qdot: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    check_finite("Lagrange state", q)?;
    check_finite("Lagrange state", qdot)?;
    let (j, _, _) = energy_terms(model, q)?;
    let f = checked_forces(model, t, q, qdot)?;
    let rhs = f + dt_dq(model, q, qdot)? - lagrange_momentum_rate(model, q, qdot)?;
    let qdd = cholesky_solve(&j, &rhs)?;
    check_finite("Lagrange right-hand side", qdd.as_slice())?;
    Ok(qdd)
}

/// `q` as `Dual64` with derivative parts `seed(s)`.
pub(crate) fn seeded(q: &[f64], seed: impl Fn(usize) -> f64) -> Vec<Dual64> {
    q.iter()
        .enumerate()
        .map(|(s, &v)| Dual64::new(v, seed(s)))
        .collect()
}

/// The Lagrange equations as a first-order [`OdeSystem`] with state y = [q; q̇] of length
/// `D` = 2M.
#[derive(Debug, Clone)]
pub struct LagrangeRhs<Mdl, const D: usize> {
    model: Mdl,
}

impl<Mdl: LagrangianModel, const D: usize> LagrangeRhs<Mdl, D> {
    /// Wraps `model`; fails unless `D` = 2M.
    pub fn new(model: Mdl) -> Result<Self, ReferenceError> {
        check_len("Lagrange state length 2M", 2 * model.dof(), D)?;
        if model.dof() == 0 {
            return Err(ReferenceError::DimensionTooSmall(0));
        }
        Ok(Self { model })
    }

    /// The wrapped model.
    pub fn model(&self) -> &Mdl {
        &self.model
    }
}

impl<Mdl: LagrangianModel, const D: usize> OdeSystem<D> for LagrangeRhs<Mdl, D> {
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        let m = D / 2;
        let (q, qdot) = y.split_at(m);
        let qdd = lagrange_qddot(&self.model, t, q, qdot)?;
        dydt[..m].copy_from_slice(qdot);
        dydt[m..].copy_from_slice(qdd.as_slice());
        Ok(())
    }
}
