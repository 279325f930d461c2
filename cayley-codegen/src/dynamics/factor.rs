//! Common-factor extraction: Σᵢ kᵢ·(f^e·xᵢ) → f^e·Σᵢ kᵢ·xᵢ, bottom-up over a whole DAG.
//!
//! The DAG's canonical products are flat (x·(y·z) is one three-factor product), so a factor that
//! every term of a sum carries — 1/(1 + s·s)² in each entry of an MRP matrix B', say, and then in
//! each term of J'B' and B'ᵀJ'B' — is otherwise multiplied again in every term. Pulling it out of
//! the sum makes it one multiplication per sum, and the smaller expression makes everything built
//! on it (derivatives included) smaller too. The rewrite is exact algebra; values change only by
//! rounding.

use std::collections::HashMap;

use crate::expr::{Graph, Id, Node};

/// The factors of a term: `Mul` factors, or the term itself to the power 1.
fn factors(g: &Graph, t: Id) -> Vec<(Id, i32)> {
    match g.node(t) {
        Node::Mul { factors } => factors.clone(),
        _ => vec![(t, 1)],
    }
}

/// Rewrites `roots` (and everything below them) with common factors pulled out of sums.
pub(crate) fn factor_sums(g: &mut Graph, roots: &[Id]) -> Vec<Id> {
    let order = g.reachable(roots);
    let mut new: HashMap<Id, Id> = HashMap::with_capacity(order.len());
    for id in order {
        let node = g.node(id).clone();
        let rebuilt = if node.children().iter().all(|c| new[c] == *c) {
            id
        } else {
            g.rebuild(&node, |c| new[&c])
        };
        let r = factor_one(g, rebuilt);
        new.insert(id, r);
    }
    roots.iter().map(|r| new[r]).collect()
}

/// Pulls the common factors out of one sum node (returns `id` when there are none).
fn factor_one(g: &mut Graph, id: Id) -> Id {
    let Node::Add { constant, terms } = g.node(id).clone() else {
        return id;
    };
    if constant.0 != 0.0 || terms.len() < 2 {
        return id;
    }
    let per_term: Vec<Vec<(Id, i32)>> = terms.iter().map(|&(t, _)| factors(g, t)).collect();
    // Bases present in every term with exponents of one sign; extract the smallest magnitude.
    let mut common: Vec<(Id, i32)> = Vec::new();
    for &(b, e0) in &per_term[0] {
        let mut e = e0;
        let mut ok = true;
        for f in &per_term[1..] {
            match f.iter().find(|&&(bb, _)| bb == b) {
                Some(&(_, ei)) if (ei > 0) == (e0 > 0) => {
                    e = if e0 > 0 { e.min(ei) } else { e.max(ei) };
                }
                _ => {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            common.push((b, e));
        }
    }
    if common.is_empty() {
        return id;
    }
    let reduced: Vec<(Id, f64)> = terms
        .iter()
        .zip(&per_term)
        .map(|(&(_, k), f)| {
            let fs: Vec<(Id, i32)> = f
                .iter()
                .map(|&(b, e)| match common.iter().find(|&&(cb, _)| cb == b) {
                    Some(&(_, ce)) => (b, e - ce),
                    None => (b, e),
                })
                .collect();
            (g.product_pow(&fs), k.0)
        })
        .collect();
    let inner = g.linear_combination(0.0, &reduced);
    let mut all = common;
    all.push((inner, 1));
    g.product_pow(&all)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::SymbolKind;
    use crate::program::Program;

    #[test]
    fn pulls_a_shared_factor_out_and_keeps_the_value() {
        let mut g = Graph::new();
        let x: Vec<Id> = (0..4).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        // d⁻²·(x0·x1) + 3·d⁻²·x2 − d⁻³·x3 with d = 1 + x0²
        let one = g.one();
        let x0s = g.powi(x[0], 2);
        let d = g.add(one, x0s);
        let a = g.product_pow(&[(d, -2), (x[0], 1), (x[1], 1)]);
        let b = g.product_pow(&[(d, -2), (x[2], 1)]);
        let c = g.product_pow(&[(d, -3), (x[3], 1)]);
        let s = g.linear_combination(0.0, &[(a, 1.0), (b, 3.0), (c, -1.0)]);
        let before = Program::build(&g, &[s]).op_counts().flops();
        let f = factor_sums(&mut g, &[s])[0];
        let after = Program::build(&g, &[f]).op_counts().flops();
        assert!(after < before, "{after} vs {before}");
        let env = |sy: &crate::expr::Symbol| [0.7, -1.3, 2.1, 0.4][sy.index as usize];
        let (u, v) = (g.eval(s, &env), g.eval(f, &env));
        assert!((u - v).abs() <= 1e-15 * v.abs());
        // Exactly the factor of smallest magnitude, d⁻²: d⁻²·(x0·x1 + 3·x2 − d⁻¹·x3).
        let a1 = g.mul(x[0], x[1]);
        let c1 = g.product_pow(&[(d, -1), (x[3], 1)]);
        let inner = g.linear_combination(0.0, &[(a1, 1.0), (x[2], 3.0), (c1, -1.0)]);
        let want = g.product_pow(&[(d, -2), (inner, 1)]);
        assert_eq!(f, want);
    }

    /// A sum with a constant term is left alone (a common factor of its other terms is not one
    /// of the constant's).
    #[test]
    fn sums_with_a_constant_are_unchanged() {
        let mut g = Graph::new();
        let x: Vec<Id> = (0..3).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        let a = g.mul(x[0], x[1]);
        let b = g.mul(x[0], x[2]);
        let s = g.linear_combination(2.0, &[(a, 3.0), (b, 3.0)]);
        assert_eq!(factor_sums(&mut g, &[s]), vec![s]);
    }

    #[test]
    fn sums_without_common_factors_are_unchanged() {
        let mut g = Graph::new();
        let x: Vec<Id> = (0..3).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        let a = g.mul(x[0], x[1]);
        let s = g.add(a, x[2]);
        assert_eq!(factor_sums(&mut g, &[s]), vec![s]);
    }
}
