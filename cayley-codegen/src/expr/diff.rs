//! Symbolic differentiation on the DAG, memoized across calls.
//!
//! `diff(e, x)` visits only the nodes of `e` whose derivative with respect to `x` is not yet in the
//! memo table, in ascending order (children first), and builds each derivative from the children's
//! derivatives with the usual rules. Every node gets one derivative node, so the derivative of a DAG
//! with `n` nodes has `O(n)` nodes per variable (no expression swell).

use super::{Func, Graph, Id, Node};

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

    fn diff_node(&mut self, id: Id, x: Id) -> Id {
        if id == x {
            return self.one();
        }
        let node = self.node(id).clone();
        match node {
            Node::Const(_) | Node::Sym(_) => self.zero(),
            Node::Add { terms, .. } => {
                let t: Vec<(Id, f64)> = terms.iter().map(|&(t, k)| (self.d(t, x), k.0)).collect();
                self.linear_combination(0.0, &t)
            }
            Node::Mul { factors } => {
                // Σᵢ eᵢ·bᵢ^(eᵢ−1)·∂bᵢ·Π_{j≠i} bⱼ^eⱼ (no division by bᵢ, valid at bᵢ = 0).
                let mut terms = Vec::new();
                for (i, &(b, e)) in factors.iter().enumerate() {
                    let db = self.d(b, x);
                    if self.is_zero(db) {
                        continue;
                    }
                    let mut f: Vec<(Id, i32)> = factors
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, &p)| p)
                        .collect();
                    f.push((b, e - 1));
                    f.push((db, 1));
                    let p = self.product_pow(&f);
                    terms.push((p, f64::from(e)));
                }
                self.linear_combination(0.0, &terms)
            }
            Node::Unary(f, a) => {
                let da = self.d(a, x);
                if self.is_zero(da) {
                    return self.zero();
                }
                let outer = match f {
                    // 1 / (2√a)
                    Func::Sqrt => {
                        let r = self.recip(id);
                        self.scale(0.5, r)
                    }
                    Func::Sin => self.cos(a),
                    Func::Cos => {
                        let s = self.sin(a);
                        self.neg(s)
                    }
                    // 1 + tan²
                    Func::Tan => {
                        let t2 = self.powi(id, 2);
                        let one = self.one();
                        self.add(one, t2)
                    }
                    // ±1/√(1 − a²)
                    Func::Asin | Func::Acos => {
                        let a2 = self.powi(a, 2);
                        let one = self.one();
                        let w = self.sub(one, a2);
                        let s = self.sqrt(w);
                        let r = self.recip(s);
                        if f == Func::Asin {
                            r
                        } else {
                            self.neg(r)
                        }
                    }
                    // 1/(1 + a²)
                    Func::Atan => {
                        let a2 = self.powi(a, 2);
                        let one = self.one();
                        let w = self.add(one, a2);
                        self.recip(w)
                    }
                    Func::Exp => id,
                    Func::Ln => self.recip(a),
                    Func::Sinh => self.unary(Func::Cosh, a),
                    Func::Cosh => self.unary(Func::Sinh, a),
                    // 1 − tanh²
                    Func::Tanh => {
                        let t2 = self.powi(id, 2);
                        let one = self.one();
                        self.sub(one, t2)
                    }
                };
                self.mul(outer, da)
            }
            Node::Atan2(y, xx) => {
                // (x·dy − y·dx) / (x² + y²)
                let dy = self.d(y, x);
                let dx = self.d(xx, x);
                let a = self.mul(xx, dy);
                let b = self.mul(y, dx);
                let num = self.sub(a, b);
                let x2 = self.powi(xx, 2);
                let y2 = self.powi(y, 2);
                let den = self.add(x2, y2);
                self.div(num, den)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::{Graph, SymbolKind};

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

    #[test]
    fn d_other_symbol_is_zero() {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let y = g.sym(SymbolKind::Coord, "q", 1);
        let e = g.sin(y);
        let d = g.diff(e, x);
        assert!(g.is_zero(d));
    }
}
