//! The equations of motion of a [`SymbolicModel`] on the expression DAG: the Lagrange equations,
//! the faithful Table 2 assembly and the fast route (see the [module docs](super) for the
//! mathematics). Everything here is symbolic; [`super::code`] turns the results into Rust.

use std::collections::HashMap;

use crate::expr::{Graph, Id, SymbolKind};
use crate::kinematics;
use crate::linalg::Matrix;
use crate::model::SymbolicModel;

use super::factor::factor_sums;
use super::ldlt::{elimination_order, ldlt_solve, ldlt_solve_in_order, Ldlt};

/// Name of the quasi-velocity symbols ω (kind [`SymbolKind::QuasiVelocity`]).
pub(crate) const OMEGA: &str = "w";

/// `vec(U)` of an N×N matrix known to be skew: u_j = χ^j_ik U_ik for the pair `i < k` of `j`,
/// reading only those entries through `entry` (so the lower triangle of a product is never formed;
/// [`kinematics::vec`] averages both triangles).
fn vec_of_skew(
    g: &mut Graph,
    n: usize,
    mut entry: impl FnMut(&mut Graph, usize, usize) -> Id,
) -> Matrix {
    let v = (0..kinematics::dof(n))
        .map(|j| {
            let (i, k, s) = kinematics::chi_pair(n, j).expect("χ pair of a component");
            let e = entry(g, i, k);
            g.scale(s, e)
        })
        .collect();
    Matrix::column(v)
}

/// Entry `(i, k)` of the product `a·b` (zero operands skipped).
pub(crate) fn product_entry(g: &mut Graph, a: &Matrix, b: &Matrix, i: usize, k: usize) -> Id {
    let mut terms = Vec::with_capacity(a.cols());
    for c in 0..a.cols() {
        let (x, y) = (a.get(i, c), b.get(c, k));
        if !g.is_zero(x) && !g.is_zero(y) {
            terms.push(g.mul(x, y));
        }
    }
    g.sum(&terms)
}

/// Ẋ = Σ_s (∂X/∂q_s) q̇_s entry by entry (Eqs. 26, 28, 31 as printed: one partial derivative per
/// coordinate and entry).
fn time_derivative(g: &mut Graph, x: &Matrix, q: &[Id], qdot: &Matrix) -> Matrix {
    let mut out = x.clone();
    for i in 0..x.rows() {
        for j in 0..x.cols() {
            let mut terms = Vec::new();
            for (s, &qs) in q.iter().enumerate() {
                let d = g.diff(x.get(i, j), qs);
                if !g.is_zero(d) {
                    terms.push(g.mul(d, qdot.at(s)));
                }
            }
            let v = g.sum(&terms);
            out.set(i, j, v);
        }
    }
    out
}

/// Every symbolic quantity the generated functions need, in one graph.
pub(crate) struct Equations {
    /// The working graph (a copy of the model's, extended).
    pub(crate) g: Graph,
    /// Velocity symbols q̇ (Lagrange state).
    pub(crate) qd: Vec<Id>,
    /// q̇ = A(q) ω (Eqs. 9–10), in (q, ω).
    pub(crate) qdot_of_w: Matrix,
    /// q̇ = A(q) ω through the matrix A (the Table 2 route's q̇).
    pub(crate) qdot_table2: Matrix,
    /// ω = A(q)⁻¹ q̇ = vec(2 (I+Q)⁻¹ Q̇ (I−Q)⁻¹) (Eq. 7), in (q, q̇).
    pub(crate) w_of_qdot: Matrix,
    /// T(q, q̇) = ½ q̇ᵀJq̇ + q̇ᵀK + T0 (Eq. 20).
    pub(crate) energy: Id,
    /// T1(q, ω) = T(q, Aω) (Eq. 22).
    pub(crate) energy_cayley: Id,
    /// p = Aᵀ(JAω + K) (Eq. 24).
    pub(crate) momentum: Matrix,
    /// g = Aᵀ(f + ∂T1/∂q|_ω) (Eqs. 12, 23).
    pub(crate) force: Matrix,
    /// −vec([P, Ω]) (Table 2 / Eq. 11).
    pub(crate) gyroscopic: Matrix,
    /// Lagrange route: J q̈ = f + ∂T/∂q − J̇q̇ − K̇, in (t, q, q̇).
    pub(crate) lagrange: Ldlt,
    /// Table 2 route: (AᵀJA) ω̇ = g − gyro − (ṗ − AᵀJAω̇), in (t, q, ω).
    pub(crate) table2: Ldlt,
    /// Fast route: the pivots of J and ω̇ = A⁻¹q̈ + vec(ΩQΩ) (= A⁻¹(q̈ − Ȧω)), in (t, q, ω).
    pub(crate) fast_pivots: Vec<Id>,
    /// Fast route ω̇.
    pub(crate) fast_wdot: Matrix,
    /// The matrix of the fast route's and the Lagrange route's solves (J, both triangles).
    pub(crate) j_solve: Matrix,
    /// The elimination order of those solves.
    pub(crate) order: Vec<usize>,
    /// The Lagrange route's right-hand side h(q, q̇) of J q̈ = h.
    pub(crate) h_lag: Matrix,
    /// The fast route's right-hand side h(q, Aω).
    pub(crate) h_fast: Matrix,
    /// The fast route's q̈ = J⁻¹ h(q, Aω).
    pub(crate) fast_qdd: Matrix,
    /// vec(ΩQΩ) = −A⁻¹Ȧω of the fast route.
    pub(crate) fast_oqo: Matrix,
}

/// `A⁻¹ v = vec(2 R skew(v) Rᵀ)` with `R = (I + Q)⁻¹` (Eq. 7 with Q̇ = skew(v)), R from
/// [`kinematics::inv_i_plus_q`]: the route for N ≥ 5, where no closed form is used.
fn apply_a_inverse(g: &mut Graph, n: usize, q: &Matrix, v: &Matrix) -> Matrix {
    let r = kinematics::inv_i_plus_q(g, n, q);
    let sv = kinematics::skew(g, n, v);
    let rs = r.matmul(g, &sv);
    let rt = r.transpose();
    vec_of_skew(g, n, |g, i, k| {
        let e = product_entry(g, &rs, &rt, i, k);
        g.scale(2.0, e)
    })
}

/// A⁻¹v: the closed form for N ≤ 4, elimination beyond.
pub(crate) fn a_inverse(g: &mut Graph, n: usize, q: &Matrix, qm: &Matrix, v: &Matrix) -> Matrix {
    match a_inverse_closed(g, n, q, qm, v) {
        Some(x) => x,
        None => apply_a_inverse(g, n, q, v),
    }
}

/// The Hodge dual of a 4×4 skew matrix, (Q*)_ij = ½ ε_ijkl Q_kl.
fn hodge_dual4(g: &mut Graph, qm: &Matrix) -> Matrix {
    let mut out = Matrix::zeros(g, 4, 4);
    for i in 0..4 {
        for j in 0..4 {
            if i == j {
                continue;
            }
            let rest: Vec<usize> = (0..4).filter(|&x| x != i && x != j).collect();
            let (k, l) = (rest[0], rest[1]);
            // sign of the permutation (i, j, k, l)
            let p = [i, j, k, l];
            let inversions = (0..4)
                .flat_map(|a| (a + 1..4).map(move |b| (a, b)))
                .filter(|&(a, b)| p[a] > p[b])
                .count();
            let sign = if inversions % 2 == 0 { 1.0 } else { -1.0 };
            let v = g.scale(sign, qm.get(k, l));
            out.set(i, j, v);
        }
    }
    out
}

/// A⁻¹v in closed form for N ≤ 4 (Eq. 7 worked out; checked against the runtime reference):
///
/// A(q)⁻¹ v = (2/d) · vec(V − QV + VQ − Q*VQ*),  V = skew(v),  d = 1 + q·q + Pf(Q)²,
///
/// where Q* is the Hodge dual and Pf the Pfaffian of Q (both only for N = 4; for N = 3 this is the
/// classical B = 2/(1 + q·q) (I − [q×]), for N = 2 it is 2/(1 + q²)). The mirror image of
/// q̇ = A ω = ½ vec(Ω + QΩ − ΩQ − QΩQ) (Eq. 8). `None` for N ≥ 5.
fn a_inverse_closed(
    g: &mut Graph,
    n: usize,
    q: &Matrix,
    qm: &Matrix,
    v: &Matrix,
) -> Option<Matrix> {
    if n > 4 {
        return None;
    }
    let vm = kinematics::skew(g, n, v);
    let qq = q.dot(g, q);
    let mut d_terms = vec![(qq, 1.0)];
    let dual = if n == 4 {
        let p1 = g.mul(qm.get(0, 1), qm.get(2, 3));
        let p2 = g.mul(qm.get(0, 2), qm.get(1, 3));
        let p3 = g.mul(qm.get(0, 3), qm.get(1, 2));
        let pf = g.linear_combination(0.0, &[(p1, 1.0), (p2, -1.0), (p3, 1.0)]);
        d_terms.push((g.powi(pf, 2), 1.0));
        Some(hodge_dual4(g, qm))
    } else {
        None
    };
    let d = g.linear_combination(1.0, &d_terms);
    let inv_d = g.recip(d);
    let c = g.scale(2.0, inv_d);
    let y = dual.as_ref().map(|qs| qs.matmul(g, &vm));
    let v_is_symbols = v.data().iter().all(|&x| g.as_symbol(x).is_some());
    Some(vec_of_skew(g, n, |g, i, k| {
        // (V − (QV − (QV)ᵀ) − Q*VQ*)_ik
        let x_ik = product_entry(g, qm, &vm, i, k);
        let x_ki = product_entry(g, qm, &vm, k, i);
        let mut terms = vec![(x_ik, -1.0), (x_ki, 1.0)];
        if let (Some(y), Some(qs)) = (&y, &dual) {
            terms.push((product_entry(g, y, qs, i, k), -1.0));
        }
        if v_is_symbols {
            terms.push((vm.get(i, k), 1.0));
            let e = g.linear_combination(0.0, &terms);
            return g.mul(c, e);
        }
        // c·V_ik + c·rest rather than c·(V_ik + rest): V_ik is then a sum that the products above
        // already use, and adding it into `rest` would re-add its terms there (sums are flattened).
        let rest = g.linear_combination(0.0, &terms);
        let cv = g.mul(c, vm.get(i, k));
        let cr = g.mul(c, rest);
        g.add(cv, cr)
    }))
}

/// A copy of `model` whose J, K, T0 and f have their common factors pulled out of sums
/// ([`factor_sums`], one pass over all four so that shared subexpressions stay shared).
fn factored(g: &mut Graph, model: &SymbolicModel) -> SymbolicModel {
    let mut roots: Vec<Id> = model.j.data().to_vec();
    roots.extend_from_slice(model.k.data());
    roots.push(model.t0);
    roots.extend_from_slice(model.f.data());
    roots.extend(model.energy);
    let new = factor_sums(g, &roots);
    let mut out = model.clone();
    let (mj, mk) = (model.j.data().len(), model.k.data().len());
    out.j = Matrix::from_vec(model.j.rows(), model.j.cols(), new[..mj].to_vec());
    out.k = Matrix::from_vec(model.k.rows(), model.k.cols(), new[mj..mj + mk].to_vec());
    out.t0 = new[mj + mk];
    let mf = model.f.data().len();
    out.f = Matrix::from_vec(
        model.f.rows(),
        model.f.cols(),
        new[mj + mk + 1..][..mf].to_vec(),
    );
    out.energy = model.energy.map(|_| new[mj + mk + 1 + mf]);
    out
}

/// J of the solves: with T as the model wrote it, J = ∂π/∂q̇ (π is linear in q̇), which shares
/// π's structure (B'ᵀ(J'B')… instead of the Hessian's symmetrized sums; −7 and −18 flops for the
/// spacecraft and the wheels), common factors pulled out as for J; otherwise the model's J.
fn solve_matrix(g: &mut Graph, model: &SymbolicModel, pi: &Matrix) -> Matrix {
    if model.energy.is_none() {
        return model.j.clone();
    }
    let m = model.q.len();
    let mut ids = Vec::with_capacity(m * (m + 1) / 2);
    for r in 0..m {
        for (c, &qdc) in model.qdot.iter().enumerate().take(r + 1) {
            let e = model.j.get(r, c);
            ids.push(if g.is_zero(e) {
                e
            } else {
                g.diff(pi.at(r), qdc)
            });
        }
    }
    let mut ids = factor_sums(g, &ids).into_iter();
    let mut j = model.j.clone();
    for r in 0..m {
        for c in 0..=r {
            let e = ids.next().expect("one entry per lower-triangle position");
            j.set(r, c, e);
            j.set(c, r, e);
        }
    }
    j
}

/// The kinematic quantities of the derivation: Q = skew(q), Ω = skew(ω), A(q) (Eq. 10), q̇ in
/// (q, ω) two ways and ω in (q, q̇).
struct Kinematics {
    qv: Matrix,
    qdv: Matrix,
    wv: Matrix,
    qm: Matrix,
    om: Matrix,
    a: Matrix,
    at: Matrix,
    /// Eq. (9) through A (the Table 2 route's q̇).
    qdot_a: Matrix,
    /// Eq. (8) in matrix form (the fast route's q̇).
    qdot_of_w: Matrix,
    /// Eq. (7).
    w_of_qdot: Matrix,
}

impl Kinematics {
    fn new(g: &mut Graph, n: usize, q: &[Id], qd: &[Id], w: &[Id]) -> Kinematics {
        let qv = Matrix::column(q.to_vec());
        let qdv = Matrix::column(qd.to_vec());
        let wv = Matrix::column(w.to_vec());
        // Q = skew(q), A(q) by Eq. (10).
        let qm = kinematics::skew(g, n, &qv);
        let eye = Matrix::identity(g, n);
        let ipq = eye.add(g, &qm);
        let imq = eye.sub(g, &qm);
        let a = kinematics::a_matrix(g, n, &qv);
        let at = a.transpose();
        // Eq. (9) through A (Table 2 route).
        let qdot_a = a.mul_vec(g, &wv);
        // Eq. (8) in matrix form, q̇ = vec(½ (I+Q) Ω (I−Q)), cheaper than A·ω (fast route).
        let om = kinematics::skew(g, n, &wv);
        let left = ipq.matmul(g, &om);
        let qdot_of_w = vec_of_skew(g, n, |g, i, k| {
            let x = product_entry(g, &left, &imq, i, k);
            g.scale(0.5, x)
        });
        let w_of_qdot = a_inverse(g, n, &qv, &qm, &qdv);
        Kinematics {
            qv,
            qdv,
            wv,
            qm,
            om,
            a,
            at,
            qdot_a,
            qdot_of_w,
            w_of_qdot,
        }
    }
}

/// The Lagrange side, in (q, q̇): T, h of J q̈ = h, the matrix of the solves, its elimination
/// order and the solve.
struct LagrangeSide {
    energy: Id,
    h_lag: Matrix,
    j_solve: Matrix,
    order: Vec<usize>,
    lagrange: Ldlt,
}

/// The Lagrange equations J q̈ = f + ∂T/∂q − J̇q̇ − K̇ (module docs). With T as the model wrote
/// it, ∂T/∂q and π = ∂T/∂q̇ come from one reverse sweep over T; otherwise T and π are assembled
/// from J, K and T0.
fn lagrange_side(g: &mut Graph, model: &SymbolicModel, qdv: &Matrix) -> LagrangeSide {
    let (q, qd) = (&model.q, &model.qdot);
    let m = q.len();
    let (energy, dt_dq, pi) = if let Some(t) = model.energy {
        let mut vars = q.clone();
        vars.extend_from_slice(qd);
        let grad = g.reverse_gradient(t, &vars);
        (
            t,
            Matrix::column(grad[..m].to_vec()),
            Matrix::column(grad[m..].to_vec()),
        )
    } else {
        let jqd = model.j.mul_vec(g, qdv);
        let pi = jqd.add(g, &model.k);
        let quad = qdv.dot(g, &jqd);
        let lin = qdv.dot(g, &model.k);
        let half_quad = g.scale(0.5, quad);
        let energy = g.sum(&[half_quad, lin, model.t0]);
        let dt_dq = Matrix::column(g.reverse_gradient(energy, q));
        (energy, dt_dq, pi)
    };
    let pi_rate = Matrix::column(g.directional(pi.data(), q, qdv.data()));
    // Common factors out of each term of h before they are combined (see the module docs).
    let dt_dq = Matrix::column(factor_sums(g, dt_dq.data()));
    let pi_rate = Matrix::column(factor_sums(g, pi_rate.data()));
    let h_lag = model.f.add(g, &dt_dq).sub(g, &pi_rate);
    // Common factors out of h as well (see the module docs).
    let h_lag = Matrix::column(factor_sums(g, h_lag.data()));
    let j_solve = solve_matrix(g, model, &pi);
    // J's own sparsity decides the elimination order (minimum degree); pivots in that order.
    let order = elimination_order(g, &j_solve);
    let lagrange = ldlt_solve_in_order(g, &j_solve, &h_lag, &order);
    LagrangeSide {
        energy,
        h_lag,
        j_solve,
        order,
        lagrange,
    }
}

/// The fast route: J q̈ = h(q, Aω), ω̇ = A⁻¹(q̈ − Ȧω) = A⁻¹q̈ + vec(ΩQΩ) (module docs). Returns
/// h(q, Aω), the solve for q̈, ω̇ and vec(ΩQΩ).
fn fast_route(
    g: &mut Graph,
    n: usize,
    qd: &[Id],
    kin: &Kinematics,
    lag: &LagrangeSide,
) -> (Matrix, Ldlt, Matrix, Matrix) {
    // q̇ → Aω.
    let sigma: HashMap<Id, Id> = qd
        .iter()
        .copied()
        .zip(kin.qdot_of_w.data().iter().copied())
        .collect();
    let h_fast = Matrix::column(g.substitute_many(lag.h_lag.data(), &sigma));
    let fast = ldlt_solve_in_order(g, &lag.j_solve, &h_fast, &lag.order);
    let wdot_acc = a_inverse(g, n, &kin.qv, &kin.qm, &fast.solution);
    let oq = kin.om.matmul(g, &kin.qm);
    let oqo = vec_of_skew(g, n, |g, i, k| product_entry(g, &oq, &kin.om, i, k));
    let fast_wdot = wdot_acc.add(g, &oqo);
    (h_fast, fast, fast_wdot, oqo)
}

/// Eq. (23): ∂T1/∂q_r at fixed ω, one partial derivative of A, J, K and T0 per coordinate
/// (`pi_c` = JAω + K).
fn dt1_dq(g: &mut Graph, model: &SymbolicModel, kin: &Kinematics, pi_c: &Matrix) -> Matrix {
    let mut dt1 = Vec::with_capacity(model.q.len());
    for &qr in &model.q {
        let da = kin.a.diff(g, qr);
        let dj = model.j.diff(g, qr);
        let dk = model.k.diff(g, qr);
        let daw = da.mul_vec(g, &kin.wv);
        let t_a = daw.dot(g, pi_c); // (∂A/∂q_r ω)ᵀ (JAω + K)
        let djq = dj.mul_vec(g, &kin.qdot_a);
        let t_j = kin.qdot_a.dot(g, &djq);
        let t_j = g.scale(0.5, t_j); // ½ ωᵀAᵀ ∂J/∂q_r Aω
        let t_k = kin.qdot_a.dot(g, &dk); // ωᵀAᵀ ∂K/∂q_r
        let t_0 = g.diff(model.t0, qr);
        dt1.push(g.sum(&[t_a, t_j, t_k, t_0]));
    }
    Matrix::column(dt1)
}

/// Table 2, in (q, ω): T1, p, g, the gyroscopic term and the solve of (AᵀJA) ω̇ = g − gyro −
/// (ṗ − AᵀJAω̇).
struct Table2 {
    energy_cayley: Id,
    momentum: Matrix,
    force: Matrix,
    gyroscopic: Matrix,
    table2: Ldlt,
}

/// The faithful Table 2 assembly (Eqs. 12, 22–31).
fn table2_route(g: &mut Graph, model: &SymbolicModel, kin: &Kinematics, energy: Id) -> Table2 {
    let (q, n, at, wv) = (&model.q, model.n, &kin.at, &kin.wv);
    let sigma_a: HashMap<Id, Id> = model
        .qdot
        .iter()
        .copied()
        .zip(kin.qdot_a.data().iter().copied())
        .collect();
    let energy_cayley = g.substitute(energy, &sigma_a);
    let ja = model.j.matmul(g, &kin.a);
    let jaw = ja.mul_vec(g, wv);
    // JAω + K, and p by Eq. (24).
    let pi_c = jaw.add(g, &model.k);
    let momentum = at.mul_vec(g, &pi_c);
    let dt1 = dt1_dq(g, model, kin, &pi_c);
    let f_c = Matrix::column(g.substitute_many(model.f.data(), &sigma_a));
    let fd = f_c.add(g, &dt1);
    // Eq. (12).
    let force = at.mul_vec(g, &fd);
    // Gyroscopic term of Table 2, ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r.
    let gyroscopic = kinematics::gyroscopic(g, n, wv, &momentum);
    // Eqs. (25), (26), (28), (31): ṗ = AᵀJA ω̇ + Ȧᵀ(JAω + K) + Aᵀ(J̇Aω + JȦω + K̇).
    let adot = time_derivative(g, &kin.a, q, &kin.qdot_a); // Eq. (26)
    let jdot = time_derivative(g, &model.j, q, &kin.qdot_a); // Eq. (28)
    let kdot = time_derivative(g, &model.k, q, &kin.qdot_a); // Eq. (31)
    let adot_w = adot.mul_vec(g, wv);
    let b1 = adot.transpose().mul_vec(g, &pi_c);
    let jd_qd = jdot.mul_vec(g, &kin.qdot_a);
    let j_adw = model.j.mul_vec(g, &adot_w);
    let inner = jd_qd.add(g, &j_adw).add(g, &kdot);
    let b2 = at.mul_vec(g, &inner);
    let pdot_rest = b1.add(g, &b2);
    let h2 = at.matmul(g, &ja); // AᵀJA
    let rhs2 = force.sub(g, &gyroscopic).sub(g, &pdot_rest);
    let table2 = ldlt_solve(g, &h2, &rhs2);
    Table2 {
        energy_cayley,
        momentum,
        force,
        gyroscopic,
        table2,
    }
}

impl Equations {
    /// The substitution q̇ → A(q)ω: the Lagrange route's expressions in (q, q̇) at the Cayley
    /// state.
    pub(crate) fn qd_at_aw(&self) -> HashMap<Id, Id> {
        self.qd
            .iter()
            .copied()
            .zip(self.qdot_of_w.data().iter().copied())
            .collect()
    }

    /// Derives all equations of `model` (already validated by the caller).
    pub(crate) fn derive(model: &SymbolicModel) -> Equations {
        let mut g = model.graph.clone();
        // The model's J, K, T0 and f with common factors pulled out of their sums.
        let model = &factored(&mut g, model);
        let m = model.q.len();
        let w: Vec<Id> = (0..m)
            .map(|i| g.sym(SymbolKind::QuasiVelocity, OMEGA, i as u32))
            .collect();
        let kin = Kinematics::new(&mut g, model.n, &model.q, &model.qdot, &w);
        let lag = lagrange_side(&mut g, model, &kin.qdv);
        let (h_fast, fast, fast_wdot, oqo) = fast_route(&mut g, model.n, &model.qdot, &kin, &lag);
        let t2 = table2_route(&mut g, model, &kin, lag.energy);
        Equations {
            g,
            qd: model.qdot.clone(),
            qdot_of_w: kin.qdot_of_w,
            qdot_table2: kin.qdot_a,
            w_of_qdot: kin.w_of_qdot,
            energy: lag.energy,
            energy_cayley: t2.energy_cayley,
            momentum: t2.momentum,
            force: t2.force,
            gyroscopic: t2.gyroscopic,
            lagrange: lag.lagrange,
            table2: t2.table2,
            fast_pivots: fast.pivots,
            fast_wdot,
            j_solve: lag.j_solve,
            order: lag.order,
            h_lag: lag.h_lag,
            h_fast,
            fast_qdd: fast.solution,
            fast_oqo: oqo,
        }
    }
}
