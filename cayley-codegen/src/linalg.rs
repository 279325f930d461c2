//! Small dense symbolic matrices (row-major) on top of [`expr`](crate::expr).
//!
//! Every operation takes the [`Graph`] explicitly. Sizes are checked: a mismatch is a programming
//! error of the generator (not user input) and panics with a message naming the operation.
//!
//! Solves and inverses use Gauss–Jordan elimination **without pivoting** (the pivot order cannot
//! depend on run-time values in straight-line code). That is exact and numerically sound for the
//! matrices the Cayley kinematics need: `I + Q` with `Q` skew-symmetric, and `I + C` with `C` a
//! Cayley rotation, both have a positive definite symmetric part, so every leading principal minor is
//! positive and no pivot vanishes. For symmetric positive definite matrices use
//! [`Matrix::cholesky_solve`]. Callers with other matrices must know that their leading principal
//! minors do not vanish.

use crate::expr::{Graph, Id, SymbolKind};

/// A dense `rows × cols` matrix of expressions (a vector is `n × 1`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<Id>,
}

impl Matrix {
    /// From a row-major vector of entries.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<Id>) -> Self {
        assert_eq!(data.len(), rows * cols, "Matrix::from_vec: wrong length");
        Matrix { rows, cols, data }
    }

    /// From a function of `(row, col)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> Id) -> Self {
        let mut data = Vec::with_capacity(rows * cols);
        for i in 0..rows {
            for j in 0..cols {
                data.push(f(i, j));
            }
        }
        Matrix { rows, cols, data }
    }

    /// A column vector.
    pub fn column(v: Vec<Id>) -> Self {
        let n = v.len();
        Matrix::from_vec(n, 1, v)
    }

    /// A column vector of symbols `name[0..n]` of the given kind.
    pub fn symbols(g: &mut Graph, kind: SymbolKind, name: &str, n: usize) -> Self {
        Matrix::column((0..n).map(|i| g.sym(kind, name, i as u32)).collect())
    }

    /// A `rows × cols` matrix of symbols `name[i·cols + j]` of the given kind.
    pub fn symbol_matrix(
        g: &mut Graph,
        kind: SymbolKind,
        name: &str,
        rows: usize,
        cols: usize,
    ) -> Self {
        Matrix::from_fn(rows, cols, |i, j| g.sym(kind, name, (i * cols + j) as u32))
    }

    /// The zero matrix.
    pub fn zeros(g: &mut Graph, rows: usize, cols: usize) -> Self {
        let z = g.zero();
        Matrix::from_vec(rows, cols, vec![z; rows * cols])
    }

    /// The identity.
    pub fn identity(g: &mut Graph, n: usize) -> Self {
        let (z, o) = (g.zero(), g.one());
        Matrix::from_fn(n, n, |i, j| if i == j { o } else { z })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Entries, row-major.
    pub fn data(&self) -> &[Id] {
        &self.data
    }

    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> Id {
        assert!(i < self.rows && j < self.cols, "Matrix::get out of range");
        self.data[i * self.cols + j]
    }

    /// Sets entry `(i, j)`.
    pub fn set(&mut self, i: usize, j: usize, v: Id) {
        assert!(i < self.rows && j < self.cols, "Matrix::set out of range");
        self.data[i * self.cols + j] = v;
    }

    /// Entry `i` of a vector (row-major position `i`).
    pub fn at(&self, i: usize) -> Id {
        self.data[i]
    }

    /// The transpose.
    pub fn transpose(&self) -> Self {
        Matrix::from_fn(self.cols, self.rows, |i, j| self.get(j, i))
    }

    fn same_shape(&self, o: &Matrix, op: &str) {
        assert!(
            self.rows == o.rows && self.cols == o.cols,
            "Matrix::{op}: shape {}x{} vs {}x{}",
            self.rows,
            self.cols,
            o.rows,
            o.cols
        );
    }

    /// Applies `f` entrywise.
    pub fn map(&self, g: &mut Graph, mut f: impl FnMut(&mut Graph, Id) -> Id) -> Self {
        Matrix::from_vec(
            self.rows,
            self.cols,
            self.data.iter().map(|&x| f(g, x)).collect(),
        )
    }

    /// `self + o`.
    pub fn add(&self, g: &mut Graph, o: &Matrix) -> Self {
        self.same_shape(o, "add");
        let d = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(&a, &b)| g.add(a, b))
            .collect();
        Matrix::from_vec(self.rows, self.cols, d)
    }

    /// `self − o`.
    pub fn sub(&self, g: &mut Graph, o: &Matrix) -> Self {
        self.same_shape(o, "sub");
        let d = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(&a, &b)| g.sub(a, b))
            .collect();
        Matrix::from_vec(self.rows, self.cols, d)
    }

    /// `−self`.
    pub fn neg(&self, g: &mut Graph) -> Self {
        self.map(g, |g, x| g.neg(x))
    }

    /// `s·self` for a scalar expression `s`.
    pub fn scale(&self, g: &mut Graph, s: Id) -> Self {
        self.map(g, |g, x| g.mul(s, x))
    }

    /// `k·self` for a number `k`.
    pub fn scale_num(&self, g: &mut Graph, k: f64) -> Self {
        self.map(g, |g, x| g.scale(k, x))
    }

    /// The matrix product.
    pub fn matmul(&self, g: &mut Graph, o: &Matrix) -> Self {
        assert_eq!(self.cols, o.rows, "Matrix::matmul: inner dimensions");
        let mut data = Vec::with_capacity(self.rows * o.cols);
        let mut terms = Vec::with_capacity(self.cols);
        for i in 0..self.rows {
            for j in 0..o.cols {
                terms.clear();
                for k in 0..self.cols {
                    let (a, b) = (self.get(i, k), o.get(k, j));
                    if !g.is_zero(a) && !g.is_zero(b) {
                        terms.push(g.mul(a, b));
                    }
                }
                data.push(g.sum(&terms));
            }
        }
        Matrix::from_vec(self.rows, o.cols, data)
    }

    /// `self · v` for a column vector.
    pub fn mul_vec(&self, g: &mut Graph, v: &Matrix) -> Self {
        self.matmul(g, v)
    }

    /// The dot product of two vectors of the same length (any orientation).
    pub fn dot(&self, g: &mut Graph, o: &Matrix) -> Id {
        assert_eq!(self.data.len(), o.data.len(), "Matrix::dot: lengths");
        let terms: Vec<Id> = self
            .data
            .iter()
            .zip(&o.data)
            .map(|(&a, &b)| g.mul(a, b))
            .collect();
        g.sum(&terms)
    }

    /// The cross product of two 3-vectors.
    pub fn cross(&self, g: &mut Graph, o: &Matrix) -> Self {
        assert!(
            self.data.len() == 3 && o.data.len() == 3,
            "Matrix::cross: 3-vectors"
        );
        let (a, b) = (&self.data, &o.data);
        let mut c = |i: usize, j: usize| {
            let x = g.mul(a[i], b[j]);
            let y = g.mul(a[j], b[i]);
            g.sub(x, y)
        };
        let v = vec![c(1, 2), c(2, 0), c(0, 1)];
        Matrix::column(v)
    }

    /// The cross-product matrix `[a×]` of a 3-vector.
    pub fn skew3(&self, g: &mut Graph) -> Self {
        assert_eq!(self.data.len(), 3, "Matrix::skew3: 3-vector");
        let z = g.zero();
        let a = &self.data;
        let (n0, n1, n2) = (g.neg(a[0]), g.neg(a[1]), g.neg(a[2]));
        Matrix::from_vec(3, 3, vec![z, n2, a[1], a[2], z, n0, n1, a[0], z])
    }

    /// The outer product `self · oᵀ` of two vectors.
    pub fn outer(&self, g: &mut Graph, o: &Matrix) -> Self {
        let (n, m) = (self.data.len(), o.data.len());
        let mut d = Vec::with_capacity(n * m);
        for i in 0..n {
            for j in 0..m {
                d.push(g.mul(self.data[i], o.data[j]));
            }
        }
        Matrix::from_vec(n, m, d)
    }

    /// Assembles a block matrix; the blocks of a block row must have equal row counts and the block
    /// columns equal column counts.
    pub fn block(blocks: &[&[&Matrix]]) -> Self {
        let rows: usize = blocks.iter().map(|r| r[0].rows).sum();
        let cols: usize = blocks[0].iter().map(|b| b.cols).sum();
        let mut data = Vec::with_capacity(rows * cols);
        for brow in blocks {
            let h = brow[0].rows;
            assert_eq!(
                brow.iter().map(|b| b.cols).sum::<usize>(),
                cols,
                "Matrix::block: column counts"
            );
            for i in 0..h {
                for b in brow.iter() {
                    assert_eq!(b.rows, h, "Matrix::block: row counts");
                    data.extend_from_slice(&b.data[i * b.cols..(i + 1) * b.cols]);
                }
            }
        }
        Matrix::from_vec(rows, cols, data)
    }

    /// Stacks matrices vertically.
    pub fn concat(parts: &[&Matrix]) -> Self {
        let cols = parts[0].cols;
        let mut data = Vec::new();
        for p in parts {
            assert_eq!(p.cols, cols, "Matrix::concat: column counts");
            data.extend_from_slice(&p.data);
        }
        Matrix::from_vec(data.len() / cols.max(1), cols, data)
    }

    /// The `rows × cols` submatrix starting at `(r0, c0)`.
    pub fn submatrix(&self, r0: usize, c0: usize, rows: usize, cols: usize) -> Self {
        assert!(
            r0 + rows <= self.rows && c0 + cols <= self.cols,
            "Matrix::submatrix out of range"
        );
        Matrix::from_fn(rows, cols, |i, j| self.get(r0 + i, c0 + j))
    }

    /// Entries `start..start+len` of a vector.
    pub fn slice(&self, start: usize, len: usize) -> Self {
        Matrix::column(self.data[start..start + len].to_vec())
    }

    /// The Euclidean (Frobenius) norm.
    pub fn norm(&self, g: &mut Graph) -> Id {
        let s = self.norm_squared(g);
        g.sqrt(s)
    }

    /// The sum of the squares of the entries.
    pub fn norm_squared(&self, g: &mut Graph) -> Id {
        let t: Vec<Id> = self.data.iter().map(|&x| g.powi(x, 2)).collect();
        g.sum(&t)
    }

    /// Solves `self · X = b` by Gauss–Jordan elimination without pivoting (see the module docs).
    pub fn solve(&self, g: &mut Graph, b: &Matrix) -> Self {
        assert_eq!(self.rows, self.cols, "Matrix::solve: square matrix");
        assert_eq!(self.rows, b.rows, "Matrix::solve: right-hand side rows");
        let n = self.rows;
        let mut a = self.clone();
        let mut x = b.clone();
        for k in 0..n {
            let inv = g.recip(a.get(k, k));
            for j in k + 1..n {
                let v = g.mul(a.get(k, j), inv);
                a.set(k, j, v);
            }
            for j in 0..x.cols {
                let v = g.mul(x.get(k, j), inv);
                x.set(k, j, v);
            }
            for i in 0..n {
                if i == k {
                    continue;
                }
                let l = a.get(i, k);
                if g.is_zero(l) {
                    continue;
                }
                for j in k + 1..n {
                    let t = g.mul(l, a.get(k, j));
                    let v = g.sub(a.get(i, j), t);
                    a.set(i, j, v);
                }
                for j in 0..x.cols {
                    let t = g.mul(l, x.get(k, j));
                    let v = g.sub(x.get(i, j), t);
                    x.set(i, j, v);
                }
                let z = g.zero();
                a.set(i, k, z);
            }
        }
        x
    }

    /// The inverse by Gauss–Jordan elimination without pivoting (see the module docs).
    pub fn inverse(&self, g: &mut Graph) -> Self {
        let i = Matrix::identity(g, self.rows);
        self.solve(g, &i)
    }

    /// Solves `self · X = b` for a symmetric positive definite `self` by Cholesky factorization
    /// `LLᵀ` (only the lower triangle of `self` is read).
    pub fn cholesky_solve(&self, g: &mut Graph, b: &Matrix) -> Self {
        assert_eq!(
            self.rows, self.cols,
            "Matrix::cholesky_solve: square matrix"
        );
        let n = self.rows;
        let mut l = Matrix::zeros(g, n, n);
        let mut inv_diag = Vec::with_capacity(n);
        for j in 0..n {
            let mut terms = vec![(self.get(j, j), 1.0)];
            for k in 0..j {
                let s = g.powi(l.get(j, k), 2);
                terms.push((s, -1.0));
            }
            let d = g.linear_combination(0.0, &terms);
            let ljj = g.sqrt(d);
            l.set(j, j, ljj);
            let inv = g.recip(ljj);
            inv_diag.push(inv);
            for i in j + 1..n {
                let mut terms = vec![(self.get(i, j), 1.0)];
                for k in 0..j {
                    let p = g.mul(l.get(i, k), l.get(j, k));
                    terms.push((p, -1.0));
                }
                let s = g.linear_combination(0.0, &terms);
                let v = g.mul(s, inv);
                l.set(i, j, v);
            }
        }
        // Forward substitution L y = b, then back substitution Lᵀ x = y.
        let mut y = b.clone();
        for c in 0..b.cols {
            for (i, &inv) in inv_diag.iter().enumerate() {
                let mut terms = vec![(y.get(i, c), 1.0)];
                for k in 0..i {
                    let p = g.mul(l.get(i, k), y.get(k, c));
                    terms.push((p, -1.0));
                }
                let s = g.linear_combination(0.0, &terms);
                let v = g.mul(s, inv);
                y.set(i, c, v);
            }
            for i in (0..n).rev() {
                let mut terms = vec![(y.get(i, c), 1.0)];
                for k in i + 1..n {
                    let p = g.mul(l.get(k, i), y.get(k, c));
                    terms.push((p, -1.0));
                }
                let s = g.linear_combination(0.0, &terms);
                let v = g.mul(s, inv_diag[i]);
                y.set(i, c, v);
            }
        }
        y
    }

    /// The Jacobian `∂self_i/∂vars_j` of a vector (`len × vars.len()`).
    pub fn jacobian(&self, g: &mut Graph, vars: &[Id]) -> Self {
        let n = self.data.len();
        let mut d = Vec::with_capacity(n * vars.len());
        for i in 0..n {
            for &v in vars {
                d.push(g.diff(self.data[i], v));
            }
        }
        Matrix::from_vec(n, vars.len(), d)
    }

    /// Entrywise derivative with respect to `x`.
    pub fn diff(&self, g: &mut Graph, x: Id) -> Self {
        self.map(g, |g, e| g.diff(e, x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_2x2_times_matrix_is_identity() {
        let mut g = Graph::new();
        let a = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "a", 2, 2);
        let inv = a.inverse(&mut g);
        let p = a.matmul(&mut g, &inv);
        let env = |s: &crate::expr::Symbol| [3.0, 1.0, -2.0, 5.0][s.index as usize];
        for i in 0..2 {
            for j in 0..2 {
                let v = g.eval(p.get(i, j), &env);
                assert!((v - if i == j { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn cross_matches_skew() {
        let mut g = Graph::new();
        let a = Matrix::symbols(&mut g, SymbolKind::Aux, "a", 3);
        let b = Matrix::symbols(&mut g, SymbolKind::Aux, "b", 3);
        let c1 = a.cross(&mut g, &b);
        let c2 = a.skew3(&mut g).matmul(&mut g, &b);
        assert_eq!(c1, c2);
    }
}
