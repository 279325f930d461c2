//! Small dense linear algebra over any num-dual scalar, for the parts of the reference
//! implementation that must run on dual numbers (so that q-derivatives come from forward-mode
//! automatic differentiation), plus a Cholesky solve that reports the failing pivot.
//!
//! nalgebra's factorizations need a `ComplexField` scalar; the model trait only asks for
//! [`DualNum<f64>`], so a plain Gaussian elimination is provided here. On `f64`-only paths the
//! reference uses nalgebra's LU directly.

use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;

use super::error::ReferenceError;

/// Solves `a · x = b` for `x` (any number of right-hand-side columns) by Gaussian elimination with
/// partial pivoting on the real parts. Works on `f64` and on every num-dual type, so that the
/// derivative parts of `x` are the exact derivatives of the solution.
pub fn solve<D: DualNum<f64> + Copy>(
    a: &DMatrix<D>,
    b: &DMatrix<D>,
) -> Result<DMatrix<D>, ReferenceError> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(ReferenceError::NotSquare {
            rows: n,
            cols: a.ncols(),
        });
    }
    if b.nrows() != n {
        return Err(ReferenceError::DimensionMismatch {
            what: "right-hand side rows",
            expected: n,
            got: b.nrows(),
        });
    }
    let mut a = a.clone();
    let mut x = b.clone();
    let scale = a.iter().map(|v| v.re().abs()).fold(0.0, f64::max);
    for col in 0..n {
        let (piv, best) = (col..n)
            .map(|r| (r, a[(r, col)].re().abs()))
            .fold((col, -1.0), |acc, c| if c.1 > acc.1 { c } else { acc });
        let nonsingular = best > f64::EPSILON * scale * n as f64;
        if !nonsingular {
            return Err(ReferenceError::Singular("dual-number linear solve"));
        }
        a.swap_rows(col, piv);
        x.swap_rows(col, piv);
        let inv = a[(col, col)].recip();
        for r in col + 1..n {
            let f = a[(r, col)] * inv;
            for c in col..n {
                let t = a[(col, c)];
                a[(r, c)] -= f * t;
            }
            for c in 0..x.ncols() {
                let t = x[(col, c)];
                x[(r, c)] -= f * t;
            }
        }
    }
    for col in (0..n).rev() {
        let inv = a[(col, col)].recip();
        for c in 0..x.ncols() {
            let mut s = x[(col, c)];
            for k in col + 1..n {
                s -= a[(col, k)] * x[(k, c)];
            }
            x[(col, c)] = s * inv;
        }
    }
    Ok(x)
}

/// Solves the symmetric positive-definite system `a · x = b` by Cholesky factorization
/// a = LLᵀ. Returns [`ReferenceError::NotPositiveDefinite`] with the 0-based index and value of
/// the first pivot that is not positive and finite (nalgebra's `Cholesky` does not report it).
/// Only the lower triangle of `a` is read.
pub fn cholesky_solve(a: &DMatrix<f64>, b: &DVector<f64>) -> Result<DVector<f64>, ReferenceError> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(ReferenceError::NotSquare {
            rows: n,
            cols: a.ncols(),
        });
    }
    if b.len() != n {
        return Err(ReferenceError::DimensionMismatch {
            what: "right-hand side length",
            expected: n,
            got: b.len(),
        });
    }
    let mut l = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return Err(ReferenceError::NotPositiveDefinite { pivot: j, value: d });
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
    let mut y = b.clone();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[(i, k)] * y[k];
        }
        y[i] /= l[(i, i)];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[(k, i)] * y[k];
        }
        y[i] /= l[(i, i)];
    }
    if y.iter().all(|v| v.is_finite()) {
        Ok(y)
    } else {
        Err(ReferenceError::NonFinite("Cholesky solve"))
    }
}
