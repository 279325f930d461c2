//! Straight-line programs: the expression DAG lowered to a schedule of instructions.
//!
//! [`Program::build`] takes the output expressions and
//! - keeps only the nodes they reach (dead-code elimination),
//! - gives every shared node one temporary (common-subexpression elimination: the hash-consed DAG
//!   already stores each subexpression once; in addition integer powers of one base share a chain,
//!   `x², x³ = x²·x, x⁴ = (x²)²`, and a base that is divided by in several places gets one
//!   reciprocal, so `a/d, b/d` become `r = 1/d; a·r, b·r`),
//! - factors equal coefficients out of sums (`k·a − k·b + c` → `k·(a − b) + c`, the inner signed
//!   sums shared between nodes), which saves one multiplication per repeated coefficient,
//! - shares sub-products and sub-sums between instructions (the DAG's canonical products and sums
//!   are flat, so `a·b·c` and `a·b·d` would each multiply `a·b`): a greedy pairwise CSE, most
//!   frequent pair first, gives `t = a·b` (or `t = a ± b`) one instruction used by all of them;
//!   and a multivariate Horner step `x·a + x·b → x·(a + b)` on sums of products used nowhere else,
//!   kept only when the whole program gets cheaper; then identical instructions are merged (value
//!   numbering),
//! - schedules the instructions depth-first from the outputs (children before parents, each
//!   instruction right before its first use in that order), which keeps live ranges short.
//!
//! For kernels that run with hardware FMA, [`Program::fuse_multiply_adds`] (module [`fuse`])
//! then turns sums of products into chains of multiply-adds.
//!
//! Each instruction is one n-ary operation whose evaluation order is fixed and documented, so that
//! [`Program::eval`] and the emitted Rust and C compute the same floating-point operations in the
//! same order:
//! - [`Instr::Sum`]: `c + k₁·t₁ + k₂·t₂ …` left to right; a term with `k = −1` is subtracted, with
//!   `k < 0` it is `acc − |k|·t`; when `c = 0` the first term starts the chain (as `t`, `−t` or `k·t`).
//! - [`Instr::Product`]: `(n₁·n₂·…) / (d₁·d₂·…)` left to right, `1 / (d₁·…)` without numerator.

use crate::expr::{Func, Graph, Id, Node, Symbol};
use rustc_hash::{FxHashMap, FxHashSet};

pub mod fuse;
pub mod split;

/// An operand of an instruction.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Operand {
    /// The result of instruction `i`.
    Temp(u32),
    /// Input `i` of [`Program::inputs`].
    Input(u32),
    /// A number.
    Const(f64),
}

/// One instruction of a straight-line program; its result is the next temporary.
#[derive(Clone, Debug, PartialEq)]
pub enum Instr {
    /// `constant + Σ k·t` (see the module docs for the order).
    Sum {
        /// The constant part (0 when absent).
        constant: f64,
        /// `(operand, coefficient)` pairs, coefficients non-zero.
        terms: Vec<(Operand, f64)>,
    },
    /// `Π num / Π den` (see the module docs for the order); at least one operand.
    Product {
        /// Numerator factors.
        num: Vec<Operand>,
        /// Denominator factors.
        den: Vec<Operand>,
    },
    /// An elementary function.
    Call(Func, Operand),
    /// `atan2(y, x)`.
    Atan2(Operand, Operand),
    /// `±a·b + c` as one multiply-add (`F::fma(±a, b, c)` in emitted Rust); only made by
    /// [`Program::fuse_multiply_adds`], never by [`Program::build`].
    MulAdd {
        /// First factor.
        a: Operand,
        /// Second factor.
        b: Operand,
        /// Addend.
        c: Operand,
        /// Whether the product is subtracted (`c − a·b`).
        negate: bool,
    },
}

impl Instr {
    /// Calls `f` on every operand.
    pub fn for_each_operand(&self, mut f: impl FnMut(Operand)) {
        match self {
            Instr::Sum { terms, .. } => terms.iter().for_each(|t| f(t.0)),
            Instr::Product { num, den } => num.iter().chain(den).for_each(|&o| f(o)),
            Instr::Call(_, a) => f(*a),
            Instr::Atan2(y, x) => {
                f(*y);
                f(*x)
            }
            Instr::MulAdd { a, b, c, .. } => {
                f(*a);
                f(*b);
                f(*c)
            }
        }
    }
}

/// Operation counts of a program by kind.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct OpCounts {
    /// Additions and subtractions.
    pub add: usize,
    /// Multiplications (including those by constant coefficients and of power chains).
    pub mul: usize,
    /// Divisions (including reciprocals).
    pub div: usize,
    /// Negations (sign flips; free on most hardware, not part of [`OpCounts::flops`]).
    pub neg: usize,
    /// Square roots.
    pub sqrt: usize,
    /// Trigonometric functions and their inverses (`sin, cos, tan, asin, acos, atan, atan2`).
    pub trig: usize,
    /// Other functions (`exp, ln, sinh, cosh, tanh`).
    pub other: usize,
    /// Fused multiply-adds `±a·b + c` (two flops, one instruction).
    pub fma: usize,
}

impl OpCounts {
    /// `add + mul + div + sqrt + trig + other + 2·fma`: every operation counts 1 (a multiply-add
    /// is a multiplication and an addition), negations count 0.
    pub fn flops(&self) -> usize {
        self.add + self.mul + self.div + self.sqrt + self.trig + self.other + 2 * self.fma
    }

    /// Floating-point instructions: like [`OpCounts::flops`], but a multiply-add counts 1.
    pub fn instructions(&self) -> usize {
        self.flops() - self.fma
    }
}

impl std::fmt::Display for OpCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} add, {} mul, {} div, {} sqrt, {} trig, {} other",
            self.add, self.mul, self.div, self.sqrt, self.trig, self.other,
        )?;
        if self.fma > 0 {
            write!(f, ", {} fma", self.fma)?;
        }
        write!(f, " ({} flops)", self.flops())
    }
}

/// A straight-line program computing a list of outputs from a list of input symbols.
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    inputs: Vec<Symbol>,
    instrs: Vec<Instr>,
    outputs: Vec<Operand>,
}

struct Lowering<'g> {
    g: &'g Graph,
    instrs: Vec<Instr>,
    val: FxHashMap<Id, Operand>,
    /// `(base operand bits, exponent) → temp` for power chains.
    powers: FxHashMap<(OperandKey, i32), Operand>,
    recips: FxHashMap<Id, Operand>,
    shared_recip: FxHashSet<Id>,
    /// `±t₁ ± t₂ …` sums created by coefficient factoring, shared across nodes.
    signed_sums: FxHashMap<Vec<(OperandKey, bool)>, Operand>,
}

#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
enum OperandKey {
    Temp(u32),
    Input(u32),
    Const(u64),
}

fn key(o: Operand) -> OperandKey {
    match o {
        Operand::Temp(t) => OperandKey::Temp(t),
        Operand::Input(i) => OperandKey::Input(i),
        Operand::Const(c) => OperandKey::Const(c.to_bits()),
    }
}

impl Lowering<'_> {
    fn push(&mut self, i: Instr) -> Operand {
        self.instrs.push(i);
        Operand::Temp((self.instrs.len() - 1) as u32)
    }

    /// `b^n` for `n ≥ 1`, sharing the chain `b² = b·b`, `b^(2k) = (b^k)²`, `b^(2k+1) = b^(2k)·b`.
    fn power(&mut self, b: Operand, n: i32) -> Operand {
        if n == 1 {
            return b;
        }
        if let Some(&p) = self.powers.get(&(key(b), n)) {
            return p;
        }
        let p = if n % 2 == 0 {
            let h = self.power(b, n / 2);
            self.push(Instr::Product {
                num: vec![h, h],
                den: vec![],
            })
        } else {
            let h = self.power(b, n - 1);
            self.push(Instr::Product {
                num: vec![h, b],
                den: vec![],
            })
        };
        self.powers.insert((key(b), n), p);
        p
    }

    /// Factors equal coefficients out of a sum: `k·a − k·b + c` becomes `k·(a − b) + c` (one
    /// multiplication per distinct |k| instead of one per term). The inner `±a ± b` sums are
    /// instructions of their own, shared between all sums that contain them.
    fn factor_coefficients(&mut self, terms: Vec<(Operand, f64)>) -> Vec<(Operand, f64)> {
        // The groups in the order of their first term, found by |k| (one look-up per term).
        let mut index: FxHashMap<u64, usize> = FxHashMap::default();
        let mut groups: Vec<(f64, Vec<(Operand, f64)>)> = Vec::new();
        for &(o, k) in &terms {
            let m = k.abs();
            if m == 1.0 {
                continue;
            }
            let gi = *index.entry(m.to_bits()).or_insert_with(|| {
                groups.push((m, Vec::new()));
                groups.len() - 1
            });
            groups[gi].1.push((o, k.signum()));
        }
        if groups.iter().all(|g| g.1.len() < 2) {
            return terms;
        }
        let mut out = Vec::with_capacity(terms.len());
        let mut done = vec![false; groups.len()];
        for &(o, k) in &terms {
            let m = k.abs();
            let group = index
                .get(&m.to_bits())
                .copied()
                .filter(|&gi| m != 1.0 && groups[gi].1.len() > 1);
            match group {
                None => out.push((o, k)),
                Some(gi) if done[gi] => {}
                Some(gi) => {
                    done[gi] = true;
                    let (m, members) = &groups[gi];
                    // Normalize so that the inner sum starts with a positive term.
                    let s0 = members[0].1;
                    let inner: Vec<(Operand, f64)> =
                        members.iter().map(|&(o, sg)| (o, sg * s0)).collect();
                    let key: Vec<(OperandKey, bool)> =
                        inner.iter().map(|&(o, sg)| (key(o), sg > 0.0)).collect();
                    let t = match self.signed_sums.get(&key) {
                        Some(&t) => t,
                        None => {
                            let t = self.push(Instr::Sum {
                                constant: 0.0,
                                terms: inner,
                            });
                            self.signed_sums.insert(key, t);
                            t
                        }
                    };
                    out.push((t, s0 * m));
                }
            }
        }
        out
    }

    fn lower(&mut self, id: Id, inputs: &FxHashMap<&Symbol, u32>) -> Operand {
        match self.g.node(id) {
            Node::Const(v) => Operand::Const(v.0),
            Node::Sym(s) => Operand::Input(inputs[s]),
            Node::Add { constant, terms } => {
                let terms: Vec<(Operand, f64)> =
                    terms.iter().map(|&(t, k)| (self.val[&t], k.0)).collect();
                let terms = self.factor_coefficients(terms);
                self.push(Instr::Sum {
                    constant: constant.0,
                    terms,
                })
            }
            Node::Mul { factors } => {
                let mut num = Vec::new();
                let mut den = Vec::new();
                for &(b, e) in factors {
                    let bo = self.val[&b];
                    if e > 0 {
                        num.push(self.power(bo, e));
                    } else if self.shared_recip.contains(&b) {
                        let r = match self.recips.get(&b) {
                            Some(&r) => r,
                            None => {
                                let r = self.push(Instr::Product {
                                    num: vec![],
                                    den: vec![bo],
                                });
                                self.recips.insert(b, r);
                                r
                            }
                        };
                        num.push(self.power(r, -e));
                    } else {
                        den.push(self.power(bo, -e));
                    }
                }
                if num.len() == 1 && den.is_empty() {
                    num[0]
                } else {
                    self.push(Instr::Product { num, den })
                }
            }
            Node::Unary(f, a) => {
                let a = self.val[a];
                self.push(Instr::Call(*f, a))
            }
            Node::Atan2(y, x) => {
                let (y, x) = (self.val[y], self.val[x]);
                self.push(Instr::Atan2(y, x))
            }
        }
    }
}

impl Program {
    /// Lowers the expressions `outputs` of `g` to a straight-line program.
    pub fn build(g: &Graph, outputs: &[Id]) -> Program {
        let order = g.reachable(outputs);
        let inputs: Vec<Symbol> = {
            let mut v: Vec<Symbol> = order
                .iter()
                .filter_map(|&id| g.as_symbol(id).cloned())
                .collect();
            v.sort();
            v
        };
        let index: FxHashMap<&Symbol, u32> = inputs
            .iter()
            .enumerate()
            .map(|(i, s)| (s, i as u32))
            .collect();
        // Bases divided by in more than one product get a shared reciprocal.
        let mut neg_uses: FxHashMap<Id, usize> = FxHashMap::default();
        for &id in &order {
            if let Node::Mul { factors } = g.node(id) {
                for &(b, e) in factors {
                    if e < 0 {
                        *neg_uses.entry(b).or_insert(0) += 1;
                    }
                }
            }
        }
        let shared_recip = neg_uses
            .into_iter()
            .filter(|&(_, n)| n > 1)
            .map(|(b, _)| b)
            .collect();
        let mut l = Lowering {
            g,
            instrs: Vec::new(),
            val: FxHashMap::with_capacity_and_hasher(order.len(), Default::default()),
            powers: FxHashMap::default(),
            recips: FxHashMap::default(),
            shared_recip,
            signed_sums: FxHashMap::default(),
        };
        for &id in &order {
            let o = l.lower(id, &index);
            l.val.insert(id, o);
        }
        let outputs: Vec<Operand> = outputs.iter().map(|o| l.val[o]).collect();
        let (instrs, outputs) = cse::run(l.instrs, outputs);
        Program {
            inputs,
            instrs,
            outputs,
        }
    }

    /// The input symbols, sorted; [`Operand::Input`]`(i)` is `inputs()[i]`.
    pub fn inputs(&self) -> &[Symbol] {
        &self.inputs
    }

    /// The instructions in execution order; instruction `i` defines [`Operand::Temp`]`(i)`.
    pub fn instrs(&self) -> &[Instr] {
        &self.instrs
    }

    /// The outputs, in the order given to [`Program::build`].
    pub fn outputs(&self) -> &[Operand] {
        &self.outputs
    }

    /// For every temporary, the index of the last instruction that reads it (`usize::MAX` when only
    /// an output reads it, `None` when nothing reads it).
    pub fn last_uses(&self) -> Vec<Option<usize>> {
        let mut last = vec![None; self.instrs.len()];
        for (i, ins) in self.instrs.iter().enumerate() {
            ins.for_each_operand(|o| {
                if let Operand::Temp(t) = o {
                    last[t as usize] = Some(i);
                }
            });
        }
        for o in &self.outputs {
            if let Operand::Temp(t) = *o {
                last[t as usize] = Some(usize::MAX);
            }
        }
        last
    }

    /// Operation counts by kind.
    pub fn op_counts(&self) -> OpCounts {
        op_counts_of(&self.instrs)
    }

    /// Evaluates the program in the documented operation order, with `env` giving the inputs.
    pub fn eval(&self, env: &dyn Fn(&Symbol) -> f64) -> Vec<f64> {
        let inputs: Vec<f64> = self.inputs.iter().map(env).collect();
        self.eval_inputs(&inputs)
    }

    /// Evaluates the program with the inputs given in the order of [`Program::inputs`]; a
    /// [`Instr::MulAdd`] rounds twice, as `a * b + c` (the `Unfused` kernels).
    pub fn eval_inputs(&self, inputs: &[f64]) -> Vec<f64> {
        self.eval_inputs_with(inputs, false)
    }

    /// Like [`Program::eval_inputs`], with [`Instr::MulAdd`] rounded once ([`f64::mul_add`]) when
    /// `fused` (the `Fused` kernels).
    pub fn eval_inputs_with(&self, inputs: &[f64], fused: bool) -> Vec<f64> {
        let mut t = Vec::with_capacity(self.instrs.len());
        let get = |t: &Vec<f64>, o: Operand| match o {
            Operand::Temp(i) => t[i as usize],
            Operand::Input(i) => inputs[i as usize],
            Operand::Const(c) => c,
        };
        for ins in &self.instrs {
            let v = match ins {
                Instr::Sum { constant, terms } => {
                    let mut it = terms.iter();
                    let mut acc = if *constant != 0.0 {
                        *constant
                    } else {
                        let &(o, k) = it.next().expect("sum without terms");
                        let x = get(&t, o);
                        if k == 1.0 {
                            x
                        } else if k == -1.0 {
                            -x
                        } else {
                            k * x
                        }
                    };
                    for &(o, k) in it {
                        let x = get(&t, o);
                        acc = if k == 1.0 {
                            acc + x
                        } else if k == -1.0 {
                            acc - x
                        } else if k > 0.0 {
                            acc + k * x
                        } else {
                            acc - (-k) * x
                        };
                    }
                    acc
                }
                Instr::Product { num, den } => {
                    let n = num.iter().map(|&o| get(&t, o)).reduce(|a, b| a * b);
                    let d = den.iter().map(|&o| get(&t, o)).reduce(|a, b| a * b);
                    match (n, d) {
                        (Some(n), None) => n,
                        (Some(n), Some(d)) => n / d,
                        (None, Some(d)) => 1.0 / d,
                        (None, None) => 1.0,
                    }
                }
                Instr::Call(f, a) => f.apply(get(&t, *a)),
                Instr::Atan2(y, x) => get(&t, *y).atan2(get(&t, *x)),
                Instr::MulAdd { a, b, c, negate } => {
                    let a = if *negate { -get(&t, *a) } else { get(&t, *a) };
                    if fused {
                        a.mul_add(get(&t, *b), get(&t, *c))
                    } else {
                        a * get(&t, *b) + get(&t, *c)
                    }
                }
            };
            t.push(v);
        }
        self.outputs.iter().map(|&o| get(&t, o)).collect()
    }
}

/// Operation counts of a list of instructions (see [`Program::op_counts`]).
fn op_counts_of(instrs: &[Instr]) -> OpCounts {
    let mut c = OpCounts::default();
    for ins in instrs {
        match ins {
            Instr::Sum { constant, terms } => {
                c.add += terms.len() - 1 + usize::from(*constant != 0.0);
                c.mul += terms.iter().filter(|t| t.1.abs() != 1.0).count();
                if *constant == 0.0 && terms[0].1 == -1.0 {
                    c.neg += 1;
                }
            }
            Instr::Product { num, den } => {
                c.mul += num.len().saturating_sub(1) + den.len().saturating_sub(1);
                c.div += usize::from(!den.is_empty());
            }
            Instr::Call(f, _) => match f {
                Func::Sqrt => c.sqrt += 1,
                Func::Sin | Func::Cos | Func::Tan | Func::Asin | Func::Acos | Func::Atan => {
                    c.trig += 1
                }
                Func::Exp | Func::Ln | Func::Sinh | Func::Cosh | Func::Tanh => c.other += 1,
            },
            Instr::Atan2(..) => c.trig += 1,
            Instr::MulAdd { .. } => c.fma += 1,
        }
    }
    c
}

/// Pairwise common-subexpression elimination across instructions, run after lowering.
///
mod cse;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::SymbolKind;

    #[test]
    fn powers_share_a_chain() {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let x2 = g.powi(x, 2);
        let x3 = g.powi(x, 3);
        let p = Program::build(&g, &[x2, x3]);
        assert_eq!(p.op_counts().mul, 2);
        assert_eq!(p.eval(&|_| 3.0), vec![9.0, 27.0]);
    }

    /// x⁸ by squaring: x², x⁴, x⁸ (three multiplications, not seven); x⁷ = x⁶·x on the chain.
    #[test]
    fn powers_are_made_by_squaring() {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let x8 = g.powi(x, 8);
        let p = Program::build(&g, &[x8]);
        assert_eq!(p.op_counts().mul, 3, "{:?}", p.instrs());
        assert_eq!(p.eval(&|_| 1.5), vec![1.5f64.powi(8)]);
        let x7 = g.powi(x, 7);
        let p = Program::build(&g, &[x7]);
        // x² , x³ = x²·x, x⁶ = (x³)², x⁷ = x⁶·x.
        assert_eq!(p.op_counts().mul, 4, "{:?}", p.instrs());
    }

    /// The text form names every count, and the multiply-adds only when there are some.
    #[test]
    fn op_counts_display() {
        let mut c = OpCounts {
            add: 3,
            mul: 2,
            ..OpCounts::default()
        };
        assert_eq!(
            c.to_string(),
            "3 add, 2 mul, 0 div, 0 sqrt, 0 trig, 0 other (5 flops)"
        );
        c.fma = 1;
        assert_eq!(
            c.to_string(),
            "3 add, 2 mul, 0 div, 0 sqrt, 0 trig, 0 other, 1 fma (7 flops)"
        );
    }

    #[test]
    fn shared_reciprocal() {
        let mut g = Graph::new();
        let a = g.sym(SymbolKind::Coord, "q", 0);
        let b = g.sym(SymbolKind::Coord, "q", 1);
        let d = g.sym(SymbolKind::Coord, "q", 2);
        let x = g.div(a, d);
        let y = g.div(b, d);
        let p = Program::build(&g, &[x, y]);
        let c = p.op_counts();
        assert_eq!((c.div, c.mul), (1, 2));
    }

    #[test]
    fn equal_coefficients_are_factored_and_shared() {
        // y0 = 0.5a − 0.5b + c, y1 = 0.5a − 0.5b + 2c: one shared (a − b), one mul by 0.5 each.
        let mut g = Graph::new();
        let a = g.sym(SymbolKind::Coord, "q", 0);
        let b = g.sym(SymbolKind::Coord, "q", 1);
        let c = g.sym(SymbolKind::Coord, "q", 2);
        let y0 = g.linear_combination(0.0, &[(a, 0.5), (b, -0.5), (c, 1.0)]);
        let y1 = g.linear_combination(0.0, &[(a, 0.5), (b, -0.5), (c, 2.0)]);
        let p = Program::build(&g, &[y0, y1]);
        let k = p.op_counts();
        assert_eq!((k.add, k.mul), (3, 3), "{k}");
        let v = p.eval(&|s| [3.0, 1.0, 10.0][s.index as usize]);
        assert_eq!(v, vec![11.0, 21.0]);
    }

    #[test]
    fn shared_sub_products_and_sub_sums_are_computed_once() {
        // a·b·c and a·b·d share a·b; (a + b + c) and (a + b − d)·… share a + b.
        let mut g = Graph::new();
        let v: Vec<Id> = (0..4).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        let (a, b, c, d) = (v[0], v[1], v[2], v[3]);
        let p0 = g.product(&[a, b, c]);
        let p1 = g.product(&[a, b, d]);
        let s0 = g.sum(&[a, b, c]);
        let s1 = g.linear_combination(0.0, &[(a, 1.0), (b, 1.0), (d, -1.0)]);
        let outs = [p0, p1, s0, s1];
        let p = Program::build(&g, &outs);
        let k = p.op_counts();
        assert_eq!((k.mul, k.add), (3, 3), "{k}");
        let env = |s: &Symbol| [1.5, -2.0, 0.25, 3.0][s.index as usize];
        let want: Vec<f64> = outs.iter().map(|&o| g.eval(o, &env)).collect();
        assert_eq!(p.eval(&env), want);
    }

    #[test]
    fn horner_factoring_keeps_values() {
        // x·a + x·b + x·c·d + e: x is factored out of the three products.
        let mut g = Graph::new();
        let v: Vec<Id> = (0..6).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        let t0 = g.mul(v[0], v[1]);
        let t1 = g.mul(v[0], v[2]);
        let t2 = g.product(&[v[0], v[3], v[4]]);
        let s = g.sum(&[t0, t1, t2, v[5]]);
        let p = Program::build(&g, &[s]);
        assert!(p.op_counts().mul <= 3, "{}", p.op_counts());
        let env = |s: &Symbol| [0.5, 1.25, -3.0, 2.0, 0.75, -1.0][s.index as usize];
        let (u, w) = (p.eval(&env)[0], g.eval(s, &env));
        assert!((u - w).abs() <= 1e-15 * w.abs().max(1.0), "{u} vs {w}");
    }

    /// Every kind of instruction, counted by hand.
    #[test]
    fn op_counts_count_each_kind_of_instruction() {
        use Operand::{Input, Temp};
        let inputs = (0..5)
            .map(|i| Symbol::new(SymbolKind::Coord, "q", i))
            .collect();
        let p = Program {
            inputs,
            instrs: vec![
                // 2 + x − 3y + z: 3 additions, 1 multiplication; a leading −1 term after a
                // constant is a subtraction, not a negation.
                Instr::Sum {
                    constant: 2.0,
                    terms: vec![(Input(0), -1.0), (Input(1), -3.0), (Input(2), 1.0)],
                },
                // −x + y: 1 addition, 1 negation.
                Instr::Sum {
                    constant: 0.0,
                    terms: vec![(Input(0), -1.0), (Input(1), 1.0)],
                },
                // a·b·c / (d·e): 2 + 1 multiplications, 1 division.
                Instr::Product {
                    num: vec![Input(0), Input(1), Input(2)],
                    den: vec![Input(3), Input(4)],
                },
                Instr::Call(Func::Sqrt, Temp(0)),
                Instr::Call(Func::Sin, Temp(1)),
                Instr::Call(Func::Atan, Temp(1)),
                Instr::Call(Func::Exp, Temp(2)),
                Instr::Atan2(Temp(3), Temp(4)),
                Instr::MulAdd {
                    a: Temp(5),
                    b: Temp(6),
                    c: Temp(7),
                    negate: true,
                },
            ],
            outputs: vec![Temp(8)],
        };
        let want = OpCounts {
            add: 4,
            mul: 4,
            div: 1,
            neg: 1,
            sqrt: 1,
            trig: 3,
            other: 1,
            fma: 1,
        };
        assert_eq!(p.op_counts(), want);
        assert_eq!(want.flops(), 4 + 4 + 1 + 1 + 3 + 1 + 2);
        assert_eq!(want.instructions(), 4 + 4 + 1 + 1 + 3 + 1 + 1);
    }

    /// The last reader of each temporary: an instruction, an output (`usize::MAX`) or none.
    #[test]
    fn last_uses_name_the_last_reader() {
        let mut g = Graph::new();
        let a = g.sym(SymbolKind::Coord, "q", 0);
        let s = g.sin(a);
        let c = g.cos(s);
        let t = g.tan(s);
        let p = Program::build(&g, &[c, t, s]);
        // sin, cos, tan in this order; sin is read by both and is an output itself.
        assert_eq!(p.instrs().len(), 3);
        assert_eq!(
            p.last_uses(),
            vec![Some(usize::MAX), Some(usize::MAX), Some(usize::MAX)]
        );
        let p = Program::build(&g, &[c, t]);
        assert_eq!(
            p.last_uses(),
            vec![Some(2), Some(usize::MAX), Some(usize::MAX)]
        );
    }

    #[test]
    fn dead_code_is_dropped() {
        let mut g = Graph::new();
        let a = g.sym(SymbolKind::Coord, "q", 0);
        let _unused = g.sin(a);
        let c = g.cos(a);
        let p = Program::build(&g, &[c]);
        assert_eq!(p.instrs().len(), 1);
        assert_eq!(p.inputs().len(), 1);
    }
}
