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
//! values it reads (the factors, A⁻¹ — and H_v when it is not on lanes, see below — each a DAG
//! node cut out of the body and replaced by a symbol) — and emitted on `Lanes<4>`: four columns per evaluation, AVX2 vectors under the FMA
//! dispatch. The uniform values and the lane inputs are outputs of an ordinary scalar kernel
//! (`rhs_jacobian_inputs`, packed four to a row), which also computes the kinematic rows and the
//! pivots; the lane kernel (`rhs_jacobian_columns`) evaluates the body once per group of four
//! columns and writes the whole Jacobian.
//!
//! E — two thirds of the scalar kernel's operations when it was a packed input, the
//! second-derivative work of ∂h/∂q_j − (∂J/∂q_j) q̈ — is computed on the lanes as well: per
//! group, one forward-mode tangent of the residual h − J z (z standing for q̈) along the group's
//! columns at once, lane l seeded with column 4g + l's direction (`Lanes::unit`, opaque to the
//! optimizer so that the known zeros of a seed do not split the vectors into scalars). One sweep
//! gives E of up to four columns for about the operations of one column's scalar E. A group with
//! no E (only quasi velocities, or cyclic coordinates) gets zeros; a tangent body larger than
//! [`MAX_BODY`] statements puts E back among the packed inputs.
//!
//! H_v = ∂h/∂q̇ at q̇ = Aω (chained right-hand sides) is on the lanes too, evaluated once for all
//! groups: one tangent of h along the velocities h depends on, four to a body, lane l seeded
//! with velocity l's direction, so lane l of row r is H_v's entry (r, l) — the spacecraft's nine
//! entries (its attitude rows along the MRP rates) cost 317 lane statements there against 683
//! scalar ones. The column bodies broadcast each entry from its lane. The bodies' results go
//! through `black_box`: with only single-lane reads of them, LLVM split the H_v body into one
//! scalar chain per lane (369 scalar multiplications in the lane kernel) and the Jacobian was
//! slower than with H_v in the scalar kernel; opaque, the spacecraft's Jacobian takes 22 % less
//! time than with H_v in the scalar kernel (BENCHMARKS.md, twelfth session).
//!
//! The scalar program of the same Jacobian is still built: it is what the C emitter prints and
//! what the generator's own interpreter tests check. [`ColumnBlocks::column_values`] gives the
//! body's inputs for one column (E as its tangent body at the column's seeds), so the body
//! substituted column by column can be checked against those entries (the tests below).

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

/// The largest E and H_v tangent bodies (statements) [`derive`] puts on lanes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bounds {
    /// E's bodies, per group.
    pub(crate) e: usize,
    /// H_v's bodies, per chunk of velocities.
    pub(crate) hv: usize,
}

impl Bounds {
    /// [`MAX_BODY`] for both.
    pub(crate) const MAX: Bounds = Bounds {
        e: MAX_BODY,
        hv: MAX_BODY,
    };
}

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
    /// The packed lane inputs in order: the row, its symbol in the body, and its value in each
    /// column (DAG nodes of the model's graph). E is among them only when it has no tangent
    /// bodies ([`Self::tangents`]).
    pub(crate) rows: Vec<(Row, Id, Vec<Id>)>,
    /// E computed on lanes by forward-mode tangents ([`Tangents`]); `None` when a tangent body
    /// would be larger than [`MAX_BODY`]: E is then a packed lane input.
    pub(crate) tangents: Option<Tangents>,
    /// The uniform values the bodies read: (its symbol in the bodies, its value in the graph).
    pub(crate) uniform: Vec<(Id, Id)>,
    /// ∂ω̇_i/∂y_j of column j as the body's M outputs, in the lane and uniform symbols.
    pub(crate) body: Vec<Id>,
    /// The graph's zero (the padding of the last group).
    pub(crate) zero: Id,
}

/// The tangent bodies of the column form: the columns' E, computed on lanes in the lane kernel
/// instead of the scalar kernel.
#[derive(Debug, Clone)]
pub(crate) struct Tangents {
    /// Per group of columns, E's M rows as a tangent body in the seed symbols
    /// `cayley_column_seed` (seed k is 1 in the lane of column k and 0 in the others) and the
    /// uniform symbols; `None` for a group none of whose columns has an E.
    pub(crate) e: Vec<Option<Vec<Id>>>,
    /// H_v = ∂h/∂q̇ of chained right-hand sides: per chunk c of [`LANES`] of the velocities h
    /// depends on ([`Self::hv_dirs`]), h's M rows as the tangent along them at q̇ = Aω, lane l
    /// seeded by `cayley_column_hv_seed` 4c + l (so lane l of row r is H_v[r][hv_dirs[4c + l]]);
    /// the column body reads entry (r, k) as the symbol `cayley_column_hv` rM + k, broadcast
    /// from its lane. Empty when the right-hand sides are not chained.
    pub(crate) hv: Vec<Vec<Id>>,
    /// The velocities q̇_k the H_v bodies differentiate along, in lane order.
    pub(crate) hv_dirs: Vec<usize>,
}

impl Tangents {
    /// The chunk and lane of H_v's column k in the H_v bodies.
    fn hv_lane(&self, k: usize) -> Option<(usize, usize)> {
        let at = self.hv_dirs.iter().position(|&d| d == k)?;
        Some((at / LANES, at % LANES))
    }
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

    /// The substitution that makes the body column j's entries (tests): every lane input,
    /// E included (its tangent body at column j's seeds), and every uniform symbol by its value.
    #[cfg(test)]
    pub(crate) fn column_values(&self, g: &mut Graph, j: usize) -> HashMap<Id, Id> {
        let uniform: HashMap<Id, Id> = self.uniform.iter().copied().collect();
        let mut map: HashMap<Id, Id> = self
            .rows
            .iter()
            .map(|(_, sym, vals)| (*sym, vals[j]))
            .collect();
        if let Some(tangents) = &self.tangents {
            let seeds: HashMap<Id, Id> = (0..self.cols)
                .map(|k| {
                    let s = seed_symbol(g, k);
                    (s, if k == j { g.one() } else { g.zero() })
                })
                .collect();
            for r in 0..self.m {
                let e = lane_symbol(g, Row::E(r));
                let v = match &tangents.e[j / LANES] {
                    Some(t) => {
                        let at = g.substitute(t[r], &seeds);
                        g.substitute(at, &uniform)
                    }
                    None => self.zero,
                };
                map.insert(e, v);
            }
            for r in 0..self.m {
                for k in 0..self.m {
                    let Some((c, l)) = tangents.hv_lane(k) else {
                        continue;
                    };
                    let seeds: HashMap<Id, Id> = (0..tangents.hv_dirs.len())
                        .map(|i| {
                            let s = hv_seed_symbol(g, i);
                            (
                                s,
                                if i == c * LANES + l {
                                    g.one()
                                } else {
                                    g.zero()
                                },
                            )
                        })
                        .collect();
                    let at = g.substitute(tangents.hv[c][r], &seeds);
                    let v = g.substitute(at, &uniform);
                    let s = hv_symbol(g, self.m, r, k);
                    map.insert(s, v);
                }
            }
        }
        map.extend(uniform);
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

/// A lane program emitted fused (when it has multiply-adds) and unfused.
struct Bodies {
    fused: Option<Program>,
    unfused: Program,
}

impl Bodies {
    fn new(p: Program) -> Self {
        let fused = p.fuse_multiply_adds();
        Bodies {
            fused: (fused.op_counts().fma > 0).then_some(fused),
            unfused: p,
        }
    }

    /// The call of function `name` (`{name}_fused` / `{name}_unfused`) in the `F::FUSED`
    /// branch (`fused`) or the other, with the const generics after `F` and the arguments.
    fn call(&self, name: &str, fused: bool, consts: &str, args: &str) -> String {
        if fused && self.fused.is_some() {
            format!("{name}_fused::<F, {consts}>({args})")
        } else {
            format!("{name}_unfused::<{consts}>({args})")
        }
    }
}

/// What a lane function computes: the column body, group g's E or chunk c's H_v columns as a
/// tangent body.
#[derive(Clone, Copy)]
enum Body {
    Column,
    Tangent(usize),
    Hv(usize),
}

/// The lane kernel `rhs_jacobian_columns` (text for the kernel module): per group of four
/// columns the E tangent body (when E is not packed) and the column body, each fused (when it
/// has multiply-adds) and unfused, stored into `jac`, with the kinematic rows copied from the
/// packed inputs. The inputs kernel is `rhs_jacobian_inputs`.
pub(crate) fn lane_kernel(
    b: &ColumnBlocks,
    g: &Graph,
    program: &Program,
) -> Result<String, EmitError> {
    let nr = b.packed_rows();
    let d = b.cols;
    let body = Bodies::new(program.clone());
    let tangents: Option<Vec<Option<Bodies>>> = b.tangents.as_ref().map(|t| {
        t.e.iter()
            .map(|x| x.as_ref().map(|x| Bodies::new(Program::build(g, x))))
            .collect()
    });
    let hv: Vec<Bodies> = b
        .tangents
        .iter()
        .flat_map(|t| &t.hv)
        .map(|x| Bodies::new(Program::build(g, x)))
        .collect();
    let a_ty = format!("[[f64; {LANES}]; {nr}]");
    let jac_ty = format!("[[f64; {d}]; {d}]");
    let mut s = String::new();
    push_kernel_docs(&mut s, b, program, tangents.as_ref(), &hv);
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
    for f in [true, false] {
        push_line(&mut s, 8, if f { "if F::FUSED {" } else { "} else {" });
        if !hv.is_empty() {
            let calls: Vec<String> = hv
                .iter()
                .enumerate()
                .map(|(c, t)| t.call(&format!("rhs_jacobian_hv{c}"), f, &LANES.to_string(), "a"))
                .collect();
            // Opaque: the column bodies read H_v lane by lane, and with only lane reads LLVM
            // splits the H_v bodies into one scalar chain per lane.
            push_line(
                &mut s,
                12,
                &format!("let hv = ::core::hint::black_box([{}]);", calls.join(", ")),
            );
        }
        for grp in 0..b.groups() {
            push_group(&mut s, b, grp, f, &body, tangents.as_ref(), !hv.is_empty());
        }
    }
    push_line(&mut s, 8, "}");
    push_line(&mut s, 4, "}");
    push_line(&mut s, 0, "}");
    let e_bodies = tangents
        .iter()
        .flatten()
        .enumerate()
        .filter_map(|(grp, t)| t.as_ref().map(|t| (Body::Tangent(grp), t)));
    let hv_bodies = hv.iter().enumerate().map(|(c, t)| (Body::Hv(c), t));
    for (kind, t) in hv_bodies.chain(e_bodies) {
        if let Some(fp) = &t.fused {
            push_body(&mut s, b, fp, true, kind)?;
        }
        push_body(&mut s, b, &t.unfused, false, kind)?;
    }
    if let Some(fp) = &body.fused {
        push_body(&mut s, b, fp, true, Body::Column)?;
    }
    push_body(&mut s, b, &body.unfused, false, Body::Column)?;
    Ok(s)
}

/// The doc comment of `rhs_jacobian_columns`: what it computes and the flops of its bodies.
fn push_kernel_docs(
    s: &mut String,
    b: &ColumnBlocks,
    program: &Program,
    tangents: Option<&Vec<Option<Bodies>>>,
    hv: &[Bodies],
) {
    push_line(s, 0, "/// The dynamic rows ∂ω̇/∂y of [`rhs_jacobian`] four columns at a time (`Lanes<4>`, one AVX2");
    push_line(s, 0, "/// vector per row), from the packed inputs of [`rhs_jacobian_inputs`]; the kinematic rows");
    push_line(
        s,
        0,
        "/// ∂q̇/∂y are copied from them. Every entry of `jac` is written.",
    );
    push_line(s, 0, "///");
    push_line(
        s,
        0,
        &format!(
            "/// Column body: {} flops per group of four columns, {} groups.",
            program.op_counts().flops(),
            b.groups()
        ),
    );
    if let Some(ts) = tangents {
        let flops: Vec<String> = ts
            .iter()
            .map(|t| {
                t.as_ref()
                    .map_or(0, |t| t.unfused.op_counts().flops())
                    .to_string()
            })
            .collect();
        push_line(
            s,
            0,
            &format!(
                "/// E as tangent bodies: {} flops in the groups.",
                flops.join(", ")
            ),
        );
    }
    if !hv.is_empty() {
        let flops: usize = hv.iter().map(|t| t.unfused.op_counts().flops()).sum();
        let bodies = if hv.len() == 1 { "body" } else { "bodies" };
        push_line(
            s,
            0,
            &format!(
                "/// H_v = ∂h/∂q̇ as {} tangent {bodies} ({flops} flops), evaluated once for all groups.",
                hv.len()
            ),
        );
    }
}

/// One group's statements in `rhs_jacobian_columns` (the `F::FUSED` branch when `fused`): E's
/// tangent body when there is one, the column body, the stores into `jac`.
fn push_group(
    s: &mut String,
    b: &ColumnBlocks,
    grp: usize,
    fused: bool,
    body: &Bodies,
    tangents: Option<&Vec<Option<Bodies>>>,
    hv: bool,
) {
    let (m, d, indent) = (b.m, b.cols, 12);
    let (lo, hi) = (grp * LANES, d.min(grp * LANES + LANES));
    let lanes = if hi - lo == LANES {
        String::new()
    } else {
        format!("[..{}]", hi - lo)
    };
    let off = grp * b.rows.len();
    let args = match tangents {
        Some(ts) => {
            let e = match &ts[grp] {
                Some(t) => t.call(
                    &format!("rhs_jacobian_e{grp}"),
                    fused,
                    &LANES.to_string(),
                    "a",
                ),
                None => format!("[::cayley_runtime::ensemble::Lanes::<{LANES}>::ZERO; {m}]"),
            };
            push_line(s, indent, &format!("let e = {e};"));
            if hv {
                "a, &e, &hv"
            } else {
                "a, &e"
            }
        }
        None => "a",
    };
    let call = body.call(
        "rhs_jacobian_column",
        fused,
        &format!("{LANES}, {off}"),
        args,
    );
    push_line(s, indent, &format!("let w = {call};"));
    for i in 0..m {
        push_line(
            s,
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
                s,
                indent,
                &format!(
                    "jac[{k}][{lo}..{hi}].copy_from_slice(&a[{}]{lanes});",
                    off + r
                ),
            );
        }
    }
}

/// A prelude line of a lane function: what it reads (the comment above its group) and the `let`.
type Prelude = (&'static str, String);

/// The prelude of a lane function: a local per input symbol of `p` (a uniform value splatted
/// from the packed array, a packed lane input of the group at `OFF`, E from the argument `e`, a
/// seed), each under a comment saying what it is; the accesses for the printer.
fn prelude(
    b: &ColumnBlocks,
    p: &Program,
    kind: Body,
) -> Result<(Vec<Access>, Vec<Prelude>), EmitError> {
    let ubase = b.groups() * b.rows.len();
    let mut accesses = Vec::with_capacity(p.inputs().len());
    let mut lines = Vec::new();
    for sym in p.inputs() {
        let n = sym.index as usize;
        let (what, v, line) = match (sym.name.as_str(), kind) {
            ("cayley_column_uniform", _) => (
                "Uniform values (the LDLᵀ factors, A⁻¹, values the tangents read; H_v when not on lanes), the same in every lane",
                format!("s{n}"),
                format!("Lanes::<L>::splat(a[{}][{}])", ubase + n / LANES, n % LANES),
            ),
            ("cayley_column_seed", Body::Tangent(grp)) => (
                "Seeds: column k's direction, 1 in its lane and 0 in the others",
                format!("seed{n}"),
                format!("Lanes::<L>::unit({})", n - grp * LANES),
            ),
            ("cayley_column_hv_seed", Body::Hv(c)) => (
                "Seeds: the direction of velocity i (of those h depends on), 1 in its lane",
                format!("seed{n}"),
                format!("Lanes::<L>::unit({})", n - c * LANES),
            ),
            ("cayley_column_hv", Body::Column) => {
                let (r, k) = (n / b.m, n % b.m);
                let (c, l) = b
                    .tangents
                    .as_ref()
                    .and_then(|t| t.hv_lane(k))
                    .ok_or_else(|| EmitError::InvalidIdent(sym.name.clone()))?;
                (
                    "H_v = ∂h/∂q̇ (row r, velocity k), from its tangent body's lane",
                    format!("hv{r}_{k}"),
                    format!("Lanes::<L>::splat(hv[{c}][{r}].0[{l}])"),
                )
            }
            ("cayley_column_e", Body::Column) if b.tangents.is_some() => (
                "E: ∂h/∂y_j − (∂J/∂y_j) q̈ (what b is besides H_v K), from the tangent body",
                format!("e{n}"),
                format!("e[{n}]"),
            ),
            (name, Body::Column) => {
                let row = match name {
                    "cayley_column_e" => Row::E(n),
                    "cayley_column_k" => Row::K(n),
                    "cayley_column_u" => Row::U(n),
                    "cayley_column_p" => Row::P(n),
                    _ => return Err(EmitError::InvalidIdent(sym.name.clone())),
                };
                let r = b
                    .rows
                    .iter()
                    .position(|x| x.0 == row)
                    .ok_or_else(|| EmitError::InvalidIdent(sym.name.clone()))?;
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
                (what, local(row), format!("Lanes(a[{at}])"))
            }
            _ => return Err(EmitError::InvalidIdent(sym.name.clone())),
        };
        lines.push((what, format!("let {v} = {line};")));
        accesses.push(Access::Scalar(v));
    }
    Ok((accesses, lines))
}

/// One lane function: the column body of the group at `OFF` (E from its argument `e` when E
/// has tangent bodies) or group g's E tangent body; the inputs read into locals, the program's
/// statements on `Lanes<L>`, the M outputs returned.
fn push_body(
    s: &mut String,
    b: &ColumnBlocks,
    p: &Program,
    fused: bool,
    kind: Body,
) -> Result<(), EmitError> {
    let nr = b.packed_rows();
    let (accesses, prelude) = prelude(b, p, kind)?;
    let printer = Printer::new(&LaneSyntax, &accesses)?;
    s.push('\n');
    let (name, docs): (String, &[&str]) = match kind {
        Body::Column => (
            "rhs_jacobian_column".to_string(),
            &[
                "/// b = E + H_v K (∂h/∂y_j − ∂J/∂y_j q̈), x = J⁻¹b by the LDLᵀ factors of `rhs`,",
                "/// c = x − (∂A/∂q_j) A⁻¹q̈, ∂ω̇/∂y_j = ∂vec(ΩQΩ)/∂y_j + A⁻¹c.",
            ],
        ),
        Body::Tangent(grp) => (
            format!("rhs_jacobian_e{grp}"),
            &[
                "/// E_j = ∂h/∂y_j − (∂J/∂y_j) q̈ as the forward-mode tangent of h − J z (z = q̈) along",
                "/// the group's columns, lane l seeded with column 4g + l's direction.",
            ],
        ),
        Body::Hv(c) => (
            format!("rhs_jacobian_hv{c}"),
            &[
                "/// H_v = ∂h/∂q̇ at q̇ = Aω as the forward-mode tangent of h(q, q̇) along the velocities,",
                "/// lane l seeded with velocity 4c + l's direction (of those h depends on).",
            ],
        ),
    };
    let what = if fused {
        "with multiply-adds `F::fma` in every lane"
    } else {
        "without multiply-adds"
    };
    let generics = match (kind, fused) {
        (Body::Column, true) => "<F: ::cayley_runtime::fma::Fma, const L: usize, const OFF: usize>",
        (Body::Column, false) => "<const L: usize, const OFF: usize>",
        (_, true) => "<F: ::cayley_runtime::fma::Fma, const L: usize>",
        (_, false) => "<const L: usize>",
    };
    let e_param = match (kind, &b.tangents) {
        (Body::Column, Some(t)) if !t.hv.is_empty() => format!(
            ", e: &[::cayley_runtime::ensemble::Lanes<L>; {m}], hv: &[[::cayley_runtime::ensemble::Lanes<L>; {m}]; {}]",
            t.hv.len(),
            m = b.m
        ),
        (Body::Column, Some(_)) => {
            format!(", e: &[::cayley_runtime::ensemble::Lanes<L>; {}]", b.m)
        }
        _ => String::new(),
    };
    let first = match kind {
        Body::Column => format!(
            "/// One group of L columns of ∂ω̇/∂y ({what}), its lane inputs at row `OFF` of `a` (lane l of group g is column 4g + l):"
        ),
        Body::Tangent(grp) => format!(
            "/// E of group {grp}'s L columns ({what}; lane l is column {} + l):",
            grp * LANES
        ),
        Body::Hv(c) => format!("/// H_v's columns of chunk {c} ({what}):"),
    };
    push_line(s, 0, &first);
    for line in docs {
        push_line(s, 0, line);
    }
    let suffix = if fused { "fused" } else { "unfused" };
    // Inlined into the FMA-dispatched kernel in optimized builds (so compiled with its target
    // features); one function of its own in debug builds, where every inlined body's locals
    // would share one stack frame (the spacecraft's, fused and unfused, overflowed a test
    // thread's 2 MiB).
    push_line(s, 0, "#[cfg_attr(debug_assertions, inline(never))]");
    push_line(s, 0, "#[cfg_attr(not(debug_assertions), inline(always))]");
    push_line(
        s,
        0,
        &format!(
            "fn {name}_{suffix}{generics}(a: &[[f64; L]; {nr}]{e_param}) -> [::cayley_runtime::ensemble::Lanes<L>; {}] {{",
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

/// The seed symbol of column k in a tangent body: 1 in the lane of column k, 0 in the others.
fn seed_symbol(g: &mut Graph, k: usize) -> Id {
    g.sym(SymbolKind::Aux, "cayley_column_seed", k as u32)
}

/// The seed symbol of the i-th velocity of the H_v bodies ([`Tangents::hv_dirs`]).
fn hv_seed_symbol(g: &mut Graph, i: usize) -> Id {
    g.sym(SymbolKind::Aux, "cayley_column_hv_seed", i as u32)
}

/// The symbol of H_v's entry (r, k) in the column body (M × M, row-major).
fn hv_symbol(g: &mut Graph, m: usize, r: usize, k: usize) -> Id {
    g.sym(SymbolKind::Aux, "cayley_column_hv", (r * m + k) as u32)
}

/// H_v on lanes: the velocities h depends on (in lane order), the tangent bodies along them
/// ([`Tangents::hv`]) and H_v as the column body reads it (M × M, the symbol of each entry h
/// depends on, zero elsewhere).
fn hv_tangents(g: &mut Graph, eqs: &Equations) -> (Vec<usize>, Vec<Vec<Id>>, Vec<Vec<Id>>) {
    let m = eqs.qd.len();
    let h: Vec<Id> = eqs.h_lag.data().to_vec();
    let depends: Vec<std::collections::HashSet<Id>> = h
        .iter()
        .map(|&hr| g.reachable(&[hr]).into_iter().collect())
        .collect();
    let dirs: Vec<usize> = (0..m)
        .filter(|&k| depends.iter().any(|d| d.contains(&eqs.qd[k])))
        .collect();
    let matrix: Vec<Vec<Id>> = (0..m)
        .map(|r| {
            (0..m)
                .map(|k| {
                    if depends[r].contains(&eqs.qd[k]) {
                        hv_symbol(g, m, r, k)
                    } else {
                        g.zero()
                    }
                })
                .collect()
        })
        .collect();
    let at = eqs.qd_at_aw();
    let bodies = (0..dirs.len().div_ceil(LANES))
        .map(|c| {
            let mut seeds = vec![g.zero(); m];
            for (i, &k) in dirs.iter().enumerate() {
                if i / LANES == c {
                    seeds[k] = hv_seed_symbol(g, i);
                }
            }
            let t = g.directional(&h, &eqs.qd, &seeds);
            g.substitute_many(&t, &at)
        })
        .collect();
    (dirs, bodies, matrix)
}

/// E as scalar rows, M × 2M (the fallback of the tangent bodies): E_j = ∂h/∂y_j − (∂J/∂y_j) q̈
/// with h = h(q, q̇) at q̇ = Aω differentiated at fixed q̇ (`chained`, zero for a quasi velocity),
/// or h = h(q, Aω) along every y_j.
fn scalar_e(g: &mut Graph, eqs: &Equations, q: &[Id], vars: &[Id], chained: bool) -> Vec<Vec<Id>> {
    let m = q.len();
    let x = &eqs.fast_qdd;
    let mut e = vec![vec![g.zero(); vars.len()]; m];
    if chained {
        let hq = lagrange_h_partials(g, eqs, q);
        for (r, e_r) in e.iter_mut().enumerate() {
            for (j, &qj) in q.iter().enumerate() {
                e_r[j] = minus_dj_x(g, eqs, r, qj, x, hq[r][j]);
            }
        }
    } else {
        for (r, e_r) in e.iter_mut().enumerate() {
            for (j, &v) in vars.iter().enumerate() {
                let dh = g.diff(eqs.h_fast.at(r), v);
                e_r[j] = minus_dj_x(g, eqs, r, v, x, dh);
            }
        }
    }
    e
}

/// E on lanes ([`Tangents`]): for each group of [`LANES`] columns, the forward-mode
/// tangent of the residual R = h − J z (z standing for q̈) along the group's columns at once,
/// column k's direction seeded by [`seed_symbol`] k — so lane l of the tangent is ∂R/∂y_j of
/// the group's column j = 4g + l, which is E_j once z = q̈ (and q̇ = Aω when `chained`, R then
/// in (q, q̇) and only the coordinates' columns seeded).
/// One tangent sweep on four lanes costs about what one column's scalar derivative costs
/// (`models/models/spacecraft.toml`: a 704-statement lane body for E of its three MRP columns
/// and x1; the scalar kernel has 1 310 statements fewer without E).
fn tangents(
    g: &mut Graph,
    eqs: &Equations,
    q: &[Id],
    vars: &[Id],
    chained: bool,
) -> (Tangents, Vec<Vec<Id>>) {
    let m = q.len();
    let z: Vec<Id> = (0..m)
        .map(|i| g.sym(SymbolKind::Aux, "cayley_column_z", i as u32))
        .collect();
    let (h, dirs) = if chained {
        (&eqs.h_lag, q)
    } else {
        (&eqs.h_fast, vars)
    };
    let jz = eqs.j_solve.mul_vec(g, &Matrix::column(z.clone()));
    let r: Vec<Id> = (0..m).map(|i| g.sub(h.at(i), jz.at(i))).collect();
    let mut at: HashMap<Id, Id> = z
        .iter()
        .copied()
        .zip(eqs.fast_qdd.data().iter().copied())
        .collect();
    if chained {
        at.extend(eqs.qd_at_aw());
    }
    let tangent = |g: &mut Graph, v: &[Id], x: &[Id], seeds: &[Id]| {
        let t = g.directional(v, x, seeds);
        g.substitute_many(&t, &at)
    };
    let e = (0..vars.len().div_ceil(LANES))
        .map(|group| {
            let seeds: Vec<Id> = (0..dirs.len())
                .map(|k| {
                    if k / LANES == group {
                        seed_symbol(g, k)
                    } else {
                        g.zero()
                    }
                })
                .collect();
            if seeds.iter().all(|&s| g.is_zero(s)) {
                return None;
            }
            let t = tangent(g, &r, dirs, &seeds);
            (!t.iter().all(|&e| g.is_zero(e))).then_some(t)
        })
        .collect();
    let (hv_dirs, hv, matrix) = if chained {
        hv_tangents(g, eqs)
    } else {
        Default::default()
    };
    (Tangents { e, hv, hv_dirs }, matrix)
}

/// The column blocks of the implicit mode of `rhs_jacobian` (y = [q; ω]), `chained` when its
/// right-hand sides go through q̇ = A(q)ω (H_v K), `kinematic` the Jacobian's rows ∂q̇/∂y
/// (M × 2M). E and H_v come from tangent bodies ([`tangents`]) as long as each is within its
/// `bounds` ([`Bounds::MAX`]; tests force the fallbacks with 0): an H_v body too large makes
/// H_v uniform values of the scalar kernel again, an E body too large makes E a packed lane
/// input ([`scalar_e`]) and H_v uniform.
pub(crate) fn derive(
    g: &mut Graph,
    eqs: &Equations,
    n: usize,
    q: &[Id],
    kinematic: &[Id],
    chained: bool,
    bounds: Bounds,
) -> ColumnBlocks {
    let m = q.len();
    let w: Vec<Id> = (0..m)
        .map(|i| g.sym(SymbolKind::QuasiVelocity, OMEGA, i as u32))
        .collect();
    let vars: Vec<Id> = q.iter().chain(&w).copied().collect();
    let (t, hv_lanes) = tangents(g, eqs, q, &vars, chained);
    let mut without_hv = t.clone();
    without_hv.hv.clear();
    without_hv.hv_dirs.clear();
    let blocks = assemble(g, eqs, n, q, kinematic, &hv_lanes, Err(t));
    let fits = |g: &Graph, bodies: &[Vec<Id>], bound: usize| {
        bodies
            .iter()
            .all(|t| Program::build(g, t).instrs().len() <= bound)
    };
    let lanes = blocks.tangents.as_ref().expect("tangent bodies");
    let e: Vec<Vec<Id>> = lanes.e.iter().flatten().cloned().collect();
    let e_fits = fits(g, &e, bounds.e);
    let hv_fits = fits(g, &lanes.hv, bounds.hv);
    if e_fits && hv_fits {
        return blocks;
    }
    // H_v = ∂h/∂q̇ at q̇ = Aω (chained) as uniform values of the scalar kernel.
    let hv = if chained {
        lagrange_h_partials(g, eqs, &eqs.qd)
    } else {
        Vec::new()
    };
    if e_fits {
        return assemble(g, eqs, n, q, kinematic, &hv, Err(without_hv));
    }
    let e = scalar_e(g, eqs, q, &vars, chained);
    assemble(g, eqs, n, q, kinematic, &hv, Ok(e))
}

/// The blocks with E as packed rows (`Ok`, M × 2M) or as tangent bodies per group (`Err`); H_v
/// (`hv`, M × M, empty when the right-hand sides are not chained) uniform.
fn assemble(
    g: &mut Graph,
    eqs: &Equations,
    n: usize,
    q: &[Id],
    kinematic: &[Id],
    hv: &[Vec<Id>],
    e: Result<Vec<Vec<Id>>, Tangents>,
) -> ColumnBlocks {
    let m = q.len();
    let cols = 2 * m;
    let w: Vec<Id> = (0..m)
        .map(|i| g.sym(SymbolKind::QuasiVelocity, OMEGA, i as u32))
        .collect();
    let vars: Vec<Id> = q.iter().chain(&w).copied().collect();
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
    let (e_s, tangents): (Vec<Id>, _) = match e {
        Ok(e) => (
            e.into_iter()
                .enumerate()
                .map(|(r, vals)| push(g, Row::E(r), vals))
                .collect(),
            None,
        ),
        Err(t) => ((0..m).map(|r| lane_symbol(g, Row::E(r))).collect(), Some(t)),
    };
    let k_s: Vec<Id> = (0..m)
        .map(|k| push(g, Row::K(k), kinematic[k * cols..(k + 1) * cols].to_vec()))
        .collect();
    let u_s: Vec<Id> = (0..m).map(|k| push(g, Row::U(k), uu[k].clone())).collect();
    let p_s: Vec<Id> = (0..m).map(|i| push(g, Row::P(i), p[i].clone())).collect();
    // H_v's entries: uniform values, or read from the H_v tangent bodies by symbol.
    let b: Vec<Id> = (0..m)
        .map(|r| {
            let mut terms = vec![(e_s[r], 1.0)];
            for (k, &hk) in hv.get(r).into_iter().flatten().enumerate() {
                if !g.is_zero(hk) {
                    terms.push((g.mul(hk, k_s[k]), 1.0));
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
    let mut lane: Vec<Id> = rows.iter().map(|r| r.1).collect();
    lane.extend(&e_s);
    let (body, tangents, uniform) = cut_all(g, lane, body, tangents);
    ColumnBlocks {
        m,
        cols,
        rows,
        tangents,
        uniform,
        body,
        zero: g.zero(),
    }
}

/// The body and the tangent bodies cut by one [`cut_uniform`] (so they share the uniform
/// values): the lane symbols are `lane` (the packed rows', E's, H_v's) and the seeds.
fn cut_all(
    g: &mut Graph,
    mut lane: Vec<Id>,
    body: Vec<Id>,
    tangents: Option<Tangents>,
) -> (Vec<Id>, Option<Tangents>, Vec<(Id, Id)>) {
    let mut roots = body.clone();
    let m = body.len();
    if let Some(t) = &tangents {
        let cols = t.e.len() * LANES;
        lane.extend((0..cols).map(|k| seed_symbol(g, k)));
        if !t.hv.is_empty() {
            lane.extend((0..t.hv_dirs.len()).map(|i| hv_seed_symbol(g, i)));
            lane.extend((0..m * m).map(|i| hv_symbol(g, m, i / m, i % m)));
        }
        for r in t.e.iter().flatten().chain(&t.hv) {
            roots.extend(r);
        }
    }
    let (cut, uniform) = cut_uniform(g, &roots, &lane);
    let tangents = tangents.map(|t| {
        let mut rest = cut[m..].chunks(m);
        let mut next = || rest.next().expect("one chunk per tangent body").to_vec();
        Tangents {
            e: t.e.iter().map(|x| x.as_ref().map(|_| next())).collect(),
            hv: t.hv.iter().map(|_| next()).collect(),
            hv_dirs: t.hv_dirs,
        }
    });
    (cut[..body.len()].to_vec(), tangents, uniform)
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
    /// same numbers, 1e-12 relative to the row, for every column of `text`'s model; the blocks
    /// from [`super::derive`], or from it within `bounds` (`Some`: 0 leaves no room for a
    /// tangent body).
    fn check_blocks(
        text: &str,
        y: &[f64],
        bounds: Option<super::Bounds>,
    ) -> (super::ColumnBlocks, crate::expr::Graph) {
        let model = crate::model::lower_model_str(text, "m.toml").expect("model");
        let model = super::super::validate(&model).expect("valid");
        let mut eqs = super::super::equations::Equations::derive(&model);
        let jac = super::super::jacobian::derive(&mut eqs, &model);
        let mut blocks = jac.rhs_columns.clone().expect("the implicit mode");
        if let Some(bounds) = bounds {
            let mut g = std::mem::take(&mut eqs.g);
            // The paper models' right-hand sides are chained through q̇ = Aω.
            let (q, k) = (&model.q, &jac.rhs_kinematic);
            blocks = super::derive(&mut g, &eqs, model.n, q, k, true, bounds);
            eqs.g = g;
        }
        let g = &mut eqs.g;
        let m = blocks.m;
        let env = env(y);
        for i in 0..m {
            let row: Vec<f64> = (0..blocks.cols)
                .map(|j| g.eval(jac.rhs_dynamic.entries[i * blocks.cols + j], &env))
                .collect();
            let scale = row.iter().fold(1e-300f64, |a, x| a.max(x.abs()));
            for (j, want) in row.iter().enumerate() {
                let map = blocks.column_values(g, j);
                let got = g.substitute(blocks.body[i], &map);
                let got = g.eval(got, &env);
                assert!(
                    (got - want).abs() <= 1e-12 * scale,
                    "row {i} column {j}: body {got}, scalar rows {want}"
                );
            }
        }
        (blocks, std::mem::take(&mut eqs.g))
    }

    fn check(text: &str, y: &[f64]) -> super::ColumnBlocks {
        check_blocks(text, y, None).0
    }

    /// Beyond the bound of a tangent body E is a packed lane input again, and the body is still
    /// each column of the scalar rows.
    #[test]
    fn e_is_packed_when_a_tangent_body_does_not_fit() {
        let text = include_str!("../../../models/models/spacecraft.toml");
        let y: Vec<f64> = (0..12).map(|i| 0.17 - 0.031 * i as f64).collect();
        let (blocks, g) = check_blocks(text, &y, Some(super::Bounds { e: 0, hv: 0 }));
        assert!(blocks.tangents.is_none());
        assert!(blocks.rows.iter().any(|r| matches!(r.0, super::Row::E(_))));
        // The lane kernel then reads E from the packed rows: no tangent body, no `e` argument.
        let program = Program::build(&g, &blocks.body);
        let text = super::lane_kernel(&blocks, &g, &program).expect("emitted");
        syn::parse_file(&text).expect("Rust");
        assert!(!text.contains("rhs_jacobian_e0"), "{text}");
        assert!(
            text.contains("rhs_jacobian_column_fused::<F, 4, 0>(a);"),
            "{text}"
        );
        assert!(text.contains("let e0 = Lanes(a[OFF]);"), "{text}");
    }

    /// Beyond the bound of an H_v tangent body (and within E's) H_v is uniform values of the
    /// scalar kernel again, E still on lanes, and the body still each column of the scalar rows.
    #[test]
    fn hv_is_uniform_when_its_tangent_body_does_not_fit() {
        let text = include_str!("../../../models/models/wheels.toml");
        let y: Vec<f64> = (0..12).map(|i| 0.11 + 0.023 * i as f64).collect();
        let bounds = super::Bounds {
            e: super::MAX_BODY,
            hv: 0,
        };
        let (blocks, g) = check_blocks(text, &y, Some(bounds));
        let tangents = blocks.tangents.as_ref().expect("E on lanes");
        assert!(tangents.hv.is_empty() && tangents.hv_dirs.is_empty());
        let program = Program::build(&g, &blocks.body);
        let text = super::lane_kernel(&blocks, &g, &program).expect("emitted");
        syn::parse_file(&text).expect("Rust");
        assert!(!text.contains("let hv") && !text.contains("hv["), "{text}");
        assert!(
            text.contains("let e = rhs_jacobian_e0_fused::<F, 4>(a);"),
            "{text}"
        );
        assert!(
            text.contains("rhs_jacobian_column_fused::<F, 4, 0>(a, &e);"),
            "{text}"
        );
    }

    #[test]
    fn the_spacecraft_column_body_is_each_column_of_the_scalar_rows() {
        let text = include_str!("../../../models/models/spacecraft.toml");
        let y: Vec<f64> = (0..12).map(|i| 0.21 - 0.037 * i as f64).collect();
        let blocks = check(text, &y);
        assert_eq!((blocks.m, blocks.cols, blocks.groups()), (6, 12, 3));
        // E on lanes: the MRP columns' tangent (and x1's) and x2's and x3's; no E for ω.
        let tangents = blocks.tangents.as_ref().expect("the tangent bodies fit");
        let present: Vec<bool> = tangents.e.iter().map(Option::is_some).collect();
        assert_eq!(present, [true, true, false]);
        // H_v on lanes: h depends on the MRP rates only (the orbit's T has no ∂T/∂x).
        assert_eq!(tangents.hv_dirs, [0, 1, 2]);
        assert_eq!(tangents.hv.len(), 1);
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
