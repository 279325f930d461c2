//! `rhs_jacobian`'s dynamic rows four columns at a time (the implicit mode of
//! [`super::jacobian`]).
//!
//! With the implicit mode every column j of ∂ω̇/∂y goes through the same pipeline, on values
//! that differ from column to column:
//!
//! ```text
//! b = E_j + H_v K_j          (the right-hand side ∂h/∂y_j − ∂J/∂y_j q̈, chained through q̇ = Aω)
//! x = J⁻¹ b                  (the right-hand side's own LDLᵀ factors: forward, diagonal, back)
//! c = x − U_j                (U_j = (∂A/∂q_j) A⁻¹q̈ for a coordinate, 0 for a quasi velocity)
//! ∂ω̇/∂y_j = P_j + A⁻¹ c      (P_j = ∂vec(ΩQΩ)/∂y_j at fixed q̈)
//! ```
//!
//! E, K (the kinematic rows ∂q̇/∂y of the same Jacobian), U and P are column-specific and
//! sparse; H_v = ∂h/∂q̇, the factors and A⁻¹ are the same for every column. The scalar program
//! computes each column's pipeline on its own (about a third of the Jacobian's operations, and
//! more of its code, for the spacecraft). Here the pipeline is built once, as a *column body*
//! whose inputs are symbols — the column's E, K, U and P rows (lane inputs) and the uniform
//! values it reads (H_v, the factors, A⁻¹, each a DAG node cut out of the body and replaced by a
//! symbol) — and emitted on `Lanes<4>`: four columns per evaluation, AVX2 vectors under the FMA
//! dispatch. The uniform values and the lane inputs are outputs of an ordinary scalar kernel
//! (`rhs_jacobian_inputs`, packed four to a row), which also computes the kinematic rows and the
//! pivots; the lane kernel (`rhs_jacobian_columns`) evaluates the body once per group of four
//! columns and writes the whole Jacobian.
//!
//! The scalar program of the same Jacobian is still built: it is what the C emitter prints and
//! what the generator's own interpreter tests check. [`ColumnBlocks::column_values`] gives the
//! body's inputs for one column, so the body substituted column by column can be checked
//! against those entries (the tests below).

use std::collections::HashMap;

use crate::emit::print::{push_line, Printer};
use crate::emit::{Access, EmitError};
use crate::expr::{Graph, Id, SymbolKind};
use crate::linalg::Matrix;
use crate::program::Program;

use super::lanes::LaneSyntax;

use super::equations::{Equations, OMEGA};
use super::jacobian::{lagrange_h_partials, minus_dj_x, InverseKinematics};
use super::ldlt::ldlt_solve_in_order;

/// Columns per evaluation of the column body: the lanes of an AVX2 vector of `f64`.
pub(crate) const LANES: usize = 4;

/// The largest column body (statements of its program), and the largest lane product of the
/// STM (`dynamics/stm.rs`), emitted on lanes; a larger model keeps the scalar program, split
/// into parts (each lane form is one generated function, and rustc's debug-info writer crashes
/// on functions much longer than [`crate::model::MAX_PART_SIZE`] statements). A fixed bound, not
/// the part size: the part size changes how code is cut into functions, never what it computes
/// (`tests/tests/macro_models.rs` checks the bits).
pub(crate) const MAX_BODY: usize = 1500;

/// The lane inputs of one column, in the body's input order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Row {
    /// E_j (row r of the right-hand side's column-specific part).
    E(usize),
    /// K_j: row k of the kinematic block ∂q̇/∂y, column j.
    K(usize),
    /// U_j: row k of (∂A/∂q_j) A⁻¹q̈.
    U(usize),
    /// P_j: row i of ∂vec(ΩQΩ)/∂y_j.
    P(usize),
}

/// The dynamic rows of `rhs_jacobian` as one column body and its inputs.
#[derive(Debug, Clone)]
pub(crate) struct ColumnBlocks {
    /// M.
    pub(crate) m: usize,
    /// Columns (2M).
    pub(crate) cols: usize,
    /// The lane inputs in order: the row, its symbol in the body, and its value in each column
    /// (DAG nodes of the model's graph).
    pub(crate) rows: Vec<(Row, Id, Vec<Id>)>,
    /// The uniform values the body reads: (its symbol in the body, its value in the graph).
    pub(crate) uniform: Vec<(Id, Id)>,
    /// ∂ω̇_i/∂y_j of column j as the body's M outputs, in the lane and uniform symbols.
    pub(crate) body: Vec<Id>,
    /// The graph's zero (the padding of the last group).
    pub(crate) zero: Id,
}

impl ColumnBlocks {
    /// Number of groups of [`LANES`] columns.
    pub(crate) fn groups(&self) -> usize {
        self.cols.div_ceil(LANES)
    }

    /// Rows of the packed array of the inputs kernel: per group one row of [`LANES`] columns for
    /// each lane input, then the uniform values, four to a row.
    pub(crate) fn packed_rows(&self) -> usize {
        self.groups() * self.rows.len() + self.uniform.len().div_ceil(LANES)
    }

    /// The packed array's entries, row-major ([`Self::packed_rows`] × [`LANES`]).
    pub(crate) fn packed(&self) -> Vec<Id> {
        let mut out = Vec::with_capacity(self.packed_rows() * LANES);
        for g in 0..self.groups() {
            for (_, _, vals) in &self.rows {
                out.extend((0..LANES).map(|l| *vals.get(g * LANES + l).unwrap_or(&self.zero)));
            }
        }
        out.extend(self.uniform.iter().map(|u| u.1));
        out.resize(self.packed_rows() * LANES, self.zero);
        out
    }

    /// The substitution that makes the body column j's entries (tests).
    #[cfg(test)]
    pub(crate) fn column_values(&self, j: usize) -> HashMap<Id, Id> {
        let mut map: HashMap<Id, Id> = self
            .rows
            .iter()
            .map(|(_, sym, vals)| (*sym, vals[j]))
            .collect();
        map.extend(self.uniform.iter().copied());
        map
    }
}

/// The local a lane input is read into.
fn local(row: Row) -> String {
    match row {
        Row::E(i) => format!("e{i}"),
        Row::K(i) => format!("k{i}"),
        Row::U(i) => format!("u{i}"),
        Row::P(i) => format!("p{i}"),
    }
}

/// The lane kernel `rhs_jacobian_columns` (text for the kernel module): the column body fused
/// (when it has multiply-adds) and unfused, each evaluated once per group of four columns and
/// stored into `jac`, with the kinematic rows copied from the packed inputs. `d` is the state
/// length 2M; the inputs kernel is `rhs_jacobian_inputs`.
pub(crate) fn lane_kernel(b: &ColumnBlocks, program: &Program) -> Result<String, EmitError> {
    let nr = b.packed_rows();
    let (m, d) = (b.m, b.cols);
    let fused = program.fuse_multiply_adds();
    let fused = (fused.op_counts().fma > 0).then_some(fused);
    let a_ty = format!("[[f64; {LANES}]; {nr}]");
    let jac_ty = format!("[[f64; {d}]; {d}]");
    let mut s = String::new();
    let ops = program.op_counts();
    push_line(&mut s, 0, "/// The dynamic rows ∂ω̇/∂y of [`rhs_jacobian`] four columns at a time (`Lanes<4>`, one AVX2");
    push_line(&mut s, 0, "/// vector per row), from the packed inputs of [`rhs_jacobian_inputs`]; the kinematic rows");
    push_line(
        &mut s,
        0,
        "/// ∂q̇/∂y are copied from them. Every entry of `jac` is written.",
    );
    push_line(&mut s, 0, "///");
    push_line(
        &mut s,
        0,
        &format!(
            "/// Column body: {} flops per group of four columns, {} groups.",
            ops.flops(),
            b.groups()
        ),
    );
    push_line(&mut s, 0, "#[inline]");
    push_line(
        &mut s,
        0,
        &format!("pub fn rhs_jacobian_columns(a: &{a_ty}, jac: &mut {jac_ty}) {{"),
    );
    push_line(
        &mut s,
        4,
        "::cayley_runtime::fma::run(RhsJacobianColumns { a, jac })",
    );
    push_line(&mut s, 0, "}");
    s.push('\n');
    push_line(&mut s, 0, "/// The arguments of [`rhs_jacobian_columns`], as a kernel for `cayley_runtime::fma::run`.");
    push_line(&mut s, 0, "struct RhsJacobianColumns<'a> {");
    push_line(&mut s, 4, &format!("a: &'a {a_ty},"));
    push_line(&mut s, 4, &format!("jac: &'a mut {jac_ty},"));
    push_line(&mut s, 0, "}");
    s.push('\n');
    push_line(
        &mut s,
        0,
        "impl ::cayley_runtime::fma::Kernel for RhsJacobianColumns<'_> {",
    );
    push_line(&mut s, 4, "type Output = ();");
    push_line(&mut s, 4, "#[inline(always)]");
    push_line(&mut s, 4, "fn run<F: ::cayley_runtime::fma::Fma>(self) {");
    push_line(&mut s, 8, "let RhsJacobianColumns { a, jac } = self;");
    let call = |f: bool, off: usize| match (f, fused.is_some()) {
        (true, true) => format!("rhs_jacobian_column_fused::<F, {LANES}, {off}>(a)"),
        _ => format!("rhs_jacobian_column_unfused::<{LANES}, {off}>(a)"),
    };
    for (f, indent) in [(true, 12), (false, 12)] {
        push_line(&mut s, 8, if f { "if F::FUSED {" } else { "} else {" });
        for g in 0..b.groups() {
            let (lo, hi) = (g * LANES, d.min(g * LANES + LANES));
            let lanes = if hi - lo == LANES {
                String::new()
            } else {
                format!("[..{}]", hi - lo)
            };
            let off = g * b.rows.len();
            push_line(&mut s, indent, &format!("let w = {};", call(f, off)));
            for i in 0..m {
                push_line(
                    &mut s,
                    indent,
                    &format!(
                        "jac[{}][{lo}..{hi}].copy_from_slice(&w[{i}].0{lanes});",
                        m + i
                    ),
                );
            }
            for (r, (row, _, _)) in b.rows.iter().enumerate() {
                if let Row::K(k) = row {
                    push_line(
                        &mut s,
                        indent,
                        &format!(
                            "jac[{k}][{lo}..{hi}].copy_from_slice(&a[{}]{lanes});",
                            off + r
                        ),
                    );
                }
            }
        }
    }
    push_line(&mut s, 8, "}");
    push_line(&mut s, 4, "}");
    push_line(&mut s, 0, "}");
    if let Some(fp) = &fused {
        push_body(&mut s, b, fp, true)?;
    }
    push_body(&mut s, b, program, false)?;
    Ok(s)
}

/// One body function: the lane inputs of the group at `OFF` and the splatted uniform values
/// read into locals, the program's statements on `Lanes<L>`, the M outputs returned.
fn push_body(s: &mut String, b: &ColumnBlocks, p: &Program, fused: bool) -> Result<(), EmitError> {
    let nr = b.packed_rows();
    let ubase = b.groups() * b.rows.len();
    let mut accesses = Vec::with_capacity(p.inputs().len());
    let mut prelude = Vec::new();
    for sym in p.inputs() {
        let name = if sym.name == "cayley_column_uniform" {
            let n = sym.index as usize;
            let v = format!("s{n}");
            prelude.push((
                "Uniform values (H_v, the LDLᵀ factors, A⁻¹), the same in every lane",
                format!(
                    "let {v} = Lanes::<L>::splat(a[{}][{}]);",
                    ubase + n / LANES,
                    n % LANES
                ),
            ));
            v
        } else {
            let i = sym.index as usize;
            let row = match sym.name.as_str() {
                "cayley_column_e" => Row::E(i),
                "cayley_column_k" => Row::K(i),
                "cayley_column_u" => Row::U(i),
                "cayley_column_p" => Row::P(i),
                _ => return Err(EmitError::InvalidIdent(sym.name.clone())),
            };
            let r = b
                .rows
                .iter()
                .position(|x| x.0 == row)
                .ok_or_else(|| EmitError::InvalidIdent(sym.name.clone()))?;
            let v = local(b.rows[r].0);
            let at = if r == 0 {
                "OFF".to_string()
            } else {
                format!("OFF + {r}")
            };
            let what = match row {
                Row::E(_) => "E: ∂h/∂y_j − (∂J/∂y_j) q̈ (what b is besides H_v K)",
                Row::K(_) => "K: ∂q̇/∂y_j (the kinematic rows)",
                Row::U(_) => "U: (∂A/∂q_j) A⁻¹q̈ (zero for a quasi velocity)",
                Row::P(_) => "P: ∂vec(ΩQΩ)/∂y_j",
            };
            prelude.push((what, format!("let {v} = Lanes(a[{at}]);")));
            v
        };
        accesses.push(Access::Scalar(name));
    }
    let printer = Printer::new(&LaneSyntax, &accesses)?;
    s.push('\n');
    let (name, generics, what) = if fused {
        (
            "rhs_jacobian_column_fused",
            "<F: ::cayley_runtime::fma::Fma, const L: usize, const OFF: usize>",
            "with multiply-adds `F::fma` in every lane",
        )
    } else {
        (
            "rhs_jacobian_column_unfused",
            "<const L: usize, const OFF: usize>",
            "without multiply-adds",
        )
    };
    push_line(
        s,
        0,
        &format!(
            "/// One group of L columns of ∂ω̇/∂y ({what}), its lane inputs at row `OFF` of `a` (lane l of group g is column 4g + l):"
        ),
    );
    push_line(
        s,
        0,
        "/// b = E + H_v K (∂h/∂y_j − ∂J/∂y_j q̈), x = J⁻¹b by the LDLᵀ factors of `rhs`,",
    );
    push_line(
        s,
        0,
        "/// c = x − (∂A/∂q_j) A⁻¹q̈, ∂ω̇/∂y_j = ∂vec(ΩQΩ)/∂y_j + A⁻¹c.",
    );
    push_line(s, 0, "#[inline(always)]");
    push_line(
        s,
        0,
        &format!(
            "fn {name}{generics}(a: &[[f64; L]; {nr}]) -> [::cayley_runtime::ensemble::Lanes<L>; {}] {{",
            b.m
        ),
    );
    push_line(
        s,
        4,
        if fused {
            "use ::cayley_runtime::ensemble::{lane_fma, Lanes};"
        } else {
            "use ::cayley_runtime::ensemble::Lanes;"
        },
    );
    let mut last = "";
    for (what, line) in &prelude {
        if *what != last {
            push_line(s, 4, &format!("// {what}"));
            last = what;
        }
        push_line(s, 4, line);
    }
    for (i, ins) in p.instrs().iter().enumerate() {
        printer.statement(s, 4, i, ins);
    }
    let outs: Vec<String> = p.outputs().iter().map(|&o| printer.operand(o)).collect();
    push_line(s, 4, &format!("[{}]", outs.join(", ")));
    push_line(s, 0, "}");
    Ok(())
}

/// The lane symbol of an input row.
fn lane_symbol(g: &mut Graph, row: Row) -> Id {
    let (name, i) = match row {
        Row::E(i) => ("cayley_column_e", i),
        Row::K(i) => ("cayley_column_k", i),
        Row::U(i) => ("cayley_column_u", i),
        Row::P(i) => ("cayley_column_p", i),
    };
    g.sym(SymbolKind::Aux, name, i as u32)
}

/// The column blocks of the implicit mode of `rhs_jacobian` (y = [q; ω]), `chained` when its
/// right-hand sides go through q̇ = A(q)ω (H_v K), `kinematic` the Jacobian's rows ∂q̇/∂y
/// (M × 2M).
pub(crate) fn derive(
    g: &mut Graph,
    eqs: &Equations,
    n: usize,
    q: &[Id],
    kinematic: &[Id],
    chained: bool,
) -> ColumnBlocks {
    let m = q.len();
    let cols = 2 * m;
    let w: Vec<Id> = (0..m)
        .map(|i| g.sym(SymbolKind::QuasiVelocity, OMEGA, i as u32))
        .collect();
    let vars: Vec<Id> = q.iter().chain(&w).copied().collect();
    let x = &eqs.fast_qdd;
    // H_v = ∂h/∂q̇ at q̇ = Aω (chained), and E: what b is besides H_v K.
    let mut e = vec![vec![g.zero(); cols]; m];
    let hv = if chained {
        let hq = lagrange_h_partials(g, eqs, q);
        for (r, e_r) in e.iter_mut().enumerate() {
            for (j, &qj) in q.iter().enumerate() {
                e_r[j] = minus_dj_x(g, eqs, r, qj, x, hq[r][j]);
            }
        }
        lagrange_h_partials(g, eqs, &eqs.qd)
    } else {
        for (r, e_r) in e.iter_mut().enumerate() {
            for (j, &v) in vars.iter().enumerate() {
                let dh = g.diff(eqs.h_fast.at(r), v);
                e_r[j] = minus_dj_x(g, eqs, r, v, x, dh);
            }
        }
        Vec::new()
    };
    // U: (∂A/∂q_j) u with u = A⁻¹q̈, the kinematic block at ω = u; P: ∂vec(ΩQΩ)/∂y_j.
    let inv = InverseKinematics::new(g, eqs, n, q);
    let mut uu = vec![vec![g.zero(); cols]; m];
    for (j, &qj) in q.iter().enumerate() {
        for (k, a_u) in inv.a_u(g, eqs, qj).into_iter().enumerate() {
            uu[k][j] = a_u;
        }
    }
    let p: Vec<Vec<Id>> = (0..m)
        .map(|i| {
            vars.iter()
                .map(|&v| g.diff(eqs.fast_oqo.at(i), v))
                .collect()
        })
        .collect();
    let ainv = &inv.rows;

    // The inputs, and the body on their symbols.
    let mut rows = Vec::new();
    let mut push = |g: &mut Graph, row: Row, vals: Vec<Id>| {
        let s = lane_symbol(g, row);
        rows.push((row, s, vals));
        s
    };
    let e_s: Vec<Id> = (0..m).map(|r| push(g, Row::E(r), e[r].clone())).collect();
    let k_s: Vec<Id> = (0..m)
        .map(|k| push(g, Row::K(k), kinematic[k * cols..(k + 1) * cols].to_vec()))
        .collect();
    let u_s: Vec<Id> = (0..m).map(|k| push(g, Row::U(k), uu[k].clone())).collect();
    let p_s: Vec<Id> = (0..m).map(|i| push(g, Row::P(i), p[i].clone())).collect();
    let b: Vec<Id> = (0..m)
        .map(|r| {
            let mut terms = vec![(e_s[r], 1.0)];
            if let Some(h) = hv.get(r) {
                for (k, &hk) in h.iter().enumerate() {
                    if !g.is_zero(hk) {
                        terms.push((g.mul(hk, k_s[k]), 1.0));
                    }
                }
            }
            g.linear_combination(0.0, &terms)
        })
        .collect();
    let sol = ldlt_solve_in_order(g, &eqs.j_solve, &Matrix::column(b), &eqs.order).solution;
    let c: Vec<Id> = (0..m).map(|k| g.sub(sol.at(k), u_s[k])).collect();
    let body: Vec<Id> = (0..m)
        .map(|i| {
            let mut terms = vec![(p_s[i], 1.0)];
            for (k, &a) in ainv[i].iter().enumerate() {
                if !g.is_zero(a) {
                    terms.push((g.mul(a, c[k]), 1.0));
                }
            }
            g.linear_combination(0.0, &terms)
        })
        .collect();
    let lane_syms: Vec<Id> = rows.iter().map(|r| r.1).collect();
    let (body, uniform) = cut_uniform(g, &body, &lane_syms);
    ColumnBlocks {
        m,
        cols,
        rows,
        uniform,
        body,
        zero: g.zero(),
    }
}

/// The body with every node that does not depend on a lane symbol, and is an operand of one
/// that does, replaced by a fresh symbol: the body's roots after the cut and the (symbol, value)
/// pairs, in the order of the values' ids.
fn cut_uniform(g: &mut Graph, body: &[Id], lane: &[Id]) -> (Vec<Id>, Vec<(Id, Id)>) {
    let order = g.reachable(body);
    let lane: std::collections::HashSet<Id> = lane.iter().copied().collect();
    let mut varying = std::collections::HashSet::new();
    for &id in &order {
        if lane.contains(&id) || g.node(id).children().iter().any(|c| varying.contains(c)) {
            varying.insert(id);
        }
    }
    let mut frontier: Vec<Id> = Vec::new();
    for &id in &order {
        if varying.contains(&id) {
            for c in g.node(id).children() {
                if !varying.contains(&c) && g.as_const(c).is_none() {
                    frontier.push(c);
                }
            }
        }
    }
    // A uniform root (a column whose entries do not depend on the lane inputs) is cut too.
    for &r in body {
        if !varying.contains(&r) && g.as_const(r).is_none() {
            frontier.push(r);
        }
    }
    frontier.sort();
    frontier.dedup();
    let mut map = HashMap::new();
    let mut uniform = Vec::with_capacity(frontier.len());
    for (k, &v) in frontier.iter().enumerate() {
        let s = g.sym(SymbolKind::Aux, "cayley_column_uniform", k as u32);
        map.insert(v, s);
        uniform.push((s, v));
    }
    (g.substitute_many(body, &map), uniform)
}

#[cfg(test)]
mod tests {
    use crate::expr::Symbol;
    use crate::program::Program;

    /// Every input symbol of the model's kernels at a made-up but generic value (the state from
    /// `y`, parameters that make the spacecraft's and the fixtures' mass matrices positive
    /// definite).
    fn env(y: &[f64]) -> impl Fn(&Symbol) -> f64 + '_ {
        move |s: &Symbol| {
            use crate::expr::SymbolKind::*;
            let i = s.index as usize;
            match s.kind {
                Coord => y[i],
                QuasiVelocity => y[y.len() / 2 + i],
                Time => 0.3,
                Param if s.name.starts_with('j') || s.name.contains("inertia") => {
                    if i.is_multiple_of(4) {
                        3.0 + i as f64
                    } else {
                        0.2
                    }
                }
                _ => 0.3 + 0.1 * i as f64 + 0.01 * s.name.len() as f64,
            }
        }
    }

    /// The column body with column j's inputs substituted is column j of the scalar rows: the
    /// same numbers, 1e-12 relative to the row, for every column of `text`'s model.
    fn check(text: &str, y: &[f64]) -> super::ColumnBlocks {
        let model = crate::model::lower_model_str(text, "m.toml").expect("model");
        let model = super::super::validate(&model).expect("valid");
        let mut eqs = super::super::equations::Equations::derive(&model);
        let jac = super::super::jacobian::derive(&mut eqs, &model);
        let blocks = jac.rhs_columns.clone().expect("the implicit mode");
        let g = &mut eqs.g;
        let m = blocks.m;
        let env = env(y);
        for i in 0..m {
            let row: Vec<f64> = (0..blocks.cols)
                .map(|j| g.eval(jac.rhs_dynamic.entries[i * blocks.cols + j], &env))
                .collect();
            let scale = row.iter().fold(1e-300f64, |a, x| a.max(x.abs()));
            for (j, want) in row.iter().enumerate() {
                let map = blocks.column_values(j);
                let got = g.substitute(blocks.body[i], &map);
                let got = g.eval(got, &env);
                assert!(
                    (got - want).abs() <= 1e-12 * scale,
                    "row {i} column {j}: body {got}, scalar rows {want}"
                );
            }
        }
        blocks
    }

    #[test]
    fn the_spacecraft_column_body_is_each_column_of_the_scalar_rows() {
        let text = include_str!("../../../models/models/spacecraft.toml");
        let y: Vec<f64> = (0..12).map(|i| 0.21 - 0.037 * i as f64).collect();
        let blocks = check(text, &y);
        assert_eq!((blocks.m, blocks.cols, blocks.groups()), (6, 12, 3));
    }

    #[test]
    fn the_wheels_column_body_is_each_column_of_the_scalar_rows() {
        let text = include_str!("../../../models/models/wheels.toml");
        let y: Vec<f64> = (0..12).map(|i| 0.13 + 0.029 * i as f64).collect();
        check(text, &y);
    }

    /// Operation counts of the scalar Jacobian, of the scalar inputs kernel and of the body
    /// (run with `--ignored --nocapture`; prints, asserts nothing).
    #[test]
    #[ignore]
    fn column_flops() {
        for text in [
            include_str!("../../../models/models/spacecraft.toml"),
            include_str!("../../../models/models/wheels.toml"),
        ] {
            let model = crate::model::lower_model_str(text, "m.toml").expect("model");
            let model = super::super::validate(&model).expect("valid");
            let mut eqs = super::super::equations::Equations::derive(&model);
            let jac = super::super::jacobian::derive(&mut eqs, &model);
            let b = jac.rhs_columns.clone().expect("implicit");
            let g = &eqs.g;
            let mut all = jac.rhs_kinematic.clone();
            all.extend(&jac.rhs_dynamic.entries);
            all.extend(&eqs.fast_pivots);
            let scalar = Program::build(g, &all);
            let mut inputs = jac.rhs_kinematic.clone();
            for (_, _, v) in &b.rows {
                inputs.extend(v);
            }
            inputs.extend(b.uniform.iter().map(|u| u.1));
            inputs.extend(&eqs.fast_pivots);
            let a = Program::build(g, &inputs);
            let body = Program::build(g, &b.body);
            println!(
                "scalar {} flops ({} instrs, fused {}); inputs kernel {} flops ({} fused), {} lane inputs, {} uniform; body {} flops ({} fused) x {} groups",
                scalar.op_counts().flops(),
                scalar.instrs().len(),
                scalar.fuse_multiply_adds().instrs().len(),
                a.op_counts().flops(),
                a.fuse_multiply_adds().instrs().len(),
                b.rows.len(),
                b.uniform.len(),
                body.op_counts().flops(),
                body.fuse_multiply_adds().instrs().len(),
                b.groups()
            );
        }
    }
}
