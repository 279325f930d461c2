//! Reverse-mode differentiation on the DAG: the gradient of one scalar with respect to many
//! variables in one sweep.
//!
//! [`Graph::reverse_gradient`] visits the nodes of `f` once, parents before children, and gives
//! each node's adjoint (∂f/∂node) to its operands by the rules of `rules.rs` (the table forward
//! mode reads too): c̄ += n̄·∂n/∂c. The result is a fixed small multiple of the size of `f`,
//! independent of the number of variables, and shares every subexpression with `f`; one
//! [`Graph::diff`] per variable costs a sweep each. Both are exact symbolic derivatives, built
//! through the smart constructors (simplified and hash-consed like any other expression).

use std::collections::HashMap;

use super::{Graph, Id};

impl Graph {
    /// ∂f/∂xᵢ for every symbol node `xᵢ` of `vars`, by one reverse (adjoint) sweep (zero for a
    /// variable `f` does not depend on).
    pub fn reverse_gradient(&mut self, f: Id, vars: &[Id]) -> Vec<Id> {
        let order = self.reachable(&[f]);
        let mut contrib: HashMap<Id, Vec<(Id, f64)>> = HashMap::new();
        let one = self.one();
        contrib.insert(f, vec![(one, 1.0)]);
        let mut adjoint: HashMap<Id, Id> = HashMap::new();
        for &id in order.iter().rev() {
            let Some(parts) = contrib.remove(&id) else {
                continue;
            };
            let a = self.linear_combination(0.0, &parts);
            if self.is_zero(a) {
                continue;
            }
            adjoint.insert(id, a);
            let rule = self.rule(id, |_, _| true);
            for p in rule.partials {
                let v = if p.factors.is_empty() && rule.common.is_none() {
                    a
                } else {
                    let mut fs = Vec::with_capacity(p.factors.len() + 2);
                    fs.push((a, 1));
                    fs.extend(p.factors);
                    fs.extend(rule.common.map(|c| (c, 1)));
                    self.product_pow(&fs)
                };
                contrib.entry(p.operand).or_default().push((v, p.coef));
            }
        }
        vars.iter()
            .map(|v| adjoint.get(v).copied().unwrap_or_else(|| self.zero()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::diff::tests::env;
    use crate::expr::{Graph, Id, Symbol, SymbolKind};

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
        let grad = g.reverse_gradient(f, &x);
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
        let n = crate::expr::rules::LONG_PRODUCT + 6;
        let x: Vec<Id> = (0..n as u32)
            .map(|i| g.sym(SymbolKind::Coord, "q", i))
            .collect();
        let fs: Vec<(Id, i32)> = x
            .iter()
            .enumerate()
            .map(|(i, &xi)| (xi, 1 + (i % 3) as i32))
            .collect();
        let f = g.product_pow(&fs);
        let grad = g.reverse_gradient(f, &x);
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
}
