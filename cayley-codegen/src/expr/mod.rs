//! The expression DAG: a hash-consed arena of canonical scalar expressions.
//!
//! This is the first stage of the pipeline `expr` → [`linalg`](crate::linalg) →
//! [`program`](crate::program) → [`emit`](crate::emit). Everything symbolic in cayley (kinematics,
//! models, dynamics) is built here.
//!
//! # Design (egg-style)
//!
//! - [`Graph`] is an arena of [`Node`]s addressed by the typed index [`Id`]. Children always precede
//!   their parents (asserted when a node is added), so `0..len` is a topological order.
//! - Hash-consing: adding a node that already exists returns the existing [`Id`]. Together with the
//!   canonical forms below, equal expressions built in two ways usually get the same `Id`
//!   (`x + y` and `y + x`, `2·(3·x)` and `6·x`, `x·x` and `x²`).
//! - All construction goes through the smart constructors ([`Graph::add`], [`Graph::mul`], ...),
//!   which fold constants and apply local simplifications that never change a value (up to
//!   floating-point rounding of constant coefficients).
//!
//! # Canonical forms
//!
//! - [`Node::Const`]: a finite or non-finite `f64`. Signed zeros are not distinguished (`-0.0` is
//!   stored as `0.0`, and `−x` at `x = 0` may evaluate to `+0`), which matters only on branch cuts
//!   such as `atan2(±0, x < 0)`.
//! - [`Node::Sym`]: a [`Symbol`] (kind, name, flattened index).
//! - [`Node::Add`] `{ constant, terms }` is `constant + Σ cᵢ·tᵢ`: the terms are sorted by `Id`, unique,
//!   with non-zero coefficients, and no term is a constant or (small) sum: sums are flattened.
//!   Negation is `-1·t`, subtraction `a + (-1)·b`, a constant multiple `k·t` is a one-term sum.
//!   Terms `k·U·cos²a + k·U·sin²a` become `k·U` (`cosh² − sinh²` likewise), and sums of sines
//!   and cosines among the factors of the terms are distributed where that leaves no more terms
//!   (`(l cθ θ̇)² + (l sθ θ̇)²` → `l² θ̇²`): module `trig.rs`, [`Graph::pythagorean_pairs`].
//! - [`Node::Mul`] `{ factors }` is `Π bᵢ^eᵢ` with integer exponents: bases sorted by `Id`, unique,
//!   non-zero exponents, no base is a constant, a (small) product or a scaled term (constant factors are pulled
//!   out into an enclosing one-term `Add`). Division is `a·b⁻¹`, integer powers are one-factor
//!   products (`x²` is `Mul{[(x, 2)]}`).
//! - [`Node::Unary`]`(f, a)` for the elementary functions in [`Func`], [`Node::Atan2`]`(y, x)`.
//!
//! # Construction API (summary)
//!
//! Leaves: [`Graph::num`], [`Graph::zero`], [`Graph::one`], [`Graph::sym`], [`Graph::symbol`].
//! Arithmetic: [`Graph::add`], [`Graph::sub`], [`Graph::neg`], [`Graph::scale`] (number × expr),
//! [`Graph::sum`], [`Graph::linear_combination`] (`c + Σ kᵢ·tᵢ` in one call), [`Graph::mul`],
//! [`Graph::div`], [`Graph::recip`], [`Graph::product`], [`Graph::product_pow`] (`Π bᵢ^eᵢ`),
//! [`Graph::powi`]. Functions: [`Graph::sqrt`], [`Graph::sin`], [`Graph::cos`], [`Graph::tan`],
//! [`Graph::exp`], [`Graph::ln`], [`Graph::unary`] (any [`Func`]), [`Graph::atan2`].
//! Inspection: [`Graph::node`], [`Graph::as_const`], [`Graph::as_symbol`], [`Graph::as_scaled`],
//! [`Graph::is_zero`], [`Graph::reachable`], [`Graph::dag_size`], [`Graph::symbols`].
//!
//! # Operations
//!
//! - [`Graph::diff`]: symbolic derivative, memoized across calls (the derivative of a DAG with `n`
//!   nodes adds `O(n)` nodes per variable — no expression swell); [`Graph::directional`]: the
//!   tangent of several expressions along a direction; [`Graph::reverse_gradient`]: the gradient
//!   of one expression with respect to many variables in one reverse sweep. Both modes read one
//!   table of derivative rules (`rules.rs`).
//! - [`Graph::substitute`]: replace nodes by other nodes (memoized per call, keeps sharing).
//! - [`Graph::eval`] / [`Graph::eval_many`]: an interpreter, for tests.
//! - [`Graph::display`] prints an s-expression, [`Graph::parse_sexpr`] reads one back:
//!   `(+ 1 (* 2 coord:q:0) (* (^ param:m:0 -1) coord:q:1))`. Symbols print as `kind:name:index`
//!   with kinds `coord`, `vel`, `qvel`, `param`, `input`, `time`, `aux`.
//!
//! ```
//! use cayley_codegen::expr::{Graph, SymbolKind};
//! let mut g = Graph::new();
//! let x = g.sym(SymbolKind::Coord, "q", 0);
//! let y = g.sym(SymbolKind::Coord, "q", 1);
//! let a = g.add(x, y);
//! let b = g.add(y, x);
//! assert_eq!(a, b);
//! let xx = g.mul(x, x);
//! assert_eq!(xx, g.powi(x, 2));
//! let d = g.diff(xx, x); // 2·x
//! assert_eq!(g.eval(d, &|_| 3.0), 6.0);
//! ```

mod diff;
mod eval;
mod reverse;
mod rules;
mod sexpr;
mod trig;

pub use sexpr::ParseError;

use rustc_hash::FxHashMap;
use std::collections::HashMap;
use std::fmt;

/// Typed index of a node in a [`Graph`].
#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Id(u32);

impl Id {
    /// The position of the node in the arena.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// What a symbol stands for (used by emitters to decide how it is read).
#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum SymbolKind {
    /// A generalized coordinate `q`.
    Coord,
    /// A generalized velocity `q̇`.
    Velocity,
    /// A quasi velocity `ω`.
    QuasiVelocity,
    /// A constant model parameter (flattened element of a parameter array).
    Param,
    /// An input (control, force) supplied at run time.
    Input,
    /// Time.
    Time,
    /// Anything else (intermediate named quantities, matrix entries given as inputs, ...).
    Aux,
}

impl SymbolKind {
    /// All kinds, in order.
    pub const ALL: [SymbolKind; 7] = [
        SymbolKind::Coord,
        SymbolKind::Velocity,
        SymbolKind::QuasiVelocity,
        SymbolKind::Param,
        SymbolKind::Input,
        SymbolKind::Time,
        SymbolKind::Aux,
    ];

    /// The short name used in s-expressions.
    pub fn as_str(self) -> &'static str {
        match self {
            SymbolKind::Coord => "coord",
            SymbolKind::Velocity => "vel",
            SymbolKind::QuasiVelocity => "qvel",
            SymbolKind::Param => "param",
            SymbolKind::Input => "input",
            SymbolKind::Time => "time",
            SymbolKind::Aux => "aux",
        }
    }

    /// Inverse of [`SymbolKind::as_str`].
    pub fn from_str_opt(s: &str) -> Option<Self> {
        SymbolKind::ALL.into_iter().find(|k| k.as_str() == s)
    }
}

/// A named scalar input of an expression: `q[3]` is `Symbol { kind: Coord, name: "q", index: 3 }`.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct Symbol {
    /// What the symbol stands for.
    pub kind: SymbolKind,
    /// The array (or scalar) it belongs to.
    pub name: String,
    /// The flattened element index (0 for scalars).
    pub index: u32,
}

impl Symbol {
    /// Creates a symbol.
    pub fn new(kind: SymbolKind, name: &str, index: u32) -> Self {
        Symbol {
            kind,
            name: name.to_string(),
            index,
        }
    }
}

impl fmt::Display for Symbol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.kind.as_str(), self.name, self.index)
    }
}

/// An `f64` compared and hashed by its bits (so that nodes can be hash-consed).
#[derive(Copy, Clone, Debug)]
pub struct Real(pub f64);

impl Real {
    fn new(v: f64) -> Self {
        // Signed zeros and NaN payloads are not distinguished: -0.0 is stored as 0.0 and every NaN
        // as `f64::NAN`, so that equal values hash the same.
        Real(if v == 0.0 {
            0.0
        } else if v.is_nan() {
            f64::NAN
        } else {
            v
        })
    }
}

impl PartialEq for Real {
    fn eq(&self, other: &Self) -> bool {
        self.0.to_bits() == other.0.to_bits()
    }
}
impl Eq for Real {}
impl std::hash::Hash for Real {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        self.0.to_bits().hash(state);
    }
}

/// Elementary functions of one argument.
#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub enum Func {
    /// Square root.
    Sqrt,
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Arc sine.
    Asin,
    /// Arc cosine.
    Acos,
    /// Arc tangent.
    Atan,
    /// Natural exponential.
    Exp,
    /// Natural logarithm.
    Ln,
    /// Hyperbolic sine.
    Sinh,
    /// Hyperbolic cosine.
    Cosh,
    /// Hyperbolic tangent.
    Tanh,
}

impl Func {
    /// All functions.
    pub const ALL: [Func; 12] = [
        Func::Sqrt,
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Asin,
        Func::Acos,
        Func::Atan,
        Func::Exp,
        Func::Ln,
        Func::Sinh,
        Func::Cosh,
        Func::Tanh,
    ];

    /// The name in s-expressions, Rust (`x.sin()`) and C (`sin(x)`, except `ln` → `log`).
    pub fn name(self) -> &'static str {
        match self {
            Func::Sqrt => "sqrt",
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
        }
    }

    /// Inverse of [`Func::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        Func::ALL.into_iter().find(|f| f.name() == s)
    }

    /// Evaluates the function (Rust's `f64` methods, the same calls the Rust emitter writes).
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sqrt => x.sqrt(),
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Asin => x.asin(),
            Func::Acos => x.acos(),
            Func::Atan => x.atan(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sinh => x.sinh(),
            Func::Cosh => x.cosh(),
            Func::Tanh => x.tanh(),
        }
    }

    /// `Some(true)` for odd functions (f(−x) = −f(x)), `Some(false)` for even ones, `None` otherwise.
    fn parity(self) -> Option<bool> {
        match self {
            Func::Sin | Func::Tan | Func::Asin | Func::Atan | Func::Sinh | Func::Tanh => Some(true),
            Func::Cos | Func::Cosh => Some(false),
            Func::Sqrt | Func::Acos | Func::Exp | Func::Ln => None,
        }
    }
}

/// A node of the DAG, in canonical form (see the module docs).
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub enum Node {
    /// A number.
    Const(Real),
    /// A symbol.
    Sym(Symbol),
    /// `constant + Σ coefficient·term`, terms sorted by `Id`.
    Add {
        /// The constant part.
        constant: Real,
        /// `(term, coefficient)` pairs.
        terms: Vec<(Id, Real)>,
    },
    /// `Π base^exponent`, bases sorted by `Id`.
    Mul {
        /// `(base, exponent)` pairs.
        factors: Vec<(Id, i32)>,
    },
    /// An elementary function.
    Unary(Func, Id),
    /// `atan2(y, x)`.
    Atan2(Id, Id),
}

impl Node {
    /// The children of this node, in order.
    pub fn children(&self) -> Vec<Id> {
        match self {
            Node::Const(_) | Node::Sym(_) => Vec::new(),
            Node::Add { terms, .. } => terms.iter().map(|t| t.0).collect(),
            Node::Mul { factors } => factors.iter().map(|f| f.0).collect(),
            Node::Unary(_, a) => vec![*a],
            Node::Atan2(y, x) => vec![*y, *x],
        }
    }

    /// Calls `f` on every child.
    pub fn for_each_child(&self, mut f: impl FnMut(Id)) {
        match self {
            Node::Const(_) | Node::Sym(_) => {}
            Node::Add { terms, .. } => terms.iter().for_each(|t| f(t.0)),
            Node::Mul { factors } => factors.iter().for_each(|t| f(t.0)),
            Node::Unary(_, a) => f(*a),
            Node::Atan2(y, x) => {
                f(*y);
                f(*x)
            }
        }
    }
}

/// Sums with more terms than this are kept as a single term when they appear inside another sum
/// (instead of being flattened), and products with more factors as a single factor of another
/// product, which bounds the cost of repeated accumulation.
pub const FLATTEN_LIMIT: usize = 64;

/// The arena of hash-consed nodes.
#[derive(Clone, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    memo: FxHashMap<Node, Id>,
    diff_memo: FxHashMap<(Id, Id), Id>,
}

impl fmt::Debug for Graph {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Graph")
            .field("len", &self.nodes.len())
            .finish()
    }
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the arena is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node behind `id`.
    pub fn node(&self, id: Id) -> &Node {
        &self.nodes[id.index()]
    }

    /// All nodes, children before parents.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Interns a node that is already in canonical form (children must exist).
    fn intern(&mut self, node: Node) -> Id {
        match self.memo.entry(node) {
            std::collections::hash_map::Entry::Occupied(e) => *e.get(),
            std::collections::hash_map::Entry::Vacant(e) => {
                let id =
                    Id(u32::try_from(self.nodes.len())
                        .expect("expression graph exceeds 2^32 nodes"));
                let node = e.key().clone();
                node.for_each_child(|c| assert!(c < id, "child {c:?} does not precede its parent"));
                self.nodes.push(node);
                e.insert(id);
                id
            }
        }
    }

    /// A constant.
    pub fn num(&mut self, v: f64) -> Id {
        self.intern(Node::Const(Real::new(v)))
    }

    /// The constant 0.
    pub fn zero(&mut self) -> Id {
        self.num(0.0)
    }

    /// The constant 1.
    pub fn one(&mut self) -> Id {
        self.num(1.0)
    }

    /// A symbol.
    pub fn symbol(&mut self, s: Symbol) -> Id {
        self.intern(Node::Sym(s))
    }

    /// A symbol from its parts.
    pub fn sym(&mut self, kind: SymbolKind, name: &str, index: u32) -> Id {
        self.symbol(Symbol::new(kind, name, index))
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(v) => Some(v.0),
            _ => None,
        }
    }

    /// The symbol of a symbol node.
    pub fn as_symbol(&self, id: Id) -> Option<&Symbol> {
        match self.node(id) {
            Node::Sym(s) => Some(s),
            _ => None,
        }
    }

    /// True for the constant 0.
    pub fn is_zero(&self, id: Id) -> bool {
        self.as_const(id) == Some(0.0)
    }

    /// True for the constant 1.
    pub fn is_one(&self, id: Id) -> bool {
        self.as_const(id) == Some(1.0)
    }

    /// If `id` is `k·t` (a one-term sum without constant), returns `(t, k)`.
    pub fn as_scaled(&self, id: Id) -> Option<(Id, f64)> {
        match self.node(id) {
            Node::Add { constant, terms } if constant.0 == 0.0 && terms.len() == 1 => {
                Some((terms[0].0, terms[0].1 .0))
            }
            _ => None,
        }
    }

    /// `constant + Σ k·t` in canonical form (flattening, like-term collection, constant folding).
    pub fn linear_combination(&mut self, constant: f64, terms: &[(Id, f64)]) -> Id {
        let (mut c, mut terms) = self.collect_terms(constant, terms);
        // cos² + sin² = 1 and cosh² − sinh² = 1 where they remove a term (trig.rs).
        for _ in 0..trig::MAX_ROUNDS {
            let Some((c2, t2)) = self.pythagorean_step(c, &terms) else {
                break;
            };
            (c, terms) = self.collect_terms(c2, &t2);
        }
        if let Some((c2, t2)) = self.expand_trig_sums(c, &terms) {
            (c, terms) = (c2, t2);
        }
        if terms.is_empty() {
            return self.num(c);
        }
        if c == 0.0 && terms.len() == 1 && terms[0].1 .0 == 1.0 {
            return terms[0].0;
        }
        self.intern(Node::Add {
            constant: Real::new(c),
            terms,
        })
    }

    /// The constant and the collected terms of `constant + Σ k·t` (sub-sums flattened, like terms
    /// merged, zero coefficients dropped, terms sorted by `Id`).
    fn collect_terms(&self, constant: f64, terms: &[(Id, f64)]) -> (f64, Vec<(Id, Real)>) {
        let mut c = constant;
        let mut acc: Vec<(Id, f64)> = Vec::with_capacity(terms.len());
        for &(t, k) in terms {
            if k == 0.0 {
                continue;
            }
            match self.node(t) {
                Node::Const(v) => c += k * v.0,
                // Distributing a non-finite coefficient (from a division by an exact zero) over a
                // sum would turn `inf·0` into NaN: such terms stay unflattened.
                Node::Add {
                    constant: c2,
                    terms: ts,
                } if ts.len() <= FLATTEN_LIMIT && k.is_finite() => {
                    c += k * c2.0;
                    acc.extend(ts.iter().map(|&(ti, ki)| (ti, k * ki.0)));
                }
                _ => acc.push((t, k)),
            }
        }
        // Like terms are collected in their order of appearance (a stable sort by term), each
        // coefficient summed as `0 + k₁ + k₂ + …`.
        acc.sort_by_key(|&(t, _)| t);
        let mut terms: Vec<(Id, Real)> = Vec::with_capacity(acc.len());
        for run in acc.chunk_by(|a, b| a.0 == b.0) {
            let k = run.iter().fold(0.0, |s, &(_, k)| s + k);
            if k != 0.0 {
                terms.push((run[0].0, Real::new(k)));
            }
        }
        (c, terms)
    }

    /// `a + b`.
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        self.linear_combination(0.0, &[(a, 1.0), (b, 1.0)])
    }

    /// `a − b`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        self.linear_combination(0.0, &[(a, 1.0), (b, -1.0)])
    }

    /// `−a`.
    pub fn neg(&mut self, a: Id) -> Id {
        self.linear_combination(0.0, &[(a, -1.0)])
    }

    /// `k·a` for a number `k`.
    pub fn scale(&mut self, k: f64, a: Id) -> Id {
        self.linear_combination(0.0, &[(a, k)])
    }

    /// `Σ terms` (0 for an empty slice).
    pub fn sum(&mut self, terms: &[Id]) -> Id {
        let t: Vec<(Id, f64)> = terms.iter().map(|&t| (t, 1.0)).collect();
        self.linear_combination(0.0, &t)
    }

    /// `Π base^exponent` in canonical form (constant factors pulled out, like bases merged).
    pub fn product_pow(&mut self, factors: &[(Id, i32)]) -> Id {
        let mut coef = 1.0f64;
        let mut acc: Vec<(Id, i64)> = Vec::with_capacity(factors.len());
        let mut stack: Vec<(Id, i64)> = factors.iter().map(|&(b, e)| (b, i64::from(e))).collect();
        while let Some((f, e)) = stack.pop() {
            if e == 0 {
                continue;
            }
            match self.node(f) {
                Node::Const(v) => coef *= powi_f64(v.0, e),
                // Like sums, products longer than the limit stay one factor of an enclosing
                // product, so that a long chain `a·b·c·…` costs linear time, not quadratic.
                Node::Mul { factors } if factors.len() <= FLATTEN_LIMIT => {
                    acc.extend(factors.iter().map(|&(b, e2)| (b, i64::from(e2) * e)));
                }
                Node::Add { constant, terms } if constant.0 == 0.0 && terms.len() == 1 => {
                    coef *= powi_f64(terms[0].1 .0, e);
                    stack.push((terms[0].0, e));
                }
                _ => acc.push((f, e)),
            }
        }
        if coef == 0.0 {
            return self.zero();
        }
        // Like bases are merged (exponents summed).
        acc.sort_unstable_by_key(|&(b, _)| b);
        let factors: Vec<(Id, i32)> = acc
            .chunk_by(|a, b| a.0 == b.0)
            .map(|run| (run[0].0, run.iter().map(|&(_, e)| e).sum::<i64>()))
            .filter(|&(_, e)| e != 0)
            .map(|(b, e)| (b, e.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32))
            .collect();
        let m = if factors.is_empty() {
            return self.num(coef);
        } else if factors.len() == 1 && factors[0].1 == 1 {
            factors[0].0
        } else {
            self.intern(Node::Mul { factors })
        };
        if coef == 1.0 {
            m
        } else {
            self.linear_combination(0.0, &[(m, coef)])
        }
    }

    /// `a·b`.
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        self.product_pow(&[(a, 1), (b, 1)])
    }

    /// `a / b`.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        self.product_pow(&[(a, 1), (b, -1)])
    }

    /// `1 / a`.
    pub fn recip(&mut self, a: Id) -> Id {
        self.product_pow(&[(a, -1)])
    }

    /// `Π factors` (1 for an empty slice).
    pub fn product(&mut self, factors: &[Id]) -> Id {
        let f: Vec<(Id, i32)> = factors.iter().map(|&t| (t, 1)).collect();
        self.product_pow(&f)
    }

    /// `a^n` for an integer `n`.
    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        self.product_pow(&[(a, n)])
    }

    /// An elementary function of `a` (constant-folded; odd/even functions absorb signs).
    pub fn unary(&mut self, f: Func, a: Id) -> Id {
        if let Some(v) = self.as_const(a) {
            return self.num(f.apply(v));
        }
        if let (Some(odd), Some((t, k))) = (f.parity(), self.as_scaled(a)) {
            if k < 0.0 {
                let pos = self.scale(-k, t);
                let r = self.intern(Node::Unary(f, pos));
                return if odd { self.neg(r) } else { r };
            }
        }
        self.intern(Node::Unary(f, a))
    }

    /// `√a`.
    pub fn sqrt(&mut self, a: Id) -> Id {
        self.unary(Func::Sqrt, a)
    }
    /// `sin a`.
    pub fn sin(&mut self, a: Id) -> Id {
        self.unary(Func::Sin, a)
    }
    /// `cos a`.
    pub fn cos(&mut self, a: Id) -> Id {
        self.unary(Func::Cos, a)
    }
    /// `tan a`.
    pub fn tan(&mut self, a: Id) -> Id {
        self.unary(Func::Tan, a)
    }
    /// `exp a`.
    pub fn exp(&mut self, a: Id) -> Id {
        self.unary(Func::Exp, a)
    }
    /// `ln a`.
    pub fn ln(&mut self, a: Id) -> Id {
        self.unary(Func::Ln, a)
    }

    /// `atan2(y, x)`.
    pub fn atan2(&mut self, y: Id, x: Id) -> Id {
        if let (Some(a), Some(b)) = (self.as_const(y), self.as_const(x)) {
            return self.num(a.atan2(b));
        }
        self.intern(Node::Atan2(y, x))
    }

    /// Rebuilds `node` with its children mapped by `f`, through the smart constructors.
    pub fn rebuild(&mut self, node: &Node, f: impl Fn(Id) -> Id) -> Id {
        match node {
            Node::Const(v) => self.num(v.0),
            Node::Sym(s) => self.symbol(s.clone()),
            Node::Add { constant, terms } => {
                let t: Vec<(Id, f64)> = terms.iter().map(|&(t, k)| (f(t), k.0)).collect();
                self.linear_combination(constant.0, &t)
            }
            Node::Mul { factors } => {
                let t: Vec<(Id, i32)> = factors.iter().map(|&(b, e)| (f(b), e)).collect();
                self.product_pow(&t)
            }
            Node::Unary(func, a) => self.unary(*func, f(*a)),
            Node::Atan2(y, x) => self.atan2(f(*y), f(*x)),
        }
    }

    /// Replaces every occurrence of a key of `map` in `e` by its value (memoized, keeps sharing).
    pub fn substitute(&mut self, e: Id, map: &HashMap<Id, Id>) -> Id {
        self.substitute_many(&[e], map)[0]
    }

    /// [`Graph::substitute`] for several roots sharing one memo table.
    pub fn substitute_many(&mut self, roots: &[Id], map: &HashMap<Id, Id>) -> Vec<Id> {
        let order = self.reachable(roots);
        let mut new: FxHashMap<Id, Id> =
            FxHashMap::with_capacity_and_hasher(order.len(), Default::default());
        for id in order {
            let r = if let Some(&m) = map.get(&id) {
                m
            } else {
                let mut same = true;
                self.node(id).for_each_child(|c| same &= new[&c] == c);
                if same {
                    id
                } else {
                    let node = self.node(id).clone();
                    self.rebuild(&node, |c| new[&c])
                }
            };
            new.insert(id, r);
        }
        roots.iter().map(|r| new[r]).collect()
    }

    /// The nodes reachable from `roots`, ascending (children before parents).
    pub fn reachable(&self, roots: &[Id]) -> Vec<Id> {
        // Children precede their parents: one sweep down from the highest root over a bit set,
        // each marked node marking its children, visits every reachable node once, descending.
        let Some(top) = roots.iter().max() else {
            return Vec::new();
        };
        let mut marked = vec![0u64; top.index() / 64 + 1];
        let mark =
            |marked: &mut Vec<u64>, id: Id| marked[id.index() / 64] |= 1 << (id.index() % 64);
        for &r in roots {
            mark(&mut marked, r);
        }
        let mut out = Vec::new();
        for w in (0..marked.len()).rev() {
            while marked[w] != 0 {
                let bit = 63 - marked[w].leading_zeros() as usize;
                marked[w] &= !(1 << bit);
                let id = Id((w * 64 + bit) as u32);
                out.push(id);
                self.node(id).for_each_child(|c| mark(&mut marked, c));
            }
        }
        out.reverse();
        out
    }

    /// Number of distinct nodes reachable from `roots` (the size of the shared expression).
    pub fn dag_size(&self, roots: &[Id]) -> usize {
        self.reachable(roots).len()
    }

    /// The symbols `e` depends on, sorted.
    pub fn symbols(&self, roots: &[Id]) -> Vec<Symbol> {
        let mut v: Vec<Symbol> = self
            .reachable(roots)
            .into_iter()
            .filter_map(|id| self.as_symbol(id).cloned())
            .collect();
        v.sort();
        v
    }

    /// An s-expression view of `e` (see the module docs for the syntax).
    pub fn display(&self, e: Id) -> impl fmt::Display + '_ {
        sexpr::Display { g: self, e }
    }

    /// Parses an s-expression (the syntax of [`Graph::display`]) into this graph.
    pub fn parse_sexpr(&mut self, s: &str) -> Result<Id, ParseError> {
        sexpr::parse(self, s)
    }
}

/// `v^e` for a 64-bit integer exponent (exact repeated squaring order of `f64::powi` for small `e`).
fn powi_f64(v: f64, e: i64) -> f64 {
    match i32::try_from(e) {
        Ok(e) => v.powi(e),
        Err(_) => v.powf(e as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xy(g: &mut Graph) -> (Id, Id) {
        (
            g.sym(SymbolKind::Coord, "q", 0),
            g.sym(SymbolKind::Coord, "q", 1),
        )
    }

    #[test]
    fn commutative_sum_same_id() {
        let mut g = Graph::new();
        let (x, y) = xy(&mut g);
        assert_eq!(g.add(x, y), g.add(y, x));
    }

    #[test]
    fn x_plus_x_is_2x() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let a = g.add(x, x);
        assert_eq!(a, g.scale(2.0, x));
    }

    #[test]
    fn x_times_x_is_x_squared() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let a = g.mul(x, x);
        assert_eq!(a, g.powi(x, 2));
    }

    #[test]
    fn nested_constant_factors_fold() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let three = g.num(3.0);
        let two = g.num(2.0);
        let a = g.mul(three, x);
        let b = g.mul(two, a);
        assert_eq!(b, g.scale(6.0, x));
    }

    #[test]
    fn x_minus_x_is_zero() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let a = g.sub(x, x);
        assert!(g.is_zero(a));
    }

    #[test]
    fn zero_and_one_identities() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let (z, o) = (g.zero(), g.one());
        assert_eq!(g.add(x, z), x);
        assert_eq!(g.mul(x, o), x);
        assert!(g.is_zero(g.clone().mul(x, z)));
    }

    #[test]
    fn division_by_self_cancels() {
        let mut g = Graph::new();
        let (x, y) = xy(&mut g);
        let xy_ = g.mul(x, y);
        assert_eq!(g.div(xy_, y), x);
    }

    #[test]
    fn double_negation() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let n = g.neg(x);
        assert_eq!(g.neg(n), x);
    }

    #[test]
    fn odd_function_absorbs_sign() {
        let mut g = Graph::new();
        let (x, _) = xy(&mut g);
        let n = g.neg(x);
        let s = g.sin(n);
        let sx = g.sin(x);
        assert_eq!(s, g.neg(sx));
        let c = g.cos(n);
        assert_eq!(c, g.cos(x));
    }

    #[test]
    fn constant_folding() {
        let mut g = Graph::new();
        let a = g.num(2.0);
        let b = g.num(3.0);
        let s = g.add(a, b);
        let p = g.mul(s, b);
        assert_eq!(g.as_const(p), Some(15.0));
    }

    #[test]
    #[should_panic(expected = "precede")]
    fn children_precede_parents() {
        let mut g = Graph::new();
        g.intern(Node::Unary(Func::Sin, Id(5)));
    }
}
