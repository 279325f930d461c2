//! Symbolic differentiation on the DAG, memoized across calls.
//!
//! `diff(e, x)` visits only the nodes of `e` whose derivative with respect to `x` is not yet in the
//! memo table, in ascending order (children first), and builds each derivative from the children's
//! derivatives with the usual rules. Every node gets one derivative node, so the derivative of a DAG
//! with `n` nodes has `O(n)` nodes per variable (no expression swell).

use super::{Func, Graph, Id, Node};

/// Products of more factors than this are differentiated as P·Σᵢ eᵢ·∂bᵢ/bᵢ. The DAG's products
/// are flat, so the division-free rule Σᵢ eᵢ·bᵢ^(eᵢ−1)·∂bᵢ·Π_{j≠i} bⱼ^eⱼ makes n products of
/// n − 1 factors (quadratic: a product of 2000 factors in a model's forces took minutes in the
/// Jacobians and their CSE); the quotient form is linear but not defined where a factor
/// vanishes, so it is kept to products far longer than models write (tested by
/// `model_long_expressions`).
pub(crate) const LONG_PRODUCT: usize = 64;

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
            Node::Mul { factors } if factors.len() > LONG_PRODUCT => {
                // P·Σᵢ eᵢ·∂bᵢ/bᵢ: linear in the number of factors (see `LONG_PRODUCT`).
                let mut terms = Vec::new();
                for &(b, e) in &factors {
                    let db = self.d(b, x);
                    if !self.is_zero(db) {
                        let p = self.product_pow(&[(db, 1), (b, -1)]);
                        terms.push((p, f64::from(e)));
                    }
                }
                let s = self.linear_combination(0.0, &terms);
                self.mul(id, s)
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

    /// A product longer than `LONG_PRODUCT` (the quotient rule) and a short one (the
    /// division-free rule) against the closed form P·Σ 1/(k + x) of Π (1 + x/k).
    #[test]
    fn d_long_and_short_products() {
        for n in [10, super::LONG_PRODUCT + 36] {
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
}
