//! The Cayley-form equations of motion (Table 2) — the model-free gyroscopic term in its three
//! forms, and the full equations for any [`LagrangianModel`] — plus [`CayleyRhs`], the
//! [`OdeSystem`] with state y = [q; ω].
//!
//! # Table 2 (project convention, CONVENTIONS.md)
//! q̇ = A(q) ω, and with T1(q, ω) = T(q, A(q) ω), p = ∂T1/∂ω:
//!
//! ṗ_k + ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r = g_k,   g_k = A_rk (f_r + ∂T1/∂q_r),
//!
//! where **∂T1/∂q_r is taken at fixed ω** (Eq. 12 with T → T1). The gyroscopic term equals
//! −vec([P, Ω]) with P = skew(p), and γ^r_ks ω_s p_r with the Hamel coefficients of Eq. (11); the
//! matrix (Lax) form is L̇ = [L, Ω] + G with L = skew(p), G = skew(g).
//!
//! For a model T = ½ q̇ᵀ J q̇ + q̇ᵀ K + T0: p = Aᵀ (J A ω + K) (Eq. 24) and, by the chain rule
//! (Eq. 25 with the corrected last terms Ȧ_lk K_l + A_lk K̇_l),
//! ṗ = (AᵀJA) ω̇ + (∂p/∂q)|_ω A ω, so ω̇ solves
//!
//! (AᵀJA) ω̇ = g − gyroscopic(ω, p) − (∂p/∂q)|_ω A ω.
//!
//! All q-derivatives are forward-mode AD (`Dual64`) of Eq. (10) and of the model's J, K, T0.
//! Models with M < N(N−1)/2 are padded (see [`super::model`]): the Cayley state has
//! 2·N(N−1)/2 components.

use nalgebra::{DMatrix, DVector};
use num_dual::{Dual64, DualNum};

use super::charts::Charts;
use super::chi::{check_len, chi_for_matrix, chi_for_vector, Chi};
use super::error::{check_finite, ReferenceError};
use super::kinematics::a_matrix_generic;
use super::lagrange::seeded;
use super::linalg::cholesky_solve;
use super::model::{checked_forces, energy_terms, kinetic_energy_generic, LagrangianModel, Padded};
use crate::system::{OdeSystem, RhsError};

/// The gyroscopic term of Table 2 by the literal χ contraction:
/// ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r with Ω = skew(ω).
pub fn gyroscopic(omega: &[f64], p: &[f64]) -> Result<DVector<f64>, ReferenceError> {
    let chi = chi_for_vector(omega)?;
    check_len("p", chi.dof(), p.len())?;
    let om = chi.skew(omega)?;
    let mut out = DVector::zeros(chi.dof());
    for e in chi.nonzeros() {
        // e = χ^r_ij
        let (r, i, j) = (e.j, e.i, e.k);
        for c in 0..chi.n() {
            if let Some((k, a)) = chi.entry(i, c) {
                out[k] += 0.5 * e.value * a * om[(c, j)] * p[r];
            }
            if let Some((k, b)) = chi.entry(c, j) {
                out[k] -= 0.5 * e.value * b * om[(i, c)] * p[r];
            }
        }
    }
    Ok(out)
}

/// The gyroscopic term as −vec([P, Ω]) = −vec(PΩ − ΩP), P = skew(p), Ω = skew(ω).
pub fn gyroscopic_commutator(omega: &[f64], p: &[f64]) -> Result<DVector<f64>, ReferenceError> {
    let chi = chi_for_vector(omega)?;
    let (om, pm) = (chi.skew(omega)?, chi.skew(p)?);
    chi.vec(&(&om * &pm - &pm * &om))
}

/// The Lax form of Table 2: L̇ = [L, Ω] + G = LΩ − ΩL + G for N×N matrices L, Ω, G.
pub fn lax_ldot(
    l: &DMatrix<f64>,
    omega: &DMatrix<f64>,
    g: &DMatrix<f64>,
) -> Result<DMatrix<f64>, ReferenceError> {
    let chi = chi_for_matrix(l)?;
    for m in [omega, g] {
        check_len("matrix rows", chi.n(), m.nrows())?;
        check_len("matrix columns", chi.n(), m.ncols())?;
    }
    Ok(l * omega - omega * l + g)
}

/// The padded model and χ for the Cayley form, after checking `q` (and `omega`) lengths.
fn setup<'a, Mdl: LagrangianModel + ?Sized>(
    model: &'a Mdl,
    q: &[f64],
    omega: Option<&[f64]>,
) -> Result<(Padded<'a, Mdl>, Chi), ReferenceError> {
    let pm = Padded::new(model)?;
    check_len("Cayley q (padded to N(N-1)/2)", pm.dof(), q.len())?;
    if let Some(w) = omega {
        check_len("omega", pm.dof(), w.len())?;
    }
    let chi = Chi::new(pm.n())?;
    Ok((pm, chi))
}

/// T1(q, ω) = T(q, A(q) ω) (Eq. 22) over any num-dual scalar.
fn t1_generic<Mdl: LagrangianModel + ?Sized, D: DualNum<f64> + Copy>(
    pm: &Padded<'_, Mdl>,
    chi: &Chi,
    q: &[D],
    omega: &[D],
) -> Result<D, ReferenceError> {
    let a = a_matrix_generic(chi, q)?;
    let qdot = a * DVector::from_column_slice(omega);
    kinetic_energy_generic(pm, q, qdot.as_slice())
}

/// p = ∂T1/∂ω = Aᵀ (J A ω + K) (Eq. 24) over any num-dual scalar.
fn momentum_generic<Mdl: LagrangianModel + ?Sized, D: DualNum<f64> + Copy>(
    pm: &Padded<'_, Mdl>,
    chi: &Chi,
    q: &[D],
    omega: &[D],
) -> Result<DVector<D>, ReferenceError> {
    let a = a_matrix_generic(chi, q)?;
    let (j, k, _) = energy_terms(pm, q)?;
    let w = DVector::from_column_slice(omega);
    Ok(a.transpose() * (j * (&a * w) + k))
}

/// T1(q, ω) = T(q, A(q) ω), the kinetic energy in Cayley variables (Eq. 22).
pub fn t1<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    omega: &[f64],
) -> Result<f64, ReferenceError> {
    let (pm, chi) = setup(model, q, Some(omega))?;
    t1_generic(&pm, &chi, q, omega)
}

/// The Jacobi integral in Cayley variables, ωᵀp − T1 = ½ ωᵀAᵀJAω − T0: the energy that is
/// conserved when the generalized forces vanish.
pub fn jacobi_integral_omega<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    omega: &[f64],
) -> Result<f64, ReferenceError> {
    Ok(momentum(model, q, omega)?.dot(&DVector::from_column_slice(omega)) - t1(model, q, omega)?)
}

/// p = ∂T1/∂ω = Aᵀ (J A ω + K), Eq. (24).
pub fn momentum<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let (pm, chi) = setup(model, q, Some(omega))?;
    momentum_generic(&pm, &chi, q, omega)
}

/// ∂T1/∂q_r at **fixed ω** (Eq. 23), r = 0..M, one `Dual64` evaluation per coordinate.
pub fn dt1_dq<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let (pm, chi) = setup(model, q, Some(omega))?;
    dt1_dq_in(&pm, &chi, q, omega)
}

/// [`dt1_dq`] for a checked padded model.
fn dt1_dq_in<Mdl: LagrangianModel + ?Sized>(
    pm: &Padded<'_, Mdl>,
    chi: &Chi,
    q: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let wd: Vec<Dual64> = omega.iter().map(|&v| Dual64::from(v)).collect();
    let mut g = DVector::zeros(q.len());
    for r in 0..q.len() {
        let qd = seeded(q, |s| if s == r { 1.0 } else { 0.0 });
        g[r] = t1_generic(pm, chi, &qd, &wd)?.eps;
    }
    Ok(g)
}

/// g = Aᵀ (f + ∂T1/∂q) (Eq. 12, ∂T1/∂q at fixed ω), with f evaluated at q̇ = A ω.
pub fn generalized_force<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    t: f64,
    q: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let (pm, chi) = setup(model, q, Some(omega))?;
    let a = a_matrix_generic(&chi, q)?;
    let qdot = &a * DVector::from_column_slice(omega);
    let f = checked_forces(&pm, t, q, qdot.as_slice())?;
    Ok(a.transpose() * (f + dt1_dq(model, q, omega)?))
}

/// The Cayley-form mass matrix AᵀJA (the coefficient of ω̇ in ṗ).
pub fn cayley_mass_matrix<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
) -> Result<DMatrix<f64>, ReferenceError> {
    let (pm, chi) = setup(model, q, None)?;
    let a = a_matrix_generic(&chi, q)?;
    let (j, _, _) = energy_terms(&pm, q)?;
    Ok(a.transpose() * j * a)
}

/// The part of ṗ not involving ω̇ (Eq. 25 without A_lk J_lm A_mi ω̇_i):
/// (∂p/∂q)|_ω q̇ = Ȧᵀ(JAω + K) + Aᵀ(J̇Aω + JȦω + K̇) with q̇ = Aω, by one `Dual64` evaluation of
/// p seeded with q̇.
pub fn momentum_rate_q<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let (pm, chi) = setup(model, q, Some(omega))?;
    let qdot = a_matrix_generic(&chi, q)? * DVector::from_column_slice(omega);
    momentum_rate_q_in(&pm, &chi, q, qdot.as_slice(), omega)
}

/// [`momentum_rate_q`] for a checked padded model, given q̇ = Aω.
fn momentum_rate_q_in<Mdl: LagrangianModel + ?Sized>(
    pm: &Padded<'_, Mdl>,
    chi: &Chi,
    q: &[f64],
    qdot: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let qd = seeded(q, |s| qdot[s]);
    let wd: Vec<Dual64> = omega.iter().map(|&v| Dual64::from(v)).collect();
    Ok(momentum_generic(pm, chi, &qd, &wd)?.map(|x| x.eps))
}

/// ω̇ from (AᵀJA) ω̇ = g − gyroscopic(ω, p) − (∂p/∂q)|_ω A ω, solved by Cholesky
/// ([`ReferenceError::NotPositiveDefinite`] if AᵀJA is not positive definite).
///
/// Equal to combining [`generalized_force`], [`momentum`], [`gyroscopic`],
/// [`momentum_rate_q`] and [`cayley_mass_matrix`], but evaluates A, J and K at q only once.
pub fn omega_dot<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    t: f64,
    q: &[f64],
    omega: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let (pm, chi) = setup(model, q, Some(omega))?;
    let a = a_matrix_generic(&chi, q)?;
    let (j, k, _) = energy_terms(&pm, q)?;
    let w = DVector::from_column_slice(omega);
    let qdot = &a * &w;
    // Eq. (24): p = Aᵀ (J q̇ + K)
    let p = a.transpose() * (&j * &qdot + k);
    // Eq. (12): g = Aᵀ (f + ∂T1/∂q|_ω)
    let f = checked_forces(&pm, t, q, qdot.as_slice())?;
    let g = a.transpose() * (f + dt1_dq_in(&pm, &chi, q, omega)?);
    let rhs = g
        - gyroscopic(omega, p.as_slice())?
        - momentum_rate_q_in(&pm, &chi, q, qdot.as_slice(), omega)?;
    cholesky_solve(&(a.transpose() * j * a), &rhs)
}

/// The Cayley-form right-hand side: (q̇, ω̇) = (A ω, [`omega_dot`]). A non-finite state or
/// result is a [`ReferenceError::NonFinite`].
pub fn cayley_rhs<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    t: f64,
    q: &[f64],
    omega: &[f64],
) -> Result<(DVector<f64>, DVector<f64>), ReferenceError> {
    let (_, chi) = setup(model, q, Some(omega))?;
    check_finite("Cayley state", q)?;
    check_finite("Cayley state", omega)?;
    let qdot = a_matrix_generic(&chi, q)? * DVector::from_column_slice(omega);
    let wdot = omega_dot(model, t, q, omega)?;
    check_finite("Cayley right-hand side", qdot.as_slice())?;
    check_finite("Cayley right-hand side", wdot.as_slice())?;
    Ok((qdot, wdot))
}

/// Converts a Lagrange state (q, q̇) of the model's M coordinates into the Cayley state
/// (q padded to N(N−1)/2, ω = A(q)⁻¹ q̇ by Eq. 7).
pub fn cayley_state<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    qdot: &[f64],
) -> Result<(DVector<f64>, DVector<f64>), ReferenceError> {
    let pm = Padded::new(model)?;
    let (qc, qdc) = (pm.pad(q)?, pm.pad(qdot)?);
    let omega = super::kinematics::omega_from_qdot(qc.as_slice(), qdc.as_slice())?;
    Ok((qc, omega))
}

/// Converts a Cayley state (padded q, ω) back to the Lagrange state (q, q̇ = A ω) of the model's
/// M coordinates (dropping the fictitious ones).
pub fn lagrange_state<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    omega: &[f64],
) -> Result<(DVector<f64>, DVector<f64>), ReferenceError> {
    let (_, chi) = setup(model, q, Some(omega))?;
    let m = model.dof();
    let qdot = a_matrix_generic(&chi, q)? * DVector::from_column_slice(omega);
    Ok((
        DVector::from_column_slice(&q[..m]),
        DVector::from_column_slice(&qdot.as_slice()[..m]),
    ))
}

/// The Cayley form (Table 2) of a model as a first-order [`OdeSystem`] with state
/// y = [q; ω] of length `D` = 2·N(N−1)/2 (= 2M without padding). With declared [`Charts`]
/// ([`CayleyRhs::with_charts`]) its [state map](OdeSystem::map_state) keeps them bounded.
#[derive(Debug, Clone)]
pub struct CayleyRhs<Mdl, const D: usize> {
    model: Mdl,
    charts: Charts,
}

impl<Mdl: LagrangianModel, const D: usize> CayleyRhs<Mdl, D> {
    /// Wraps `model`; fails unless the model's dimensions are consistent and `D` = 2·N(N−1)/2.
    pub fn new(model: Mdl) -> Result<Self, ReferenceError> {
        let mc = Padded::new(&model)?.dof();
        check_len("Cayley state length 2N(N-1)/2", 2 * mc, D)?;
        Ok(Self {
            model,
            charts: Charts::default(),
        })
    }

    /// The same right-hand side with a state map that wraps the coordinates `angles` into
    /// (−π, π] and switches each block of `mrp_blocks` with |s| > 1 to its shadow set (0-based
    /// coordinate indices, as a generated type's `ANGLES` and `MRP_BLOCKS`), keeping the
    /// physical velocity ([`Charts::map_cayley`]); fails on an index not below M or a coordinate
    /// declared twice.
    pub fn with_charts(
        mut self,
        angles: &[usize],
        mrp_blocks: &[[usize; 3]],
    ) -> Result<Self, ReferenceError> {
        self.charts = Charts::new(D / 2, angles, mrp_blocks)?;
        Ok(self)
    }

    /// The same right-hand side with the declared angles among `cyclic` (a generated type's
    /// `CYCLIC`) kept within ±[`crate::maps::TURNS_LIMIT`] by whole turns instead of wrapped, as
    /// the generated `map_state` does ([`Charts::with_cyclic`]); call after
    /// [`Self::with_charts`].
    pub fn with_cyclic(mut self, cyclic: &[usize]) -> Self {
        self.charts = self.charts.with_cyclic(cyclic);
        self
    }

    /// The wrapped model.
    pub fn model(&self) -> &Mdl {
        &self.model
    }
}

impl<Mdl: LagrangianModel, const D: usize> OdeSystem<D> for CayleyRhs<Mdl, D> {
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        let m = D / 2;
        let (q, omega) = y.split_at(m);
        let (qdot, wdot) = cayley_rhs(&self.model, t, q, omega)?;
        dydt[..m].copy_from_slice(qdot.as_slice());
        dydt[m..].copy_from_slice(wdot.as_slice());
        Ok(())
    }

    /// The declared charts' map ([`Charts::map_cayley`]); a state whose kinematics fail is left
    /// as it is (the next right-hand side reports it).
    fn map_state(&self, _t: f64, y: &mut [f64; D]) -> bool {
        self.charts.map_cayley(y).unwrap_or(false)
    }
}
