//! The unrolled LDLᵀ solve of a symmetric positive definite system on the expression DAG.
//!
//! `H = L D Lᵀ` with `L` unit lower triangular and `D = diag(d₀, …, d_{n−1})`, computed without
//! square roots and without pivoting (an SPD matrix needs none). Only the lower triangle of `H` is
//! read. Structural zeros are pruned for free: the DAG folds `0·x` and `x + 0`, so an entry of `L`
//! whose column of `H` below the diagonal is zero (a block-diagonal `J`, say) stays the constant
//! 0 and every product with it disappears from the program.
//!
//! The pivots `dₖ` are returned as expressions. The generated code checks them, in order, after the
//! straight-line program: the first pivot that is not `> 0` (or is not finite) is reported as
//! `RhsError::NotPositiveDefinite { pivot, value }` and nothing is written to the output. A failed
//! pivot can only make later values `inf`/NaN, never a panic (floating-point division does not
//! trap), and those values are discarded.

use crate::expr::{Graph, Id};
use crate::linalg::Matrix;

/// A symbolic LDLᵀ solve: the pivots `dₖ` and the solution `x` of `H x = b`.
pub(crate) struct Ldlt {
    /// The pivots d₀ … d_{n−1} (the diagonal of D).
    pub(crate) pivots: Vec<Id>,
    /// The solution, `n × 1`.
    pub(crate) solution: Matrix,
}

/// Solves `h · x = b` for a symmetric `h` (lower triangle read) by an unrolled LDLᵀ factorization.
pub(crate) fn ldlt_solve(g: &mut Graph, h: &Matrix, b: &Matrix) -> Ldlt {
    let n = h.rows();
    // w[i][j] = L_ij·d_j (i > j), l[i][j] = L_ij.
    let zero = g.zero();
    let mut w = vec![vec![zero; n]; n];
    let mut l = vec![vec![zero; n]; n];
    let mut pivots = Vec::with_capacity(n);
    let mut inv_pivots = Vec::with_capacity(n);
    for j in 0..n {
        let mut terms = vec![(h.get(j, j), 1.0)];
        for k in 0..j {
            if !g.is_zero(l[j][k]) {
                terms.push((g.mul(w[j][k], l[j][k]), -1.0));
            }
        }
        let d = g.linear_combination(0.0, &terms);
        let inv = g.recip(d);
        pivots.push(d);
        inv_pivots.push(inv);
        for i in j + 1..n {
            let mut terms = vec![(h.get(i, j), 1.0)];
            for k in 0..j {
                if !g.is_zero(w[i][k]) && !g.is_zero(l[j][k]) {
                    terms.push((g.mul(w[i][k], l[j][k]), -1.0));
                }
            }
            let wij = g.linear_combination(0.0, &terms);
            w[i][j] = wij;
            l[i][j] = if g.is_zero(wij) {
                zero
            } else {
                g.mul(wij, inv)
            };
        }
    }
    // L z = b, then y = D⁻¹ z, then Lᵀ x = y.
    let mut z = Vec::with_capacity(n);
    for (i, li) in l.iter().enumerate() {
        let mut terms = vec![(b.at(i), 1.0)];
        for (k, &zk) in z.iter().enumerate() {
            if !g.is_zero(li[k]) && !g.is_zero(zk) {
                terms.push((g.mul(li[k], zk), -1.0));
            }
        }
        z.push(g.linear_combination(0.0, &terms));
    }
    let mut x = vec![zero; n];
    for i in (0..n).rev() {
        let yi = g.mul(z[i], inv_pivots[i]);
        let mut terms = vec![(yi, 1.0)];
        for k in i + 1..n {
            if !g.is_zero(l[k][i]) && !g.is_zero(x[k]) {
                terms.push((g.mul(l[k][i], x[k]), -1.0));
            }
        }
        x[i] = g.linear_combination(0.0, &terms);
    }
    Ldlt {
        pivots,
        solution: Matrix::column(x),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::SymbolKind;

    #[test]
    fn solves_a_dense_spd_system() {
        let mut g = Graph::new();
        let h = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "h", 3, 3);
        let b = Matrix::symbols(&mut g, SymbolKind::Aux, "b", 3);
        let s = ldlt_solve(&mut g, &h, &b);
        // H = [[4, 2, 1], [2, 5, 3], [1, 3, 6]], b = [1, 2, 3].
        let hv = [4.0, 2.0, 1.0, 2.0, 5.0, 3.0, 1.0, 3.0, 6.0];
        let bv = [1.0, 2.0, 3.0];
        let env = |sy: &crate::expr::Symbol| {
            if sy.name == "h" {
                hv[sy.index as usize]
            } else {
                bv[sy.index as usize]
            }
        };
        let x: Vec<f64> = (0..3).map(|i| g.eval(s.solution.at(i), &env)).collect();
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| hv[3 * i + j] * x[j]).sum();
            assert!((r - bv[i]).abs() < 1e-14, "row {i}: {r}");
        }
        // d₀ = 4, d₁ = 5 − 2²/4 = 4, d₂ = det H/(d₀d₁) = 67/16.
        let d: Vec<f64> = s.pivots.iter().map(|&p| g.eval(p, &env)).collect();
        assert_eq!(d[0], 4.0);
        assert_eq!(d[1], 4.0);
        assert!((d[2] - 67.0 / 16.0).abs() < 1e-14);
    }

    #[test]
    fn block_diagonal_structure_is_pruned() {
        let mut g = Graph::new();
        let a = g.sym(SymbolKind::Aux, "a", 0);
        let c = g.sym(SymbolKind::Aux, "c", 0);
        let z = g.zero();
        let h = Matrix::from_vec(2, 2, vec![a, z, z, c]);
        let b = Matrix::symbols(&mut g, SymbolKind::Aux, "b", 2);
        let s = ldlt_solve(&mut g, &h, &b);
        let b0 = b.at(0);
        assert_eq!(s.pivots, vec![a, c]);
        assert_eq!(s.solution.at(0), g.div(b0, a));
    }
}
