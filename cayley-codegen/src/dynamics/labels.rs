//! Comments naming the route's quantities — and the model's `let` quantities, by their names —
//! where the generated code computes them: the mass
//! matrix J, the right side h = f + ∂T/∂q − (J̇q̇ + K̇) of J q̈ = h, the LDLᵀ pivots, q̈ = J⁻¹h,
//! A⁻¹q̈, vec(ΩQΩ), q̇ = Aω, ω = A⁻¹q̇, the energies, p, g and the gyroscopic term. (∂T/∂q itself
//! is not named: its terms are merged into the flat sums of h, which are.)
//!
//! The CSE'd program mixes the quantities (shared products, factored sums, value numbering), so
//! an instruction cannot be traced back to a DAG node by structure. It is found **by value**
//! instead: the named quantities and every instruction of a program are evaluated at
//! [`SAMPLES`] deterministic pseudo-random points of (q, ω, t, parameters, inputs) with
//! q̇ = A(q)ω, and a quantity tags the first instruction whose values agree with its own at every
//! point to [`TOLERANCE`] (relative). Two different functions of the state agreeing at two random
//! points to 1e-9 does not happen by chance; when two quantities are equal as functions (the first
//! pivot and a diagonal entry of J), the instruction computes both and carries both names.
//! A quantity that no instruction computes on its own (a term merged into a flat sum, a value that
//! is an input or a constant) gets no comment. The labels are comments only: the program, its
//! operations and its op counts are those without them.

use std::collections::HashMap;

use crate::expr::{Id, Symbol};
use crate::model::SymbolicModel;
use crate::program::{Instr, Operand, Program};

use super::equations::Equations;

/// How many sample points a match must agree at.
pub(super) const SAMPLES: usize = 2;

/// The relative agreement of a match.
pub(super) const TOLERANCE: f64 = 1e-9;

/// The named quantities of a model's routes, evaluated at the sample points.
pub(super) struct Labeler {
    /// The value of every symbol at each point.
    points: Vec<HashMap<Symbol, f64>>,
    /// `(label, value at each point)`, in label order.
    quantities: Vec<(String, Vec<f64>)>,
}

/// A named quantity: a label and a linear combination of DAG nodes.
type Quantity = (String, Vec<(Id, f64)>);

/// A deterministic value in [0.2, 0.8) for `(symbol, point)` (splitmix64 of its fields).
fn sample_value(s: &Symbol, point: usize) -> f64 {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15 ^ (point as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    for b in s
        .name
        .bytes()
        .chain([s.kind as u8, 0xFF])
        .chain(s.index.to_le_bytes())
    {
        h = (h ^ u64::from(b)).wrapping_mul(0x94D0_49BB_1331_11EB);
        h ^= h >> 31;
    }
    0.2 + 0.6 * ((h >> 11) as f64 / (1u64 << 53) as f64)
}

impl Labeler {
    /// The quantities of `eqs` (model `model`) at the sample points.
    pub(super) fn new(model: &SymbolicModel, eqs: &Equations) -> Self {
        Self::at_points(model, eqs, 0..SAMPLES)
    }

    /// [`Labeler::new`] at the sample points `range` (another range checks a match
    /// independently).
    fn at_points(model: &SymbolicModel, eqs: &Equations, range: std::ops::Range<usize>) -> Self {
        let named = quantities(model, eqs);
        let g = &eqs.g;
        let mut roots: Vec<Id> = named
            .iter()
            .flat_map(|(_, c)| c.iter().map(|x| x.0))
            .collect();
        roots.sort_unstable();
        roots.dedup();
        let mut points = Vec::with_capacity(range.len());
        let mut quantities: Vec<(String, Vec<f64>)> =
            named.iter().map(|(l, _)| (l.clone(), Vec::new())).collect();
        for point in range {
            let env = state_point(model, eqs, point);
            let f = |s: &Symbol| {
                env.get(s)
                    .copied()
                    .unwrap_or_else(|| sample_value(s, point))
            };
            let vals: HashMap<Id, f64> =
                roots.iter().copied().zip(g.eval_many(&roots, &f)).collect();
            for ((_, combo), (_, out)) in named.iter().zip(quantities.iter_mut()) {
                out.push(combo.iter().map(|&(id, k)| k * vals[&id]).sum());
            }
            points.push(env);
        }
        // A quantity that is zero (or not finite) at a point would match any such instruction.
        quantities.retain(|(_, v)| v.iter().all(|x| x.is_finite() && x.abs() > 1e-200));
        Labeler { points, quantities }
    }

    /// The label of every instruction of `program` (see the module docs).
    pub(super) fn labels(&self, program: &Program) -> Vec<Option<String>> {
        let values: Vec<Vec<f64>> = (0..SAMPLES)
            .map(|p| {
                let env = |s: &Symbol| {
                    self.points[p]
                        .get(s)
                        .copied()
                        .unwrap_or_else(|| sample_value(s, p))
                };
                let inputs: Vec<f64> = program.inputs().iter().map(env).collect();
                temporaries(program, &inputs)
            })
            .collect();
        // Instructions sorted by their value at the first point, for a range search per quantity.
        let mut sorted: Vec<usize> = (0..program.instrs().len())
            .filter(|&i| values[0][i].is_finite())
            .collect();
        sorted.sort_by(|&a, &b| values[0][a].total_cmp(&values[0][b]));
        let mut labels: Vec<Option<String>> = vec![None; program.instrs().len()];
        for (label, qv) in &self.quantities {
            let close = |a: f64, b: f64| (a - b).abs() <= TOLERANCE * a.abs().max(b.abs());
            let lo = qv[0] - TOLERANCE * qv[0].abs();
            let start = sorted.partition_point(|&i| values[0][i] < lo);
            let hit = sorted[start..]
                .iter()
                .take_while(|&&i| values[0][i] <= qv[0] + TOLERANCE * qv[0].abs())
                .filter(|&&i| (0..SAMPLES).all(|p| close(values[p][i], qv[p])))
                .min();
            if let Some(&i) = hit {
                match &mut labels[i] {
                    Some(l) => {
                        l.push_str("; ");
                        l.push_str(label);
                    }
                    l => *l = Some(label.clone()),
                }
            }
        }
        labels
    }
}

/// The values of the state symbols at sample point `point`: q, ω (and t, parameters, inputs)
/// from [`sample_value`], q̇ = A(q)ω from the model's kinematics, so that the Cayley and the
/// Lagrange kernels see the same motion.
fn state_point(model: &SymbolicModel, eqs: &Equations, point: usize) -> HashMap<Symbol, f64> {
    let g = &eqs.g;
    let mut env: HashMap<Symbol, f64> = HashMap::new();
    let symbols = g.symbols(eqs.qdot_of_w.data());
    for s in symbols {
        let v = sample_value(&s, point);
        env.insert(s, v);
    }
    let f = |s: &Symbol| {
        env.get(s)
            .copied()
            .unwrap_or_else(|| sample_value(s, point))
    };
    let qd = g.eval_many(eqs.qdot_of_w.data(), &f);
    for (&id, v) in model.qdot.iter().zip(qd) {
        if let Some(s) = g.as_symbol(id) {
            env.insert(s.clone(), v);
        }
    }
    env
}

/// Every temporary of `program` at `inputs` (its documented operation order, multiply-adds
/// rounded twice).
fn temporaries(program: &Program, inputs: &[f64]) -> Vec<f64> {
    let mut t: Vec<f64> = Vec::with_capacity(program.instrs().len());
    for ins in program.instrs() {
        let get = |o: Operand| match o {
            Operand::Temp(i) => t[i as usize],
            Operand::Input(i) => inputs[i as usize],
            Operand::Const(c) => c,
        };
        let v = match ins {
            Instr::Sum { constant, terms } => terms
                .iter()
                .fold(*constant, |acc, &(o, k)| acc + k * get(o)),
            Instr::Product { num, den } => {
                let n: f64 = num.iter().map(|&o| get(o)).product();
                let d: f64 = den.iter().map(|&o| get(o)).product();
                n / d
            }
            Instr::Call(f, a) => f.apply(get(*a)),
            Instr::Atan2(y, x) => get(*y).atan2(get(*x)),
            Instr::MulAdd { a, b, c, negate } => {
                let a = if *negate { -get(*a) } else { get(*a) };
                a * get(*b) + get(*c)
            }
        };
        t.push(v);
    }
    t
}

/// The named quantities of the routes (labels in the generated comments' ASCII notation).
fn quantities(model: &SymbolicModel, eqs: &Equations) -> Vec<Quantity> {
    let m = eqs.qd.len();
    let coord = |i: usize| {
        model
            .coords
            .get(i)
            .filter(|_| i < model.m)
            .cloned()
            .unwrap_or_else(|| format!("q{i}, fictitious"))
    };
    let one = |id: Id| vec![(id, 1.0)];
    let mut out: Vec<Quantity> = Vec::new();
    for i in 0..m {
        for k in 0..=i {
            out.push((
                format!("J[{i}][{k}]: mass matrix ({}, {})", coord(i), coord(k)),
                one(eqs.j_solve.get(i, k)),
            ));
        }
    }
    for (p, &i) in eqs.order.iter().enumerate() {
        out.push((
            format!("D[{p}]: LDL^T pivot {p} of J ({})", coord(i)),
            one(eqs.lagrange.pivots[p]),
        ));
    }
    for (p, &id) in eqs.table2.pivots.iter().enumerate() {
        out.push((format!("D[{p}]: LDL^T pivot {p} of A^T J A"), one(id)));
    }
    let per_row: [(&str, &crate::linalg::Matrix); 8] = [
        (
            "h[{i}]: right side of J qdd = h, f + dT/dq - (Jdot qd + Kdot)",
            &eqs.h_lag,
        ),
        ("qdd[{i}] = (J^-1 h)[{i}] ({c})", &eqs.lagrange.solution),
        ("vec(W Q W)[{i}] = -(A^-1 Adot w)[{i}]", &eqs.fast_oqo),
        ("dq/dt[{i}] = (A(q) w)[{i}] ({c})", &eqs.qdot_of_w),
        ("w[{i}] = (A(q)^-1 dq/dt)[{i}]", &eqs.w_of_qdot),
        ("p[{i}]: Cayley momentum A^T (J A w + K)", &eqs.momentum),
        ("g[{i}]: generalized force A^T (f + dT1/dq)", &eqs.force),
        ("gyroscopic term -vec([P, W])[{i}]", &eqs.gyroscopic),
    ];
    for (pattern, mat) in per_row {
        for i in 0..m {
            let label = pattern
                .replace("{i}", &i.to_string())
                .replace("{c}", &coord(i));
            out.push((label, one(mat.at(i))));
        }
    }
    for i in 0..m {
        out.push((
            format!("(A^-1 qdd)[{i}]"),
            vec![(eqs.fast_wdot.at(i), 1.0), (eqs.fast_oqo.at(i), -1.0)],
        ));
    }
    // The model's own `let` quantities, by their names (`let w[2]` is entry 2 of `w`).
    for (name, mat) in &model.lets {
        for r in 0..mat.rows() {
            for c in 0..mat.cols() {
                let label = match (mat.rows(), mat.cols()) {
                    (1, 1) => format!("let {name}"),
                    (_, 1) => format!("let {name}[{r}]"),
                    _ => format!("let {name}[{r}][{c}]"),
                };
                out.push((label, one(mat.get(r, c))));
            }
        }
    }
    out.push(("T: kinetic energy".into(), one(eqs.energy)));
    out.push((
        "T1: kinetic energy in (q, w)".into(),
        one(eqs.energy_cayley),
    ));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The wheel satellite's model file, lowered and derived.
    fn wheels() -> (SymbolicModel, Equations) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/models/wheels.toml");
        let text = std::fs::read_to_string(path).expect("models/models/wheels.toml");
        let model = crate::model::lower_model_str(&text, path).expect("lowers");
        let model = super::super::validate(&model).expect("valid");
        let eqs = Equations::derive(&model);
        (model, eqs)
    }

    /// Every label the fast `rhs` gets is right at a point the match never saw: the labelled
    /// instruction's value equals the named quantity's there (1e-9), for the unfused and the
    /// fused program; and the route's blocks are named (the wheels' first three pivots are the
    /// parameter j_a, which no instruction computes).
    #[test]
    fn labels_name_what_the_instruction_computes() {
        let (model, eqs) = wheels();
        let mut roots: Vec<Id> = eqs.qdot_of_w.data().to_vec();
        roots.extend_from_slice(eqs.fast_wdot.data());
        roots.extend_from_slice(&eqs.fast_pivots);
        let plain = Program::build(&eqs.g, &roots);
        let fused = plain.fuse_multiply_adds();
        let labeler = Labeler::new(&model, &eqs);
        let check = Labeler::at_points(&model, &eqs, 7..8);
        let value: HashMap<&str, f64> = check
            .quantities
            .iter()
            .map(|(l, v)| (l.as_str(), v[0]))
            .collect();
        for program in [&plain, &fused] {
            let labels = labeler.labels(program);
            let env = |s: &Symbol| {
                check.points[0]
                    .get(s)
                    .copied()
                    .unwrap_or_else(|| sample_value(s, 7))
            };
            let inputs: Vec<f64> = program.inputs().iter().map(env).collect();
            let t = temporaries(program, &inputs);
            let mut checked = 0;
            for (i, l) in labels.iter().enumerate() {
                let Some(l) = l else { continue };
                for name in l.split("; ") {
                    let want = value[name];
                    assert!(
                        (t[i] - want).abs() <= 1e-9 * want.abs().max(1e-300),
                        "t{i} labelled `{name}`: {} vs {want}",
                        t[i]
                    );
                    checked += 1;
                }
            }
            let all: Vec<&str> = labels.iter().flatten().map(String::as_str).collect();
            assert!(
                all.iter().any(|l| l.starts_with("let ")),
                "no `let` quantity of the model labelled in {all:?}"
            );
            for block in [
                "J[0][0]: mass matrix",
                ": LDL^T pivot 3 of J (q1)",
                "h[",
                "qdd[",
            ] {
                assert!(
                    all.iter().any(|l| l.contains(block)),
                    "no `{block}` label in {all:?}"
                );
            }
            assert!(checked > 20, "only {checked} labels");
        }
    }
}
