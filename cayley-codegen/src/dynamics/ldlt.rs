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
//! **The last block by its adjugate.** When the last (up to three) unknowns of the order form a
//! structurally dense block of the Schur complement S that is coupled to unknowns eliminated
//! before it (the wheels' B'ᵀ(J' − j_a I)B'), that block is not factored further: its inverse is
//! adj(S)/det(S) in closed form ([`Matrix::adjugate_inverse`], S symmetric from its lower
//! triangle, and [`Matrix::leading_minors`] for the pivots). It depends on the matrix only, so it
//! is computed alongside the right-hand side b, and b then enters through one matrix–vector
//! product instead of the sequential forward and back substitutions through S (each step waits
//! for the previous one's multiply–add; the adjugate has one division instead of three in a
//! chain). This shortens the critical path of the generated RHS, which an integrator's
//! dependent stages wait on, for about 15 more flops. Its pivots are the ratios of leading principal minors, dₖ = Δₖ₊₁/Δₖ
//! (Δ₁ = S₀₀, Δ₂ = S₀₀S₁₁ − S₁₀², Δ₃ = det S), the same numbers LDLᵀ would give.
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
/// unknown with the fewest structurally non-zero couplings to the remaining ones (on ties the one
/// with the simplest diagonal entry, then the first), the fill of each elimination added. A coupled block whose other diagonal block is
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
    // Ties go to the unknown with the simplest diagonal entry (fewest DAG nodes): a diagonal block
    // of parameters (the wheels' j_a I) before an equally coupled block of configuration-dependent
    // entries, then to the first index.
    let size: Vec<usize> = (0..n).map(|i| g.reachable(&[h.get(i, i)]).len()).collect();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for _ in 0..n {
        let degree = |i: usize| (0..n).filter(|&j| !done[j] && adj[i][j]).count();
        let next = (0..n)
            .filter(|&i| !done[i])
            .min_by_key(|&i| (degree(i), size[i], i))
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
    // The Schur complement entry (i, j), i ≥ j ≥ k, after eliminating the first k unknowns.
    let schur = |g: &mut Graph, w: &[Vec<Id>], l: &[Vec<Id>], i: usize, j: usize, k: usize| {
        let mut terms = vec![(h.get(i, j), 1.0)];
        for m in 0..k {
            if !g.is_zero(w[i][m]) && !g.is_zero(l[j][m]) {
                terms.push((g.mul(w[i][m], l[j][m]), -1.0));
            }
        }
        g.linear_combination(0.0, &terms)
    };
    let mut k = 0;
    let mut last_block = None;
    while k < n {
        // Only a true Schur complement (coupled to unknowns already eliminated) goes by its
        // adjugate: measured on the paper's models, the wheel satellite's RHS gets 6 % faster
        // (its solve is on the critical path), while for the spacecraft's attitude block, a
        // diagonal block of J itself, the adjugate's extra operations cost more than the
        // shorter chain saves (8 % slower).
        if n - k == n.min(3) && (k..n).any(|i| (0..k).any(|m| !g.is_zero(l[i][m]))) {
            let s: Vec<Vec<Id>> = (k..n)
                .map(|i| (k..=i).map(|j| schur(g, &w, &l, i, j, k)).collect())
                .collect();
            if s.iter().flatten().all(|&e| !g.is_zero(e)) {
                last_block = Some(s);
                break;
            }
        }
        let j = k;
        let d = schur(g, &w, &l, j, j, j);
        let inv = g.recip(d);
        pivots.push(d);
        inv_pivots.push(inv);
        for i in j + 1..n {
            let wij = schur(g, &w, &l, i, j, j);
            w[i][j] = wij;
            l[i][j] = if g.is_zero(wij) {
                zero
            } else {
                g.mul(wij, inv)
            };
        }
        k += 1;
    }
    // L z = b for the factored unknowns; the reduced right-hand side of the last block.
    let mut z = Vec::with_capacity(n);
    for (i, li) in l.iter().enumerate() {
        let mut terms = vec![(b.at(i), 1.0)];
        for (m, &zm) in z.iter().enumerate().take(k) {
            if !g.is_zero(li[m]) && !g.is_zero(zm) {
                terms.push((g.mul(li[m], zm), -1.0));
            }
        }
        z.push(g.linear_combination(0.0, &terms));
    }
    let mut x = vec![zero; n];
    if let Some(s) = last_block {
        let block = Matrix::from_fn(n - k, n - k, |i, j| s[i.max(j)][i.min(j)]);
        let (inv, minors) = (block.adjugate_inverse(g), block.leading_minors(g));
        // dₚ = Δₚ₊₁/Δₚ (d₀ = Δ₁): the pivots LDLᵀ would give, for the checks only.
        for p in 0..minors.len() {
            pivots.push(if p == 0 {
                minors[0]
            } else {
                g.div(minors[p], minors[p - 1])
            });
        }
        for r in 0..n - k {
            let mut terms = Vec::with_capacity(n - k);
            for c in 0..n - k {
                let e = inv.get(r.max(c), r.min(c));
                terms.push((g.mul(e, z[k + c]), 1.0));
            }
            x[k + r] = g.linear_combination(0.0, &terms);
        }
    }
    // y = D⁻¹ z, then Lᵀ x = y for the factored unknowns.
    for i in (0..k).rev() {
        let yi = g.mul(z[i], inv_pivots[i]);
        let mut terms = vec![(yi, 1.0)];
        for m in i + 1..n {
            if !g.is_zero(l[m][i]) && !g.is_zero(x[m]) {
                terms.push((g.mul(l[m][i], x[m]), -1.0));
            }
        }
        x[i] = g.linear_combination(0.0, &terms);
    }
    let mut solution = vec![zero; n];
    for (p, &i) in order.iter().enumerate() {
        solution[i] = x[p];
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

    /// A dense 5×5 SPD system: two unknowns by LDLᵀ, the last three by the adjugate. The solution
    /// has a small residual and the pivots equal a plain numerical LDLᵀ's.
    #[test]
    fn factored_unknowns_and_the_adjugate_block_together() {
        let mut g = Graph::new();
        let h = Matrix::symbol_matrix(&mut g, SymbolKind::Aux, "h", 5, 5);
        let b = Matrix::symbols(&mut g, SymbolKind::Aux, "b", 5);
        // H = G Gᵀ + I with a fixed G (lower triangle read), b = [1, −2, 3, −4, 5].
        let gm = [
            [1.0, 0.3, -0.2, 0.5, 0.1],
            [0.4, 1.2, 0.7, -0.3, 0.2],
            [-0.6, 0.1, 0.9, 0.4, -0.5],
            [0.2, -0.8, 0.3, 1.1, 0.6],
            [0.5, 0.2, -0.4, 0.3, 0.8],
        ];
        let mut hv = [[0.0; 5]; 5];
        for i in 0..5 {
            for j in 0..5 {
                hv[i][j] = (0..5).map(|k| gm[i][k] * gm[j][k]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let bv = [1.0, -2.0, 3.0, -4.0, 5.0];
        let env = |sy: &crate::expr::Symbol| {
            let i = sy.index as usize;
            if sy.name == "h" {
                hv[i / 5][i % 5]
            } else {
                bv[i]
            }
        };
        let s = ldlt_solve(&mut g, &h, &b);
        let x: Vec<f64> = (0..5).map(|i| g.eval(s.solution.at(i), &env)).collect();
        for i in 0..5 {
            let r: f64 = (0..5).map(|j| hv[i][j] * x[j]).sum();
            assert!((r - bv[i]).abs() < 1e-13, "row {i}: {r} vs {}", bv[i]);
        }
        // Plain LDLᵀ, numerically.
        let mut a = hv;
        let mut d = [0.0; 5];
        for j in 0..5 {
            d[j] = a[j][j];
            let l: Vec<f64> = (0..5).map(|i| a[i][j] / d[j]).collect();
            for i in j + 1..5 {
                for k in j + 1..=i {
                    a[i][k] -= l[i] * d[j] * l[k];
                }
            }
        }
        let p: Vec<f64> = s.pivots.iter().map(|&e| g.eval(e, &env)).collect();
        for j in 0..5 {
            assert!(
                (p[j] - d[j]).abs() < 1e-13 * d[j],
                "pivot {j}: {} vs {}",
                p[j],
                d[j]
            );
        }
        // The last block went by its adjugate: the solution divides by the two factored pivots
        // and by det S once, not by five pivots.
        let divisions = crate::program::Program::build(&g, s.solution.data())
            .op_counts()
            .div;
        assert_eq!(divisions, 3);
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
