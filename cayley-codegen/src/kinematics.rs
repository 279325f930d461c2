//! The Cayley kinematics for a fixed dimension N (2 ≤ N ≤ 10), expanded symbolically.
//!
//! Everything here follows CONVENTIONS.md with **0-based** indices: component `q[j]` is the paper's
//! q_(j+1), and [`chi`]`(n, i, k)` returns the paper's χ^(j+1)_(i+1)(k+1) as `(j, ±1)`. χ is folded
//! into the generated indexing: no χ table exists at run time, `skew`/`vec` are plain element moves
//! with signs.
//!
//! | item | equation | route |
//! |---|---|---|
//! | `skew`, `vec` | Eq. (1)–(2), Table 1 | U_ik = χ^j_ik u_j, u_j = ½ χ^j_ik U_ik |
//! | `cayley` | Eq. (4) | X = (I + Q)⁻¹ by unrolled Gauss–Jordan, C = 2X − I |
//! | `cayley_inverse` | Eq. (5) | Y = (I + C)⁻¹ by unrolled Gauss–Jordan, q = vec(2Y − I) |
//! | `a_matrix` | Eq. (10) | the literal χ contraction, quadratic in q |
//! | `da_dq` | ∂(10)/∂q_r | symbolic derivative of A (linear in q) |
//! | `qdot_from_omega` | Eq. (8)–(9) | q̇ = vec(½ (I + Q) Ω (I − Q)) = A(q) ω, upper triangle only |
//! | `omega_from_qdot` | Eq. (7) | ω = vec(2 X Q̇ Xᵀ) with X = (I + Q)⁻¹ (since (I − Q)⁻¹ = Xᵀ), upper triangle only |
//! | `gyroscopic` | Table 2 | ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r (= −vec([P, Ω])) |
//! | `HAMEL` | Eq. (11) | γ^m_vr as a constant table `[m][v][r]` |
//!
//! # Numerics of the solves
//! Gauss–Jordan elimination runs without pivoting (straight-line code cannot choose pivots at run
//! time). It never breaks down here: I + Q and I + C (for C a Cayley rotation, the symmetric part of
//! I + C is 2XXᵀ) have positive definite symmetric parts, so all leading principal minors are
//! positive. Its element growth is ~|q| though, so for N ≥ 4 one step of iterative refinement
//! X ← X + X(I − (I + Q)X) follows, which makes X as accurate as a pivoted LU (tested at |q| = 10³
//! against a refined double-double oracle). For N = 2 and N = 3 the closed forms are used instead (for N = 3 the Rodrigues matrix
//! C = ((1 − q·q) I + 2qqᵀ − 2[q×]) / (1 + q·q) and X = (I − [q×] + qqᵀ) / (1 + q·q)), which are
//! accurate to a few ulps for any |q|.

use crate::emit::{Access, FunctionSpec, OutputBlock, Param, ParamType};
use crate::expr::{Graph, Id, Symbol, SymbolKind};
use crate::linalg::Matrix;
use crate::program::Program;

/// Smallest supported dimension.
pub const MIN_N: usize = 2;
/// Largest supported dimension.
pub const MAX_N: usize = 10;

/// M = N(N−1)/2.
pub fn dof(n: usize) -> usize {
    n * n.saturating_sub(1) / 2
}

/// χ^j_ik (0-based): `Some((j, ±1))` for `i ≠ k` (both < n), `None` on the diagonal or out of range.
pub fn chi(n: usize, i: usize, k: usize) -> Option<(usize, f64)> {
    if i == k || i >= n || k >= n {
        return None;
    }
    // Eq. (3) with 1-based x = max + 1, y = min + 1, written over integers.
    let (x, y) = ((i.max(k) + 1) as i64, (i.min(k) + 1) as i64);
    let nn = n as i64;
    let z = (y * y + y + nn * nn + nn) / 2 - nn * y - x + 1;
    let parity = if (i + k).is_multiple_of(2) { 1.0 } else { -1.0 };
    let sgn = if k > i { 1.0 } else { -1.0 };
    Some(((z - 1) as usize, parity * sgn))
}

/// The pair `(i, k)`, `i < k`, of component `j` and the value χ^j_ik.
pub fn chi_pair(n: usize, j: usize) -> Option<(usize, usize, f64)> {
    for i in 0..n {
        for k in i + 1..n {
            if let Some((jj, s)) = chi(n, i, k) {
                if jj == j {
                    return Some((i, k, s));
                }
            }
        }
    }
    None
}

/// All nonzero χ^j_ik as `(j, i, k, value)`, both orders of `(i, k)`, ordered by `i`, then `k`.
pub fn chi_nonzeros(n: usize) -> Vec<(usize, usize, usize, f64)> {
    let mut v = Vec::with_capacity(2 * dof(n));
    for i in 0..n {
        for k in 0..n {
            if let Some((j, s)) = chi(n, i, k) {
                v.push((j, i, k, s));
            }
        }
    }
    v
}

/// Eq. (1): the N×N skew matrix of a generating vector of length M.
pub fn skew(g: &mut Graph, n: usize, u: &Matrix) -> Matrix {
    assert_eq!(u.data().len(), dof(n), "kinematics::skew: length M");
    let z = g.zero();
    let mut out = Matrix::from_vec(n, n, vec![z; n * n]);
    for (j, i, k, s) in chi_nonzeros(n) {
        let v = g.scale(s, u.at(j));
        out.set(i, k, v);
    }
    out
}

/// Table 1: the generating vector u_j = ½ χ^j_ik U_ik of an N×N matrix (of its skew part).
pub fn vec(g: &mut Graph, n: usize, u: &Matrix) -> Matrix {
    let m = dof(n);
    let mut terms: Vec<Vec<(Id, f64)>> = vec![Vec::new(); m];
    for (j, i, k, s) in chi_nonzeros(n) {
        terms[j].push((u.get(i, k), 0.5 * s));
    }
    Matrix::column(
        terms
            .into_iter()
            .map(|t| g.linear_combination(0.0, &t))
            .collect(),
    )
}

/// The generating vector of a matrix known to be skew-symmetric, read from its upper triangle
/// only: u_j = χ^j_ik U_ik for the pair i < k of j (the lower triangle is never computed).
pub fn vec_of_skew(g: &mut Graph, n: usize, u: &Matrix) -> Matrix {
    Matrix::column(
        (0..dof(n))
            .map(|j| {
                let (i, k, s) = chi_pair(n, j).expect("component index below M");
                g.scale(s, u.get(i, k))
            })
            .collect(),
    )
}

/// X = (I + Q)⁻¹ for Q = skew(q) (closed form for N ≤ 3, unrolled Gauss–Jordan otherwise).
pub fn inv_i_plus_q(g: &mut Graph, n: usize, q: &Matrix) -> Matrix {
    let qm = skew(g, n, q);
    match n {
        2 => {
            // [[1, −q], [q, 1]]⁻¹ = [[1, q], [−q, 1]] / (1 + q²)
            let q2 = g.powi(q.at(0), 2);
            let d = g.linear_combination(1.0, &[(q2, 1.0)]);
            let r = g.recip(d);
            let nq = g.neg(q.at(0));
            let e = [r, g.mul(q.at(0), r), g.mul(nq, r), r];
            Matrix::from_vec(2, 2, e.to_vec())
        }
        3 => {
            // (I − [q×] + qqᵀ) / (1 + q·q)
            let qq = q.dot(g, q);
            let d = g.linear_combination(1.0, &[(qq, 1.0)]);
            let r = g.recip(d);
            let i = Matrix::identity(g, 3);
            let qqt = q.outer(g, q);
            let num = i.sub(g, &qm).add(g, &qqt);
            num.scale(g, r)
        }
        _ => {
            let i = Matrix::identity(g, n);
            let a = i.add(g, &qm);
            let x0 = a.inverse(g);
            // One step of iterative refinement, X = X₀ + X₀(I − (I + Q)X₀): elimination without
            // pivoting has element growth ~|q|, the refined inverse is as accurate as a pivoted LU.
            let ax = a.matmul(g, &x0);
            let r = i.sub(g, &ax);
            let corr = x0.matmul(g, &r);
            x0.add(g, &corr)
        }
    }
}

/// Eq. (4): C = (I − Q)(I + Q)⁻¹ = 2(I + Q)⁻¹ − I.
pub fn cayley(g: &mut Graph, n: usize, q: &Matrix) -> Matrix {
    if n == 3 {
        // Rodrigues: ((1 − q·q) I + 2qqᵀ − 2[q×]) / (1 + q·q).
        let qm = skew(g, n, q);
        let qq = q.dot(g, q);
        let d = g.linear_combination(1.0, &[(qq, 1.0)]);
        let r = g.recip(d);
        let diag = g.linear_combination(1.0, &[(qq, -1.0)]);
        let i = Matrix::identity(g, 3).scale(g, diag);
        let qqt2 = q.outer(g, q).scale_num(g, 2.0);
        let qm2 = qm.scale_num(g, 2.0);
        let num = i.add(g, &qqt2).sub(g, &qm2);
        return num.scale(g, r);
    }
    let x = inv_i_plus_q(g, n, q);
    Matrix::from_fn(n, n, |i, j| {
        let c = if i == j { -1.0 } else { 0.0 };
        g.linear_combination(c, &[(x.get(i, j), 2.0)])
    })
}

/// Eq. (5): q = vec((I + C)⁻¹(I − C)) = vec(2(I + C)⁻¹) for an N×N matrix of expressions `c`.
pub fn cayley_inverse(g: &mut Graph, n: usize, c: &Matrix) -> Matrix {
    let i = Matrix::identity(g, n);
    let y = i.add(g, c).inverse(g);
    let two_y = y.scale_num(g, 2.0);
    vec(g, n, &two_y)
}

/// Eq. (10): A_im = ½ (δ_im − χ^i_vp χ^m_vl Q_lp − ½ χ^i_vp χ^m_kl Q_vk Q_lp), χ expanded.
pub fn a_matrix(g: &mut Graph, n: usize, q: &Matrix) -> Matrix {
    let m = dof(n);
    let qm = skew(g, n, q);
    let nz = chi_nonzeros(n);
    let mut terms: Vec<Vec<(Id, f64)>> = vec![Vec::new(); m * m];
    for &(i, v, p, s1) in &nz {
        for &(mm, a, b, s2) in &nz {
            let s = 0.5 * s1 * s2;
            // − ½ χ^i_vp χ^m_vl Q_lp
            if a == v {
                terms[i * m + mm].push((qm.get(b, p), -s));
            }
            // − ¼ χ^i_vp χ^m_kl Q_vk Q_lp
            let prod = g.mul(qm.get(v, a), qm.get(b, p));
            terms[i * m + mm].push((prod, -0.5 * s));
        }
    }
    Matrix::from_fn(m, m, |i, j| {
        let c = if i == j { 0.5 } else { 0.0 };
        g.linear_combination(c, &terms[i * m + j])
    })
}

/// ∂A/∂q_r for r = 0..M (linear in q).
pub fn da_dq(g: &mut Graph, a: &Matrix, q: &Matrix) -> Vec<Matrix> {
    q.data().iter().map(|&qr| a.diff(g, qr)).collect()
}

/// Eqs. (8)–(9): q̇ = A(q) ω = vec(½ (I + Q) Ω (I − Q)).
pub fn qdot_from_omega(g: &mut Graph, n: usize, q: &Matrix, omega: &Matrix) -> Matrix {
    let qm = skew(g, n, q);
    let om = skew(g, n, omega);
    let i = Matrix::identity(g, n);
    let ip = i.add(g, &qm);
    let im = i.sub(g, &qm);
    let left = ip.matmul(g, &om);
    let prod = left.matmul(g, &im).scale_num(g, 0.5);
    // ½(I + Q)Ω(I − Q) is skew-symmetric: only its upper triangle is computed.
    vec_of_skew(g, n, &prod)
}

/// Eq. (7): ω = vec(2 (I + Q)⁻¹ Q̇ (I − Q)⁻¹) = vec(2 X Q̇ Xᵀ).
pub fn omega_from_qdot(g: &mut Graph, n: usize, q: &Matrix, qdot: &Matrix) -> Matrix {
    let x = inv_i_plus_q(g, n, q);
    let qd = skew(g, n, qdot);
    let xt = x.transpose();
    let w = x.matmul(g, &qd).matmul(g, &xt).scale_num(g, 2.0);
    // 2XQ̇Xᵀ is skew-symmetric: only its upper triangle is computed.
    vec_of_skew(g, n, &w)
}

/// Table 2: the gyroscopic term ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r, Ω = skew(ω).
pub fn gyroscopic(g: &mut Graph, n: usize, omega: &Matrix, p: &Matrix) -> Matrix {
    let m = dof(n);
    let om = skew(g, n, omega);
    let mut terms: Vec<Vec<(Id, f64)>> = vec![Vec::new(); m];
    for (r, i, j, s) in chi_nonzeros(n) {
        for c in 0..n {
            if let Some((k, a)) = chi(n, i, c) {
                let t = g.mul(om.get(c, j), p.at(r));
                terms[k].push((t, 0.5 * s * a));
            }
            if let Some((k, b)) = chi(n, c, j) {
                let t = g.mul(om.get(i, c), p.at(r));
                terms[k].push((t, -0.5 * s * b));
            }
        }
    }
    Matrix::column(
        terms
            .into_iter()
            .map(|t| g.linear_combination(0.0, &t))
            .collect(),
    )
}

/// Eq. (11): γ^m_vr = ½ χ^m_ik (χ^v_ic χ^r_ck − χ^v_ck χ^r_ic), as `data[(m·M + v)·M + r]`.
pub fn hamel(n: usize) -> Vec<f64> {
    let mm = dof(n);
    let mut data = vec![0.0; mm * mm * mm];
    for (m, i, k, s) in chi_nonzeros(n) {
        for c in 0..n {
            if let (Some((v, a)), Some((r, b))) = (chi(n, i, c), chi(n, c, k)) {
                data[(m * mm + v) * mm + r] += 0.5 * s * a * b;
            }
            if let (Some((v, a)), Some((r, b))) = (chi(n, c, k), chi(n, i, c)) {
                data[(m * mm + v) * mm + r] -= 0.5 * s * a * b;
            }
        }
    }
    data
}

/// The functions the kinematics generator can emit.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Item {
    /// `skew(u: &[f64; M]) -> [[f64; N]; N]`.
    Skew,
    /// `vec(u: &[[f64; N]; N]) -> [f64; M]`.
    Vec,
    /// `cayley(q: &[f64; M]) -> [[f64; N]; N]`.
    Cayley,
    /// `cayley_inverse(c: &[[f64; N]; N]) -> [f64; M]`.
    CayleyInverse,
    /// `a_matrix(q: &[f64; M]) -> [[f64; M]; M]`.
    AMatrix,
    /// `da_dq(q: &[f64; M]) -> [[[f64; M]; M]; M]`, indexed `[r][i][m]` = ∂A_im/∂q_r.
    DaDq,
    /// `qdot_from_omega(q: &[f64; M], omega: &[f64; M]) -> [f64; M]`.
    QdotFromOmega,
    /// `omega_from_qdot(q: &[f64; M], qdot: &[f64; M]) -> [f64; M]`.
    OmegaFromQdot,
    /// `gyroscopic(omega: &[f64; M], p: &[f64; M]) -> [f64; M]`.
    Gyroscopic,
    /// `pub const HAMEL: [[[f64; M]; M]; M]`, indexed `[m][v][r]` = γ^m_vr.
    Hamel,
}

impl Item {
    /// Every item, in emission order.
    pub const ALL: [Item; 10] = [
        Item::Skew,
        Item::Vec,
        Item::Cayley,
        Item::CayleyInverse,
        Item::AMatrix,
        Item::DaDq,
        Item::QdotFromOmega,
        Item::OmegaFromQdot,
        Item::Gyroscopic,
        Item::Hamel,
    ];

    /// The generated function (or constant) name.
    pub fn name(self) -> &'static str {
        match self {
            Item::Skew => "skew",
            Item::Vec => "vec",
            Item::Cayley => "cayley",
            Item::CayleyInverse => "cayley_inverse",
            Item::AMatrix => "a_matrix",
            Item::DaDq => "da_dq",
            Item::QdotFromOmega => "qdot_from_omega",
            Item::OmegaFromQdot => "omega_from_qdot",
            Item::Gyroscopic => "gyroscopic",
            Item::Hamel => "HAMEL",
        }
    }
}

/// One generated function: its program and its signature.
#[derive(Clone, Debug)]
pub struct GeneratedFunction {
    /// What it implements.
    pub item: Item,
    /// The straight-line program.
    pub program: Program,
    /// Name, parameters, outputs.
    pub spec: FunctionSpec,
}

/// Errors of the kinematics generator.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KinematicsError {
    /// N outside 2..=10.
    #[error("kinematics dimension N = {0} is outside {MIN_N}..={MAX_N}")]
    UnsupportedN(usize),
}

fn vector_inputs(name: &str, kind: SymbolKind, m: usize) -> Vec<(Symbol, Access)> {
    (0..m)
        .map(|j| {
            (
                Symbol::new(kind, name, j as u32),
                Access::Index {
                    base: name.to_string(),
                    index: j,
                },
            )
        })
        .collect()
}

fn matrix_inputs(name: &str, kind: SymbolKind, n: usize) -> Vec<(Symbol, Access)> {
    (0..n * n)
        .map(|e| {
            (
                Symbol::new(kind, name, e as u32),
                Access::Index2 {
                    base: name.to_string(),
                    row: e / n,
                    col: e % n,
                },
            )
        })
        .collect()
}

fn vector_targets(m: usize) -> Vec<Access> {
    (0..m)
        .map(|j| Access::Index {
            base: FunctionSpec::RETURN.to_string(),
            index: j,
        })
        .collect()
}

fn matrix_targets(r: usize, c: usize) -> Vec<Access> {
    (0..r * c)
        .map(|e| Access::Index2 {
            base: FunctionSpec::RETURN.to_string(),
            row: e / c,
            col: e % c,
        })
        .collect()
}

/// Outputs, parameters, input accesses, return type, equation tag, output targets, doc line.
type Parts = (
    Vec<Id>,
    Vec<Param>,
    Vec<(Symbol, Access)>,
    ParamType,
    &'static str,
    Vec<Access>,
    String,
);

/// The parts of the items that take generating vectors, matrices or q alone (Eqs. 1, 4, 5,
/// 10, Table 1).
fn static_parts(g: &mut Graph, n: usize, q: &Matrix, item: Item) -> Option<Parts> {
    let m = dof(n);
    let vec_m = ParamType::Array(m);
    let mat_n = ParamType::Matrix(n, n);
    Some(match item {
        Item::Skew => {
            let u = Matrix::symbols(g, SymbolKind::Aux, "u", m);
            let s = skew(g, n, &u);
            (
                s.data().to_vec(),
                vec![Param::input("u", vec_m.clone())],
                vector_inputs("u", SymbolKind::Aux, m),
                mat_n.clone(),
                "Eq. (1): U_ik = chi^j_ik u_j",
                matrix_targets(n, n),
                format!("Eq. (1): the {n}x{n} skew-symmetric matrix of a generating vector."),
            )
        }
        Item::Vec => {
            let u = Matrix::symbol_matrix(g, SymbolKind::Aux, "u", n, n);
            let v = vec(g, n, &u);
            (
                v.data().to_vec(),
                vec![Param::input("u", mat_n.clone())],
                matrix_inputs("u", SymbolKind::Aux, n),
                vec_m.clone(),
                "Table 1: u_j = 1/2 chi^j_ik U_ik",
                vector_targets(m),
                "Table 1: the generating vector of (the skew part of) a matrix.".to_string(),
            )
        }
        Item::Cayley => {
            let c = cayley(g, n, q);
            (
                c.data().to_vec(),
                vec![Param::input("q", vec_m.clone())],
                vector_inputs("q", SymbolKind::Coord, m),
                mat_n.clone(),
                "Eq. (4): C = (I - Q)(I + Q)^-1",
                matrix_targets(n, n),
                "Eq. (4): the Cayley transform C(q), a rotation matrix.".to_string(),
            )
        }
        Item::CayleyInverse => {
            let c = Matrix::symbol_matrix(g, SymbolKind::Aux, "c", n, n);
            let v = cayley_inverse(g, n, &c);
            (
                v.data().to_vec(),
                vec![Param::input("c", mat_n.clone())],
                matrix_inputs("c", SymbolKind::Aux, n),
                vec_m.clone(),
                "Eq. (5): Q = (I + C)^-1 (I - C), q = vec(Q)",
                vector_targets(m),
                "Eq. (5): the extended Rodrigues parameters of a rotation matrix (singular for principal rotations of ±π).".to_string(),
            )
        }
        Item::AMatrix => {
            let a = a_matrix(g, n, q);
            (
                a.data().to_vec(),
                vec![Param::input("q", vec_m.clone())],
                vector_inputs("q", SymbolKind::Coord, m),
                ParamType::Matrix(m, m),
                "Eq. (10): A_im = 1/2 (delta_im - chi^i_vp chi^m_vl Q_lp - 1/2 chi^i_vp chi^m_kl Q_vk Q_lp)",
                matrix_targets(m, m),
                "Eq. (10): the matrix A(q) of qdot = A(q) omega.".to_string(),
            )
        }
        Item::DaDq => {
            let a = a_matrix(g, n, q);
            let d = da_dq(g, &a, q);
            let outs: Vec<Id> = d.iter().flat_map(|x| x.data().to_vec()).collect();
            let targets = (0..m * m * m)
                .map(|e| Access::Index3 {
                    base: FunctionSpec::RETURN.to_string(),
                    a: e / (m * m),
                    b: (e / m) % m,
                    c: e % m,
                })
                .collect();
            (
                outs,
                vec![Param::input("q", vec_m.clone())],
                vector_inputs("q", SymbolKind::Coord, m),
                ParamType::Tensor3(m, m, m),
                "d Eq. (10) / dq_r: out[r][i][m] = dA_im/dq_r",
                targets,
                "The derivatives dA/dq_r of Eq. (10): `out[r][i][m]` = dA_im/dq_r.".to_string(),
            )
        }
        _ => return None,
    })
}

/// The parts of the items that take velocities (Eqs. 7–9, the gyroscopic term of Table 2).
fn velocity_parts(g: &mut Graph, n: usize, q: &Matrix, item: Item) -> Option<Parts> {
    let m = dof(n);
    let vec_m = ParamType::Array(m);
    Some(match item {
        Item::QdotFromOmega => {
            let w = Matrix::symbols(g, SymbolKind::QuasiVelocity, "omega", m);
            let v = qdot_from_omega(g, n, q, &w);
            let mut inputs = vector_inputs("q", SymbolKind::Coord, m);
            inputs.extend(vector_inputs("omega", SymbolKind::QuasiVelocity, m));
            (
                v.data().to_vec(),
                vec![
                    Param::input("q", vec_m.clone()),
                    Param::input("omega", vec_m.clone()),
                ],
                inputs,
                vec_m.clone(),
                "Eqs. (8)-(9): qdot = A(q) omega = vec(1/2 (I + Q) Omega (I - Q))",
                vector_targets(m),
                "Eqs. (8)-(9): the kinematics qdot = A(q) omega.".to_string(),
            )
        }
        Item::OmegaFromQdot => {
            let qd = Matrix::symbols(g, SymbolKind::Velocity, "qdot", m);
            let v = omega_from_qdot(g, n, q, &qd);
            let mut inputs = vector_inputs("q", SymbolKind::Coord, m);
            inputs.extend(vector_inputs("qdot", SymbolKind::Velocity, m));
            (
                v.data().to_vec(),
                vec![
                    Param::input("q", vec_m.clone()),
                    Param::input("qdot", vec_m.clone()),
                ],
                inputs,
                vec_m.clone(),
                "Eq. (7): Omega = 2 (I + Q)^-1 Qdot (I - Q)^-1, omega = vec(Omega)",
                vector_targets(m),
                "Eq. (7): the quasi velocities omega(q, qdot), the inverse of A(q).".to_string(),
            )
        }
        Item::Gyroscopic => {
            let w = Matrix::symbols(g, SymbolKind::QuasiVelocity, "omega", m);
            let p = Matrix::symbols(g, SymbolKind::Aux, "p", m);
            let v = gyroscopic(g, n, &w, &p);
            let mut inputs = vector_inputs("omega", SymbolKind::QuasiVelocity, m);
            inputs.extend(vector_inputs("p", SymbolKind::Aux, m));
            (
                v.data().to_vec(),
                vec![
                    Param::input("omega", vec_m.clone()),
                    Param::input("p", vec_m.clone()),
                ],
                inputs,
                vec_m.clone(),
                "Table 2: 1/2 chi^r_ij (chi^k_ic Omega_cj - chi^k_cj Omega_ic) p_r = -vec([P, Omega])",
                vector_targets(m),
                "Table 2: the gyroscopic term of the momentum equation as a function of (omega, p).".to_string(),
            )
        }
        _ => return None,
    })
}

/// Builds the symbolic functions for dimension `n` (the [`Item::Hamel`] constant has no program and
/// is skipped here; see [`hamel`]).
pub fn functions(n: usize, items: &[Item]) -> Result<Vec<GeneratedFunction>, KinematicsError> {
    if !(MIN_N..=MAX_N).contains(&n) {
        return Err(KinematicsError::UnsupportedN(n));
    }
    let m = dof(n);
    let mut out = Vec::new();
    for &item in items {
        let mut g = Graph::new();
        let q = Matrix::symbols(&mut g, SymbolKind::Coord, "q", m);
        let Some((outputs, params, inputs, ret, tag, targets, doc)) =
            static_parts(&mut g, n, &q, item).or_else(|| velocity_parts(&mut g, n, &q, item))
        else {
            // `Item::Hamel`: a constant, no program.
            continue;
        };
        let program = Program::build(&g, &outputs);
        let spec = FunctionSpec {
            name: item.name().to_string(),
            doc: vec![doc, format!("Generated for N = {n} (M = {m}).")],
            params,
            ret: Some(ret),
            blocks: vec![OutputBlock {
                equation: tag.to_string(),
                targets,
            }],
            inputs,
        };
        out.push(GeneratedFunction {
            item,
            program,
            spec,
        });
    }
    Ok(out)
}
