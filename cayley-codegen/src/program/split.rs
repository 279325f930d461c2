//! Splitting a program into parts of bounded size, with spill slots for the values that cross
//! from one part to a later one.
//!
//! rustc's and LLVM's time grows faster than linearly with the size of one function, so a long
//! program is emitted as a sequence of functions ("parts") of at most `max_stmts` statements each:
//! an instruction weighs one statement plus one per output store of its value. Parts exchange the
//! values they share through one stack array (the *spill* array): a value defined in part `a` and
//! read in a later part is stored into a slot at the end of `a` and loaded at the start of every
//! part that reads it. A slot is reused once its last reader has loaded it (loads happen at the
//! start of a part, stores at its end, so a slot freed by part `c` can be written by part `c`).
//!
//! Output stores of temporaries go into the part that defines the value; stores of inputs and
//! constants go into the last part while it has room, then into store-only parts. The split is a
//! pure function of the program, the part size and the outputs to store, so emitters only print.

use std::ops::Range;

use super::{Operand, Program};

/// One part of a split program.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Part {
    /// The instructions of the part (temporaries are numbered by instruction).
    pub instrs: Range<usize>,
    /// `(temp, slot)`: values of earlier parts that this part reads, loaded at its start (in
    /// temp order).
    pub loads: Vec<(u32, usize)>,
    /// `(temp, slot)`: values of this part read by later parts, stored at its end (in temp
    /// order).
    pub stores: Vec<(u32, usize)>,
    /// The outputs this part stores (indices into [`Program::outputs`], in the order given to
    /// [`Program::split`]).
    pub outputs: Vec<usize>,
}

/// A program split into parts ([`Program::split`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Split {
    /// The parts, in execution order (at least one).
    pub parts: Vec<Part>,
    /// The number of spill slots the parts share (0 for a single part).
    pub slots: usize,
}

impl Split {
    /// Whether the program stays in one piece.
    pub fn is_single(&self) -> bool {
        self.parts.len() == 1
    }
}

impl Program {
    /// Splits the program into parts of at most `max_stmts` statements (an instruction with more
    /// stores than that forms a part of its own), storing the outputs `stores` (indices into
    /// [`Program::outputs`], in the order they are to be written; outputs not listed are not
    /// stored, e.g. zeros of a zero-initialized array).
    pub fn split(&self, max_stmts: usize, stores: &[usize]) -> Split {
        let k = max_stmts.max(1);
        let n = self.instrs.len();
        let mut stores_of = vec![0usize; n];
        let mut other = 0usize;
        for &o in stores {
            match self.outputs[o] {
                Operand::Temp(t) => stores_of[t as usize] += 1,
                _ => other += 1,
            }
        }
        // Instruction ranges of bounded weight.
        let mut part_of = vec![0usize; n];
        let mut ranges: Vec<Range<usize>> = Vec::new();
        let (mut start, mut acc) = (0usize, 0usize);
        for (i, &st) in stores_of.iter().enumerate() {
            let w = 1 + st;
            if acc > 0 && acc + w > k {
                ranges.push(start..i);
                start = i;
                acc = 0;
            }
            part_of[i] = ranges.len();
            acc += w;
        }
        ranges.push(start..n);
        let first_other = ranges.len() - 1;
        let room = k.saturating_sub(acc);
        if other > room {
            let extra = (other - room).div_ceil(k);
            ranges.extend(std::iter::repeat_n(n..n, extra));
        }
        let mut parts: Vec<Part> = ranges
            .into_iter()
            .map(|instrs| Part {
                instrs,
                loads: Vec::new(),
                stores: Vec::new(),
                outputs: Vec::new(),
            })
            .collect();
        let mut other_seen = 0usize;
        for &o in stores {
            let p = match self.outputs[o] {
                Operand::Temp(t) => part_of[t as usize],
                _ => {
                    let p = if other_seen < room {
                        first_other
                    } else {
                        first_other + 1 + (other_seen - room) / k
                    };
                    other_seen += 1;
                    p
                }
            };
            parts[p].outputs.push(o);
        }
        let slots = if parts.len() > 1 {
            self.assign_slots(&mut parts, &part_of)
        } else {
            0
        };
        Split { parts, slots }
    }

    /// Fills the loads and stores of `parts` and returns the number of slots.
    fn assign_slots(&self, parts: &mut [Part], part_of: &[usize]) -> usize {
        let n = self.instrs.len();
        // The last part reading each temp outside its own part.
        let mut last_reader = vec![None::<usize>; n];
        let mut loads: Vec<std::collections::BTreeSet<u32>> = vec![Default::default(); parts.len()];
        for (i, ins) in self.instrs.iter().enumerate() {
            let p = part_of[i];
            ins.for_each_operand(|o| {
                if let Operand::Temp(t) = o {
                    if part_of[t as usize] != p {
                        let l = &mut last_reader[t as usize];
                        *l = Some(l.map_or(p, |q: usize| q.max(p)));
                        loads[p].insert(t);
                    }
                }
            });
        }
        let mut slot = vec![None::<usize>; n];
        let mut free: Vec<usize> = Vec::new();
        let mut n_slots = 0usize;
        let mut release: Vec<Vec<usize>> = vec![Vec::new(); parts.len()];
        for c in 0..parts.len() {
            free.append(&mut release[c]);
            // Lowest free slot first (deterministic and compact).
            free.sort_unstable_by(|a, b| b.cmp(a));
            for t in parts[c].instrs.clone() {
                if let Some(u) = last_reader[t] {
                    let s = free.pop().unwrap_or_else(|| {
                        n_slots += 1;
                        n_slots - 1
                    });
                    slot[t] = Some(s);
                    release[u].push(s);
                    parts[c].stores.push((t as u32, s));
                }
            }
        }
        for (part, l) in parts.iter_mut().zip(loads) {
            part.loads = l
                .into_iter()
                .map(|t| (t, slot[t as usize].expect("a loaded value has a slot")))
                .collect();
        }
        n_slots
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::{Graph, Id, SymbolKind};
    use crate::program::{Operand, Program};

    /// A recurrence e = sin(a·b) + a, (a, b) ← (b, e), from a = x + y, b = x·y: every value is read
    /// by the next two steps, so values cross part boundaries at every part size. The graph, the
    /// outputs e, and the inputs x, y.
    fn recurrence(len: usize) -> (Graph, Vec<Id>, [Id; 2]) {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "q", 0);
        let y = g.sym(SymbolKind::Coord, "q", 1);
        let mut a = g.add(x, y);
        let mut b = g.mul(x, y);
        let mut outs = Vec::new();
        for _ in 0..len {
            let c = g.mul(a, b);
            let d = g.sin(c);
            let e = g.add(d, a);
            outs.push(e);
            a = b;
            b = e;
        }
        (g, outs, [x, y])
    }

    /// The [`recurrence`] as a program.
    fn chain(len: usize) -> Program {
        let (g, outs, _) = recurrence(len);
        Program::build(&g, &outs)
    }

    /// [`chain`] with 17 more outputs that are inputs and constants (stored in the last part
    /// while it has room, then in store-only parts).
    fn chain_and_inputs(len: usize) -> Program {
        let (mut g, mut outs, xy) = recurrence(len);
        for i in 0..17 {
            outs.push(if i % 3 == 0 {
                g.num(f64::from(i))
            } else {
                xy[i as usize % 2]
            });
        }
        Program::build(&g, &outs)
    }

    /// Every part within the bound, every instruction in exactly one part, in order; every
    /// cross-part read loaded from a slot that holds that value (no slot overwritten while live).
    #[test]
    fn parts_are_bounded_and_slots_carry_the_right_values() {
        for p in [chain(40), chain_and_inputs(12)] {
            parts_are_bounded(&p);
        }
    }

    fn parts_are_bounded(p: &Program) {
        let all: Vec<usize> = (0..p.outputs().len()).collect();
        for k in [1, 2, 3, 5, 8, 13, 1000] {
            let s = p.split(k, &all);
            let mut next = 0;
            let mut slot_holds: Vec<Option<u32>> = vec![None; s.slots];
            for part in &s.parts {
                assert_eq!(part.instrs.start, next);
                next = part.instrs.end;
                let weight = part.instrs.len() + part.outputs.len();
                assert!(weight <= k.max(2), "k = {k}: part of weight {weight}");
                for &(t, sl) in &part.loads {
                    assert_eq!(slot_holds[sl], Some(t), "k = {k}: slot {sl}");
                }
                for i in part.instrs.clone() {
                    p.instrs()[i].for_each_operand(|o| {
                        if let Operand::Temp(t) = o {
                            let local = part.instrs.contains(&(t as usize));
                            assert!(local || part.loads.iter().any(|l| l.0 == t));
                        }
                    });
                }
                for &(t, sl) in &part.stores {
                    slot_holds[sl] = Some(t);
                }
            }
            assert_eq!(next, p.instrs().len());
            // Greedy: a part ends only where its next instruction would not fit.
            let temp_stores = |part: &super::Part, t: Option<usize>| {
                part.outputs
                    .iter()
                    .filter(|&&o| match (p.outputs()[o], t) {
                        (Operand::Temp(u), Some(t)) => u as usize == t,
                        (Operand::Temp(_), None) => true,
                        _ => false,
                    })
                    .count()
            };
            for w in s.parts.windows(2) {
                let (a, b) = (&w[0], &w[1]);
                if b.instrs.is_empty() {
                    continue;
                }
                let weight = a.instrs.len() + temp_stores(a, None);
                let next_weight = 1 + temp_stores(b, Some(b.instrs.start));
                assert!(
                    weight + next_weight > k,
                    "k = {k}: a part of weight {weight} closed before one of {next_weight}"
                );
            }
            let stored: usize = s.parts.iter().map(|q| q.outputs.len()).sum();
            assert_eq!(stored, all.len());
            assert_eq!(s.is_single(), s.parts.len() == 1);
            if k == 1000 {
                assert!(s.is_single());
                assert_eq!(s.slots, 0);
            }
        }
    }
}
