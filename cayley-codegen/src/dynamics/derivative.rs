//! Whole-graph derivatives on the DAG, cheaper than one [`Graph::diff`] per variable:
//!
//! - [`gradient`]: reverse mode. One backward sweep over the nodes of a scalar `f` gives ∂f/∂xᵢ for
//!   every `xᵢ` at once, each node's adjoint built from its parents' (a fixed small multiple of the
//!   size of `f`, independent of the number of variables), sharing every subexpression with `f`.
//! - [`directional`]: forward mode. Σ_s (∂v/∂x_s) d_s for a vector `v` by one tangent sweep:
//!   the variables are shifted, x_s → x_s + ε d_s, differentiated once in ε and ε set to 0.
//!
//! Both are exact symbolic derivatives (never numeric), and both produce nodes of the same graph
//! through its smart constructors, so the results are simplified and hash-consed like any other
//! expression.

use std::collections::HashMap;

use crate::expr::{Func, Graph, Id, Node, SymbolKind};
use crate::linalg::Matrix;

/// The partial derivative of `f(a)` with respect to its argument, as an expression (`id` is the
/// node `f(a)` itself).
fn unary_derivative(g: &mut Graph, f: Func, a: Id, id: Id) -> Id {
    match f {
        Func::Sqrt => {
            let r = g.recip(id);
            g.scale(0.5, r)
        }
        Func::Sin => g.cos(a),
        Func::Cos => {
            let s = g.sin(a);
            g.neg(s)
        }
        Func::Tan => {
            let t2 = g.powi(id, 2);
            let one = g.one();
            g.add(one, t2)
        }
        Func::Asin | Func::Acos => {
            let a2 = g.powi(a, 2);
            let one = g.one();
            let w = g.sub(one, a2);
            let s = g.sqrt(w);
            let r = g.recip(s);
            if f == Func::Asin {
                r
            } else {
                g.neg(r)
            }
        }
        Func::Atan => {
            let a2 = g.powi(a, 2);
            let one = g.one();
            let w = g.add(one, a2);
            g.recip(w)
        }
        Func::Exp => id,
        Func::Ln => g.recip(a),
        Func::Sinh => g.unary(Func::Cosh, a),
        Func::Cosh => g.unary(Func::Sinh, a),
        Func::Tanh => {
            let t2 = g.powi(id, 2);
            let one = g.one();
            g.sub(one, t2)
        }
    }
}

/// ∂f/∂xᵢ for every symbol node `xᵢ` of `vars`, by one reverse (adjoint) sweep.
pub(crate) fn gradient(g: &mut Graph, f: Id, vars: &[Id]) -> Vec<Id> {
    let order = g.reachable(&[f]);
    let mut contrib: HashMap<Id, Vec<(Id, f64)>> = HashMap::new();
    let one = g.one();
    contrib.insert(f, vec![(one, 1.0)]);
    let mut adjoint: HashMap<Id, Id> = HashMap::new();
    for &id in order.iter().rev() {
        let Some(parts) = contrib.remove(&id) else {
            continue;
        };
        let a = g.linear_combination(0.0, &parts);
        if g.is_zero(a) {
            continue;
        }
        adjoint.insert(id, a);
        let node = g.node(id).clone();
        let mut push = |child: Id, v: Id, k: f64| contrib.entry(child).or_default().push((v, k));
        match node {
            Node::Const(_) | Node::Sym(_) => {}
            Node::Add { terms, .. } => {
                for (t, k) in terms {
                    push(t, a, k.0);
                }
            }
            Node::Mul { factors } if factors.len() > crate::expr::LONG_PRODUCT => {
                // ā·P·eᵢ/bᵢ, linear in the number of factors (see `LONG_PRODUCT`).
                for &(b, e) in &factors {
                    let v = g.product_pow(&[(a, 1), (id, 1), (b, -1)]);
                    push(b, v, f64::from(e));
                }
            }
            Node::Mul { factors } => {
                for (i, &(b, e)) in factors.iter().enumerate() {
                    let mut fs: Vec<(Id, i32)> = factors
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, &p)| p)
                        .collect();
                    fs.push((b, e - 1));
                    fs.push((a, 1));
                    let v = g.product_pow(&fs);
                    push(b, v, f64::from(e));
                }
            }
            Node::Unary(func, x) => {
                let d = unary_derivative(g, func, x, id);
                let v = g.mul(a, d);
                push(x, v, 1.0);
            }
            Node::Atan2(y, x) => {
                let x2 = g.powi(x, 2);
                let y2 = g.powi(y, 2);
                let den = g.add(x2, y2);
                let inv = g.recip(den);
                let vy = g.product(&[a, x, inv]);
                let vx = g.product(&[a, y, inv]);
                push(y, vy, 1.0);
                push(x, vx, -1.0);
            }
        }
    }
    vars.iter()
        .map(|v| adjoint.get(v).copied().unwrap_or_else(|| g.zero()))
        .collect()
}

/// Σ_s (∂v/∂x_s) d_s for every entry of `v`, by one forward (tangent) sweep.
pub(crate) fn directional(g: &mut Graph, v: &Matrix, x: &[Id], d: &Matrix) -> Matrix {
    let eps = g.sym(SymbolKind::Aux, "cayley_directional_eps", 0);
    let zero = g.zero();
    let shift: HashMap<Id, Id> = x
        .iter()
        .enumerate()
        .map(|(s, &xs)| {
            let t = g.mul(eps, d.at(s));
            (xs, g.add(xs, t))
        })
        .collect();
    let shifted = g.substitute_many(v.data(), &shift);
    let tangents: Vec<Id> = shifted.iter().map(|&e| g.diff(e, eps)).collect();
    let at_zero: HashMap<Id, Id> = [(eps, zero)].into_iter().collect();
    Matrix::from_vec(v.rows(), v.cols(), g.substitute_many(&tangents, &at_zero))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::Symbol;

    fn env(s: &Symbol) -> f64 {
        [0.3, -1.2, 0.7, 2.1][s.index as usize % 4]
            + if s.kind == SymbolKind::Velocity {
                0.5
            } else {
                0.0
            }
    }

    #[test]
    fn reverse_gradient_equals_forward_diff() {
        let mut g = Graph::new();
        let x: Vec<Id> = (0..3).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        // f = sin(x0·x1²)/(1 + x2²) + sqrt(2 + x0²)·atan2(x1, x2) + exp(x0)·x2⁻³
        let x1s = g.powi(x[1], 2);
        let p = g.mul(x[0], x1s);
        let s = g.sin(p);
        let one = g.one();
        let x2s = g.powi(x[2], 2);
        let den = g.add(one, x2s);
        let a = g.div(s, den);
        let two = g.num(2.0);
        let x0s = g.powi(x[0], 2);
        let r = g.add(two, x0s);
        let sq = g.sqrt(r);
        let at = g.atan2(x[1], x[2]);
        let b = g.mul(sq, at);
        let ex = g.exp(x[0]);
        let x2c = g.powi(x[2], -3);
        let c = g.mul(ex, x2c);
        let f = g.sum(&[a, b, c]);
        let grad = gradient(&mut g, f, &x);
        for (i, &xi) in x.iter().enumerate() {
            let fwd = g.diff(f, xi);
            let (u, v) = (g.eval(grad[i], &env), g.eval(fwd, &env));
            assert!(
                (u - v).abs() <= 1e-13 * v.abs().max(1.0),
                "∂f/∂x{i}: {u} vs {v}"
            );
        }
    }

    /// A product longer than `LONG_PRODUCT` (quotient rule in both modes): reverse equals
    /// forward and the closed form Σ_s P·e_s/x_s of Π x_s^(e_s).
    #[test]
    fn reverse_gradient_of_a_long_product() {
        let mut g = Graph::new();
        let n = crate::expr::LONG_PRODUCT + 6;
        let x: Vec<Id> = (0..n as u32)
            .map(|i| g.sym(SymbolKind::Coord, "q", i))
            .collect();
        let fs: Vec<(Id, i32)> = x
            .iter()
            .enumerate()
            .map(|(i, &xi)| (xi, 1 + (i % 3) as i32))
            .collect();
        let f = g.product_pow(&fs);
        let grad = gradient(&mut g, f, &x);
        let p = g.eval(f, &env);
        for (i, (&xi, &(_, e))) in x.iter().zip(&fs).enumerate() {
            let fwd = g.diff(f, xi);
            let want = p * f64::from(e) / env(&Symbol::new(SymbolKind::Coord, "q", i as u32));
            for v in [g.eval(grad[i], &env), g.eval(fwd, &env)] {
                assert!(
                    (v - want).abs() <= 1e-12 * want.abs(),
                    "∂f/∂x{i}: {v} vs {want}"
                );
            }
        }
    }

    #[test]
    fn directional_equals_sum_of_partials() {
        let mut g = Graph::new();
        let x: Vec<Id> = (0..3).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        let d: Vec<Id> = (0..3)
            .map(|i| g.sym(SymbolKind::Velocity, "qd", i))
            .collect();
        let c0 = g.cos(x[1]);
        let e0 = g.product(&[x[0], x[2], c0]);
        let r = g.powi(x[0], -2);
        let e1 = g.mul(r, x[1]);
        let v = Matrix::column(vec![e0, e1]);
        let dir = directional(&mut g, &v, &x, &Matrix::column(d.clone()));
        for i in 0..2 {
            let mut terms = Vec::new();
            for s in 0..3 {
                let ds = g.diff(v.at(i), x[s]);
                terms.push(g.mul(ds, d[s]));
            }
            let want = g.sum(&terms);
            let (u, w) = (g.eval(dir.at(i), &env), g.eval(want, &env));
            assert!(
                (u - w).abs() <= 1e-13 * w.abs().max(1.0),
                "entry {i}: {u} vs {w}"
            );
            assert!(g
                .symbols(&[dir.at(i)])
                .iter()
                .all(|s| s.kind != SymbolKind::Aux));
        }
    }
}
