//! Small dense symbolic matrices (row-major) on top of [`expr`](crate::expr).
//!
//! Every operation takes the [`Graph`] explicitly. Sizes are checked: a mismatch is a programming
//! error of the generator (not user input) and panics with a message naming the operation.
//!
//! Solves use Gauss–Jordan elimination **without pivoting** (the pivot order cannot depend on
//! run-time values in straight-line code). That is exact and numerically sound for the matrices
//! the Cayley kinematics need: `I + Q` with `Q` skew-symmetric, and `I + C` with `C` a Cayley
//! rotation, both have a positive definite symmetric part, so every leading principal minor is
//! positive and no pivot vanishes. For symmetric positive definite matrices use
//! [`Matrix::cholesky_solve`]. Callers with other matrices must know that their leading principal
//! minors do not vanish.
//!
//! The determinant, the adjugate and the leading principal minors of matrices up to 3 × 3 are
//! closed forms ([`Matrix::det`], [`Matrix::adjugate`], [`Matrix::leading_minors`],
//! [`Matrix::adjugate_inverse`] = adj/det), which need no pivots at all. They serve the model
//! language's `det` and `inv` and the last block of the generated LDLᵀ solve (`dynamics::ldlt`),
//! one implementation for both; [`Matrix::inverse`] (Gauss–Jordan, any size) serves the
//! kinematics.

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

    /// The inverse of a square matrix up to 3 × 3 in closed form, adj(self)/det(self): exact for
    /// every regular matrix (no pivots), one division. (Where Gauss–Jordan needs no pivoting it
    /// is the more accurate of the two: the closed form of `(I + C)⁻¹` loses a digit more at
    /// |q| ~ 10³, so the kinematics keep [`Matrix::inverse`].)
    ///
    /// The entries of the lower triangle are created before those of the upper one, so the
    /// inverse of a symmetric matrix is built from its lower triangle (the upper entries are the
    /// same DAG nodes).
    pub fn adjugate_inverse(&self, g: &mut Graph) -> Self {
        assert!(
            self.rows == self.cols && (1..=3).contains(&self.rows),
            "Matrix::adjugate_inverse: square matrix up to 3x3"
        );
        let e = |i: usize, j: usize| self.get(i, j);
        match self.rows {
            1 => Matrix::from_vec(1, 1, vec![g.recip(e(0, 0))]),
            2 => {
                let d = self.det(g);
                let r = g.recip(d);
                let i00 = g.mul(e(1, 1), r);
                let i11 = g.mul(e(0, 0), r);
                let x = g.mul(e(1, 0), r);
                let i10 = g.neg(x);
                let y = g.mul(e(0, 1), r);
                let i01 = g.neg(y);
                Matrix::from_vec(2, 2, vec![i00, i01, i10, i11])
            }
            _ => {
                // Cofactors column by column (the first column is the determinant's).
                let z = g.zero();
                let mut c = [[z; 3]; 3];
                for j in 0..3 {
                    for (i, row) in c.iter_mut().enumerate() {
                        row[j] = self.cofactor3(g, i, j);
                    }
                }
                let d = self.det(g);
                let r = g.recip(d);
                let mut inv = Matrix::zeros(g, 3, 3);
                // inv(i, j) = adj(i, j)/det = C(j, i)/det; lower triangle first.
                let lower = (0..3).flat_map(|i| (0..=i).map(move |j| (i, j)));
                let upper = (0..3).flat_map(|i| (i + 1..3).map(move |j| (i, j)));
                for (i, j) in lower.chain(upper) {
                    let v = g.mul(c[j][i], r);
                    inv.set(i, j, v);
                }
                inv
            }
        }
    }

    /// The cofactor C(i, j) = (−1)^(i+j) M(i, j) of a 3 × 3 matrix, from the cyclic form
    /// m(i₁, j₁)·m(i₂, j₂) − m(i₁, j₂)·m(i₂, j₁) with i₁ = i + 1, i₂ = i + 2 (mod 3), likewise j
    /// (the sign is built in).
    fn cofactor3(&self, g: &mut Graph, i: usize, j: usize) -> Id {
        let (i1, i2, j1, j2) = ((i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3);
        let p = g.mul(self.get(i1, j1), self.get(i2, j2));
        let q = g.mul(self.get(i1, j2), self.get(i2, j1));
        g.sub(p, q)
    }

    /// The determinant of a square matrix up to 3 × 3, in closed form (3 × 3: expansion along the
    /// first column, with the adjugate's cofactors). Larger sizes are a programming error.
    pub fn det(&self, g: &mut Graph) -> Id {
        assert!(
            self.rows == self.cols && (1..=3).contains(&self.rows),
            "Matrix::det: square matrix up to 3x3"
        );
        let e = |i: usize, j: usize| self.get(i, j);
        match self.rows {
            1 => e(0, 0),
            2 => {
                let p = g.mul(e(0, 0), e(1, 1));
                let q = g.mul(e(0, 1), e(1, 0));
                g.sub(p, q)
            }
            _ => {
                let c: Vec<Id> = (0..3).map(|i| self.cofactor3(g, i, 0)).collect();
                let t: Vec<Id> = (0..3).map(|i| g.mul(e(i, 0), c[i])).collect();
                g.sum(&t)
            }
        }
    }

    /// The adjugate (transposed cofactor matrix) of a square matrix up to 3 × 3:
    /// `self · adj(self) = det(self) · I`.
    pub fn adjugate(&self, g: &mut Graph) -> Self {
        assert!(
            self.rows == self.cols && (1..=3).contains(&self.rows),
            "Matrix::adjugate: square matrix up to 3x3"
        );
        let e = |i: usize, j: usize| self.get(i, j);
        match self.rows {
            1 => Matrix::from_vec(1, 1, vec![g.one()]),
            2 => {
                let (b, c) = (g.neg(e(0, 1)), g.neg(e(1, 0)));
                Matrix::from_vec(2, 2, vec![e(1, 1), b, c, e(0, 0)])
            }
            _ => Matrix::from_fn(3, 3, |i, j| self.cofactor3(g, j, i)),
        }
    }

    /// The leading principal minors Δ₁, …, Δₙ of a square matrix up to 3 × 3 (Δₙ = det): the
    /// pivots of an LDLᵀ factorization are their ratios dₖ = Δₖ₊₁/Δₖ.
    pub fn leading_minors(&self, g: &mut Graph) -> Vec<Id> {
        (1..=self.rows)
            .map(|k| self.submatrix(0, 0, k, k).det(g))
            .collect()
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
    use crate::expr::Symbol;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random values for the symbols `a[0..n²]` and `b[0..n²]` (entries in [−1, 1], `shift`
    /// added on the diagonal).
    fn values(rng: &mut ChaCha8Rng, n: usize, shift: f64) -> (Vec<f64>, Vec<f64>) {
        let mut v = || -> Vec<f64> {
            (0..n * n)
                .map(|k| rng.gen_range(-1.0..1.0) + if k % (n + 1) == 0 { shift } else { 0.0 })
                .collect()
        };
        (v(), v())
    }

    /// The entries of `m` evaluated with `a`, `b` as the values of the symbols `a`, `b`.
    fn eval(g: &Graph, m: &Matrix, a: &[f64], b: &[f64]) -> Vec<f64> {
        let env = |s: &Symbol| match s.name.as_str() {
            "a" => a[s.index as usize],
            _ => b[s.index as usize],
        };
        m.data().iter().map(|&x| g.eval(x, &env)).collect()
    }

    /// The Leibniz formula Σ_σ sgn(σ) Π_i x(i, σ(i)) of a row-major n × n matrix (n ≤ 3),
    /// independent of the cofactors under test.
    fn leibniz(x: &[f64], n: usize) -> f64 {
        let perms: &[(&[usize], f64)] = match n {
            1 => &[(&[0], 1.0)],
            2 => &[(&[0, 1], 1.0), (&[1, 0], -1.0)],
            _ => &[
                (&[0, 1, 2], 1.0),
                (&[1, 2, 0], 1.0),
                (&[2, 0, 1], 1.0),
                (&[0, 2, 1], -1.0),
                (&[2, 1, 0], -1.0),
                (&[1, 0, 2], -1.0),
            ],
        };
        perms
            .iter()
            .map(|(p, s)| s * (0..n).map(|i| x[i * n + p[i]]).product::<f64>())
            .sum()
    }

    /// The numeric product of two row-major n × n matrices.
    fn product(x: &[f64], y: &[f64], n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] = (0..n).map(|k| x[i * n + k] * y[k * n + j]).sum();
            }
        }
        out
    }

    fn assert_close(x: f64, want: f64, tol: f64, what: &str) {
        assert!(
            (x - want).abs() <= tol * (1.0 + want.abs()),
            "{what}: {x} vs {want}"
        );
    }

    #[test]
    fn inverse_times_matrix_is_identity_at_random_points_closed_form_and_gauss_jordan() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in 1..=5 {
            let mut g = Graph::new();
            let a = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "a", n, n);
            let inv = if n <= 3 {
                a.adjugate_inverse(&mut g)
            } else {
                a.inverse(&mut g)
            };
            for _ in 0..20 {
                // Closed form: any regular matrix; Gauss–Jordan (n > 3): diagonally dominant.
                let (av, _) = values(&mut rng, n, if n > 3 { 4.0 } else { 0.0 });
                let iv = eval(&g, &inv, &av, &[]);
                let p = product(&av, &iv, n);
                let cond = iv.iter().map(|x| x.abs()).fold(1.0, f64::max);
                for i in 0..n {
                    for j in 0..n {
                        let want = if i == j { 1.0 } else { 0.0 };
                        assert_close(p[i * n + j], want, 1e-13 * cond, "M·M⁻¹");
                    }
                }
            }
        }
    }

    #[test]
    fn det_is_the_leibniz_formula_and_multiplicative() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for n in 1..=3 {
            let mut g = Graph::new();
            let a = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "a", n, n);
            let b = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "b", n, n);
            let da = a.det(&mut g);
            let db = b.det(&mut g);
            let dab = a.matmul(&mut g, &b).det(&mut g);
            let d = Matrix::from_vec(1, 3, vec![da, db, dab]);
            for _ in 0..50 {
                let (av, bv) = values(&mut rng, n, 0.0);
                let v = eval(&g, &d, &av, &bv);
                assert_close(v[0], leibniz(&av, n), 1e-14, "det A");
                assert_close(v[1], leibniz(&bv, n), 1e-14, "det B");
                assert_close(v[2], v[0] * v[1], 1e-13, "det AB");
            }
        }
    }

    #[test]
    fn adjugate_times_matrix_is_det_times_identity() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for n in 1..=3 {
            let mut g = Graph::new();
            let a = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "a", n, n);
            let adj = a.adjugate(&mut g);
            for _ in 0..50 {
                let (av, _) = values(&mut rng, n, 0.0);
                let p = product(&av, &eval(&g, &adj, &av, &[]), n);
                let q = product(&eval(&g, &adj, &av, &[]), &av, n);
                let d = leibniz(&av, n);
                for i in 0..n {
                    for j in 0..n {
                        let want = if i == j { d } else { 0.0 };
                        assert_close(p[i * n + j], want, 1e-14, "M·adj M");
                        assert_close(q[i * n + j], want, 1e-14, "adj M·M");
                    }
                }
            }
        }
    }

    #[test]
    fn symmetric_inverse_is_built_from_the_lower_triangle_and_minors_are_leading_dets() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        for n in 1..=3 {
            let mut g = Graph::new();
            let a = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "a", n, n);
            let s = Matrix::from_fn(n, n, |i, j| a.get(i.max(j), i.min(j)));
            let inv = s.adjugate_inverse(&mut g);
            let minors = s.leading_minors(&mut g);
            assert_eq!(minors.len(), n);
            for i in 0..n {
                for j in 0..i {
                    assert_eq!(inv.get(i, j), inv.get(j, i), "the same node at ({i}, {j})");
                }
            }
            let m = Matrix::column(minors);
            for _ in 0..20 {
                let (av, _) = values(&mut rng, n, 0.0);
                let sv: Vec<f64> = (0..n * n)
                    .map(|k| av[(k / n).max(k % n) * n + (k / n).min(k % n)])
                    .collect();
                let v = eval(&g, &m, &av, &[]);
                for k in 1..=n {
                    let sub: Vec<f64> = (0..k * k).map(|x| sv[(x / k) * n + x % k]).collect();
                    assert_close(v[k - 1], leibniz(&sub, k), 1e-14, "leading minor");
                }
                let iv = eval(&g, &inv, &av, &[]);
                let p = product(&sv, &iv, n);
                let cond = iv.iter().map(|x| x.abs()).fold(1.0, f64::max);
                for i in 0..n {
                    for j in 0..n {
                        let want = if i == j { 1.0 } else { 0.0 };
                        assert_close(p[i * n + j], want, 1e-13 * cond, "S·S⁻¹");
                    }
                }
            }
        }
    }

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
