//! The numerical relative tensor χ^j_ik (Eq. 3), the skew/vec maps between a generating vector
//! and its skew-symmetric matrix (Eqs. 1–2), and the size relations M = N(N−1)/2.
//!
//! # Index mapping
//! The paper's indices are 1-based: j = 1..M, i, k = 1..N. This API is 0-based everywhere except in
//! [`chi_one_based`], which is Eq. (3) verbatim. The 0-based χ value `Chi::get(j, i, k)` equals the
//! paper's χ^(j+1)_(i+1)(k+1).
//!
//! # Convention (CONVENTIONS.md)
//! For i ≠ k let x = max(i, k), y = min(i, k), z = y²/2 + (1/2 − N)y − x + N²/2 + N/2 + 1 (all
//! 1-based); then χ^j_ik = (−1)^(i+k) sgn(k − i) for j = z and 0 otherwise. The pairs i < k are
//! mapped one-to-one onto j = 1..M, reproducing the layout of Eq. (2). Skew matrix of a vector:
//! U_ik = χ^j_ik u_j; vector of a skew matrix: u_j = ½ χ^j_ik U_ik (summation over repeated
//! indices).

use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;

use super::error::ReferenceError;

/// M = N(N−1)/2, the number of degrees of freedom of a rotation in N dimensions (0 for N < 2).
pub fn dof(n: usize) -> usize {
    n * n.saturating_sub(1) / 2
}

/// The smallest N ≥ 2 with N(N−1)/2 ≥ `m`: the dimension of the rigid body whose rotation can
/// carry an `m`-DOF system (padding with fictitious coordinates when N(N−1)/2 > m).
pub fn n_for_dof(m: usize) -> usize {
    let mut n = 2;
    while dof(n) < m {
        n += 1;
    }
    n
}

/// The N ≥ 2 with N(N−1)/2 = `m` exactly, if there is one.
pub fn exact_n(m: usize) -> Option<usize> {
    let n = n_for_dof(m);
    (dof(n) == m).then_some(n)
}

/// Eq. (3) verbatim, with the paper's **1-based** indices: χ^j_ik for dimension `n`
/// (j = 1..M, i, k = 1..N). Out-of-range indices give 0.
pub fn chi_one_based(n: usize, j: usize, i: usize, k: usize) -> i8 {
    let m = dof(n);
    if i == k || i == 0 || k == 0 || i > n || k > n || j == 0 || j > m {
        return 0;
    }
    let (x, y) = (i.max(k) as i64, i.min(k) as i64);
    let nn = n as i64;
    // z = y²/2 + (1/2 − N) y − x + N²/2 + N/2 + 1, written over integers (y² + y and N² + N are
    // even).
    let z = (y * y + y + nn * nn + nn) / 2 - nn * y - x + 1;
    if z != j as i64 {
        return 0;
    }
    let parity = if (i + k).is_multiple_of(2) { 1 } else { -1 };
    let sgn = if k > i { 1 } else { -1 };
    parity * sgn
}

/// One nonzero element of χ, 0-based: `chi[j][i][k] = value` (±1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiEntry {
    /// Upper index j (0-based, 0..M).
    pub j: usize,
    /// First lower index i (0-based, 0..N).
    pub i: usize,
    /// Second lower index k (0-based, 0..N).
    pub k: usize,
    /// The value χ^j_ik = ±1.
    pub value: f64,
}

/// The χ tensor of one dimension N as a lookup table (0-based indices, see the module docs).
///
/// Each j has exactly two nonzeros χ^j_ik = −χ^j_ki = ±1 (at the pair i < k of Eq. (2)), so the
/// table stores, for each ordered pair (i, k), i ≠ k, the index j and the sign.
#[derive(Debug, Clone, PartialEq)]
pub struct Chi {
    n: usize,
    /// `pairs[j] = (i, k, χ^j_ik)` with i < k.
    pairs: Vec<(usize, usize, f64)>,
    /// `table[i * n + k] = Some((j, χ^j_ik))` for i ≠ k.
    table: Vec<Option<(usize, f64)>>,
}

impl Chi {
    /// Builds χ for dimension `n` ≥ 2 from Eq. (3).
    pub fn new(n: usize) -> Result<Self, ReferenceError> {
        if n < 2 {
            return Err(ReferenceError::DimensionTooSmall(n));
        }
        let m = dof(n);
        let mut pairs = vec![(0, 0, 0.0); m];
        let mut table = vec![None; n * n];
        for i in 0..n {
            for k in 0..n {
                if i == k {
                    continue;
                }
                // The j of Eq. (3) for this pair (exactly one, as the tests check).
                let hit = (0..m)
                    .map(|j| (j, chi_one_based(n, j + 1, i + 1, k + 1)))
                    .find(|&(_, v)| v != 0);
                if let Some((j, v)) = hit {
                    table[i * n + k] = Some((j, f64::from(v)));
                    if i < k {
                        pairs[j] = (i, k, f64::from(v));
                    }
                }
            }
        }
        Ok(Self { n, pairs, table })
    }

    /// χ for the N with N(N−1)/2 = `m` (error if `m` is not such a number).
    pub fn for_dof(m: usize) -> Result<Self, ReferenceError> {
        Self::new(exact_n(m).ok_or(ReferenceError::NotTriangular(m))?)
    }

    /// The dimension N.
    pub fn n(&self) -> usize {
        self.n
    }

    /// M = N(N−1)/2.
    pub fn dof(&self) -> usize {
        self.pairs.len()
    }

    /// χ^j_ik (0-based indices); 0 for out-of-range indices.
    pub fn get(&self, j: usize, i: usize, k: usize) -> f64 {
        match self.entry(i, k) {
            Some((jj, v)) if jj == j => v,
            _ => 0.0,
        }
    }

    /// For i ≠ k, the unique j with χ^j_ik ≠ 0 and the value χ^j_ik (0-based indices).
    pub fn entry(&self, i: usize, k: usize) -> Option<(usize, f64)> {
        if i >= self.n || k >= self.n {
            return None;
        }
        self.table[i * self.n + k]
    }

    /// The pair (i, k), i < k, at which component j sits, and χ^j_ik (±1). `None` if j ≥ M.
    pub fn pair(&self, j: usize) -> Option<(usize, usize, f64)> {
        self.pairs.get(j).copied()
    }

    /// All 2M nonzero elements χ^j_ik (both orders of i, k), ordered by i, then k.
    pub fn nonzeros(&self) -> impl Iterator<Item = ChiEntry> + '_ {
        let n = self.n;
        self.table.iter().enumerate().filter_map(move |(idx, e)| {
            e.map(|(j, value)| ChiEntry {
                j,
                i: idx / n,
                k: idx % n,
                value,
            })
        })
    }

    /// Eq. (1): the skew matrix U_ik = χ^j_ik u_j of a generating vector `u` of length M.
    pub fn skew<D: DualNum<f64> + Copy>(&self, u: &[D]) -> Result<DMatrix<D>, ReferenceError> {
        check_len("generating vector", self.dof(), u.len())?;
        let mut s = DMatrix::from_element(self.n, self.n, D::from(0.0));
        for e in self.nonzeros() {
            s[(e.i, e.k)] += u[e.j] * e.value;
        }
        Ok(s)
    }

    /// The generating vector u_j = ½ χ^j_ik U_ik of an N×N matrix (for a non-skew matrix, that of
    /// its skew part).
    pub fn vec<D: DualNum<f64> + Copy>(
        &self,
        u: &DMatrix<D>,
    ) -> Result<DVector<D>, ReferenceError> {
        if u.nrows() != self.n || u.ncols() != self.n {
            return Err(ReferenceError::DimensionMismatch {
                what: "skew matrix size N",
                expected: self.n,
                got: if u.nrows() != self.n {
                    u.nrows()
                } else {
                    u.ncols()
                },
            });
        }
        let mut v = DVector::from_element(self.dof(), D::from(0.0));
        for e in self.nonzeros() {
            v[e.j] += u[(e.i, e.k)] * (0.5 * e.value);
        }
        Ok(v)
    }
}

/// Errors unless `got == expected`.
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    got: usize,
) -> Result<(), ReferenceError> {
    if expected == got {
        Ok(())
    } else {
        Err(ReferenceError::DimensionMismatch {
            what,
            expected,
            got,
        })
    }
}

/// χ for the N with N(N−1)/2 = `u.len()`.
pub(crate) fn chi_for_vector<T>(u: &[T]) -> Result<Chi, ReferenceError> {
    Chi::for_dof(u.len())
}

/// χ for a square N×N matrix.
pub(crate) fn chi_for_matrix<T: nalgebra::Scalar>(u: &DMatrix<T>) -> Result<Chi, ReferenceError> {
    if u.nrows() != u.ncols() {
        return Err(ReferenceError::NotSquare {
            rows: u.nrows(),
            cols: u.ncols(),
        });
    }
    Chi::new(u.nrows())
}

/// Eq. (1): the skew matrix of a generating vector of length M = N(N−1)/2.
pub fn skew(u: &[f64]) -> Result<DMatrix<f64>, ReferenceError> {
    chi_for_vector(u)?.skew(u)
}

/// The generating vector of an N×N skew matrix, u_j = ½ χ^j_ik U_ik (Table 1).
pub fn vec(u: &DMatrix<f64>) -> Result<DVector<f64>, ReferenceError> {
    chi_for_matrix(u)?.vec(u)
}
