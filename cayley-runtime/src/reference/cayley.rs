//! The Cayley transform between extended Rodrigues parameters q (generating vector of the skew
//! matrix Q) and rotation matrices C ∈ SO(N): forward Eq. (4), inverse Eq. (5).
//!
//! Both are computed by solving linear systems (LU), never by forming an explicit inverse:
//! C = (I + Q)⁻¹(I − Q) solves (I + Q) C = I − Q, and Q = (I + C)⁻¹(I − C) solves (I + C) Q = I − C.
//! I + Q is invertible for every skew Q (its eigenvalues are 1 + iλ), so the forward map is total;
//! the inverse fails exactly for rotations with a principal angle of ±π.

use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;

use super::chi::{chi_for_matrix, chi_for_vector, Chi};
use super::error::ReferenceError;
use super::linalg;

/// Eq. (4): C = (I − Q)(I + Q)⁻¹ = (I + Q)⁻¹(I − Q) for q of length M = N(N−1)/2.
pub fn cayley(q: &[f64]) -> Result<DMatrix<f64>, ReferenceError> {
    let chi = chi_for_vector(q)?;
    let qm = chi.skew(q)?;
    let id = DMatrix::<f64>::identity(chi.n(), chi.n());
    (&id + &qm)
        .lu()
        .solve(&(&id - &qm))
        .ok_or(ReferenceError::Singular("Cayley transform I + Q"))
}

/// Eq. (5): q = vec(Q) with Q = (I + C)⁻¹(I − C), for an N×N rotation matrix C. (For a C that is
/// not orthogonal, the generating vector of the skew part of that Q is returned.) Fails with
/// [`ReferenceError::Singular`] when I + C is singular (a principal rotation of ±π).
pub fn cayley_inverse(c: &DMatrix<f64>) -> Result<DVector<f64>, ReferenceError> {
    let chi = chi_for_matrix(c)?;
    let id = DMatrix::<f64>::identity(chi.n(), chi.n());
    let qm = (&id + c)
        .lu()
        .solve(&(&id - c))
        .ok_or(ReferenceError::Singular("inverse Cayley transform I + C"))?;
    if qm.iter().all(|v| v.is_finite()) {
        chi.vec(&qm)
    } else {
        Err(ReferenceError::Singular("inverse Cayley transform I + C"))
    }
}

/// Eq. (4) over any num-dual scalar (e.g. to get Ċ = (∂C/∂q) q̇ exactly with `Dual64`).
pub fn cayley_generic<D: DualNum<f64> + Copy>(
    chi: &Chi,
    q: &[D],
) -> Result<DMatrix<D>, ReferenceError> {
    let qm = chi.skew(q)?;
    let id = DMatrix::<D>::identity(chi.n(), chi.n());
    linalg::solve(&(&id + &qm), &(&id - &qm))
}
