//! The `angles` and `mrp` declarations: their resolution onto coordinate indices (with located
//! errors), the numerical checks that the model really has the declared symmetry, and the
//! detection of cyclic coordinates.
//!
//! - **Angles** θᵢ: T and f at q and at q + 2π eᵢ agree.
//! - **MRP blocks** s: the shadow map s′ = −s/|s|², ṡ′ = −ṡ/|s|² + 2s(s·ṡ)/|s|⁴ (the other
//!   coordinates and velocities fixed) leaves T unchanged and maps f as a covector,
//!   f(s, ṡ) = Jᵀ f(s′, ṡ′) with J = ∂s′/∂s = −I/|s|² + 2ssᵀ/|s|⁴ (symmetric).
//!
//! Both are checked with the DAG interpreter at [`POINTS`] pseudo-random points (fixed seed) to
//! [`TOLERANCE`] relative to the size of the compared values: the shifted arguments of the
//! trigonometric functions and the shadow set's divisions round, so equality is not exact, but a
//! model without the symmetry differs at order one.
//!
//! A coordinate is **cyclic** when J, K, T0 and f do not depend on it: its symbol is not reachable
//! from them, or the derivative of each with respect to it simplifies to zero on the DAG.

use std::collections::{HashMap, HashSet};

use crate::expr::{Id, Symbol, SymbolKind};

use super::ast::{ModelSource, Name};
use super::error::ModelError;
use super::symbolic::SymbolicModel;

/// Number of pseudo-random points of the periodicity and shadow-set checks.
pub const POINTS: usize = 4;

/// Relative tolerance of the periodicity and shadow-set checks.
pub const TOLERANCE: f64 = 1e-9;

const SEED: u64 = 0x5851_F42D_4C95_7F2D;

/// Which declaration of a [`SymbolicModel`] a failed check refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Declared {
    /// `angles[k]` (the k-th entry of [`SymbolicModel::angles`]).
    Angle(usize),
    /// `mrp_blocks[k]`.
    Mrp(usize),
}

/// Resolves the declarations of `src` onto 0-based coordinate indices, reporting unknown and
/// duplicate coordinates, blocks that are not three coordinates and coordinates declared both an
/// angle and an MRP.
pub(crate) fn resolve(
    src: &ModelSource,
    errors: &mut Vec<ModelError>,
) -> (Vec<usize>, Vec<[usize; 3]>) {
    let (mut angles, mut blocks) = (Vec::new(), Vec::new());
    let Some((coords, _)) = &src.coords else {
        return (angles, blocks); // missing `coords` is reported by the lowering
    };
    let list = coords
        .iter()
        .map(|c| c.text.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let find = |n: &Name, key: &str, errors: &mut Vec<ModelError>| {
        let i = coords.iter().position(|c| c.text == n.text);
        if i.is_none() {
            errors.push(ModelError::new(
                n.loc,
                format!(
                    "unknown coordinate `{}` in `{key}`; the coordinates are {list}",
                    n.text
                ),
            ));
        }
        i
    };
    let mut mrp_of: HashSet<usize> = HashSet::new();
    for n in src.angles.iter().flat_map(|a| &a.0) {
        match find(n, "angles", errors) {
            Some(i) if angles.contains(&i) => errors.push(ModelError::new(
                n.loc,
                format!("duplicate coordinate `{}` in `angles`", n.text),
            )),
            Some(i) => angles.push(i),
            None => {}
        }
    }
    for (names, loc) in &src.mrp {
        if names.len() != 3 {
            errors.push(ModelError::new(
                *loc,
                format!(
                    "an `mrp` block is exactly three coordinates (s1, s2, s3), found {}",
                    names.len()
                ),
            ));
        }
        let mut block = Vec::new();
        for n in names {
            match find(n, "mrp", errors) {
                Some(i) if angles.contains(&i) => errors.push(ModelError::new(
                    n.loc,
                    format!("`{}` is declared both an angle and an MRP", n.text),
                )),
                Some(i) if !mrp_of.insert(i) => errors.push(ModelError::new(
                    n.loc,
                    format!("duplicate coordinate `{}` in `mrp`", n.text),
                )),
                Some(i) => block.push(i),
                None => {}
            }
        }
        if let [a, b, c] = block[..] {
            blocks.push([a, b, c]);
        }
    }
    (angles, blocks)
}

/// The numerical checks of every declaration of `model`, as errors located at the declarations
/// of `src` (the source `model` was lowered from).
pub(crate) fn check_located(model: &SymbolicModel, src: &ModelSource) -> Vec<ModelError> {
    check(model)
        .into_iter()
        .map(|(d, msg)| {
            let loc = match d {
                Declared::Angle(k) => src
                    .angles
                    .iter()
                    .flat_map(|a| &a.0)
                    .find(|n| n.text == model.coords[model.angles[k]])
                    .map(|n| n.loc),
                Declared::Mrp(k) => src
                    .mrp
                    .iter()
                    .find(|(b, _)| {
                        b.first()
                            .is_some_and(|n| n.text == model.coords[model.mrp_blocks[k][0]])
                    })
                    .map(|b| b.1),
            };
            ModelError::new(loc.unwrap_or(src.loc), msg)
        })
        .collect()
}

/// The numerical checks of every declaration of `model`: the failed ones with a one-line message.
pub fn check(model: &SymbolicModel) -> Vec<(Declared, String)> {
    let mut out = Vec::new();
    if model.angles.is_empty() && model.mrp_blocks.is_empty() {
        return out;
    }
    let probe = Probe::new(model);
    let name = |i: usize| model.coords.get(i).cloned().unwrap_or(format!("q{i}"));
    for base in model.graph.sample_points(&probe.roots, POINTS, SEED) {
        let q: Vec<f64> = (0..model.q.len())
            .map(|i| probe.value(&base, model.q[i]))
            .collect();
        let qd: Vec<f64> = (0..model.q.len())
            .map(|i| probe.value(&base, model.qdot[i]))
            .collect();
        let (t1, f1) = probe.eval(&base, &q, &qd);
        for (k, &i) in model.angles.iter().enumerate() {
            if out.iter().any(|(d, _)| *d == Declared::Angle(k)) {
                continue;
            }
            let mut q2 = q.clone();
            q2[i] += std::f64::consts::TAU;
            let (t2, f2) = probe.eval(&base, &q2, &qd);
            let what = format!("`{0}` is declared an angle but", name(i));
            let at = format!("at {} + 2π", name(i));
            if let Some(msg) = compare(&what, (&at, ""), (t1, &f1), (t2, &f2), &name) {
                out.push((Declared::Angle(k), msg));
            }
        }
        for (k, block) in model.mrp_blocks.iter().enumerate() {
            if out.iter().any(|(d, _)| *d == Declared::Mrp(k)) {
                continue;
            }
            let (q2, qd2, jac) = shadow(&q, &qd, block);
            let (t2, mut f2) = probe.eval(&base, &q2, &qd2);
            // The covector: f(s) = Jᵀ f(s′) (J symmetric).
            let fs: Vec<f64> = block.iter().map(|&c| f2[c]).collect();
            for (r, &row) in block.iter().enumerate() {
                f2[row] = (0..3).map(|c| jac[r][c] * fs[c]).sum();
            }
            let names: Vec<String> = block.iter().map(|&i| name(i)).collect();
            let what = format!("`[{}]` is declared an MRP block but", names.join(", "));
            let at = "at its shadow set s′ = −s/|s|²";
            let cov = " (f(s) vs Jᵀ f(s′), J = ∂s′/∂s: a covector)";
            if let Some(msg) = compare(&what, (at, cov), (t1, &f1), (t2, &f2), &name) {
                out.push((Declared::Mrp(k), msg));
            }
        }
    }
    out
}

/// The shadow map of one MRP block at (q, q̇): the mapped coordinates, velocities and J = ∂s′/∂s.
fn shadow(q: &[f64], qd: &[f64], block: &[usize; 3]) -> (Vec<f64>, Vec<f64>, [[f64; 3]; 3]) {
    let s: Vec<f64> = block.iter().map(|&i| q[i]).collect();
    let sd: Vec<f64> = block.iter().map(|&i| qd[i]).collect();
    let n: f64 = s.iter().map(|x| x * x).sum();
    let dot: f64 = s.iter().zip(&sd).map(|(a, b)| a * b).sum();
    let (mut q2, mut qd2) = (q.to_vec(), qd.to_vec());
    let mut jac = [[0.0; 3]; 3];
    for (r, &i) in block.iter().enumerate() {
        q2[i] = -s[r] / n;
        qd2[i] = -sd[r] / n + 2.0 * s[r] * dot / (n * n);
        for c in 0..3 {
            let eye = if r == c { 1.0 } else { 0.0 };
            jac[r][c] = -eye / n + 2.0 * s[r] * s[c] / (n * n);
        }
    }
    (q2, qd2, jac)
}

/// `None` when (T, f) at both points agree (`at` names the second point, `note` says how f was
/// mapped) to [`TOLERANCE`] (or are not finite: such points are
/// skipped), else the message.
fn compare(
    what: &str,
    (at, note): (&str, &str),
    (t1, f1): (f64, &[f64]),
    (t2, f2): (f64, &[f64]),
    name: &dyn Fn(usize) -> String,
) -> Option<String> {
    if !(t1.is_finite() && t2.is_finite() && f1.iter().chain(f2).all(|v| v.is_finite())) {
        return None;
    }
    if (t1 - t2).abs() > TOLERANCE * t1.abs().max(t2.abs()) {
        return Some(format!(
            "{what} the kinetic energy {at} differs: {t1:.12e} vs {t2:.12e}"
        ));
    }
    let scale = f1.iter().chain(f2).fold(0.0f64, |m, v| m.max(v.abs()));
    let k = (0..f1.len()).find(|&k| (f1[k] - f2[k]).abs() > TOLERANCE * scale)?;
    Some(format!(
        "{what} the generalized force on `{}` {at} differs{note}: {:.12e} vs {:.12e}",
        name(k),
        f1[k],
        f2[k]
    ))
}

/// T and f of a model evaluated at chosen coordinates and velocities.
struct Probe<'m> {
    model: &'m SymbolicModel,
    /// T (the model's own, else J, K, T0) then f.
    roots: Vec<Id>,
}

impl<'m> Probe<'m> {
    fn new(model: &'m SymbolicModel) -> Self {
        let mut roots = match model.energy {
            Some(t) => vec![t],
            None => {
                let mut r = model.j.data().to_vec();
                r.extend_from_slice(model.k.data());
                r.push(model.t0);
                r
            }
        };
        roots.extend_from_slice(model.f.data());
        Probe { model, roots }
    }

    /// The base point's value of symbol `id` (0.5 when unreachable).
    fn value(&self, base: &HashMap<Symbol, f64>, id: Id) -> f64 {
        let g = &self.model.graph;
        g.as_symbol(id)
            .and_then(|s| base.get(s))
            .copied()
            .unwrap_or(0.5)
    }

    fn eval(&self, base: &HashMap<Symbol, f64>, q: &[f64], qd: &[f64]) -> (f64, Vec<f64>) {
        let env = |s: &Symbol| match s.kind {
            SymbolKind::Coord => q.get(s.index as usize).copied().unwrap_or(0.5),
            SymbolKind::Velocity => qd.get(s.index as usize).copied().unwrap_or(0.5),
            _ => base.get(s).copied().unwrap_or(0.5),
        };
        let v = self.model.graph.eval_many(&self.roots, &env);
        let mp = q.len();
        let nf = self.model.f.data().len();
        let f = v[v.len() - nf..].to_vec();
        let t = match self.model.energy {
            Some(_) => v[0],
            None => {
                let (j, k, t0) = (&v[..mp * mp], &v[mp * mp..mp * mp + mp], v[mp * mp + mp]);
                let mut t = t0;
                for r in 0..mp {
                    t += k[r] * qd[r];
                    for c in 0..mp {
                        t += 0.5 * qd[r] * j[r * mp + c] * qd[c];
                    }
                }
                t
            }
        };
        (t, f)
    }
}

impl SymbolicModel {
    /// The 0-based indices of the cyclic real coordinates: those on which J, K, T0 and f (so T
    /// and f) do not depend — structurally, on the DAG after simplification. They may be
    /// re-centred without changing the dynamics (the wheel angles of a momentum-wheel satellite).
    pub fn cyclic(&self) -> Vec<usize> {
        let mut roots = self.j.data().to_vec();
        roots.extend_from_slice(self.k.data());
        roots.push(self.t0);
        roots.extend_from_slice(self.f.data());
        let used: HashSet<Symbol> = self.graph.symbols(&roots).into_iter().collect();
        let mut g = None;
        (0..self.m.min(self.q.len()))
            .filter(|&i| {
                let x = self.q[i];
                if self.graph.as_symbol(x).is_none_or(|s| !used.contains(s)) {
                    return true;
                }
                let g = g.get_or_insert_with(|| self.graph.clone());
                roots.iter().all(|&r| {
                    let d = g.diff(r, x);
                    g.is_zero(d)
                })
            })
            .collect()
    }
}
