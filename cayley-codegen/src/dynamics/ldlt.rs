//! The unrolled LDLᵀ solve of a symmetric positive definite system on the expression DAG.
//!
//! `H = L D Lᵀ` with `L` unit lower triangular and `D = diag(d₀, …, d_{n−1})`, computed without
//! square roots and without pivoting (an SPD matrix needs none). Only the lower triangle of `H` is
//! read. Structural zeros are pruned for free: the DAG folds `0·x` and `x + 0`, so an entry of `L`
//! whose column of `H` below the diagonal is zero (a block-diagonal `J`, say) stays the constant
//! 0 and every product with it disappears from the program.
//!
//! The unknowns can be eliminated in any order ([`ldlt_solve_in_order`]);
//! [`elimination_order`] picks a minimum-degree order of the structural sparsity, so that a
//! diagonal block is eliminated first and its coupling costs almost nothing.
//!
//! The pivots `dₖ` are returned as expressions, in elimination order. The generated code checks them, in order, after the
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
    let order: Vec<usize> = (0..n).collect();
    ldlt_solve_in_order(g, h, b, &order)
}

/// A minimum-degree elimination order of the symmetric `h` (lower triangle read): repeatedly the
/// unknown with the fewest structurally non-zero couplings to the remaining ones (the first on
/// ties), the fill of each elimination added. A coupled block whose other diagonal block is
/// diagonal (the wheel model: J = [[BᵀJ'B, j_a Bᵀ], [j_a B, j_a I]]) is then eliminated through
/// the diagonal block, which costs almost nothing; a structurally dense matrix keeps `0..n`.
pub(crate) fn elimination_order(g: &Graph, h: &Matrix) -> Vec<usize> {
    let n = h.rows();
    let mut adj = vec![vec![false; n]; n];
    for (i, j) in (0..n).flat_map(|i| (0..i).map(move |j| (i, j))) {
        if !g.is_zero(h.get(i, j)) {
            adj[i][j] = true;
            adj[j][i] = true;
        }
    }
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for _ in 0..n {
        let degree = |i: usize| (0..n).filter(|&j| !done[j] && adj[i][j]).count();
        let next = (0..n)
            .filter(|&i| !done[i])
            .min_by_key(|&i| (degree(i), i))
            .expect("an unknown left");
        done[next] = true;
        let nb: Vec<usize> = (0..n).filter(|&j| !done[j] && adj[next][j]).collect();
        for &a in &nb {
            for &b in &nb {
                if a != b {
                    adj[a][b] = true;
                }
            }
        }
        order.push(next);
    }
    order
}

/// [`ldlt_solve`] eliminating the unknowns in the order `order` (a permutation of `0..n`): the
/// factorization of `P H Pᵀ`; pivot `k` is the one of unknown `order[k]`, the solution is in the
/// original order.
pub(crate) fn ldlt_solve_in_order(
    g: &mut Graph,
    h0: &Matrix,
    b0: &Matrix,
    order: &[usize],
) -> Ldlt {
    let n = h0.rows();
    let mut hv = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            let (a, c) = (order[i], order[j]);
            // lower triangle of the permuted matrix = the lower triangle of h where possible
            let (r, k) = if a >= c { (a, c) } else { (c, a) };
            hv.push(h0.get(r, k));
        }
    }
    let h = &Matrix::from_vec(n, n, hv);
    let b = &Matrix::column(order.iter().map(|&i| b0.at(i)).collect());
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
    let mut solution = vec![zero; n];
    for (k, &i) in order.iter().enumerate() {
        solution[i] = x[k];
    }
    Ldlt {
        pivots,
        solution: Matrix::column(solution),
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
    fn any_elimination_order_solves_and_min_degree_takes_the_diagonal_block_first() {
        let mut g = Graph::new();
        let h = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "h", 3, 3);
        let b = Matrix::symbols(&mut g, SymbolKind::Aux, "b", 3);
        let hv = [4.0, 2.0, 1.0, 2.0, 5.0, 3.0, 1.0, 3.0, 6.0];
        let bv = [1.0, 2.0, 3.0];
        let env = |sy: &crate::expr::Symbol| {
            if sy.name == "h" {
                hv[sy.index as usize]
            } else {
                bv[sy.index as usize]
            }
        };
        for order in [[2, 0, 1], [1, 2, 0], [2, 1, 0]] {
            let s = ldlt_solve_in_order(&mut g, &h, &b, &order);
            let x: Vec<f64> = (0..3).map(|i| g.eval(s.solution.at(i), &env)).collect();
            for i in 0..3 {
                let r: f64 = (0..3).map(|j| hv[3 * i + j] * x[j]).sum();
                assert!((r - bv[i]).abs() < 1e-14, "order {order:?}, row {i}: {r}");
            }
            // The first pivot is the diagonal entry of the first unknown eliminated.
            assert_eq!(g.eval(s.pivots[0], &env), hv[4 * order[0]]);
        }
        // [[a, b, c], [b, d, 0], [c, 0, e]]: unknowns 1 and 2 are coupled only to 0, so 1 goes
        // first; then 0 and 2 have one coupling each and the first index wins.
        let z = g.zero();
        let e = |g: &mut Graph, i| g.sym(SymbolKind::Aux, "e", i);
        let (a, bb, c, d, ee) = (
            e(&mut g, 0),
            e(&mut g, 1),
            e(&mut g, 2),
            e(&mut g, 3),
            e(&mut g, 4),
        );
        let m = Matrix::from_vec(3, 3, vec![a, bb, c, bb, d, z, c, z, ee]);
        assert_eq!(elimination_order(&g, &m), vec![1, 0, 2]);
        let dense = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "f", 3, 3);
        assert_eq!(elimination_order(&g, &dense), vec![0, 1, 2]);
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
