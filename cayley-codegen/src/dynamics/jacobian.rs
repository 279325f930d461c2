//! Jacobians of the right-hand sides with respect to the state, derived on the DAG from the
//! same output expressions the right-hand sides are emitted from (see the [module docs](super),
//! "Jacobians").
//!
//! - `rhs_jacobian`: ∂ẏ/∂y of the fast route, y = [q; ω], row i = ∂ẏ_i/∂y. The kinematic rows
//!   are known in closed form: ∂q̇/∂ω = A(q) (Eq. 10, [`kinematics::a_matrix`]) and ∂q̇/∂q is
//!   differentiated from q̇ = ½ vec((I+Q) Ω (I−Q)) (linear in q and ω, so each entry is a short
//!   bilinear form). The dynamic rows ∂ω̇/∂y are built three ways — forward mode (one memoized
//!   tangent sweep per state component, shared by all rows), reverse mode (one adjoint sweep per
//!   row), and the implicitly differentiated solve ([`Mode::Implicit`]) — and the one with the
//!   fewest operations on the DAG ([`dag_flops`], before CSE) is kept (all three counts are
//!   reported in the generated docs). Counting each candidate's CSE'd program instead gave the
//!   same choice on the paper's models (spacecraft `rhs`: forward 14 786, reverse 14 547,
//!   implicit 14 435 flops with the pivots; `lagrange_rhs`: 6 657, 6 711, 6 589) but was 80 % of
//!   the generation time.
//!   The implicit candidate forms its right-hand sides ∂h/∂y_j two ways and keeps the cheaper:
//!   differentiated along y_j directly, or chained through q̇ = A(q)ω ([`chained_columns`]:
//!   ∂h/∂ω = (∂h/∂q̇) A, ∂h/∂q|_ω = ∂h/∂q|_q̇ + (∂h/∂q̇) ∂q̇/∂q), which keeps h's sparsity in q̇
//!   (`models/models/spacecraft.toml`: `rhs_jacobian` 8 739 → 5 571 flops).
//! - `rhs_param_jacobian`: ∂ẏ/∂p ([`param_components`] gives the column order), by the cheaper
//!   of reverse mode and the implicit solve (∂q̇/∂p = 0).
//! - `lagrange_jacobian`: ∂ẏ/∂y of the Lagrange RHS, y = [q; q̇]: ∂q̇/∂q = 0 and ∂q̇/∂q̇ = I
//!   (constants, nothing computed), ∂q̈/∂y by the cheapest of the three as above.
//!
//! Structural zeros (entries whose derivative is identically zero on the DAG) are not computed:
//! they are constant outputs of the kernel (stored as `0.0`, which the C kernels need).

use std::collections::HashMap;

use crate::expr::{Graph, Id, Node, SymbolKind};
use crate::kinematics;
use crate::linalg::Matrix;
use crate::model::{Shape, SymbolicModel};

use super::equations::{a_inverse, Equations, OMEGA};
use super::ldlt::ldlt_solve_in_order;

/// How a block of a Jacobian was differentiated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// One tangent sweep per state component (memoized [`Graph::diff`]).
    Forward,
    /// One adjoint sweep per output row.
    Reverse,
    /// The solve differentiated implicitly: J q̈ = h gives ∂q̈/∂y_j = J⁻¹(∂h/∂y_j − ∂J/∂y_j q̈),
    /// one substitution pass through the factors the right-hand side already computes (shared),
    /// instead of differentiating the unrolled factorization; for ω̇ = A⁻¹q̈ + vec(ΩQΩ) the chain
    /// rule through q̈ on top (A⁻¹ and ΩQΩ differentiated at fixed q̈).
    Implicit,
}

/// The dynamic rows of one Jacobian and the flops of both modes.
#[derive(Debug, Clone)]
pub(crate) struct DynamicRows {
    /// The rows, row-major (`rows × vars`).
    pub(crate) entries: Vec<Id>,
    /// The mode kept.
    pub(crate) mode: Mode,
    /// Operations of the forward-mode rows on the DAG ([`dag_flops`]); `None` when they were
    /// not built (the parameter Jacobian, where forward mode is never the cheapest).
    pub(crate) forward_flops: Option<usize>,
    /// Operations of the reverse-mode rows on the DAG.
    pub(crate) reverse_flops: usize,
    /// Operations of the implicit rows on the DAG.
    pub(crate) implicit_flops: usize,
}

/// ∂ẏ/∂p of the fast route, D × P row-major (P scalar parameter and input components).
#[derive(Debug, Clone)]
pub(crate) struct ParamJacobian {
    /// The column names in order (`"jp[0][1]"`, `"mass"`, `"u[2]"`).
    pub(crate) columns: Vec<String>,
    /// ∂q̇/∂p = 0, M × P (q̇ = A(q)ω does not depend on them): structural zeros.
    pub(crate) kinematic: Vec<Id>,
    /// ∂ω̇/∂p, M × P.
    pub(crate) dynamic: DynamicRows,
}

/// The Jacobians, dense row-major D × D (D = 2M) and D × P, structural zeros as the graph's zero.
#[derive(Debug, Clone)]
pub(crate) struct Jacobians {
    /// ∂q̇/∂[q; ω], M × 2M: [∂q̇/∂q | A(q)].
    pub(crate) rhs_kinematic: Vec<Id>,
    /// ∂ω̇/∂[q; ω], M × 2M.
    pub(crate) rhs_dynamic: DynamicRows,
    /// The same rows as one column body evaluated four columns at a time (the implicit mode
    /// only; [`super::columns`]), which the Rust `rhs_jacobian` runs.
    pub(crate) rhs_columns: Option<super::columns::ColumnBlocks>,
    /// ∂q̇/∂[q; q̇] = [0 | I], M × 2M.
    pub(crate) lagrange_kinematic: Vec<Id>,
    /// ∂q̈/∂[q; q̇], M × 2M.
    pub(crate) lagrange_dynamic: DynamicRows,
    /// ∂ẏ/∂p of `rhs`; `None` when the model has neither parameters nor inputs (P = 0).
    pub(crate) rhs_param: Option<ParamJacobian>,
}

/// The operations of a block of rows as the DAG has them, before CSE (every node reachable from
/// the block once: a sum of t terms t − 1 additions plus its non-unit coefficients and constant,
/// a product Σ|eᵢ| − 1 multiplications or divisions, a function one). An estimate that ranks the
/// candidates in linear time; building each candidate's program with CSE costs most of the
/// generation time for no change of the choice on the paper's models (see the module docs).
fn dag_flops(g: &Graph, ids: &[Id]) -> usize {
    let roots: Vec<Id> = ids.iter().copied().filter(|&i| !g.is_zero(i)).collect();
    g.reachable(&roots)
        .iter()
        .map(|&id| match g.node(id) {
            Node::Const(_) | Node::Sym(_) => 0,
            Node::Add { constant, terms } => {
                let scaled = terms.iter().filter(|(_, k)| k.0.abs() != 1.0).count();
                terms.len() - 1 + usize::from(constant.0 != 0.0) + scaled
            }
            Node::Mul { factors } => factors
                .iter()
                .map(|&(_, e)| e.unsigned_abs() as usize)
                .sum::<usize>()
                .saturating_sub(1),
            Node::Unary(..) | Node::Atan2(..) => 1,
        })
        .sum()
}

/// ∂outputs/∂vars row-major, forward mode (memoized tangent sweeps).
fn forward_rows(g: &mut Graph, outputs: &[Id], vars: &[Id]) -> Vec<Id> {
    let mut forward = Vec::with_capacity(outputs.len() * vars.len());
    for &o in outputs {
        for &x in vars {
            forward.push(g.diff(o, x));
        }
    }
    forward
}

/// ∂outputs/∂vars row-major, reverse mode (one adjoint sweep per output).
fn reverse_rows(g: &mut Graph, outputs: &[Id], vars: &[Id]) -> Vec<Id> {
    let mut reverse = Vec::with_capacity(outputs.len() * vars.len());
    for &o in outputs {
        reverse.extend(g.reverse_gradient(o, vars));
    }
    reverse
}

/// The solve J(q) x = h(q, v) differentiated implicitly: column j of the result is
/// ∂x/∂vars_j = J⁻¹(∂h/∂vars_j − ∂J/∂vars_j x), by the same unrolled LDLᵀ (same order, so the
/// factors are the same DAG nodes as the right-hand side's).
fn implicit_columns(
    g: &mut Graph,
    eqs: &Equations,
    h: &Matrix,
    x: &Matrix,
    vars: &[Id],
) -> Vec<Matrix> {
    let m = h.rows();
    let mut cols = Vec::with_capacity(vars.len());
    for &v in vars {
        let mut b = Vec::with_capacity(m);
        for r in 0..m {
            let dh = g.diff(h.at(r), v);
            b.push(minus_dj_x(g, eqs, r, v, x, dh));
        }
        let b = Matrix::column(b);
        cols.push(if b.data().iter().all(|&e| g.is_zero(e)) {
            b
        } else {
            ldlt_solve_in_order(g, &eqs.j_solve, &b, &eqs.order).solution
        });
    }
    cols
}

/// `first − Σ_c (∂J_rc/∂v) x_c`: row r of the implicit right-hand side ∂h/∂v − (∂J/∂v) x, with
/// `first` standing for ∂h_r/∂v.
pub(super) fn minus_dj_x(
    g: &mut Graph,
    eqs: &Equations,
    r: usize,
    v: Id,
    x: &Matrix,
    first: Id,
) -> Id {
    let mut terms = vec![(first, 1.0)];
    for c in 0..x.rows() {
        let dj = g.diff(eqs.j_solve.get(r, c), v);
        if !g.is_zero(dj) && !g.is_zero(x.at(c)) {
            terms.push((g.mul(dj, x.at(c)), -1.0));
        }
    }
    g.linear_combination(0.0, &terms)
}

/// ∂h_r/∂vars of the Lagrange route's h(q, q̇) at q̇ = A(q)ω, one row per r.
pub(super) fn lagrange_h_partials(g: &mut Graph, eqs: &Equations, vars: &[Id]) -> Vec<Vec<Id>> {
    let sigma = eqs.qd_at_aw();
    (0..eqs.qd.len())
        .map(|r| {
            let d: Vec<Id> = vars.iter().map(|&v| g.diff(eqs.h_lag.at(r), v)).collect();
            g.substitute_many(&d, &sigma)
        })
        .collect()
}

/// A⁻¹ as the fast route's Jacobian uses it: z stands for q̈.
pub(super) struct InverseKinematics {
    /// A⁻¹z (linear in the symbols `cayley_jacobian_qdd`).
    pub(super) az: Matrix,
    /// z → q̈.
    pub(super) at_qdd: HashMap<Id, Id>,
    /// ω → u = A⁻¹q̈, for the kinematic block at u.
    pub(super) at_u: HashMap<Id, Id>,
    /// A⁻¹'s rows: ∂(A⁻¹z)_i/∂z_k.
    pub(super) rows: Vec<Vec<Id>>,
}

impl InverseKinematics {
    pub(super) fn new(g: &mut Graph, eqs: &Equations, n: usize, q: &[Id]) -> Self {
        let m = q.len();
        let z: Vec<Id> = (0..m)
            .map(|i| g.sym(SymbolKind::Aux, "cayley_jacobian_qdd", i as u32))
            .collect();
        let qv = Matrix::column(q.to_vec());
        let qm = kinematics::skew(g, n, &qv);
        let az = a_inverse(g, n, &qv, &qm, &Matrix::column(z.clone()));
        let at_qdd: HashMap<Id, Id> = z
            .iter()
            .copied()
            .zip(eqs.fast_qdd.data().iter().copied())
            .collect();
        let u = g.substitute_many(az.data(), &at_qdd);
        let at_u: HashMap<Id, Id> = (0..m)
            .map(|k| g.sym(SymbolKind::QuasiVelocity, OMEGA, k as u32))
            .zip(u.iter().copied())
            .collect();
        let rows = (0..m)
            .map(|i| z.iter().map(|&zk| g.diff(az.at(i), zk)).collect())
            .collect();
        InverseKinematics {
            az,
            at_qdd,
            at_u,
            rows,
        }
    }

    /// (∂A/∂q_j) u: the kinematic block ∂(A(q)ω)/∂q_j at ω = u.
    pub(super) fn a_u(&self, g: &mut Graph, eqs: &Equations, qj: Id) -> Vec<Id> {
        let d: Vec<Id> = (0..eqs.qd.len())
            .map(|k| g.diff(eqs.qdot_of_w.at(k), qj))
            .collect();
        g.substitute_many(&d, &self.at_u)
    }
}

/// The columns ∂q̈/∂y_j of the fast route, y = [q; ω], with the right-hand sides ∂h/∂y_j chained
/// through q̇ = A(q)ω instead of differentiated along it: with H_q = ∂h/∂q|_q̇ and H_v = ∂h/∂q̇ of
/// the Lagrange route's h(q, q̇) (at q̇ = Aω), ∂h/∂q_j|_ω = H_q e_j + H_v ∂q̇/∂q_j and ∂h/∂ω_j =
/// H_v A e_j. H_v keeps h's sparsity in q̇ (the spacecraft's orbit rows do not depend on it, its
/// attitude rows only on ṡ), where a tangent along A e_j touches every velocity.
/// `kinematic` is ∂q̇/∂[q; ω] (M × 2M, [∂q̇/∂q | A]).
fn chained_columns(g: &mut Graph, eqs: &Equations, q: &[Id], kinematic: &[Id]) -> Vec<Matrix> {
    let m = q.len();
    let (h_q, h_v) = (
        lagrange_h_partials(g, eqs, q),
        lagrange_h_partials(g, eqs, &eqs.qd),
    );
    let x = &eqs.fast_qdd;
    let mut cols = Vec::with_capacity(2 * m);
    for j in 0..2 * m {
        let mut b = Vec::with_capacity(m);
        for r in 0..m {
            let mut terms = Vec::new();
            if j < m {
                terms.push((minus_dj_x(g, eqs, r, q[j], x, h_q[r][j]), 1.0));
            }
            for (k, &hv) in h_v[r].iter().enumerate() {
                let dk = kinematic[k * 2 * m + j];
                if !g.is_zero(hv) && !g.is_zero(dk) {
                    terms.push((g.mul(hv, dk), 1.0));
                }
            }
            b.push(g.linear_combination(0.0, &terms));
        }
        let b = Matrix::column(b);
        cols.push(if b.data().iter().all(|&e| g.is_zero(e)) {
            b
        } else {
            ldlt_solve_in_order(g, &eqs.j_solve, &b, &eqs.order).solution
        });
    }
    cols
}

/// ∂ω̇/∂y of the fast route ω̇ = A⁻¹(q) q̈ + vec(ΩQΩ), q̈ = J⁻¹h(q, Aω): with z standing for q̈,
/// ∂ω̇/∂y_j = ∂(A⁻¹z + vec(ΩQΩ))/∂y_j at z = q̈ plus A⁻¹ ∂q̈/∂y_j, the columns ∂q̈/∂y_j given
/// (`cols`, one per variable), or by [`implicit_columns`] when `None`.
///
/// A coordinate's ∂A⁻¹/∂q_j z is not differentiated through the closed form of A⁻¹ (rational
/// in q): ∂A⁻¹/∂q_j = −A⁻¹ (∂A/∂q_j) A⁻¹, and (∂A/∂q_j) u with u = A⁻¹q̈ is the kinematic
/// block ∂(A(q)ω)/∂q_j at ω = u (bilinear, a few operations per entry), so column j is
/// ∂vec(ΩQΩ)/∂q_j + A⁻¹(∂q̈/∂q_j − ∂(A u)/∂q_j): one A⁻¹ product per column as before
/// (`rhs_jacobian` of `models/models/spacecraft.toml` 5 571 → 5 533 flops, of `wheels.toml`
/// 4 941 → 4 854).
fn implicit_wdot_rows(
    g: &mut Graph,
    eqs: &Equations,
    n: usize,
    q: &[Id],
    vars: &[Id],
    cols: Option<Vec<Matrix>>,
) -> Vec<Id> {
    let m = q.len();
    let cols = cols.unwrap_or_else(|| implicit_columns(g, eqs, &eqs.h_fast, &eqs.fast_qdd, vars));
    let inv = InverseKinematics::new(g, eqs, n, q);
    // What A⁻¹ multiplies in column j: ∂q̈/∂q_j − (∂A/∂q_j) u for a coordinate, ∂q̈/∂vars_j
    // for any other variable (whether column j is a coordinate's).
    let inputs: Vec<(Vec<Id>, bool)> = vars
        .iter()
        .zip(&cols)
        .map(|(&v, col)| {
            if !q.contains(&v) {
                return (col.data().to_vec(), false);
            }
            let a_u = inv.a_u(g, eqs, v);
            let c = (0..m)
                .map(|k| g.linear_combination(0.0, &[(col.at(k), 1.0), (a_u[k], -1.0)]))
                .collect();
            (c, true)
        })
        .collect();
    let wz = inv.az.add(g, &eqs.fast_oqo);
    let mut rows = Vec::with_capacity(m * vars.len());
    for i in 0..m {
        // A⁻¹'s row i (A⁻¹z is linear in z).
        let ainv = &inv.rows[i];
        for (j, &v) in vars.iter().enumerate() {
            let (c, coordinate) = &inputs[j];
            let partial = if *coordinate {
                // ∂A⁻¹/∂q_j z is in the A⁻¹ product below.
                g.diff(eqs.fast_oqo.at(i), v)
            } else {
                let d = g.diff(wz.at(i), v);
                g.substitute(d, &inv.at_qdd)
            };
            let mut terms = vec![(partial, 1.0)];
            for (&a, &c) in ainv.iter().zip(c) {
                if !g.is_zero(a) && !g.is_zero(c) {
                    terms.push((g.mul(a, c), 1.0));
                }
            }
            rows.push(g.linear_combination(0.0, &terms));
        }
    }
    rows
}

/// The cheapest of the candidate row sets by [`dag_flops`] (forward when built, reverse,
/// implicit; the first on a tie).
fn cheapest(
    g: &Graph,
    forward: Option<Vec<Id>>,
    reverse: Vec<Id>,
    implicit: Vec<Id>,
) -> DynamicRows {
    let forward_flops = forward.as_ref().map(|f| dag_flops(g, f));
    let (reverse_flops, implicit_flops) = (dag_flops(g, &reverse), dag_flops(g, &implicit));
    let best = forward_flops
        .unwrap_or(usize::MAX)
        .min(reverse_flops)
        .min(implicit_flops);
    let (entries, mode) = match forward {
        Some(f) if forward_flops == Some(best) => (f, Mode::Forward),
        _ if reverse_flops == best => (reverse, Mode::Reverse),
        _ => (implicit, Mode::Implicit),
    };
    DynamicRows {
        entries,
        mode,
        forward_flops,
        reverse_flops,
        implicit_flops,
    }
}

/// Derives both Jacobians of `model` on the equations' graph.
pub(crate) fn derive(eqs: &mut Equations, model: &SymbolicModel) -> Jacobians {
    // The graph is taken out of `eqs` while the other fields are read, and put back.
    let mut graph = std::mem::take(&mut eqs.g);
    let jac = derive_in(&mut graph, eqs, model);
    eqs.g = graph;
    jac
}

fn derive_in(g: &mut Graph, eqs: &Equations, model: &SymbolicModel) -> Jacobians {
    let m = model.q.len();
    let w: Vec<Id> = (0..m)
        .map(|i| g.sym(SymbolKind::QuasiVelocity, OMEGA, i as u32))
        .collect();
    let a = kinematics::a_matrix(g, model.n, &Matrix::column(model.q.clone()));
    let mut rhs_kinematic = Vec::with_capacity(2 * m * m);
    for i in 0..m {
        let qdot_i = eqs.qdot_of_w.at(i);
        for &qj in &model.q {
            rhs_kinematic.push(g.diff(qdot_i, qj));
        }
        for j in 0..m {
            rhs_kinematic.push(a.get(i, j));
        }
    }
    let mut y_cayley = model.q.clone();
    y_cayley.extend_from_slice(&w);
    let wdot = eqs.fast_wdot.data().to_vec();
    let forward = forward_rows(g, &wdot, &y_cayley);
    let reverse = reverse_rows(g, &wdot, &y_cayley);
    let implicit = implicit_wdot_rows(g, eqs, model.n, &model.q, &y_cayley, None);
    let cols = chained_columns(g, eqs, &model.q, &rhs_kinematic);
    let chained = implicit_wdot_rows(g, eqs, model.n, &model.q, &y_cayley, Some(cols));
    // The implicit candidate is the cheaper of its two ways of forming ∂h/∂y.
    let is_chained = dag_flops(g, &chained) < dag_flops(g, &implicit);
    let implicit = if is_chained { chained } else { implicit };
    let rhs_dynamic = cheapest(g, Some(forward), reverse, implicit);
    let rhs_columns = (rhs_dynamic.mode == Mode::Implicit).then(|| {
        super::columns::derive(
            g,
            eqs,
            model.n,
            &model.q,
            &rhs_kinematic,
            is_chained,
            super::columns::Bounds::MAX,
        )
    });

    let (zero, one) = (g.zero(), g.one());
    let mut lagrange_kinematic = Vec::with_capacity(2 * m * m);
    for i in 0..m {
        lagrange_kinematic.extend((0..m).map(|_| zero));
        lagrange_kinematic.extend((0..m).map(|j| if i == j { one } else { zero }));
    }
    let mut y_lagrange = model.q.clone();
    y_lagrange.extend_from_slice(&eqs.qd);
    let qdd = eqs.lagrange.solution.data().to_vec();
    let forward = forward_rows(g, &qdd, &y_lagrange);
    let reverse = reverse_rows(g, &qdd, &y_lagrange);
    let cols = implicit_columns(g, eqs, &eqs.h_lag, &eqs.lagrange.solution, &y_lagrange);
    let implicit = (0..m)
        .flat_map(|i| cols.iter().map(move |c| c.at(i)))
        .collect();
    let lagrange_dynamic = cheapest(g, Some(forward), reverse, implicit);
    let rhs_param = param_jacobian(g, eqs, model);
    Jacobians {
        rhs_kinematic,
        rhs_dynamic,
        rhs_columns,
        lagrange_kinematic,
        lagrange_dynamic,
        rhs_param,
    }
}

/// The scalar components of the parameters and then of the inputs, in declaration order
/// (vectors and matrices component by component, row-major): their symbols and column names.
pub(crate) fn param_components(g: &mut Graph, model: &SymbolicModel) -> (Vec<Id>, Vec<String>) {
    let (mut syms, mut names) = (Vec::new(), Vec::new());
    for (kind, decls) in [
        (SymbolKind::Param, &model.params),
        (SymbolKind::Input, &model.inputs),
    ] {
        for d in decls {
            for e in 0..d.shape.len() {
                syms.push(g.sym(kind, &d.name, e as u32));
                names.push(match d.shape {
                    Shape::Scalar => d.name.clone(),
                    Shape::Vector(_) => format!("{}[{e}]", d.name),
                    Shape::Matrix(_, c) => format!("{}[{}][{}]", d.name, e / c, e % c),
                });
            }
        }
    }
    (syms, names)
}

/// ∂ω̇/∂p of the fast route by the cheaper of reverse mode (one adjoint sweep per row) and the
/// implicit solve. The parameters enter ω̇ = A⁻¹q̈ + vec(ΩQΩ) only through q̈ = J⁻¹h, so the
/// implicit rows are A⁻¹ J⁻¹(∂h/∂p_j − ∂J/∂p_j q̈) (one substitution pass through the right-hand
/// side's own factors per parameter). Forward mode is not built: per parameter it
/// differentiates the same h and J and then the unrolled solve on top, so it is never the
/// cheaper (on the six models of `tests/build.rs` it was 13–40 % above the implicit rows, and
/// building it took a third of the parameter Jacobian's generation time).
fn param_jacobian(g: &mut Graph, eqs: &Equations, model: &SymbolicModel) -> Option<ParamJacobian> {
    let (vars, columns) = param_components(g, model);
    if vars.is_empty() {
        return None;
    }
    let wdot = eqs.fast_wdot.data().to_vec();
    let reverse = reverse_rows(g, &wdot, &vars);
    let implicit = implicit_wdot_rows(g, eqs, model.n, &model.q, &vars, None);
    let kinematic = vec![g.zero(); model.q.len() * vars.len()];
    Some(ParamJacobian {
        kinematic,
        columns,
        dynamic: cheapest(g, None, reverse, implicit),
    })
}

#[cfg(test)]
pub(super) mod tests {
    use crate::emit::{Access, FunctionSpec};
    use crate::expr::Symbol;
    use crate::program::Program;

    /// The value of an input of a kernel: the state from `y`, time 0.3, parameters that make the
    /// mass matrices of the fixtures positive definite (diagonal 3 + i, off-diagonal 0.2, other
    /// elements 0.3 + 0.1 i).
    fn value(spec: &FunctionSpec, s: &Symbol, y: &[f64]) -> f64 {
        let (_, a) = spec.inputs.iter().find(|(x, _)| x == s).expect("an input");
        match a {
            Access::Index { base, index } if base == "y" => y[*index],
            Access::Index { index, .. } => 0.3 + 0.1 * *index as f64,
            Access::Index2 { row, col, .. } if row == col => 3.0 + *row as f64,
            Access::Index2 { .. } => 0.2,
            _ => 0.3,
        }
    }

    pub(in crate::dynamics) fn kernel<'a>(
        gen: &'a crate::dynamics::Generated,
        name: &str,
    ) -> (&'a Program, &'a FunctionSpec) {
        gen.kernels
            .iter()
            .find(|(_, s, _)| s.name == name)
            .map(|(p, s, _)| (p, s))
            .expect(name)
    }

    /// The kernel `name` at `y` as a dense matrix (`rows × cols`) from its output targets: the
    /// program, or with `fused` its multiply-add form (what runs on a CPU with FMA) with fused
    /// rounding.
    pub(in crate::dynamics) fn run(
        gen: &crate::dynamics::Generated,
        name: &str,
        y: &[f64],
        cols: usize,
        fused: bool,
    ) -> Vec<Vec<f64>> {
        run_shifted(gen, name, y, cols, fused, &|_| 0.0)
    }

    /// [`run`] with `shift(s)` added to the value of every input `s`.
    fn run_shifted(
        gen: &crate::dynamics::Generated,
        name: &str,
        y: &[f64],
        cols: usize,
        fused: bool,
        shift: &dyn Fn(&Symbol) -> f64,
    ) -> Vec<Vec<f64>> {
        let (p, spec) = kernel(gen, name);
        let p = if fused {
            p.fuse_multiply_adds()
        } else {
            p.clone()
        };
        let inputs: Vec<f64> = p
            .inputs()
            .iter()
            .map(|s| value(spec, s, y) + shift(s))
            .collect();
        let out = p.eval_inputs_with(&inputs, fused);
        let mut m = vec![vec![0.0; cols]; y.len()];
        let targets = spec.blocks.iter().flat_map(|b| b.targets.iter());
        for (v, t) in out.iter().zip(targets) {
            match t {
                Access::Index2 { base, row, col } if base == FunctionSpec::RETURN => {
                    m[*row][*col] = *v
                }
                Access::Index { base, index } if base == FunctionSpec::RETURN => m[*index][0] = *v,
                _ => {}
            }
        }
        m
    }

    /// The Jacobian programs against central differences of the right-hand-side programs (the
    /// interpreter, no compiled code; unfused and fused, which caught a sign lost by the
    /// multiply-add fusion), relative 1e-7 per row.
    fn check(text: &str, state: &[f64]) {
        let model = crate::model::lower_model_str(text, "fixture.toml").expect("model");
        check_generated(
            &crate::dynamics::generate(&model).expect("generated"),
            state,
        );
    }

    fn check_generated(gen: &crate::dynamics::Generated, state: &[f64]) {
        let gen = gen.clone();
        let d = state.len();
        let kernels = [
            ("rhs", "rhs_jacobian"),
            ("lagrange_rhs", "lagrange_jacobian"),
        ];
        for ((rhs, jac), fused) in kernels.into_iter().flat_map(|k| [(k, false), (k, true)]) {
            let j = run(&gen, jac, state, d, fused);
            for c in 0..d {
                let h = 1e-5 * state[c].abs().max(0.1);
                let (mut yp, mut ym) = (state.to_vec(), state.to_vec());
                yp[c] += h;
                ym[c] -= h;
                let (fp, fm) = (run(&gen, rhs, &yp, 1, fused), run(&gen, rhs, &ym, 1, fused));
                for r in 0..d {
                    let fd = (fp[r][0] - fm[r][0]) / (yp[c] - ym[c]);
                    let scale = j[r].iter().fold(1e-300f64, |m, x| m.max(x.abs()));
                    assert!(
                        (j[r][c] - fd).abs() <= 1e-7 * scale,
                        "{jac}[{r}][{c}] = {} but central differences give {fd} (fused: {fused})",
                        j[r][c]
                    );
                }
            }
        }
    }

    #[test]
    fn rigid_mrp_jacobians_match_central_differences() {
        let text = include_str!("../../tests/model_fixtures/rigid_mrp.toml");
        check(text, &[0.1, -0.2, 0.3, 0.4, -0.5, 0.6]);
    }

    /// The padded 2-DOF model of `tests/build.rs` in the model language (N = 3, one fictitious
    /// coordinate, which is not at rest here: the Jacobian is of the whole RHS).
    #[test]
    fn padded_jacobians_match_central_differences() {
        let text = r#"
name = "Padded2"
coords = ["a", "b"]
[params]
m1 = "f64"
m2 = "f64"
c = "f64"
k = "f64"
s = "f64"
[inputs]
u = "f64"
[dynamics]
kinetic_energy = "0.5 * ((m1 + c * b * b) * der(a) * der(a) + 2.0 * c * a * b * der(a) * der(b) + (m2 + c * a * a) * der(b) * der(b)) + k * b * der(a) + 0.5 * k * a * a"
forces = "vec(-s * a - der(a), u - s * b)"
"#;
        check(text, &[0.4, -0.7, 0.5, 0.3, -0.6, 0.8]);
    }

    /// The padded 2-DOF model built on the DAG from J, K, T0 (no `kinetic_energy`), as
    /// `tests/build.rs` builds it.
    #[test]
    fn padded_from_j_k_t0_jacobians_match_central_differences() {
        use crate::expr::{Graph, SymbolKind};
        use crate::linalg::Matrix;
        use crate::model::{Decl, Shape, SymbolicModel, Visibility};
        let mut g = Graph::new();
        let q: Vec<_> = (0..3).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
        let qd: Vec<_> = (0..3)
            .map(|i| g.sym(SymbolKind::Velocity, "qd", i))
            .collect();
        let t = g.sym(SymbolKind::Time, "t", 0);
        let names = ["m1", "m2", "c", "k", "s"];
        let p: Vec<_> = names
            .iter()
            .map(|n| g.sym(SymbolKind::Param, n, 0))
            .collect();
        let (m1, m2, cc, k, s) = (p[0], p[1], p[2], p[3], p[4]);
        let u = g.sym(SymbolKind::Input, "u", 0);
        let q1s = g.powi(q[0], 2);
        let q2s = g.powi(q[1], 2);
        let cq2 = g.mul(cc, q2s);
        let cq1 = g.mul(cc, q1s);
        let j00 = g.add(m1, cq2);
        let j11 = g.add(m2, cq1);
        let j01 = g.product(&[cc, q[0], q[1]]);
        let (z, o) = (g.zero(), g.one());
        let j = Matrix::from_vec(3, 3, vec![j00, j01, z, j01, j11, z, z, z, o]);
        let k0 = g.mul(k, q[1]);
        let kv = Matrix::column(vec![k0, z, z]);
        let kq = g.mul(k, q1s);
        let t0 = g.scale(0.5, kq);
        let sq1 = g.mul(s, q[0]);
        let f0 = g.linear_combination(0.0, &[(sq1, -1.0), (qd[0], -1.0)]);
        let sq2 = g.mul(s, q[1]);
        let f1 = g.sub(u, sq2);
        let f = Matrix::column(vec![f0, f1, z]);
        let decl = |n: &str| Decl {
            name: n.to_string(),
            shape: Shape::Scalar,
        };
        let model = SymbolicModel {
            name: "Padded2".into(),
            vis: Visibility::Public,
            docs: vec![],
            m: 2,
            n: 3,
            coords: vec!["a".into(), "b".into()],
            params: names.iter().map(|n| decl(n)).collect(),
            inputs: vec![decl("u")],
            graph: g,
            q,
            qdot: qd,
            t,
            j,
            k: kv,
            t0,
            energy: None,
            f,
            lets: Vec::new(),
            notes: Vec::new(),
            angles: Vec::new(),
            mrp_blocks: Vec::new(),
        };
        let gen = crate::dynamics::generate(&model).expect("model");
        check_generated(&gen, &[0.4, -0.7, 0.5, 0.3, -0.6, 0.8]);
    }

    /// A model without parameters and inputs has no parameter Jacobian (P = 0), the other two
    /// Jacobians as usual.
    #[test]
    fn no_parameters_no_parameter_jacobian() {
        let text = r#"
name = "Bare"
coords = ["a", "b", "c"]
[dynamics]
kinetic_energy = "0.5 * (der(a) * der(a) + der(b) * der(b) + der(c) * der(c))"
forces = "vec(-a, -b, -c)"
"#;
        let model = crate::model::lower_model_str(text, "bare.toml").expect("model");
        let gen = crate::dynamics::generate(&model).expect("generated");
        assert!(gen.ops("rhs_jacobian").is_some());
        assert!(gen.ops("rhs_param_jacobian").is_none());
        assert!(!gen.code.contains("PARAM_JACOBIAN_COLUMNS"));
        let c = gen.c_files("bare").expect("C");
        assert!(c.header.contains("cayley_bare_rhs_jacobian("));
        assert!(!c.header.contains("param_jacobian"));
    }

    /// `rhs_param_jacobian` of the rigid body against central differences of `rhs` in each
    /// parameter component: one column per scalar component in declaration order (jb 3 × 3
    /// row-major, tau, c: 13, counted here from the declarations), the column named as the
    /// component, its values ∂ẏ/∂p_c (relative 1e-7 per row).
    #[test]
    fn rigid_mrp_param_jacobian_matches_central_differences() {
        use crate::emit::ParamType;
        use crate::model::Shape;
        let text = include_str!("../../tests/model_fixtures/rigid_mrp.toml");
        let model = crate::model::lower_model_str(text, "fixture.toml").expect("model");
        let gen = crate::dynamics::generate(&model).expect("generated");
        let want: Vec<String> = model
            .params
            .iter()
            .flat_map(|d| {
                let n = d.name.clone();
                match d.shape {
                    Shape::Scalar => vec![n],
                    Shape::Vector(k) => (0..k).map(|i| format!("{n}[{i}]")).collect(),
                    Shape::Matrix(r, c) => (0..r * c)
                        .map(|i| format!("{n}[{}][{}]", i / c, i % c))
                        .collect(),
                }
            })
            .collect();
        assert_eq!(want.len(), 13);
        let list: String = want.iter().map(|n| format!("\"{n}\",")).collect();
        let at = gen
            .code
            .find("PARAM_JACOBIAN_COLUMNS:")
            .expect("the column names");
        let decl: String = gen.code[at..]
            .split_once("];")
            .expect("an array")
            .0
            .chars()
            .filter(|c| !c.is_whitespace())
            .collect();
        assert!(
            decl == format!("PARAM_JACOBIAN_COLUMNS:[&'staticstr;13]=[{list}")
                || decl
                    == format!(
                        "PARAM_JACOBIAN_COLUMNS:[&'staticstr;13]=[{}",
                        &list[..list.len() - 1]
                    ),
            "{decl}"
        );
        let (_, spec) = kernel(&gen, "rhs_param_jacobian");
        assert!(
            matches!(spec.ret, Some(ParamType::Matrix(6, 13))),
            "{:?}",
            spec.ret
        );
        let y = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6];
        let none = |_: &Symbol| 0.0;
        for fused in [false, true] {
            let jp = run_shifted(&gen, "rhs_param_jacobian", &y, 13, fused, &none);
            for (c, name) in want.iter().enumerate() {
                // The component's symbol from its name: `base[i][j]` is element i·3 + j.
                let (base, idx) = match name.split_once('[') {
                    None => (name.as_str(), 0),
                    Some((b, rest)) => {
                        let ix: Vec<u32> = rest
                            .split(['[', ']'])
                            .filter(|s| !s.is_empty())
                            .map(|s| s.parse().unwrap())
                            .collect();
                        (b, ix.iter().fold(0, |a, &i| a * 3 + i))
                    }
                };
                let sym = Symbol::new(crate::expr::SymbolKind::Param, base, idx);
                let h = 1e-5;
                let plus = |s: &Symbol| if *s == sym { h } else { 0.0 };
                let minus = |s: &Symbol| if *s == sym { -h } else { 0.0 };
                let fp = run_shifted(&gen, "rhs", &y, 1, fused, &plus);
                let fm = run_shifted(&gen, "rhs", &y, 1, fused, &minus);
                for r in 0..6 {
                    let fd = (fp[r][0] - fm[r][0]) / (2.0 * h);
                    let scale = jp[r].iter().fold(1e-300f64, |m, x| m.max(x.abs()));
                    assert!(
                        (jp[r][c] - fd).abs() <= 1e-7 * scale,
                        "d ydot[{r}] / d {name} = {} but central differences give {fd}",
                        jp[r][c]
                    );
                }
            }
        }
    }

    #[test]
    fn pendulum_jacobians_match_central_differences() {
        let text = include_str!("../../tests/model_fixtures/pendulum_angles.toml");
        let model = crate::model::lower_model_str(text, "p.toml").expect("model");
        let d = 2 * crate::dynamics::generate(&model)
            .unwrap()
            .kernels
            .iter()
            .find(|(_, s, _)| s.name == "rhs")
            .map(|(_, s, _)| match s.ret {
                Some(crate::emit::ParamType::Array(n)) => n / 2,
                _ => 0,
            })
            .unwrap();
        let y: Vec<f64> = (0..d).map(|i| 0.3 - 0.17 * i as f64).collect();
        check(text, &y);
    }
}

#[cfg(test)]
mod timing {
    /// Where the generation time goes for the paper's spacecraft model file (run with
    /// `--ignored --nocapture`; prints, asserts nothing).
    #[test]
    #[ignore]
    fn spacecraft_generation_phases() {
        let text = include_str!("../../../models/models/spacecraft.toml");
        let model = crate::model::lower_model_str(text, "spacecraft.toml").expect("model");
        let start = std::time::Instant::now();
        let model = super::super::validate(&model).expect("valid");
        let mut eqs = super::super::equations::Equations::derive(&model);
        let t_eqs = start.elapsed();
        let jac = super::derive(&mut eqs, &model);
        let t_jac = start.elapsed();
        let opts = crate::emit::rust::RustOptions::default();
        let labeler = super::super::labels::Labeler::new(&model, &eqs);
        let gen = super::super::code::emit(&model, eqs, Some(jac), &opts, &labeler).expect("emit");
        let t_all = start.elapsed();
        println!(
            "equations {t_eqs:?}, jacobians {:?}, emit {:?}\n{}",
            t_jac - t_eqs,
            t_all - t_jac,
            gen.report()
        );
    }
}
