//! The typed error of the reference implementation ([`ReferenceError`]).

use thiserror::Error;

use crate::system::RhsError;

/// Why a reference computation could not be carried out. Returned instead of panicking or
/// producing NaN.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ReferenceError {
    /// The dimension N of the rotation must be at least 2 (M = N(N−1)/2 ≥ 1).
    #[error("the dimension N must be at least 2, got {0}")]
    DimensionTooSmall(usize),
    /// A vector's length is not M = N(N−1)/2 for any N ≥ 2.
    #[error(
        "a vector of length {0} is not the generating vector of a skew matrix (need N(N-1)/2)"
    )]
    NotTriangular(usize),
    /// A matrix that must be square is not.
    #[error("matrix is {rows}x{cols}, expected a square matrix")]
    NotSquare {
        /// Rows of the matrix.
        rows: usize,
        /// Columns of the matrix.
        cols: usize,
    },
    /// Two sizes that must agree do not.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// What was being checked.
        what: &'static str,
        /// The required length.
        expected: usize,
        /// The length found.
        got: usize,
    },
    /// A linear system is singular (to working precision).
    #[error("singular matrix in {0}")]
    Singular(&'static str),
    /// A mass matrix (J, or AᵀJA in the Cayley form) is not positive definite: pivot `pivot`
    /// (0-based) of its Cholesky factorization was `value` ≤ 0 or not finite.
    #[error("mass matrix is not positive definite: pivot {pivot} is {value:e}")]
    NotPositiveDefinite {
        /// 0-based index of the failing pivot.
        pivot: usize,
        /// The pivot's value.
        value: f64,
    },
    /// A model reports a Cayley dimension N too small for its number of degrees of freedom.
    #[error("model has {dof} degrees of freedom but N = {n} only holds N(N-1)/2 = {capacity}")]
    ModelDimension {
        /// The model's number of degrees of freedom M.
        dof: usize,
        /// The model's N.
        n: usize,
        /// N(N−1)/2.
        capacity: usize,
    },
    /// A computed quantity is not finite (NaN or infinite).
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
}

impl From<ReferenceError> for RhsError {
    /// A non-positive-definite mass matrix maps to [`RhsError::NotPositiveDefinite`]; every other
    /// failure (which cannot occur for a correctly sized state once a right-hand side has been
    /// constructed, except through a misbehaving model) maps to [`RhsError::Domain`].
    fn from(e: ReferenceError) -> Self {
        match e {
            ReferenceError::NotPositiveDefinite { pivot, value } => RhsError::NotPositiveDefinite {
                pivot,
                value,
                coordinate: None,
            },
            ReferenceError::Singular(_) => RhsError::Domain("singular matrix in the reference RHS"),
            ReferenceError::NonFinite(_) => {
                RhsError::Domain("non-finite value in the reference RHS")
            }
            _ => RhsError::Domain("model returned a vector or matrix of the wrong size"),
        }
    }
}

/// Errors with [`ReferenceError::NonFinite`] unless every value is finite.
pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), ReferenceError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ReferenceError::NonFinite(what))
    }
}
