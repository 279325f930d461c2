//! Cayley kinematics: the matrix A(q) of q̇ = A(q) ω (Eq. 9), computed two ways — the literal χ
//! contraction of Eq. (10) and column by column from the matrix relation Eq. (8) — its inverse map
//! ω(q, q̇) (Eq. 7), and its derivatives ∂A/∂q_r and Ȧ by forward-mode automatic differentiation.
//!
//! Convention (CONVENTIONS.md): Eqs. (7), (8), (10) agree with each other and correspond to
//! Ω = −Ċ Cᵀ (not Ω = C⁻¹Ċ as Eq. (6) prints). Ω = skew(ω), Q = skew(q).

use nalgebra::{DMatrix, DVector};
use num_dual::{Dual64, DualNum};

use super::chi::{check_len, chi_for_vector, Chi};
use super::error::ReferenceError;

/// Eq. (10), the literal χ contraction (0-based indices, summation over repeated indices):
/// A_im = ½ (δ_im − χ^i_vp χ^m_vl Q_lp − ½ χ^i_vp χ^m_kl Q_vk Q_lp), over any num-dual scalar.
pub fn a_matrix_generic<D: DualNum<f64> + Copy>(
    chi: &Chi,
    q: &[D],
) -> Result<DMatrix<D>, ReferenceError> {
    let qm = chi.skew(q)?;
    let m = chi.dof();
    let mut a = DMatrix::from_element(m, m, D::from(0.0));
    for i in 0..m {
        a[(i, i)] = D::from(0.5);
    }
    // χ^i_vp is nonzero only at its two entries (v, p); likewise χ^m_vl and χ^m_kl.
    for e1 in chi.nonzeros() {
        let (i, v, p) = (e1.j, e1.i, e1.k);
        for e2 in chi.nonzeros() {
            let mm = e2.j;
            let s = 0.5 * e1.value * e2.value;
            // − ½ χ^i_vp χ^m_vl Q_lp (e2 = χ^m_vl: first lower index must be v).
            if e2.i == v {
                let l = e2.k;
                a[(i, mm)] -= qm[(l, p)] * s;
            }
            // − ¼ χ^i_vp χ^m_kl Q_vk Q_lp (e2 = χ^m_kl).
            let (k, l) = (e2.i, e2.k);
            a[(i, mm)] -= qm[(v, k)] * qm[(l, p)] * (0.5 * s);
        }
    }
    Ok(a)
}

/// A(q) from the matrix relation Eq. (8), Q̇ = ½ (I + Q) Ω (I − Q): column m of A is
/// vec(½ (I + Q) skew(e_m) (I − Q)), over any num-dual scalar.
pub fn a_matrix_eq8_generic<D: DualNum<f64> + Copy>(
    chi: &Chi,
    q: &[D],
) -> Result<DMatrix<D>, ReferenceError> {
    let qm = chi.skew(q)?;
    let (n, m) = (chi.n(), chi.dof());
    let id = DMatrix::<D>::identity(n, n);
    let (ip, im) = (&id + &qm, &id - &qm);
    let mut a = DMatrix::from_element(m, m, D::from(0.0));
    for col in 0..m {
        let mut e = vec![D::from(0.0); m];
        e[col] = D::from(1.0);
        let qdot = (&ip * chi.skew(&e)? * &im) * D::from(0.5);
        a.set_column(col, &chi.vec(&qdot)?);
    }
    Ok(a)
}

/// A(q) of q̇ = A ω by the literal χ contraction of Eq. (10); q has length M = N(N−1)/2.
pub fn a_matrix(q: &[f64]) -> Result<DMatrix<f64>, ReferenceError> {
    a_matrix_generic(&chi_for_vector(q)?, q)
}

/// A(q) of q̇ = A ω from the matrix relation Eq. (8), column by column.
pub fn a_matrix_eq8(q: &[f64]) -> Result<DMatrix<f64>, ReferenceError> {
    a_matrix_eq8_generic(&chi_for_vector(q)?, q)
}

/// Eq. (9): q̇ = A(q) ω.
pub fn qdot_from_omega(q: &[f64], omega: &[f64]) -> Result<DVector<f64>, ReferenceError> {
    check_len("omega", q.len(), omega.len())?;
    Ok(a_matrix(q)? * DVector::from_column_slice(omega))
}

/// Eq. (7): ω = vec(Ω) with Ω = 2 (I + Q)⁻¹ Q̇ (I − Q)⁻¹, by two solves with one LU of I + Q
/// (using (I − Q)ᵀ = I + Q: X (I − Q)⁻¹ = ((I + Q)⁻¹ Xᵀ)ᵀ). This is the inverse of A(q).
pub fn omega_from_qdot(q: &[f64], qdot: &[f64]) -> Result<DVector<f64>, ReferenceError> {
    let chi = chi_for_vector(q)?;
    check_len("qdot", q.len(), qdot.len())?;
    let (qm, qdm) = (chi.skew(q)?, chi.skew(qdot)?);
    let n = chi.n();
    let lu = (DMatrix::<f64>::identity(n, n) + qm).lu();
    let singular = ReferenceError::Singular("Cayley kinematics I + Q");
    let x = lu.solve(&qdm).ok_or(singular.clone())?;
    let y = lu.solve(&x.transpose()).ok_or(singular)?.transpose();
    chi.vec(&(y * 2.0))
}

/// ∂A/∂q_r for r = 0..M (element r of the result is the M×M matrix ∂A/∂q_r), by forward-mode
/// automatic differentiation of Eq. (10) with `Dual64`.
pub fn da_dq(q: &[f64]) -> Result<Vec<DMatrix<f64>>, ReferenceError> {
    let chi = chi_for_vector(q)?;
    (0..q.len())
        .map(|r| {
            let qd: Vec<Dual64> = q
                .iter()
                .enumerate()
                .map(|(s, &v)| Dual64::new(v, if s == r { 1.0 } else { 0.0 }))
                .collect();
            Ok(a_matrix_generic(&chi, &qd)?.map(|x| x.eps))
        })
        .collect()
}

/// Eq. (26): Ȧ = (∂A/∂q_s) q̇_s, the derivative of A along q̇, by one forward-mode (`Dual64`)
/// evaluation of Eq. (10) seeded with q̇.
pub fn a_dot(q: &[f64], qdot: &[f64]) -> Result<DMatrix<f64>, ReferenceError> {
    let chi = chi_for_vector(q)?;
    check_len("qdot", q.len(), qdot.len())?;
    let qd: Vec<Dual64> = q
        .iter()
        .zip(qdot)
        .map(|(&v, &d)| Dual64::new(v, d))
        .collect();
    Ok(a_matrix_generic(&chi, &qd)?.map(|x| x.eps))
}
