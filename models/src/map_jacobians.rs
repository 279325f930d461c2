//! The exact Jacobians of the maps between the Cayley state z = [q; ω] and the traditional state
//! y of each paper model (issue 12, item 3), for covariance in the quantities users think in.
//!
//! - `M(z) = ∂y/∂z`, the Jacobian of Cayley → traditional ([`StateMap::trad_from_cayley`]);
//! - `N(y) = ∂z/∂y`, the Jacobian of traditional → Cayley ([`StateMap::cayley_from_trad`]);
//!   at corresponding points N(y(z)) = M(z)⁻¹ (the maps are inverse to each other).
//!
//! Both come from forward-mode automatic differentiation (num-dual's `DualSVec64<12>`) through
//! one generic implementation of the conversions ([`StateMap::to_cayley_g`],
//! [`StateMap::from_cayley_g`]) that is, at `f64`, the same arithmetic as the models' own
//! `to_cayley` / `from_cayley` (tested to agree to 1e-14): q̇ = A(q)ω through Eq. (8)
//! Q̇ = ½(I + Q)Ω(I − Q), ω = A(q)⁻¹q̇ through Eq. (7) Ω = 2(I + Q)⁻¹Q̇(I − Q)⁻¹ solved by
//! Gaussian elimination without pivoting (I + Q with Q skew has every leading principal minor
//! ≥ 1, so no pivot is ever small), and the attitude kinematics of MRPs (Eqs. (18), (19)) or CRPs.
//!
//! Traditional states (component order, as the models' `initial`):
//!
//! | model | y |
//! |---|---|
//! | spacecraft | [s'1..3 (MRPs, body w.r.t. LVLH), ω'1..3 (inertial body rate, rad/s), x1..3 (ER), v1..3 (ER/s)] |
//! | wheels (CRP) | [q'1..3 (CRPs, body w.r.t. inertial), ω_b1..3 (rad/s), θ1..3 (rad), θ̇1..3 (rad/s)] |
//! | wheels (MRP) | [σ1..3 (MRPs), ω_b1..3, θ1..3, θ̇1..3] |
//!
//! A covariance P0 of the traditional initial state propagates with the state transition matrix
//! Φ(t) = ∂z(t)/∂z(0) of the Cayley state as
//!
//! ```text
//! P_trad(t) = M(t) Φ(t) N0 P0 N0ᵀ Φ(t)ᵀ M(t)ᵀ,   M(t) = ∂y/∂z at z(t),  N0 = ∂z/∂y at y(0) = M(0)⁻¹.
//! ```

use nalgebra::SVector;
use num_dual::{jacobian, Dual64, DualNum, DualSVec, DualSVec64};

use crate::spacecraft::Spacecraft;

/// Which conversion: the spacecraft's (MRPs relative to LVLH, with the LVLH rate n C1 â3 in the
/// body rate), or the wheel satellite's with CRPs or MRPs relative to inertial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StateMap {
    /// The spacecraft: y = [s', ω', x, v], ω' = B'(s')ṡ' + n C1(s') â3.
    Spacecraft {
        /// The circular mean motion n, rad/s.
        mean_motion: f64,
    },
    /// The paper's wheel satellite: y = [q', ω_b, θ, θ̇], ω_b = B'(q')q̇'.
    WheelsCrp,
    /// The MRP wheel satellite: y = [σ, ω_b, θ, θ̇], ω_b = B(σ)σ̇.
    WheelsMrp,
}

type M3<D> = [[D; 3]; 3];
type M4<D> = [[D; 4]; 4];

fn c<D: DualNum<f64> + Copy>(x: f64) -> D {
    D::from(x)
}

fn mat3_vec<D: DualNum<f64> + Copy>(a: &M3<D>, v: [D; 3]) -> [D; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// (1 − s·s)I + 2 sign [s×] + 2ssᵀ, times `scale`: the MRP A' (sign +1, scale ¼) and B'
/// (sign −1, scale 4/(1 + s·s)²) of Eqs. (18), (19).
fn mrp_pattern<D: DualNum<f64> + Copy>(s: [D; 3], sign: f64, scale: D) -> M3<D> {
    let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let k = [
        [c(0.0), -s[2], s[1]],
        [s[2], c(0.0), -s[0]],
        [-s[1], s[0], c(0.0)],
    ];
    let mut m = [[c::<D>(0.0); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let diag = if i == j { c::<D>(1.0) - ss } else { c(0.0) };
            m[i][j] = (diag + k[i][j] * (2.0 * sign) + s[i] * s[j] * 2.0) * scale;
        }
    }
    m
}

/// The attitude kinematics matrix A' (p̊ = A' ω) and its inverse B' of the attitude parameters
/// `p`: MRPs (`mrp`) or CRPs (A' = ½(I + [q×] + qqᵀ), B' = 2/(1 + q·q)(I − [q×])).
fn attitude_a_b<D: DualNum<f64> + Copy>(p: [D; 3], mrp: bool) -> (M3<D>, M3<D>) {
    let pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    if mrp {
        let d = c::<D>(1.0) + pp;
        let a = mrp_pattern(p, 1.0, c(0.25));
        let b = mrp_pattern(p, -1.0, (d * d).recip() * 4.0);
        return (a, b);
    }
    let k = [
        [c(0.0), -p[2], p[1]],
        [p[2], c(0.0), -p[0]],
        [-p[1], p[0], c(0.0)],
    ];
    let mut a = [[c::<D>(0.0); 3]; 3];
    let mut b = [[c::<D>(0.0); 3]; 3];
    let f = (c::<D>(1.0) + pp).recip() * 2.0;
    for i in 0..3 {
        for j in 0..3 {
            let eye = if i == j { c::<D>(1.0) } else { c(0.0) };
            a[i][j] = (eye + k[i][j] + p[i] * p[j]) * 0.5;
            b[i][j] = (eye - k[i][j]) * f;
        }
    }
    (a, b)
}

/// The third column of the MRP direction-cosine matrix C1(s) times n: the LVLH rate in body axes
/// (as [`crate::kinematics::mrp_dcm_column`]: u = s × â3, C â3 = â3 + (8 s × u − 4(1 − s·s)u)/(1 + s·s)²).
fn lvlh_rate<D: DualNum<f64> + Copy>(s: [D; 3], n: f64) -> [D; 3] {
    let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let d = c::<D>(1.0) + ss;
    let u = [s[1], -s[0], c(0.0)];
    let su = [
        s[1] * u[2] - s[2] * u[1],
        s[2] * u[0] - s[0] * u[2],
        s[0] * u[1] - s[1] * u[0],
    ];
    let k = (c::<D>(1.0) - ss) * 4.0;
    let inv = (d * d).recip();
    let e = [0.0, 0.0, 1.0];
    [0, 1, 2].map(|i| ((su[i] * 8.0 - u[i] * k) * inv + e[i]) * n)
}

/// The N = 4 skew matrix of q (layout of [`crate::kinematics::skew4`]).
fn skew4<D: DualNum<f64> + Copy>(q: &[D]) -> M4<D> {
    let z = c::<D>(0.0);
    [
        [z, -q[5], q[4], -q[3]],
        [q[5], z, -q[2], q[1]],
        [-q[4], q[2], z, -q[0]],
        [q[3], -q[1], q[0], z],
    ]
}

/// The generating vector of a matrix's skew part (the inverse of [`skew4`]).
fn vec4<D: DualNum<f64> + Copy>(u: &M4<D>) -> [D; 6] {
    [
        (u[3][2] - u[2][3]) * 0.5,
        (u[1][3] - u[3][1]) * 0.5,
        (u[2][1] - u[1][2]) * 0.5,
        (u[3][0] - u[0][3]) * 0.5,
        (u[0][2] - u[2][0]) * 0.5,
        (u[1][0] - u[0][1]) * 0.5,
    ]
}

fn mul4<D: DualNum<f64> + Copy>(a: &M4<D>, b: &M4<D>) -> M4<D> {
    let mut m = [[c::<D>(0.0); 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] + a[i][3] * b[3][j];
        }
    }
    m
}

/// I + sign·Q.
fn eye_plus<D: DualNum<f64> + Copy>(q: &M4<D>, sign: f64) -> M4<D> {
    let mut m = *q;
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = *x * sign + if i == j { 1.0 } else { 0.0 };
        }
    }
    m
}

/// X = (I + Q)⁻¹ B by Gaussian elimination without pivoting (see the module docs: every leading
/// principal minor of I + Q is at least 1).
#[allow(clippy::needless_range_loop)] // index-based elimination reads as the algorithm
fn solve_i_plus_q<D: DualNum<f64> + Copy>(q: &M4<D>, b: &M4<D>) -> M4<D> {
    let mut a = eye_plus(q, 1.0);
    let mut x = *b;
    for k in 0..4 {
        let inv = a[k][k].recip();
        for i in k + 1..4 {
            let f = a[i][k] * inv;
            for j in k..4 {
                a[i][j] -= f * a[k][j];
            }
            for j in 0..4 {
                x[i][j] -= f * x[k][j];
            }
        }
    }
    for k in (0..4).rev() {
        let inv = a[k][k].recip();
        for j in 0..4 {
            let mut s = x[k][j];
            for l in k + 1..4 {
                s -= a[k][l] * x[l][j];
            }
            x[k][j] = s * inv;
        }
    }
    x
}

fn transpose4<D: Copy>(a: &M4<D>) -> M4<D> {
    [0, 1, 2, 3].map(|i| [0, 1, 2, 3].map(|j| a[j][i]))
}

/// q̇ = A(q)ω for N = 4 through Eq. (8), generic.
pub fn cayley_qdot_g<D: DualNum<f64> + Copy>(q: &[D], w: &[D]) -> [D; 6] {
    let qm = skew4(q);
    let m = mul4(&mul4(&eye_plus(&qm, 1.0), &skew4(w)), &eye_plus(&qm, -1.0));
    vec4(&m).map(|x| x * 0.5)
}

/// ω = A(q)⁻¹q̇ for N = 4 through Eq. (7), generic: X = (I + Q)⁻¹Q̇, Ωᵀ = 2(I + Q)⁻¹Xᵀ.
pub fn cayley_omega_g<D: DualNum<f64> + Copy>(q: &[D], qd: &[D]) -> [D; 6] {
    let qm = skew4(q);
    let x = solve_i_plus_q(&qm, &skew4(qd));
    let wt = solve_i_plus_q(&qm, &transpose4(&x));
    vec4(&transpose4(&wt)).map(|v| v * 2.0)
}

/// Converts a 12-array between scalar types.
fn lift<D: DualNum<f64> + Copy>(y: &[f64; 12]) -> [D; 12] {
    y.map(D::from)
}

/// Converts a row-major nalgebra matrix into nested arrays.
fn to_rows(m: &nalgebra::SMatrix<f64, 12, 12>) -> [[f64; 12]; 12] {
    let mut out = [[0.0; 12]; 12];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = m[(i, j)];
        }
    }
    out
}

impl StateMap {
    /// The map of a spacecraft model.
    pub fn spacecraft(sc: &Spacecraft) -> Self {
        StateMap::Spacecraft {
            mean_motion: sc.mean_motion,
        }
    }

    fn mrp(self) -> bool {
        !matches!(self, StateMap::WheelsCrp)
    }

    /// The rate the body rate is measured from, in body axes, at attitude `p` (zero but for the
    /// spacecraft's LVLH rate).
    fn reference_rate<D: DualNum<f64> + Copy>(self, p: [D; 3]) -> [D; 3] {
        match self {
            StateMap::Spacecraft { mean_motion } => lvlh_rate(p, mean_motion),
            _ => [c(0.0); 3],
        }
    }

    /// Traditional → Cayley state, generic: q = [y0..3, y6..9], q̇ = [A'(p)(ω − ω_ref), y9..12],
    /// ω = A(q)⁻¹q̇.
    pub fn to_cayley_g<D: DualNum<f64> + Copy>(self, y: &[D; 12]) -> [D; 12] {
        let p = [y[0], y[1], y[2]];
        let (a, _) = attitude_a_b(p, self.mrp());
        let r = self.reference_rate(p);
        let pd = mat3_vec(&a, [y[3] - r[0], y[4] - r[1], y[5] - r[2]]);
        let q = [y[0], y[1], y[2], y[6], y[7], y[8]];
        let qd = [pd[0], pd[1], pd[2], y[9], y[10], y[11]];
        let w = cayley_omega_g(&q, &qd);
        let mut z = [c(0.0); 12];
        z[..6].copy_from_slice(&q);
        z[6..].copy_from_slice(&w);
        z
    }

    /// Cayley → traditional state, generic: q̇ = A(q)ω, body rate B'(p)ṗ + ω_ref, velocity part of q̇.
    pub fn from_cayley_g<D: DualNum<f64> + Copy>(self, z: &[D; 12]) -> [D; 12] {
        let qd = cayley_qdot_g(&z[..6], &z[6..]);
        let p = [z[0], z[1], z[2]];
        let (_, b) = attitude_a_b(p, self.mrp());
        let r = self.reference_rate(p);
        let w = mat3_vec(&b, [qd[0], qd[1], qd[2]]);
        [
            z[0],
            z[1],
            z[2],
            w[0] + r[0],
            w[1] + r[1],
            w[2] + r[2],
            z[3],
            z[4],
            z[5],
            qd[3],
            qd[4],
            qd[5],
        ]
    }

    /// M(z) = ∂y/∂z at the Cayley state `z` (row i: traditional component i; exact, AD).
    pub fn trad_from_cayley(self, z: &[f64; 12]) -> [[f64; 12]; 12] {
        let (_, m) = jacobian(
            |x: SVector<DualSVec64<12>, 12>| {
                let mut a = [DualSVec64::<12>::from(0.0); 12];
                a.copy_from_slice(x.as_slice());
                SVector::from(self.from_cayley_g(&a))
            },
            SVector::from(*z),
        );
        to_rows(&m)
    }

    /// M(z) and its rate Ṁ = Σ_k (∂M/∂z_k) ż_k along `zdot` (exact, nested forward AD: the
    /// Jacobian over dual numbers whose ε part carries the direction ż).
    pub fn trad_from_cayley_and_rate(
        self,
        z: &[f64; 12],
        zdot: &[f64; 12],
    ) -> ([[f64; 12]; 12], [[f64; 12]; 12]) {
        type D = DualSVec<Dual64, f64, 12>;
        let x: [Dual64; 12] = std::array::from_fn(|i| Dual64::new(z[i], zdot[i]));
        let (_, m) = jacobian(
            |x: SVector<D, 12>| {
                let mut a = [D::from(0.0); 12];
                a.copy_from_slice(x.as_slice());
                SVector::from(self.from_cayley_g(&a))
            },
            SVector::from(x),
        );
        (to_rows(&m.map(|d| d.re)), to_rows(&m.map(|d| d.eps)))
    }

    /// The Jacobian of the traditional right-hand side, ∂ẏ/∂y = (M F + Ṁ) M⁻¹, from the
    /// Cayley-form Jacobian `f_z` = ∂ż/∂z at the Cayley state `z` with ż = `zdot`: ẏ = M(z) ż
    /// with z = z(y), so ∂ẏ/∂y = (M ∂ż/∂z + Σ_k ∂M/∂z_k ż_k) ∂z/∂y, and ∂z/∂y = N(y(z)) = M⁻¹.
    pub fn traditional_jacobian(
        self,
        z: &[f64; 12],
        zdot: &[f64; 12],
        f_z: &[[f64; 12]; 12],
    ) -> [[f64; 12]; 12] {
        let (m, mdot) = self.trad_from_cayley_and_rate(z, zdot);
        let n = self.cayley_from_trad(&self.from_cayley(z));
        let mut a = mat_mul(&m, f_z);
        for (ra, rd) in a.iter_mut().zip(&mdot) {
            for (x, d) in ra.iter_mut().zip(rd) {
                *x += d;
            }
        }
        mat_mul(&a, &n)
    }

    /// N(y) = ∂z/∂y at the traditional state `y` (row i: Cayley component i; exact, AD).
    pub fn cayley_from_trad(self, y: &[f64; 12]) -> [[f64; 12]; 12] {
        let (_, m) = jacobian(
            |x: SVector<DualSVec64<12>, 12>| {
                let mut a = [DualSVec64::<12>::from(0.0); 12];
                a.copy_from_slice(x.as_slice());
                SVector::from(self.to_cayley_g(&a))
            },
            SVector::from(*y),
        );
        to_rows(&m)
    }

    /// [`Self::to_cayley_g`] at `f64`.
    pub fn to_cayley(self, y: &[f64; 12]) -> [f64; 12] {
        self.to_cayley_g(&lift::<f64>(y))
    }

    /// [`Self::from_cayley_g`] at `f64`.
    pub fn from_cayley(self, z: &[f64; 12]) -> [f64; 12] {
        self.from_cayley_g(&lift::<f64>(z))
    }

    /// The names of the traditional state's components, in order (the CSV column stems).
    pub fn names(self) -> [&'static str; 12] {
        match self {
            StateMap::Spacecraft { .. } => [
                "s1", "s2", "s3", "w1", "w2", "w3", "x1", "x2", "x3", "v1", "v2", "v3",
            ],
            StateMap::WheelsCrp => [
                "q1", "q2", "q3", "wb1", "wb2", "wb3", "th1", "th2", "th3", "thd1", "thd2", "thd3",
            ],
            StateMap::WheelsMrp => [
                "sigma1", "sigma2", "sigma3", "wb1", "wb2", "wb3", "th1", "th2", "th3", "thd1",
                "thd2", "thd3",
            ],
        }
    }

    /// The attitude's B' matrix at attitude parameters `p` (ω = B'ṗ): the small rotation of an
    /// attitude error δp is δθ = B'(p) δp (rad, body axes).
    pub fn attitude_b(self, p: [f64; 3]) -> [[f64; 3]; 3] {
        attitude_a_b(p, self.mrp()).1
    }
}

/// The 12 × 12 product a·b.
pub fn mat_mul(a: &[[f64; 12]; 12], b: &[[f64; 12]; 12]) -> [[f64; 12]; 12] {
    let mut m = [[0.0; 12]; 12];
    for (i, row) in m.iter_mut().enumerate() {
        for (k, aik) in a[i].iter().enumerate() {
            for (x, bkj) in row.iter_mut().zip(&b[k]) {
                *x += aik * bkj;
            }
        }
    }
    m
}

/// The transpose of a 12 × 12 matrix.
pub fn transpose(a: &[[f64; 12]; 12]) -> [[f64; 12]; 12] {
    let mut m = [[0.0; 12]; 12];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[j][i];
        }
    }
    m
}
