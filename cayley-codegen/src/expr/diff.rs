//! Forward-mode differentiation on the DAG, memoized across calls.
//!
//! `diff(e, x)` visits only the nodes of `e` whose derivative with respect to `x` is not yet in the
//! memo table, in ascending order (children first), and builds each derivative from the children's
//! derivatives with the rules of `rules.rs` (the table reverse mode reads too). Every node gets
//! one derivative node, so the derivative of a DAG with `n` nodes has `O(n)` nodes per variable
//! (no expression swell). [`Graph::directional`] is the tangent of several expressions along a
//! direction, by the same rules.

use std::collections::HashMap;

use super::{Graph, Id, SymbolKind};

impl Graph {
    /// `∂e/∂x` where `x` is a symbol node (for any other `x` the result treats `x` as the only
    /// variable node: `∂x/∂x = 1`, every other leaf is constant).
    pub fn diff(&mut self, e: Id, x: Id) -> Id {
        if let Some(&d) = self.diff_memo.get(&(e, x)) {
            return d;
        }
        // Collect the nodes below `e` whose derivative is not memoized.
        let mut todo = Vec::new();
        let mut seen = rustc_hash::FxHashSet::default();
        let mut stack = vec![e];
        while let Some(id) = stack.pop() {
            if self.diff_memo.contains_key(&(id, x)) || !seen.insert(id) {
                continue;
            }
            todo.push(id);
            self.node(id).for_each_child(|c| stack.push(c));
        }
        todo.sort_unstable();
        for id in todo {
            let d = self.diff_node(id, x);
            self.diff_memo.insert((id, x), d);
        }
        self.diff_memo[&(e, x)]
    }

    /// The gradient of `e` with respect to each variable.
    pub fn gradient(&mut self, e: Id, vars: &[Id]) -> Vec<Id> {
        vars.iter().map(|&v| self.diff(e, v)).collect()
    }

    fn d(&self, id: Id, x: Id) -> Id {
        self.diff_memo[&(id, x)]
    }

    /// `∂id/∂x` from the memoized derivatives of its operands: Σᵢ (∂id/∂cᵢ)·∂cᵢ/∂x by the
    /// node's [rule](Graph::rule), operands with a zero derivative skipped.
    fn diff_node(&mut self, id: Id, x: Id) -> Id {
        if id == x {
            return self.one();
        }
        let rule = self.rule(id, |g, c| !g.is_zero(g.d(c, x)));
        if rule.partials.is_empty() {
            return self.zero();
        }
        let mut terms = Vec::with_capacity(rule.partials.len());
        for p in rule.partials {
            let dc = self.d(p.operand, x);
            let t = if p.factors.is_empty() {
                dc
            } else {
                let mut f = p.factors;
                f.push((dc, 1));
                self.product_pow(&f)
            };
            terms.push((t, p.coef));
        }
        if rule.unary {
            // One argument, coefficient 1: the term is the derivative.
            return terms[0].0;
        }
        let s = self.linear_combination(0.0, &terms);
        match rule.common {
            Some(c) => self.mul(c, s),
            None => s,
        }
    }

    /// Σ_s (∂vᵢ/∂x_s)·d_s for every expression `vᵢ` of `v` (the tangent of `v` along the direction
    /// `d` of the symbols `x`), by one forward sweep: the variables are shifted,
    /// x_s → x_s + ε·d_s, differentiated once in ε and ε set to 0.
    pub fn directional(&mut self, v: &[Id], x: &[Id], d: &[Id]) -> Vec<Id> {
        let eps = self.sym(SymbolKind::Aux, "cayley_directional_eps", 0);
        let zero = self.zero();
        let shift: HashMap<Id, Id> = x
            .iter()
            .zip(d)
            .map(|(&xs, &ds)| {
                let t = self.mul(eps, ds);
                (xs, self.add(xs, t))
            })
            .collect();
        let shifted = self.substitute_many(v, &shift);
        let tangents: Vec<Id> = shifted.iter().map(|&e| self.diff(e, eps)).collect();
        let at_zero: HashMap<Id, Id> = [(eps, zero)].into_iter().collect();
        self.substitute_many(&tangents, &at_zero)
    }
}

#[cfg(test)]
pub(super) mod tests {
    use crate::expr::{Graph, Id, Symbol, SymbolKind};

    #[test]
    fn d_x_squared() {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let e = g.powi(x, 2);
        let d = g.diff(e, x);
        assert_eq!(d, g.scale(2.0, x));
    }

    #[test]
    fn d_sin_is_cos() {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let e = g.sin(x);
        let d = g.diff(e, x);
        assert_eq!(d, g.cos(x));
    }

    /// A product longer than `LONG_PRODUCT` (the quotient rule) and a short one (the
    /// division-free rule) against the closed form P·Σ 1/(k + x) of Π (1 + x/k).
    #[test]
    fn d_long_and_short_products() {
        for n in [10, crate::expr::rules::LONG_PRODUCT + 36] {
            let mut g = Graph::new();
            let x = g.sym(SymbolKind::Coord, "q", 0);
            let fs: Vec<_> = (1..=n)
                .map(|k| {
                    let t = g.scale(1.0 / k as f64, x);
                    let one = g.one();
                    g.add(one, t)
                })
                .collect();
            let e = g.product(&fs);
            let d = g.diff(e, x);
            let xv = 0.3;
            let p: f64 = (1..=n).map(|k| 1.0 + xv / k as f64).product();
            let want = p * (1..=n).map(|k| 1.0 / (k as f64 + xv)).sum::<f64>();
            let got = g.eval(d, &|_| xv);
            assert!(
                (got - want).abs() <= 1e-12 * want.abs(),
                "n = {n}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn d_other_symbol_is_zero() {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let y = g.sym(SymbolKind::Coord, "q", 1);
        let e = g.sin(y);
        let d = g.diff(e, x);
        assert!(g.is_zero(d));
    }

    /// A fixed point for the tests of the differentiation modes (velocities offset by 0.5).
    pub(in crate::expr) fn env(s: &Symbol) -> f64 {
        [0.3, -1.2, 0.7, 2.1][s.index as usize % 4]
            + if s.kind == SymbolKind::Velocity {
                0.5
            } else {
                0.0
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
        let v = [e0, e1];
        let dir = g.directional(&v, &x, &d);
        for i in 0..2 {
            let mut terms = Vec::new();
            for s in 0..3 {
                let ds = g.diff(v[i], x[s]);
                terms.push(g.mul(ds, d[s]));
            }
            let want = g.sum(&terms);
            let (u, w) = (g.eval(dir[i], &env), g.eval(want, &env));
            assert!(
                (u - w).abs() <= 1e-13 * w.abs().max(1.0),
                "entry {i}: {u} vs {w}"
            );
            assert!(g
                .symbols(&[dir[i]])
                .iter()
                .all(|s| s.kind != SymbolKind::Aux));
        }
    }
}
