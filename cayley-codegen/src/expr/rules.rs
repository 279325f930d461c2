//! The one table of derivative rules: for every kind of node, the partial derivative of the node
//! with respect to each of its operands (the local factors of the chain rule).
//!
//! Both modes of differentiation read it. Forward mode ([`Graph::diff`], `diff.rs`) multiplies
//! each partial by the derivative of its operand and sums: ∂n/∂x = Σᵢ (∂n/∂cᵢ)·∂cᵢ/∂x. Reverse
//! mode ([`Graph::reverse_gradient`], `reverse.rs`) multiplies the node's adjoint by each partial
//! and adds it to the operand's adjoint: c̄ᵢ += n̄·∂n/∂cᵢ. A partial is kept as a list of factors
//! (not as one expression), so that each mode builds its chain-rule term as one flat product with
//! the seed (∂cᵢ/∂x, or n̄) and no intermediate node.
//!
//! | node | ∂node/∂operand |
//! |---|---|
//! | `c + Σ kᵢ·tᵢ` | `kᵢ` |
//! | `Π bᵢ^eᵢ` (short) | `eᵢ·bᵢ^(eᵢ−1)·Π_{j≠i} bⱼ^eⱼ` (division-free, valid at bᵢ = 0) |
//! | `P = Π bᵢ^eᵢ` (more than [`LONG_PRODUCT`] factors) | `eᵢ·P·bᵢ⁻¹` (common factor P) |
//! | `√a` | `½·(√a)⁻¹` |
//! | `sin a`, `cos a`, `tan a` | `cos a`, `−sin a`, `1 + tan²a` |
//! | `asin a`, `acos a`, `atan a` | `±(√(1 − a²))⁻¹`, `(1 + a²)⁻¹` |
//! | `exp a`, `ln a` | `exp a`, `a⁻¹` |
//! | `sinh a`, `cosh a`, `tanh a` | `cosh a`, `sinh a`, `1 − tanh²a` |
//! | `atan2(y, x)` | `x`, `−y` (common factor `(x² + y²)⁻¹`) |

use super::{Func, Graph, Id, Node};

/// Products of more factors than this are differentiated as P·Σᵢ eᵢ·∂bᵢ/bᵢ. The DAG's products
/// are flat, so the division-free rule Σᵢ eᵢ·bᵢ^(eᵢ−1)·∂bᵢ·Π_{j≠i} bⱼ^eⱼ makes n products of
/// n − 1 factors (quadratic: a product of 2000 factors in a model's forces took minutes in the
/// Jacobians and their CSE); the quotient form is linear but not defined where a factor
/// vanishes, so it is kept to products far longer than models write (tested by
/// `model_long_expressions`).
pub(crate) const LONG_PRODUCT: usize = 64;

/// The partial derivative of a node with respect to one operand: `coef · Π factors`, times the
/// rule's common factor.
pub(crate) struct Partial {
    /// The operand (a child of the node).
    pub(crate) operand: Id,
    /// A numeric factor.
    pub(crate) coef: f64,
    /// The symbolic factors (`(base, exponent)`, as [`Graph::product_pow`] takes them); empty
    /// for a constant partial.
    pub(crate) factors: Vec<(Id, i32)>,
}

/// The derivative rule of one node: its partials, operand by operand.
pub(crate) struct Rule {
    /// A factor of every partial (the product itself for long products, `(x² + y²)⁻¹` for
    /// `atan2`): forward mode multiplies the sum of the terms by it once.
    pub(crate) common: Option<Id>,
    /// The partials, in operand order, for the operands asked for.
    pub(crate) partials: Vec<Partial>,
    /// The node is a function of one argument: forward mode's derivative is its one term, not
    /// a sum of terms.
    pub(crate) unary: bool,
}

impl Graph {
    /// The derivative rule of node `id`. `live(g, c)` says which operands carry a derivative
    /// (forward mode: those whose derivative is not zero; reverse mode: all); the partials of
    /// the others are not built, and no node is created when no operand is live. The terms of
    /// a sum are all kept: a term with a non-finite coefficient and a zero derivative makes the
    /// derivative NaN, as it makes the value.
    pub(crate) fn rule(&mut self, id: Id, live: impl Fn(&Graph, Id) -> bool) -> Rule {
        let mut rule = Rule {
            common: None,
            partials: Vec::new(),
            unary: false,
        };
        match self.node(id).clone() {
            Node::Const(_) | Node::Sym(_) => {}
            Node::Add { terms, .. } => {
                rule.partials = terms
                    .iter()
                    .map(|&(t, k)| Partial {
                        operand: t,
                        coef: k.0,
                        factors: Vec::new(),
                    })
                    .collect();
            }
            Node::Mul { factors } if factors.len() > LONG_PRODUCT => {
                rule.common = Some(id);
                rule.partials = factors
                    .iter()
                    .filter(|&&(b, _)| live(&*self, b))
                    .map(|&(b, e)| Partial {
                        operand: b,
                        coef: f64::from(e),
                        factors: vec![(b, -1)],
                    })
                    .collect();
            }
            Node::Mul { factors } => {
                for (i, &(b, e)) in factors.iter().enumerate() {
                    if !live(&*self, b) {
                        continue;
                    }
                    let mut f: Vec<(Id, i32)> = factors
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != i)
                        .map(|(_, &p)| p)
                        .collect();
                    f.push((b, e - 1));
                    rule.partials.push(Partial {
                        operand: b,
                        coef: f64::from(e),
                        factors: f,
                    });
                }
            }
            Node::Unary(f, a) => {
                rule.unary = true;
                if live(&*self, a) {
                    let d = self.func_derivative(f, a, id);
                    rule.partials.push(Partial {
                        operand: a,
                        coef: 1.0,
                        factors: vec![(d, 1)],
                    });
                }
            }
            Node::Atan2(y, x) => {
                let (ly, lx) = (live(&*self, y), live(&*self, x));
                if ly || lx {
                    let x2 = self.powi(x, 2);
                    let y2 = self.powi(y, 2);
                    let den = self.add(x2, y2);
                    rule.common = Some(self.recip(den));
                }
                for (operand, coef, factor, on) in [(y, 1.0, x, ly), (x, -1.0, y, lx)] {
                    if on {
                        rule.partials.push(Partial {
                            operand,
                            coef,
                            factors: vec![(factor, 1)],
                        });
                    }
                }
            }
        }
        rule
    }

    /// `f′(a)`, the derivative of the elementary function `f` at its argument `a` (`id` is the
    /// node `f(a)` itself, which some derivatives reuse).
    pub(crate) fn func_derivative(&mut self, f: Func, a: Id, id: Id) -> Id {
        match f {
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
        }
    }
}

#[cfg(test)]
mod tests {
    //! Every rule against num-dual (automatic differentiation of the same function written in
    //! Rust, independent of the table) at random points, in both modes; and forward against
    //! reverse mode on random expressions, both against a dual-number interpreter of the DAG.

    use crate::expr::{Func, Graph, Id, Node, Symbol, SymbolKind};
    use num_dual::{Dual64, DualNum};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random points per rule.
    const POINTS: usize = 25;

    fn vars(g: &mut Graph) -> [Id; 2] {
        [
            g.sym(SymbolKind::Coord, "x", 0),
            g.sym(SymbolKind::Coord, "x", 1),
        ]
    }

    /// `f` of a dual number, as num-dual computes it.
    fn dual_apply(f: Func, a: Dual64) -> Dual64 {
        match f {
            Func::Sqrt => a.sqrt(),
            Func::Sin => a.sin(),
            Func::Cos => a.cos(),
            Func::Tan => a.tan(),
            Func::Asin => a.asin(),
            Func::Acos => a.acos(),
            Func::Atan => a.atan(),
            Func::Exp => a.exp(),
            Func::Ln => a.ln(),
            Func::Sinh => a.sinh(),
            Func::Cosh => a.cosh(),
            Func::Tanh => a.tanh(),
        }
    }

    /// |got − want| ≤ 1e-12·max(|want|, 1).
    fn close(got: f64, want: f64, what: &str) {
        assert!(
            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{what}: {got} vs {want}"
        );
    }

    /// ∂e/∂x₀ and ∂e/∂x₁ of `e = build(x₀, x₁)`, forward ([`Graph::diff`]) and reverse mode
    /// ([`Graph::reverse_gradient`]), at `extra` and at random points of the box `dom`, against
    /// num-dual's derivative of `reference`.
    fn check(
        name: &str,
        dom: [(f64, f64); 2],
        extra: &[[f64; 2]],
        build: impl Fn(&mut Graph, Id, Id) -> Id,
        reference: impl Fn(Dual64, Dual64) -> Dual64,
    ) {
        let mut g = Graph::new();
        let [x0, x1] = vars(&mut g);
        let e = build(&mut g, x0, x1);
        let forward = [g.diff(e, x0), g.diff(e, x1)];
        let reverse = g.reverse_gradient(e, &[x0, x1]);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut points = extra.to_vec();
        points.extend((0..POINTS).map(|_| dom.map(|(lo, hi)| rng.gen_range(lo..hi))));
        for p in points {
            let env = |s: &Symbol| p[s.index as usize];
            for i in 0..2 {
                let seed = |j: usize| Dual64::new(p[j], if i == j { 1.0 } else { 0.0 });
                let want = reference(seed(0), seed(1)).eps;
                let what = format!("{name}: ∂/∂x{i} at {p:?}");
                close(g.eval(forward[i], &env), want, &format!("{what}, forward"));
                close(g.eval(reverse[i], &env), want, &format!("{what}, reverse"));
            }
        }
    }

    /// The rule of `f`, through the chain rule: `f(x₀·x₁)`.
    fn unary(f: Func, dom0: (f64, f64)) {
        check(
            f.name(),
            [dom0, (0.5, 1.5)],
            &[],
            |g, x, y| {
                let a = g.mul(x, y);
                g.unary(f, a)
            },
            |x, y| dual_apply(f, x * y),
        );
    }

    #[test]
    fn rule_sum() {
        check(
            "sum",
            [(-2.0, 2.0), (-2.0, 2.0)],
            &[],
            |g, x, y| {
                let xy = g.mul(x, y);
                g.linear_combination(2.5, &[(x, 3.0), (y, -0.5), (xy, 1.5)])
            },
            |x, y| x * 3.0 - y * 0.5 + x * y * 1.5 + 2.5,
        );
    }

    /// x₀³·x₁⁻²·(1 + x₀), also where a factor vanishes (the division-free rule).
    #[test]
    fn rule_product() {
        check(
            "product",
            [(-2.0, 2.0), (0.5, 2.0)],
            &[[0.0, 1.3], [-1.0, 0.7]],
            |g, x, y| {
                let one = g.one();
                let s = g.add(one, x);
                g.product_pow(&[(x, 3), (y, -2), (s, 1)])
            },
            |x, y| x.powi(3) * y.powi(-2) * (x + 1.0),
        );
    }

    /// Π_{k=1}^{n} (1 + x₀x₁/k) with n past `LONG_PRODUCT` (the quotient rule).
    #[test]
    fn rule_long_product() {
        let n = super::LONG_PRODUCT + 6;
        check(
            "long product",
            [(0.2, 1.0), (0.2, 1.0)],
            &[],
            |g, x, y| {
                let xy = g.mul(x, y);
                let fs: Vec<Id> = (1..=n)
                    .map(|k| g.linear_combination(1.0, &[(xy, 1.0 / k as f64)]))
                    .collect();
                let p = g.product(&fs);
                assert!(
                    matches!(g.node(p), Node::Mul { factors } if factors.len() == n),
                    "one product of {n} factors"
                );
                p
            },
            |x, y| {
                (1..=n).fold(Dual64::from_re(1.0), |p, k| {
                    p * (x * y * (1.0 / k as f64) + 1.0)
                })
            },
        );
    }

    #[test]
    fn rule_sqrt() {
        unary(Func::Sqrt, (0.2, 3.0));
    }

    #[test]
    fn rule_sin() {
        unary(Func::Sin, (-2.0, 2.0));
    }

    #[test]
    fn rule_cos() {
        unary(Func::Cos, (-2.0, 2.0));
    }

    #[test]
    fn rule_tan() {
        unary(Func::Tan, (-1.0, 1.0));
    }

    #[test]
    fn rule_asin() {
        unary(Func::Asin, (-0.6, 0.6));
    }

    #[test]
    fn rule_acos() {
        unary(Func::Acos, (-0.6, 0.6));
    }

    #[test]
    fn rule_atan() {
        unary(Func::Atan, (-3.0, 3.0));
    }

    #[test]
    fn rule_exp() {
        unary(Func::Exp, (-2.0, 2.0));
    }

    #[test]
    fn rule_ln() {
        unary(Func::Ln, (0.2, 3.0));
    }

    #[test]
    fn rule_sinh() {
        unary(Func::Sinh, (-2.0, 2.0));
    }

    #[test]
    fn rule_cosh() {
        unary(Func::Cosh, (-2.0, 2.0));
    }

    #[test]
    fn rule_tanh() {
        unary(Func::Tanh, (-2.0, 2.0));
    }

    /// atan2(x₀x₁, x₀ + x₁) in all four quadrants (x₀ > 0, so the arguments never both vanish).
    #[test]
    fn rule_atan2() {
        check(
            "atan2",
            [(0.5, 2.0), (-2.0, 2.0)],
            &[],
            |g, x, y| {
                let xy = g.mul(x, y);
                let s = g.add(x, y);
                g.atan2(xy, s)
            },
            |x, y| (x * y).atan2(x + y),
        );
    }

    /// The value and the derivative of `e` by dual numbers, node by node (independent of the
    /// table: num-dual's own rules).
    fn eval_dual(g: &Graph, e: Id, env: &dyn Fn(&Symbol) -> Dual64) -> Dual64 {
        let order = g.reachable(&[e]);
        let mut v: rustc_hash::FxHashMap<Id, Dual64> = Default::default();
        for id in order {
            let x = match g.node(id) {
                Node::Const(c) => Dual64::from_re(c.0),
                Node::Sym(s) => env(s),
                Node::Add { constant, terms } => terms
                    .iter()
                    .fold(Dual64::from_re(constant.0), |acc, &(t, k)| {
                        acc + v[&t] * k.0
                    }),
                Node::Mul { factors } => factors
                    .iter()
                    .fold(Dual64::from_re(1.0), |acc, &(b, p)| acc * v[&b].powi(p)),
                Node::Unary(f, a) => dual_apply(*f, v[a]),
                Node::Atan2(y, x) => v[y].atan2(v[x]),
            };
            v.insert(id, x);
        }
        v[&e]
    }

    /// A random expression of `xs` with every kind of node (arguments kept in the functions'
    /// domains): sums, products and powers, every function, atan2, a long product.
    fn random_expression(g: &mut Graph, xs: &[Id], rng: &mut ChaCha8Rng) -> Id {
        let mut pool = xs.to_vec();
        for _ in 0..12 {
            let a = pool[rng.gen_range(0..pool.len())];
            let b = pool[rng.gen_range(0..pool.len())];
            let k = f64::from(rng.gen_range(-3i32..=3)) * 0.5;
            let e = match rng.gen_range(0..6) {
                0 => g.linear_combination(k, &[(a, 1.0), (b, k)]),
                1 => g.product_pow(&[(a, rng.gen_range(1..=3)), (b, 1)]),
                2 => {
                    // a / (1 + b²)
                    let b2 = g.powi(b, 2);
                    let one = g.one();
                    let d = g.add(one, b2);
                    g.div(a, d)
                }
                3 => g.atan2(a, b),
                4 => {
                    let f = Func::ALL[rng.gen_range(0..Func::ALL.len())];
                    // A bounded argument in the domain of every function: 0.5 + 0.4·tanh(a).
                    let t = g.unary(Func::Tanh, a);
                    let arg = g.linear_combination(0.5, &[(t, 0.4)]);
                    g.unary(f, arg)
                }
                _ => {
                    // A long product of 1 + 0.01·k·a (k = 1..=70).
                    let fs: Vec<Id> = (1..=super::LONG_PRODUCT + 6)
                        .map(|k| g.linear_combination(1.0, &[(a, 0.01 * k as f64)]))
                        .collect();
                    g.product(&fs)
                }
            };
            pool.push(e);
        }
        let tail: Vec<Id> = pool[pool.len() - 4..].to_vec();
        g.sum(&tail)
    }

    #[test]
    fn forward_and_reverse_mode_agree_on_random_expressions() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut checked = 0;
        for _ in 0..60 {
            let mut g = Graph::new();
            let xs: Vec<Id> = (0..3).map(|i| g.sym(SymbolKind::Coord, "x", i)).collect();
            let e = random_expression(&mut g, &xs, &mut rng);
            let forward: Vec<Id> = xs.iter().map(|&x| g.diff(e, x)).collect();
            let reverse = g.reverse_gradient(e, &xs);
            for _ in 0..4 {
                let p: Vec<f64> = (0..3).map(|_| rng.gen_range(-1.5..1.5)).collect();
                let env = |s: &Symbol| p[s.index as usize];
                for i in 0..3 {
                    let seed = |s: &Symbol| {
                        let j = s.index as usize;
                        Dual64::new(p[j], if i == j { 1.0 } else { 0.0 })
                    };
                    let want = eval_dual(&g, e, &seed);
                    if !want.re.is_finite() || !want.eps.is_finite() || want.eps.abs() > 1e8 {
                        continue;
                    }
                    checked += 1;
                    let (f, r) = (g.eval(forward[i], &env), g.eval(reverse[i], &env));
                    let tol = 1e-10 * want.eps.abs().max(want.re.abs()).max(1.0);
                    assert!(
                        (f - want.eps).abs() <= tol && (r - want.eps).abs() <= tol,
                        "∂e/∂x{i} at {p:?}: forward {f}, reverse {r}, dual {}",
                        want.eps
                    );
                }
            }
        }
        assert!(checked > 450, "only {checked} finite samples");
    }
}
