//! Multiply-add fusion: the last pass before emission for kernels that run with hardware FMA.
//!
//! Scalar double arithmetic issues on two execution ports of current x86-64 cores, so a kernel of
//! a few hundred dependent-but-parallel operations runs at about two operations per cycle: its
//! time is its instruction count. A fused multiply-add `±a·b + c` does the work of two
//! instructions in one. [`Program::fuse_multiply_adds`] rewrites every [`Instr::Sum`] into a
//! chain of [`Instr::MulAdd`]s:
//!
//! - a term `k·x` with `|k| ≠ 1` becomes `fma(k, x, acc)`;
//! - a term `±p` whose product `p = x₁·…·xₙ` (no denominator) is read only as `±1` terms of sums
//!   becomes `fma(±(x₁·…·xₙ₋₁), xₙ, acc)`; `p` itself disappears (when it is read by several sums,
//!   each gets its own multiply-add: one multiplication fewer, no extra instruction);
//! - a term `k·(x·y)` becomes `fma(±(|k|·x), y, acc)` when the scaled factor `|k|·x` serves at
//!   least two such products (the `(2/d)·aᵢ` of the closed-form A⁻¹): one multiplication for all
//!   of them instead of one per product;
//! - a sum read only once, as a `±1` term of another sum, is not computed on its own: its terms
//!   join the other chain (a chain of products needs a multiplication to start, a chain with a
//!   plain term does not);
//! - the chain starts from the constant or a `±1` term that is no product (no instruction), else
//!   from a coefficient term or a product (one multiplication); the other terms follow in the order
//!   in which their operands are ready (estimated latencies), so that the chain does not wait for
//!   a late operand while earlier ones are available; runs of `±1` terms stay one sum.
//!
//! The values are the same up to rounding (each multiply-add rounds once; the [`Program`]
//! interpreter evaluates both roundings, [`Program::eval_inputs_with`]), the schedule is the same
//! (new instructions take the place of the sum they replace), and instructions that came out
//! identical (chains of different sums that start with the same scaled term) are merged.

use super::{key, Instr, Operand, OperandKey, Program};
use rustc_hash::FxHashMap;

impl Program {
    /// The same computation with multiply-adds (see the [module docs](self)).
    pub fn fuse_multiply_adds(&self) -> Program {
        let reads = Reads::of(self);
        let scaled_choice = scaled_choices(&self.instrs, &reads);
        let n = self.instrs.len();
        let mut f = Fuser {
            instrs: &self.instrs,
            reads,
            scaled_choice,
            inlined: vec![None; n],
            scaled_factor: FxHashMap::default(),
            out: Out {
                instrs: Vec::with_capacity(n),
                ready: Vec::with_capacity(n),
            },
            map: vec![Operand::Const(f64::NAN); n],
            factors: vec![None; n],
        };
        for i in 0..n {
            f.instr(i);
        }
        let outputs = self.outputs.iter().map(|&o| f.m(o)).collect();
        // Items that cancelled may leave the instructions that made them unread.
        let (instrs, outputs) = drop_unread(f.out.instrs, outputs);
        // Chains of different sums may start with the same scaled term (`8·x + a`, `8·x − b`).
        let (instrs, outputs) = super::cse::value_numbering(instrs, outputs);
        Program {
            inputs: self.inputs.clone(),
            instrs,
            outputs,
        }
    }
}

/// Drops the instructions that no output needs, keeping the order of the others (operands come
/// before their readers, so one backward sweep finds them), and renumbers the temporaries.
fn drop_unread(instrs: Vec<Instr>, outputs: Vec<Operand>) -> (Vec<Instr>, Vec<Operand>) {
    let mut needed = vec![false; instrs.len()];
    for o in &outputs {
        if let Operand::Temp(t) = *o {
            needed[t as usize] = true;
        }
    }
    for i in (0..instrs.len()).rev() {
        if needed[i] {
            instrs[i].for_each_operand(|o| {
                if let Operand::Temp(t) = o {
                    needed[t as usize] = true;
                }
            });
        }
    }
    if needed.iter().all(|&n| n) {
        return (instrs, outputs);
    }
    let mut new_index = vec![u32::MAX; instrs.len()];
    let mut kept = Vec::with_capacity(instrs.len());
    for (i, mut ins) in instrs.into_iter().enumerate() {
        if needed[i] {
            super::cse::map_operands(&mut ins, &|o| match o {
                Operand::Temp(t) => Operand::Temp(new_index[t as usize]),
                o => o,
            });
            new_index[i] = kept.len() as u32;
            kept.push(ins);
        }
    }
    let outputs = outputs
        .into_iter()
        .map(|o| match o {
            Operand::Temp(t) => Operand::Temp(new_index[t as usize]),
            o => o,
        })
        .collect();
    (kept, outputs)
}

/// How each temporary is read: as a ±1 term of a sum, as a k·t term (the coefficients), and
/// any other way (outputs included).
struct Reads {
    unit: Vec<usize>,
    scaled: Vec<Vec<f64>>,
    other: Vec<usize>,
}

impl Reads {
    fn of(p: &Program) -> Reads {
        let n = p.instrs.len();
        let mut r = Reads {
            unit: vec![0; n],
            scaled: vec![Vec::new(); n],
            other: vec![0; n],
        };
        for ins in &p.instrs {
            match ins {
                Instr::Sum { terms, .. } => {
                    for &(o, k) in terms {
                        if let Operand::Temp(t) = o {
                            if k.abs() == 1.0 {
                                r.unit[t as usize] += 1;
                            } else {
                                r.scaled[t as usize].push(k);
                            }
                        }
                    }
                }
                _ => ins.for_each_operand(|o| {
                    if let Operand::Temp(t) = o {
                        r.other[t as usize] += 1;
                    }
                }),
            }
        }
        for &o in &p.outputs {
            if let Operand::Temp(t) = o {
                r.other[t as usize] += 1;
            }
        }
        r
    }
}

/// `(|k|, scaled factor, other factor)` of the products `x·y` that dissolve into
/// `fma(±(|k|·x), y, acc)`: read only as `k·(x·y)` (one |k|), where the scaled factor `|k|·x`
/// serves at least two such products (`(2/d)·aᵢ` for several aᵢ): one multiplication for the
/// shared factor instead of one per product.
fn scaled_choices(instrs: &[Instr], reads: &Reads) -> Vec<Option<(f64, Operand, Operand)>> {
    let scaled_pair = |i: usize| match &instrs[i] {
        Instr::Product { num, den } if num.len() == 2 && den.is_empty() && reads.other[i] == 0 => {
            let r = &reads.scaled[i];
            let k = r.first()?.abs();
            r.iter()
                .all(|c| c.abs() == k)
                .then_some((k.to_bits(), num[0], num[1]))
        }
        _ => None,
    };
    let n = instrs.len();
    let mut uses: FxHashMap<(u64, OperandKey), usize> = FxHashMap::default();
    for i in 0..n {
        if let Some((k, a, b)) = scaled_pair(i) {
            *uses.entry((k, key(a))).or_default() += 1;
            if b != a {
                *uses.entry((k, key(b))).or_default() += 1;
            }
        }
    }
    (0..n)
        .map(|i| {
            let (k, a, b) = scaled_pair(i)?;
            let (ua, ub) = (uses[&(k, key(a))], uses[&(k, key(b))]);
            let (x, y, u) = if ua >= ub { (a, b, ua) } else { (b, a, ub) };
            (u >= 2).then_some((f64::from_bits(k), x, y))
        })
        .collect()
}

/// The rewrite in progress: the old program, the decisions about its temporaries, and the new
/// program.
struct Fuser<'p> {
    instrs: &'p [Instr],
    reads: Reads,
    scaled_choice: Vec<Option<(f64, Operand, Operand)>>,
    /// The sums that join the chain of the sum reading them: their constant and items.
    inlined: Vec<Option<(f64, Vec<Item>)>>,
    /// The shared scaled factors `|k|·x`, made at their first use.
    scaled_factor: FxHashMap<(u64, OperandKey), Operand>,
    out: Out,
    /// Old temporary → new operand.
    map: Vec<Operand>,
    /// A dissolved product → its two factors instead.
    factors: Vec<Option<(Operand, Operand)>>,
}

impl Fuser<'_> {
    /// The new operand of an old one.
    fn m(&self, o: Operand) -> Operand {
        match o {
            Operand::Temp(t) => self.map[t as usize],
            o => o,
        }
    }

    /// Whether product `i` is not computed on its own: a scaled pair (see [`scaled_choices`]),
    /// or a product without denominator read only as ±1 terms of sums, which becomes
    /// `fma(±(x₁·…·xₙ₋₁), xₙ, acc)` in each.
    fn dissolves(&self, i: usize) -> bool {
        self.scaled_choice[i].is_some()
            || matches!(&self.instrs[i], Instr::Product { num, den } if num.len() >= 2 && den.is_empty())
                && self.reads.other[i] == 0
                && self.reads.scaled[i].is_empty()
                && self.reads.unit[i] > 0
    }

    /// Whether sum `i` is read once, as a ±1 term of another sum: its terms join the other
    /// chain instead (which saves the multiplication that starts a chain of products).
    fn inlines(&self, i: usize) -> bool {
        matches!(self.instrs[i], Instr::Sum { .. })
            && self.reads.unit[i] == 1
            && self.reads.scaled[i].is_empty()
            && self.reads.other[i] == 0
    }

    /// Rewrites instruction `i`.
    fn instr(&mut self, i: usize) {
        let instrs = self.instrs;
        match &instrs[i] {
            Instr::Product { .. } if self.scaled_choice[i].is_some() => {
                let (_, x, y) = self.scaled_choice[i].expect("scaled product");
                self.factors[i] = Some((self.m(x), self.m(y)));
            }
            Instr::Product { num, .. } if self.dissolves(i) => {
                let last = self.m(num[num.len() - 1]);
                let first = if num.len() == 2 {
                    self.m(num[0])
                } else {
                    let head = num[..num.len() - 1].iter().map(|&o| self.m(o)).collect();
                    self.out.push(Instr::Product {
                        num: head,
                        den: Vec::new(),
                    })
                };
                self.factors[i] = Some((first, last));
            }
            Instr::Sum { constant, terms } => {
                let (constant, items) = self.sum_items(*constant, terms);
                if self.inlines(i) {
                    self.inlined[i] = Some((constant, items));
                } else {
                    self.map[i] = self.out.chain(constant, items);
                }
            }
            other => {
                let mut ins = other.clone();
                super::cse::map_operands(&mut ins, &|o| self.m(o));
                self.map[i] = self.out.push(ins);
            }
        }
    }

    /// The constant and the chain items of `constant + Σ terms`: inlined sums spliced in,
    /// dissolved products as multiply-add items, coefficient terms as `fma(k, x, ·)`.
    fn sum_items(&mut self, mut constant: f64, terms: &[(Operand, f64)]) -> (f64, Vec<Item>) {
        let mut items: Vec<Item> = Vec::with_capacity(terms.len());
        for &(o, k) in terms {
            items.push(match o {
                Operand::Temp(t) if k.abs() == 1.0 && self.inlined[t as usize].is_some() => {
                    // A sum read only here: its terms join this chain.
                    let (c, sub) = self.inlined[t as usize].take().expect("inlined sum");
                    constant += k * c;
                    items.extend(sub.into_iter().map(|it| match it {
                        Item::Unit(o, j) => Item::Unit(o, k * j),
                        Item::Fused(a, b, neg) => Item::Fused(a, b, neg != (k < 0.0)),
                    }));
                    continue;
                }
                Operand::Temp(t) if k.abs() == 1.0 && self.factors[t as usize].is_some() => {
                    let (a, b) = self.factors[t as usize].expect("dissolved product");
                    Item::Fused(a, b, k < 0.0)
                }
                Operand::Temp(t) if self.factors[t as usize].is_some() => {
                    let (x, y) = self.factors[t as usize].expect("dissolved product");
                    let out = &mut self.out;
                    let s = *self
                        .scaled_factor
                        .entry((k.abs().to_bits(), key(x)))
                        .or_insert_with(|| {
                            out.push(Instr::Sum {
                                constant: 0.0,
                                terms: vec![(x, k.abs())],
                            })
                        });
                    Item::Fused(s, y, k < 0.0)
                }
                _ if k.abs() != 1.0 => Item::Fused(Operand::Const(k), self.m(o), false),
                _ => Item::Unit(self.m(o), k),
            });
        }
        cancel_opposites(&mut items);
        (constant, items)
    }
}

/// Removes the pairs of items that cancel exactly, `k·x` and `−k·x` or `a·b` and `−a·b`, which
/// splicing an inlined sum into a chain can bring together (`(x + y) − x`, where the two sums
/// were separate instructions). Without this the chain would compute `x − x` (exactly 0 for a
/// finite x, and an instruction for nothing). Linear in the number of items.
fn cancel_opposites(items: &mut Vec<Item>) {
    /// An item as (its value up to sign, whether it is negated).
    fn signed(it: &Item) -> ((bool, OperandKey, OperandKey), bool) {
        match *it {
            Item::Unit(o, k) => ((false, key(o), key(Operand::Const(1.0))), k < 0.0),
            Item::Fused(Operand::Const(k), x, neg) => (
                (true, key(Operand::Const(k.abs())), key(x)),
                neg != (k < 0.0),
            ),
            Item::Fused(a, b, neg) => ((true, key(a), key(b)), neg),
        }
    }
    if items.len() < 2 {
        return;
    }
    // Per value, the indices of its items not yet cancelled, all of one sign.
    let mut open: FxHashMap<(bool, OperandKey, OperandKey), (bool, Vec<usize>)> =
        FxHashMap::default();
    let mut keep = vec![true; items.len()];
    for (i, it) in items.iter().enumerate() {
        let (value, negative) = signed(it);
        let entry = open.entry(value).or_insert((negative, Vec::new()));
        if entry.0 != negative {
            if let Some(j) = entry.1.pop() {
                keep[i] = false;
                keep[j] = false;
                continue;
            }
            entry.0 = negative;
        }
        entry.1.push(i);
    }
    let mut i = 0;
    items.retain(|_| {
        i += 1;
        keep[i - 1]
    });
}

/// A term of a sum being rewritten.
#[derive(Copy, Clone)]
enum Item {
    /// `k·x` with `k = ±1`.
    Unit(Operand, f64),
    /// `±a·b` (a coefficient term `k·x` is `Fused(k, x, false)`).
    Fused(Operand, Operand, bool),
}

/// Latencies (cycles) of the operations, for ordering the terms of a chain: a term whose
/// operands are ready late joins the chain late, so the chain is not waiting for it.
const LAT_ARITH: u32 = 4;
const LAT_DIV: u32 = 14;
const LAT_CALL: u32 = 20;

/// The program being built, with the estimated time at which each temporary is ready.
struct Out {
    instrs: Vec<Instr>,
    ready: Vec<u32>,
}

impl Out {
    fn ready(&self, o: Operand) -> u32 {
        match o {
            Operand::Temp(t) => self.ready[t as usize],
            _ => 0,
        }
    }

    fn item_ready(&self, it: &Item) -> u32 {
        match *it {
            Item::Unit(o, _) => self.ready(o),
            Item::Fused(a, b, _) => self.ready(a).max(self.ready(b)),
        }
    }

    fn push(&mut self, ins: Instr) -> Operand {
        let mut r = 0;
        ins.for_each_operand(|o| r = r.max(self.ready(o)));
        let lat = match &ins {
            Instr::Sum { terms, .. } => LAT_ARITH * terms.len() as u32,
            Instr::Product { num, den } => {
                LAT_ARITH * num.len() as u32 + if den.is_empty() { 0 } else { LAT_DIV }
            }
            Instr::MulAdd { .. } => LAT_ARITH,
            Instr::Call(..) | Instr::Atan2(..) => LAT_CALL,
        };
        self.instrs.push(ins);
        self.ready.push(r + lat);
        Operand::Temp(self.instrs.len() as u32 - 1)
    }

    /// `constant + Σ items` as a chain: it starts from the constant or the earliest ±1 term (no
    /// instruction), else from the earliest product or coefficient term (one multiplication);
    /// the other terms follow in the order in which they are ready, runs of ±1 terms as one
    /// sum, products and coefficient terms as multiply-adds. Without products or coefficients
    /// the sum stays as it is.
    fn chain(&mut self, constant: f64, mut items: Vec<Item>) -> Operand {
        if items.is_empty() {
            // Every term cancelled (see `cancel_opposites`).
            return Operand::Const(constant);
        }
        if items.iter().all(|it| matches!(it, Item::Unit(..))) {
            let terms = items
                .into_iter()
                .map(|it| match it {
                    Item::Unit(o, k) => (o, k),
                    Item::Fused(..) => unreachable!(),
                })
                .collect();
            return self.push(Instr::Sum { constant, terms });
        }
        // Stable sort: ties keep the order of the sum.
        items.sort_by_key(|it| self.item_ready(it));
        let first_unit = items
            .iter()
            .position(|it| matches!(it, Item::Unit(_, k) if *k == 1.0))
            .or_else(|| items.iter().position(|it| matches!(it, Item::Unit(..))));
        let mut acc = if constant != 0.0 {
            Operand::Const(constant)
        } else if let Some(j) = first_unit {
            match items.remove(j) {
                Item::Unit(o, 1.0) => o,
                Item::Unit(o, k) => self.push(Instr::Sum {
                    constant: 0.0,
                    terms: vec![(o, k)],
                }),
                Item::Fused(..) => unreachable!(),
            }
        } else {
            let j = items
                .iter()
                .position(|it| {
                    matches!(
                        it,
                        Item::Fused(Operand::Const(_), _, _) | Item::Fused(_, _, false)
                    )
                })
                .unwrap_or(0);
            match items.remove(j) {
                // A coefficient term of a sum inlined with −1 carries `negate`.
                Item::Fused(Operand::Const(k), x, negate) => self.push(Instr::Sum {
                    constant: 0.0,
                    terms: vec![(x, if negate { -k } else { k })],
                }),
                Item::Fused(a, b, negate) => {
                    let p = self.push(Instr::Product {
                        num: vec![a, b],
                        den: Vec::new(),
                    });
                    if negate {
                        self.push(Instr::Sum {
                            constant: 0.0,
                            terms: vec![(p, -1.0)],
                        })
                    } else {
                        p
                    }
                }
                Item::Unit(..) => unreachable!(),
            }
        };
        let mut units: Vec<(Operand, f64)> = Vec::new();
        for it in items {
            match it {
                Item::Unit(o, k) => units.push((o, k)),
                Item::Fused(a, b, negate) => {
                    acc = self.add_units(acc, &mut units);
                    acc = self.push(Instr::MulAdd {
                        a,
                        b,
                        c: acc,
                        negate,
                    });
                }
            }
        }
        self.add_units(acc, &mut units)
    }

    /// `acc + Σ units` (no instruction without units).
    fn add_units(&mut self, acc: Operand, units: &mut Vec<(Operand, f64)>) -> Operand {
        if units.is_empty() {
            return acc;
        }
        let mut terms = vec![(acc, 1.0)];
        terms.append(units);
        self.push(Instr::Sum {
            constant: 0.0,
            terms,
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::{Graph, Symbol, SymbolKind};
    use crate::program::{Instr, Operand, Program};
    use rand::{Rng, SeedableRng};

    /// Every instruction of `p` is read (by a later one or as an output): nothing dead is left.
    fn assert_all_read(p: &Program) {
        let mut read = vec![false; p.instrs().len()];
        let mut mark = |o: Operand| {
            if let Operand::Temp(t) = o {
                read[t as usize] = true;
            }
        };
        for ins in p.instrs() {
            ins.for_each_operand(&mut mark);
        }
        p.outputs().iter().for_each(|&o| mark(o));
        assert!(
            read.iter().all(|&r| r),
            "unread instructions: {:?}",
            p.instrs()
        );
    }

    /// Random polynomials of a few inputs with small integer coefficients: evaluated at small
    /// integers every operation is exact, so the fused and the unfused program must agree bit for
    /// bit, with either rounding of the multiply-adds.
    #[test]
    fn fused_programs_compute_the_same_polynomials() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut fused_any, mut checked) = (0, 0);
        for _ in 0..200 {
            let mut g = Graph::new();
            let xs: Vec<_> = (0..4)
                .map(|i| g.symbol(Symbol::new(SymbolKind::Coord, "x", i)))
                .collect();
            let mut pool = xs.clone();
            for _ in 0..8 {
                // Factors of inputs, so that the degree (and the size of the values) grows slowly.
                let a = xs[rng.gen_range(0..xs.len())];
                let b = pool[rng.gen_range(0..pool.len())];
                let c = pool[rng.gen_range(0..pool.len())];
                let x = xs[rng.gen_range(0..xs.len())];
                let k = g.num(f64::from(rng.gen_range(-3i32..=3)));
                let e = match rng.gen_range(0..3) {
                    0 => {
                        let ab = g.mul(a, b);
                        let kc = g.mul(k, c);
                        g.add(ab, kc)
                    }
                    1 => {
                        let ab = g.mul(a, b);
                        let abx = g.mul(ab, x);
                        let d = g.sub(k, abx);
                        g.add(d, c)
                    }
                    _ => {
                        let kb = g.mul(k, b);
                        let s = g.add(c, kb);
                        g.mul(s, x)
                    }
                };
                pool.push(e);
            }
            let outs: Vec<_> = pool[pool.len() - 4..].to_vec();
            let p = Program::build(&g, &outs);
            let f = p.fuse_multiply_adds();
            let n_fma = f
                .instrs()
                .iter()
                .filter(|i| matches!(i, Instr::MulAdd { .. }))
                .count();
            fused_any += n_fma;
            assert_all_read(&f);
            assert_eq!(f.op_counts().fma, n_fma);
            assert!(f.op_counts().instructions() <= p.op_counts().instructions());
            for _ in 0..4 {
                let inputs: Vec<f64> = (0..p.inputs().len())
                    .map(|_| f64::from(rng.gen_range(-3i32..=3)))
                    .collect();
                let want = p.eval_inputs(&inputs);
                // Exact only while every value stays below 2⁵³ (checked on the outputs, with
                // margin for the intermediates).
                if want.iter().any(|v| v.abs() > 2f64.powi(40)) {
                    continue;
                }
                checked += 1;
                assert_eq!(f.eval_inputs_with(&inputs, false), want);
                assert_eq!(f.eval_inputs_with(&inputs, true), want);
            }
        }
        assert!(fused_any > 200, "only {fused_any} multiply-adds");
        assert!(checked > 600, "only {checked} exact samples");
    }

    #[test]
    fn a_scaled_factor_shared_by_products_is_made_once() {
        // eᵢ = bᵢ − 2·d·aᵢ (i = 0..3): one 2·d and three multiply-adds instead of three
        // products and three multiply-adds.
        let mut g = Graph::new();
        let x: Vec<_> = (0..7)
            .map(|i| g.symbol(Symbol::new(SymbolKind::Coord, "x", i)))
            .collect();
        let m2 = g.num(-2.0);
        let outs: Vec<_> = (0..3)
            .map(|i| {
                let da = g.mul(x[0], x[1 + i]);
                let s = g.mul(m2, da);
                g.add(x[4 + i], s)
            })
            .collect();
        let p = Program::build(&g, &outs);
        let f = p.fuse_multiply_adds();
        let c = f.op_counts();
        assert_eq!((c.mul, c.fma, c.add), (1, 3, 0), "{:?}", f.instrs());
        let v = [3.0, -1.5, 2.0, 0.25, 7.0, -4.0, 0.5];
        assert_eq!(f.eval_inputs_with(&v, true), p.eval_inputs(&v));
    }

    #[test]
    fn terms_of_an_inlined_sum_that_cancel_the_chains_are_dropped() {
        // t0 = x0 + x1·x2 (read once: inlined), t1 = 3·x3, out = t0 − x0 + x3 − t1 + 3·x3 − x1·x2
        // as two instructions, the way coefficient factoring can leave them: the fused chain must
        // not compute x0 − x0, 3·x3 − 3·x3 or x1·x2 − x1·x2. What is left is x3, exactly.
        use super::super::Operand::{Const, Input, Temp};
        let inputs = (0..4)
            .map(|i| Symbol::new(SymbolKind::Coord, "x", i))
            .collect();
        let p = Program {
            inputs,
            instrs: vec![
                Instr::Product {
                    num: vec![Input(1), Input(2)],
                    den: vec![],
                },
                Instr::Sum {
                    constant: 0.0,
                    terms: vec![(Input(0), 1.0), (Temp(0), 1.0)],
                },
                Instr::Sum {
                    constant: 0.5,
                    terms: vec![
                        (Temp(1), 1.0),
                        (Input(0), -1.0),
                        (Input(3), 1.0),
                        (Input(3), -3.0),
                        (Input(3), 3.0),
                        (Temp(0), -1.0),
                    ],
                },
            ],
            outputs: vec![Temp(2), Const(2.0)],
        };
        let f = p.fuse_multiply_adds();
        let x = [1e300, -3.5, 7.25, 0.1];
        assert_eq!(f.eval_inputs_with(&x, true), [0.5 + 0.1, 2.0]);
        assert_eq!(f.op_counts().instructions(), 1, "{:?}", f.instrs());
        assert_all_read(&f);
        // And when everything cancels, no instruction at all: the constant.
        let q = Program {
            inputs: p.inputs.clone(),
            instrs: vec![
                Instr::Sum {
                    constant: 0.0,
                    terms: vec![(Input(0), 1.0), (Input(1), 2.0)],
                },
                Instr::Sum {
                    constant: 0.25,
                    terms: vec![(Temp(0), -1.0), (Input(0), 1.0), (Input(1), 2.0)],
                },
            ],
            outputs: vec![Temp(1)],
        };
        let f = q.fuse_multiply_adds();
        assert_eq!(f.instrs().len(), 0, "{:?}", f.instrs());
        assert_eq!(f.eval_inputs_with(&x, false), [0.25]);
    }

    /// ±1 terms stay additions: x0 + x1 + 2·x2 is one addition and one multiply-add, not
    /// multiply-adds by 1.
    #[test]
    fn unit_terms_are_added_not_multiplied() {
        let mut g = Graph::new();
        let x: Vec<_> = (0..3)
            .map(|i| g.symbol(Symbol::new(SymbolKind::Coord, "x", i)))
            .collect();
        let e = g.linear_combination(0.0, &[(x[0], 1.0), (x[1], -1.0), (x[2], 2.0)]);
        let p = Program::build(&g, &[e]);
        let f = p.fuse_multiply_adds();
        let c = f.op_counts();
        assert_eq!((c.add, c.mul, c.fma), (1, 0, 1), "{:?}", f.instrs());
        let v = [1.5, -2.0, 0.25];
        assert_eq!(f.eval_inputs_with(&v, true), [1.5 + 2.0 + 0.5]);
    }

    /// A term whose operand is ready late (after a square root) joins the chain last, so the
    /// chain does not wait for it: x0·x1 + √x2·x3 + x4·x5 ends with the multiply-add of √x2.
    #[test]
    fn late_operands_join_the_chain_last() {
        let mut g = Graph::new();
        let x: Vec<_> = (0..6)
            .map(|i| g.symbol(Symbol::new(SymbolKind::Coord, "x", i)))
            .collect();
        let r = g.sqrt(x[2]);
        let terms = [g.mul(x[0], x[1]), g.mul(r, x[3]), g.mul(x[4], x[5])];
        let e = g.sum(&terms);
        let p = Program::build(&g, &[e]);
        let f = p.fuse_multiply_adds();
        let Operand::Temp(last) = f.outputs()[0] else {
            panic!("{:?}", f.instrs())
        };
        let Instr::MulAdd { a, b, .. } = f.instrs()[last as usize] else {
            panic!("{:?}", f.instrs())
        };
        let sqrt_at = f
            .instrs()
            .iter()
            .position(|i| matches!(i, Instr::Call(..)))
            .expect("the square root");
        assert!(
            [a, b].contains(&Operand::Temp(sqrt_at as u32)),
            "{:?}",
            f.instrs()
        );
    }

    #[test]
    fn coefficient_terms_and_single_use_products_fuse() {
        // 2·a + b·c − d·e  →  t = 2·a; t = fma(b, c, t); fma(−d, e, t)
        let mut g = Graph::new();
        let s: Vec<_> = (0..5)
            .map(|i| g.symbol(Symbol::new(SymbolKind::Coord, "x", i)))
            .collect();
        let two = g.num(2.0);
        let a2 = g.mul(two, s[0]);
        let bc = g.mul(s[1], s[2]);
        let de = g.mul(s[3], s[4]);
        let sum = g.add(a2, bc);
        let e = g.sub(sum, de);
        let p = Program::build(&g, &[e]);
        let f = p.fuse_multiply_adds();
        let c = f.op_counts();
        assert_eq!((c.mul, c.add, c.fma), (1, 0, 2), "{:?}", f.instrs());
        assert_eq!(c.flops(), p.op_counts().flops());
        let x = [1.5, -2.25, 3.0, 0.5, 7.0];
        assert_eq!(f.eval_inputs_with(&x, false), p.eval_inputs(&x));
    }
}
