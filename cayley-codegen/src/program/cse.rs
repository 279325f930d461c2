//! Pairwise common-subexpression elimination on straight-line programs.
//!
//! The DAG's canonical products and sums are flat (`a·b·c` is one three-factor product), so a
//! sub-product `a·b` that several products contain, or a sub-sum `±(a ± b)` that several sums
//! contain, is computed again in each. This pass finds them greedily, most frequent first: every
//! product containing both `a` and `b` gets one new factor `t = a·b` instead (a pair present in
//! `c` products saves `c − 1` multiplications); every sum containing `k·a` and `±k·b` gets the
//! term `k·t` with `t = a ± b` (saves `c − 1` additions and, for `|k| ≠ 1`, `c` multiplications).
//! New pairs may contain earlier ones (`(a·b)·c`), so shared sub-products of any length are found.
//! An instruction that already is exactly the pair is reused. Ties are broken by operand order,
//! so the result is deterministic. Finally the instructions are re-scheduled (dependencies first,
//! otherwise in the original order), renumbered, and unused ones dropped.

use super::{key, op_counts_of, Instr, Operand, OperandKey};
use rustc_hash::FxHashMap;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// `(smaller operand, larger operand, same sign)`.
type PairKey = (OperandKey, OperandKey, bool);

/// Which instructions the pass rewrites.
#[derive(Copy, Clone, PartialEq, Eq)]
enum Kind {
    Product,
    Sum,
}

/// The operands (with coefficients; 1 for products) of one instruction being rewritten.
struct Bag {
    instr: usize,
    items: Vec<(Operand, f64)>,
    /// Whether the instruction is nothing but its items (no denominator / no constant).
    pure: bool,
}

/// The distinct pairs of `items` that the pass can share: two different operands whose
/// coefficients have the same magnitude, with whether their signs agree; sorted.
///
/// The items are grouped by coefficient magnitude (one sort), so only pairs inside a group are
/// formed: O(k log k + p log p) for k items and p pairs instead of visiting all k² pairs (a sum
/// of thousands of terms with different coefficients has none).
fn pairs_of(items: &[(Operand, f64)]) -> Vec<PairKey> {
    // (|k| bits, operand, k > 0), sorted and without repeats: a group per magnitude, each sorted
    // by operand, so that `x ≤ y` below.
    let mut e: Vec<(u64, OperandKey, bool)> = items
        .iter()
        .map(|&(o, k)| (k.abs().to_bits(), key(o), k > 0.0))
        .collect();
    e.sort_unstable();
    e.dedup();
    let mut v = Vec::new();
    for group in e.chunk_by(|a, b| a.0 == b.0) {
        for (i, &(_, x, sx)) in group.iter().enumerate() {
            for &(_, y, sy) in &group[i + 1..] {
                if x != y {
                    v.push((x, y, sx == sy));
                }
            }
        }
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// The pairs of `items` that involve position `i`, as `pairs_of` forms them (unsorted).
fn pairs_with(items: &[(Operand, f64)], i: usize, out: &mut Vec<PairKey>) {
    let (a, ka) = items[i];
    let x = key(a);
    for (j, &(b, kb)) in items.iter().enumerate() {
        if j == i || ka.abs().to_bits() != kb.abs().to_bits() {
            continue;
        }
        let y = key(b);
        if x == y {
            continue;
        }
        let same = (ka > 0.0) == (kb > 0.0);
        out.push(if x < y { (x, y, same) } else { (y, x, same) });
    }
}

/// True when no two items have the same operand.
fn distinct_operands(items: &[(Operand, f64)]) -> bool {
    let mut k: Vec<OperandKey> = items.iter().map(|&(o, _)| key(o)).collect();
    k.sort_unstable();
    k.windows(2).all(|w| w[0] != w[1])
}

/// The bags containing one pair, ascending (most pairs are in one bag only: no allocation).
enum Members {
    One(u32),
    Many(Vec<u32>),
}

impl Members {
    fn as_slice(&self) -> &[u32] {
        match self {
            Members::One(b) => std::slice::from_ref(b),
            Members::Many(v) => v,
        }
    }

    fn len(&self) -> usize {
        self.as_slice().len()
    }
}

/// Every distinct pair gets a dense id; `members[id]` lists the bags containing it.
#[derive(Default)]
struct PairTable {
    ids: FxHashMap<PairKey, u32>,
    members: Vec<Members>,
}

impl PairTable {
    /// Adds bag `b` to the members of `p`; returns the pair's id and its new member count.
    fn insert(&mut self, p: PairKey, b: usize) -> (usize, usize) {
        let b = b as u32;
        let next = self.members.len() as u32;
        let id = *self.ids.entry(p).or_insert(next) as usize;
        if id == next as usize {
            self.members.push(Members::One(b));
            return (id, 1);
        }
        let m = &mut self.members[id];
        match m {
            Members::One(a) if *a == b => {}
            Members::One(a) => {
                let a = *a;
                *m = Members::Many(if a < b { vec![a, b] } else { vec![b, a] });
            }
            Members::Many(v) => {
                if let Err(pos) = v.binary_search(&b) {
                    v.insert(pos, b);
                }
            }
        }
        (id, m.len())
    }

    fn remove(&mut self, p: &PairKey, b: usize) {
        let b = b as u32;
        if let Some(&id) = self.ids.get(p) {
            match &mut self.members[id as usize] {
                m @ Members::One(_) if m.as_slice() == [b] => *m = Members::Many(Vec::new()),
                Members::One(_) => {}
                Members::Many(v) => {
                    if let Ok(pos) = v.binary_search(&b) {
                        v.remove(pos);
                    }
                }
            }
        }
    }
}

/// The bags of the instructions `kind` rewrites (products of at least two factors, sums of at
/// least two terms).
fn bags_of(instrs: &[Instr], kind: Kind) -> Vec<Bag> {
    let mut bags: Vec<Bag> = Vec::new();
    for (i, ins) in instrs.iter().enumerate() {
        match (kind, ins) {
            (Kind::Product, Instr::Product { num, den }) if num.len() >= 2 => bags.push(Bag {
                instr: i,
                items: num.iter().map(|&o| (o, 1.0)).collect(),
                pure: den.is_empty(),
            }),
            (Kind::Sum, Instr::Sum { constant, terms }) if terms.len() >= 2 => bags.push(Bag {
                instr: i,
                items: terms.clone(),
                pure: *constant == 0.0,
            }),
            _ => {}
        }
    }
    bags
}

/// The position of the first item with operand key `k` (other than `skip`).
fn find(items: &[(Operand, f64)], k: OperandKey, skip: Option<usize>) -> Option<usize> {
    items
        .iter()
        .enumerate()
        .position(|(i, &(o, _))| Some(i) != skip && key(o) == k)
}

/// The greedy pass over the bags of one kind: the pair table, the heap of pairs by member
/// count, and the bookkeeping of the bags rewritten so far.
struct Greedy {
    kind: Kind,
    bags: Vec<Bag>,
    table: PairTable,
    /// Bags whose operands are all different are updated incrementally (only the pairs of the
    /// removed and added items change); the others recompute their pairs.
    distinct: Vec<bool>,
    heap: BinaryHeap<(usize, Reverse<PairKey>, usize)>,
    dirty: Vec<bool>,
    gone: Vec<PairKey>,
    added: Vec<PairKey>,
}

impl Greedy {
    fn new(bags: Vec<Bag>, kind: Kind) -> Self {
        let mut table = PairTable::default();
        for (b, bag) in bags.iter().enumerate() {
            for p in pairs_of(&bag.items) {
                table.insert(p, b);
            }
        }
        let distinct = bags.iter().map(|b| distinct_operands(&b.items)).collect();
        let heap = table
            .ids
            .iter()
            .map(|(&p, &id)| (table.members[id as usize].len(), Reverse(p), id as usize))
            .filter(|e| e.0 >= 2)
            .collect();
        let dirty = vec![false; bags.len()];
        Greedy {
            kind,
            bags,
            table,
            distinct,
            heap,
            dirty,
            gone: Vec::new(),
            added: Vec::new(),
        }
    }

    /// Shares pairs, most frequent first, until no pair is in two bags.
    fn run(&mut self, instrs: &mut Vec<Instr>) {
        while let Some((c, Reverse(pk), pid)) = self.heap.pop() {
            let now = self.table.members[pid].len();
            if now != c {
                if now >= 2 {
                    self.heap.push((now, Reverse(pk), pid));
                }
                continue;
            }
            let users: Vec<usize> = self.table.members[pid]
                .as_slice()
                .iter()
                .map(|&b| b as usize)
                .collect();
            let (t, exact) = self.shared_value(instrs, &users, pk);
            for b in users {
                if Some(b) != exact {
                    self.replace_pair(b, pk, t);
                }
            }
        }
    }

    /// The value of pair `pk` shared by the bags `users`: an instruction among them that is
    /// exactly the pair (unit coefficient), else a new instruction; and the bag that is the pair.
    fn shared_value(
        &self,
        instrs: &mut Vec<Instr>,
        users: &[usize],
        pk: PairKey,
    ) -> (Operand, Option<usize>) {
        let exact = users.iter().copied().find(|&b| {
            let bag = &self.bags[b];
            let first = bag.items.iter().position(|&(o, _)| key(o) == pk.0);
            bag.pure && bag.items.len() == 2 && first.is_some_and(|i| bag.items[i].1 == 1.0)
        });
        if let Some(b) = exact {
            return (Operand::Temp(self.bags[b].instr as u32), exact);
        }
        let b0 = &self.bags[users[0]];
        let ia = find(&b0.items, pk.0, None).expect("pair member");
        let ib = find(&b0.items, pk.1, Some(ia)).expect("pair member");
        let (a, _) = b0.items[ia];
        let (bo, _) = b0.items[ib];
        let ins = match self.kind {
            Kind::Product => Instr::Product {
                num: vec![a, bo],
                den: vec![],
            },
            Kind::Sum => Instr::Sum {
                constant: 0.0,
                terms: vec![(a, 1.0), (bo, if pk.2 { 1.0 } else { -1.0 })],
            },
        };
        instrs.push(ins);
        (Operand::Temp((instrs.len() - 1) as u32), None)
    }

    /// Replaces the two items of pair `pk` in bag `b` by `t` (with the first item's
    /// coefficient), and updates the pair table and the heap.
    fn replace_pair(&mut self, b: usize, pk: PairKey, t: Operand) {
        let tk = key(t);
        self.dirty[b] = true;
        let items = &mut self.bags[b].items;
        let incremental = self.distinct[b] && find(items, tk, None).is_none();
        let (gone, added) = (&mut self.gone, &mut self.added);
        gone.clear();
        added.clear();
        let ia = find(items, pk.0, None).expect("pair member");
        if incremental {
            // All operands differ and `t` is new: the pairs of the two removed items go,
            // the pairs of `t` come.
            let ib = find(items, pk.1, None).expect("pair member");
            pairs_with(items, ia, gone);
            pairs_with(items, ib, gone);
            let ka = items[ia].1;
            items.remove(ia);
            let ib = find(items, pk.1, None).expect("pair member");
            items.remove(ib);
            items.push((t, ka));
            pairs_with(items, items.len() - 1, added);
        } else {
            let old = pairs_of(items);
            let ka = items[ia].1;
            items.remove(ia);
            let ib = find(items, pk.1, None).expect("pair member");
            items.remove(ib);
            items.push((t, ka));
            self.distinct[b] = false;
            let new = pairs_of(items);
            gone.extend(old.iter().filter(|p| new.binary_search(p).is_err()));
            added.extend(new.iter().filter(|p| old.binary_search(p).is_err()));
        }
        for p in gone.iter() {
            self.table.remove(p, b);
        }
        for &p in added.iter() {
            let (id, n) = self.table.insert(p, b);
            if n >= 2 {
                self.heap.push((n, Reverse(p), id));
            }
        }
    }

    /// Writes the rewritten bags back into their instructions.
    fn write_back(self, instrs: &mut [Instr]) {
        for (b, bag) in self.bags.into_iter().enumerate() {
            if !self.dirty[b] {
                continue;
            }
            match &mut instrs[bag.instr] {
                Instr::Product { num, .. } => *num = bag.items.into_iter().map(|i| i.0).collect(),
                Instr::Sum { terms, .. } => *terms = bag.items,
                _ => {}
            }
        }
    }
}

/// Shares the pairs of the instructions of `kind`, most frequent first (see the module docs).
fn greedy(instrs: &mut Vec<Instr>, kind: Kind) {
    let mut pass = Greedy::new(bags_of(instrs, kind), kind);
    pass.run(instrs);
    pass.write_back(instrs);
}

/// Multivariate Horner: in a sum, the products used nowhere else that share a factor `x` are
/// rewritten as one product, `k₁·x·a + k₂·x·b → x·(k₁·a + k₂·b)` (saves one multiplication per
/// product but one), most frequent factor first, repeated on the inner sums.
fn horner(instrs: &mut Vec<Instr>, outputs: &[Operand]) {
    let mut uses = vec![0usize; instrs.len()];
    let count = |uses: &mut Vec<usize>, o: Operand, d: isize| {
        if let Operand::Temp(t) = o {
            let u = &mut uses[t as usize];
            *u = (*u as isize + d) as usize;
        }
    };
    for ins in instrs.iter() {
        ins.for_each_operand(|o| count(&mut uses, o, 1));
    }
    for &o in outputs {
        count(&mut uses, o, 1);
    }
    let mut s = 0;
    while s < instrs.len() {
        while let Instr::Sum { terms, .. } = &instrs[s] {
            // Factor → the terms (positions) whose single-use products contain it.
            let mut by_factor: FxHashMap<OperandKey, (Operand, Vec<usize>)> = FxHashMap::default();
            for (pos, &(o, _)) in terms.iter().enumerate() {
                let Operand::Temp(p) = o else { continue };
                if uses[p as usize] != 1 {
                    continue;
                }
                let Instr::Product { num, .. } = &instrs[p as usize] else {
                    continue;
                };
                let mut seen: Vec<OperandKey> = Vec::new();
                for &f in num {
                    let k = key(f);
                    if !seen.contains(&k) {
                        seen.push(k);
                        by_factor.entry(k).or_insert((f, Vec::new())).1.push(pos);
                    }
                }
            }
            let best = by_factor
                .into_iter()
                .filter(|(_, (_, v))| v.len() >= 2)
                .max_by(|a, b| a.1 .1.len().cmp(&b.1 .1.len()).then(b.0.cmp(&a.0)));
            let Some((xk, (x, positions))) = best else {
                break;
            };
            let terms = terms.clone();
            let mut inner = Vec::with_capacity(positions.len());
            for &pos in &positions {
                let (o, k) = terms[pos];
                let Operand::Temp(p) = o else { unreachable!() };
                if let Instr::Product { num, .. } = &mut instrs[p as usize] {
                    let i = num.iter().position(|&f| key(f) == xk).expect("factor");
                    num.remove(i);
                }
                count(&mut uses, x, -1);
                inner.push((o, k));
            }
            instrs.push(Instr::Sum {
                constant: 0.0,
                terms: inner,
            });
            uses.push(1);
            let inner_sum = Operand::Temp((instrs.len() - 1) as u32);
            instrs.push(Instr::Product {
                num: vec![x, inner_sum],
                den: vec![],
            });
            count(&mut uses, x, 1);
            uses.push(1);
            let prod = Operand::Temp((instrs.len() - 1) as u32);
            let mut rest: Vec<(Operand, f64)> = terms
                .iter()
                .enumerate()
                .filter(|(i, _)| !positions.contains(i))
                .map(|(_, &t)| t)
                .collect();
            rest.push((prod, 1.0));
            if let Instr::Sum { terms, .. } = &mut instrs[s] {
                *terms = rest;
            }
        }
        s += 1;
    }
}

/// The operand an instruction merely copies (`Π [x]`, `0 + 1·x`), if any; an empty product
/// (left by the Horner step when it takes a product's only factor) is the constant 1.
fn alias_of(ins: &Instr) -> Option<Operand> {
    match ins {
        Instr::Product { num, den } if num.is_empty() && den.is_empty() => {
            Some(Operand::Const(1.0))
        }
        Instr::Product { num, den } if num.len() == 1 && den.is_empty() => Some(num[0]),
        Instr::Sum { constant, terms }
            if *constant == 0.0 && terms.len() == 1 && terms[0].1 == 1.0 =>
        {
            Some(terms[0].0)
        }
        _ => None,
    }
}

pub(super) fn map_operands(ins: &mut Instr, f: &impl Fn(Operand) -> Operand) {
    match ins {
        Instr::Sum { terms, .. } => terms.iter_mut().for_each(|t| t.0 = f(t.0)),
        Instr::Product { num, den } => num.iter_mut().chain(den).for_each(|o| *o = f(*o)),
        Instr::Call(_, a) => *a = f(*a),
        Instr::Atan2(y, x) => {
            *y = f(*y);
            *x = f(*x)
        }
        Instr::MulAdd { a, b, c, .. } => {
            *a = f(*a);
            *b = f(*b);
            *c = f(*c)
        }
    }
}

/// Resolves copies, schedules dependencies first (otherwise in index order), drops unused
/// instructions and renumbers the temporaries.
fn finish(mut instrs: Vec<Instr>, outputs: Vec<Operand>) -> (Vec<Instr>, Vec<Operand>) {
    let n = instrs.len();
    let mut alias: Vec<Option<Operand>> = instrs.iter().map(alias_of).collect();
    // Follow alias chains (they are acyclic: a copy's value is a strict sub-expression).
    let resolve = |alias: &Vec<Option<Operand>>, mut o: Operand| {
        while let Operand::Temp(t) = o {
            match alias[t as usize] {
                Some(a) => o = a,
                None => break,
            }
        }
        o
    };
    for i in 0..n {
        if let Some(a) = alias[i] {
            alias[i] = Some(resolve(&alias, a));
        }
    }
    let r = |o: Operand| resolve(&alias, o);
    for ins in &mut instrs {
        map_operands(ins, &r);
    }
    let outputs: Vec<Operand> = outputs.into_iter().map(r).collect();
    // Which instructions are needed.
    let mut needed = vec![false; n];
    let mut stack: Vec<usize> = outputs
        .iter()
        .filter_map(|o| match o {
            Operand::Temp(t) => Some(*t as usize),
            _ => None,
        })
        .collect();
    while let Some(i) = stack.pop() {
        if needed[i] {
            continue;
        }
        needed[i] = true;
        instrs[i].for_each_operand(|o| {
            if let Operand::Temp(t) = o {
                stack.push(t as usize);
            }
        });
    }
    // Schedule: depth-first from the outputs, in output order, each instruction right after
    // its (not yet placed) dependencies, in operand order. Every needed instruction is
    // reached from an output. Values are computed close to their first use, so fewer are
    // live at once (the spacecraft's `rhs`: 6 % fewer machine instructions and 8 % less time
    // than scheduling in index order, with the same operations).
    let mut placed: Vec<Option<u32>> = vec![None; n];
    let mut order: Vec<usize> = Vec::with_capacity(n);
    let mut deps = Vec::new();
    let roots: Vec<usize> = outputs
        .iter()
        .filter_map(|o| match o {
            Operand::Temp(t) => Some(*t as usize),
            _ => None,
        })
        .collect();
    for root in roots {
        if placed[root].is_some() {
            continue;
        }
        let mut stack = vec![(root, false)];
        while let Some((i, expanded)) = stack.pop() {
            if placed[i].is_some() {
                continue;
            }
            if expanded {
                placed[i] = Some(order.len() as u32);
                order.push(i);
                continue;
            }
            stack.push((i, true));
            deps.clear();
            instrs[i].for_each_operand(|o| {
                if let Operand::Temp(t) = o {
                    deps.push(t as usize);
                }
            });
            for &d in deps.iter().rev() {
                if placed[d].is_none() {
                    stack.push((d, false));
                }
            }
        }
    }
    let renum = |o: Operand| match o {
        Operand::Temp(t) => Operand::Temp(placed[t as usize].expect("scheduled")),
        o => o,
    };
    let mut slots: Vec<Option<Instr>> = instrs.into_iter().map(Some).collect();
    let mut out = Vec::with_capacity(order.len());
    for &i in &order {
        let mut ins = slots[i].take().expect("each instruction is scheduled once");
        map_operands(&mut ins, &renum);
        out.push(ins);
    }
    let outputs = outputs.into_iter().map(renum).collect();
    value_numbering(out, outputs)
}

/// Merges instructions that compute the same operation on the same operands (up to the order
/// of commutative operands) into the first of them; the input is in schedule order.
pub(super) fn value_numbering(
    instrs: Vec<Instr>,
    outputs: Vec<Operand>,
) -> (Vec<Instr>, Vec<Operand>) {
    #[derive(PartialEq, Eq, Hash)]
    enum Key {
        Sum(u64, Vec<(OperandKey, u64)>),
        Product(Vec<OperandKey>, Vec<OperandKey>),
        Call(crate::expr::Func, OperandKey),
        Atan2(OperandKey, OperandKey),
        MulAdd(OperandKey, OperandKey, OperandKey, bool),
    }
    let mut map: Vec<Operand> = Vec::with_capacity(instrs.len());
    let mut seen: FxHashMap<Key, u32> = FxHashMap::default();
    let mut out: Vec<Instr> = Vec::with_capacity(instrs.len());
    for mut ins in instrs {
        map_operands(&mut ins, &|o| match o {
            Operand::Temp(t) => map[t as usize],
            o => o,
        });
        let k = match &ins {
            Instr::Sum { constant, terms } => {
                let mut v: Vec<(OperandKey, u64)> =
                    terms.iter().map(|&(o, c)| (key(o), c.to_bits())).collect();
                v.sort_unstable();
                Key::Sum(constant.to_bits(), v)
            }
            Instr::Product { num, den } => {
                let mut a: Vec<OperandKey> = num.iter().map(|&o| key(o)).collect();
                let mut b: Vec<OperandKey> = den.iter().map(|&o| key(o)).collect();
                a.sort_unstable();
                b.sort_unstable();
                Key::Product(a, b)
            }
            Instr::Call(f, a) => Key::Call(*f, key(*a)),
            Instr::Atan2(y, x) => Key::Atan2(key(*y), key(*x)),
            Instr::MulAdd { a, b, c, negate } => {
                let (a, b) = (key(*a).min(key(*b)), key(*a).max(key(*b)));
                Key::MulAdd(a, b, key(*c), *negate)
            }
        };
        match seen.get(&k) {
            Some(&t) => map.push(Operand::Temp(t)),
            None => {
                let t = out.len() as u32;
                seen.insert(k, t);
                out.push(ins);
                map.push(Operand::Temp(t));
            }
        }
    }
    let outputs = outputs
        .into_iter()
        .map(|o| match o {
            Operand::Temp(t) => map[t as usize],
            o => o,
        })
        .collect();
    (out, outputs)
}

/// Runs the pass (products, then sums) and re-schedules, with and without the Horner step;
/// the cheaper program wins (the one without on a tie).
pub(super) fn run(mut instrs: Vec<Instr>, outputs: Vec<Operand>) -> (Vec<Instr>, Vec<Operand>) {
    let plain = {
        let mut instrs = instrs.clone();
        greedy(&mut instrs, Kind::Product);
        greedy(&mut instrs, Kind::Sum);
        finish(instrs, outputs.clone())
    };
    horner(&mut instrs, &outputs);
    greedy(&mut instrs, Kind::Product);
    greedy(&mut instrs, Kind::Sum);
    let factored = finish(instrs, outputs);
    if op_counts_of(&factored.0).flops() < op_counts_of(&plain.0).flops() {
        factored
    } else {
        plain
    }
}

#[cfg(test)]
mod tests {
    use super::{key, pairs_of, Operand, PairKey};
    use crate::expr::{Graph, Symbol, SymbolKind};
    use crate::program::Program;
    use rand::{Rng, SeedableRng};

    /// Every pair of positions, as the pass defines them (the quadratic definition).
    fn all_pairs(items: &[(Operand, f64)]) -> Vec<PairKey> {
        let mut v = Vec::new();
        for i in 0..items.len() {
            for j in i + 1..items.len() {
                let ((a, ka), (b, kb)) = (items[i], items[j]);
                let (x, y) = (key(a), key(b));
                if ka.abs().to_bits() == kb.abs().to_bits() && x != y {
                    let same = (ka > 0.0) == (kb > 0.0);
                    v.push(if x < y { (x, y, same) } else { (y, x, same) });
                }
            }
        }
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Random bags with repeated operands, repeated magnitudes and both signs.
    #[test]
    fn pairs_of_equals_the_quadratic_definition() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let operands = [
            Operand::Temp(0),
            Operand::Temp(7),
            Operand::Input(0),
            Operand::Input(3),
            Operand::Const(2.0),
            Operand::Const(-0.5),
        ];
        let coefs = [1.0, -1.0, 2.0, -2.0, 0.5, 3.0];
        let mut nonempty = 0;
        for _ in 0..500 {
            let n = rng.gen_range(0..12);
            let items: Vec<(Operand, f64)> = (0..n)
                .map(|_| {
                    let o = operands[rng.gen_range(0..operands.len())];
                    (o, coefs[rng.gen_range(0..coefs.len())])
                })
                .collect();
            let want = all_pairs(&items);
            nonempty += usize::from(!want.is_empty());
            assert_eq!(pairs_of(&items), want, "{items:?}");
        }
        assert!(nonempty > 300, "only {nonempty} bags with pairs");
    }

    /// One sum of 6000 terms with distinct coefficients but for six (18 million pairs of
    /// positions, hardly any of them shareable) and a product of 200 factors next to it (all
    /// 19 900 pairs shareable): the program computes them (against the DAG interpreter).
    #[test]
    fn nodes_of_thousands_of_operands() {
        let mut g = Graph::new();
        let xs: Vec<_> = (0..6000)
            .map(|i| g.symbol(Symbol::new(SymbolKind::Coord, "x", i)))
            .collect();
        let terms: Vec<_> = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                (
                    x,
                    if i % 1000 == 0 {
                        2.0
                    } else {
                        1.0 + i as f64 / 7.0
                    },
                )
            })
            .collect();
        let sum = g.linear_combination(0.25, &terms);
        let prod = g.product(&xs[..200]);
        let p = Program::build(&g, &[sum, prod]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let v: Vec<f64> = (0..xs.len()).map(|_| rng.gen_range(0.9..1.1)).collect();
        let env = |s: &Symbol| v[s.index as usize];
        let got = p.eval(&env);
        for (o, (&e, got)) in [sum, prod].iter().zip(&got).enumerate() {
            let want = g.eval(e, &env);
            assert!(
                (got - want).abs() <= 1e-12 * want.abs(),
                "output {o}: {got} vs {want}"
            );
        }
    }
}
