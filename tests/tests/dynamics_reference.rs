//! The generated Cayley-form code of the random 3-DOF model (N = 3) and the paper's spacecraft and
//! momentum-wheel models (N = 4) against the runtime's generic automatic-differentiation
//! reference (`cayley_runtime::reference`), at 100 random states each:
//! - `rhs` (fast route) and `rhs_table2` (faithful Table 2) equal the reference Cayley RHS;
//! - both equal the reference Lagrange RHS converted through A: ω̇ = A⁻¹(q̈ − Ȧω);
//! - `rhs` ≡ `rhs_table2`; `momentum`, `generalized_force`, `gyroscopic`, T, T1, ω ↔ q̇ and the
//!   generated `lagrange_rhs` equal their reference counterparts.
//!
//! The reference models below are written independently of `tests/build.rs` (nalgebra over
//! num-dual scalars, the same physics formulas); every derivative in the reference comes from
//! dual numbers, every derivative in the generated code from symbolic differentiation.
//!
//! The Jacobians are tested in `jacobian_support/`, the state transition matrices of the
//! generated `…WithStm` systems in `stm_support/`.

mod jacobian_support;
mod stm_support;

#[allow(dead_code)]
mod random3 {
    include!(concat!(env!("OUT_DIR"), "/random3.rs"));
}
#[allow(dead_code)]
mod spacecraft {
    include!(concat!(env!("OUT_DIR"), "/spacecraft.rs"));
}
#[allow(dead_code)]
mod free5 {
    include!(concat!(env!("OUT_DIR"), "/free5.rs"));
}
#[allow(dead_code)]
mod padded2 {
    include!(concat!(env!("OUT_DIR"), "/padded2.rs"));
}
#[allow(dead_code)]
mod wheels {
    include!(concat!(env!("OUT_DIR"), "/wheels.rs"));
}

use cayley_runtime::reference::{
    self as rf, a_dot, cayley_rhs, generalized_force, gyroscopic, lagrange_qddot, momentum,
    omega_from_qdot, qdot_from_omega, t1, LagrangianModel,
};
use cayley_runtime::RhsError;
use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TOL: f64 = 1e-12;

/// ‖a − b‖∞ ≤ TOL·‖b‖∞ (relative in the max norm), with the worst component in the message.
#[track_caller]
fn assert_close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= TOL * scale,
        "{what}: relative error {:e}\n  generated {a:?}\n  reference {b:?}",
        err / scale
    );
}

fn mat3(m: &[[f64; 3]; 3]) -> DMatrix<f64> {
    DMatrix::from_fn(3, 3, |i, j| m[i][j])
}

fn lift<D: DualNum<f64> + Copy>(m: &DMatrix<f64>) -> DMatrix<D> {
    m.map(D::from)
}

fn skew3<D: DualNum<f64> + Copy>(v: &[D]) -> DMatrix<D> {
    let z = D::from(0.0);
    DMatrix::from_row_slice(3, 3, &[z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z])
}

/// The inverse of a 3×3 matrix by its adjugate.
fn inverse3<D: DualNum<f64> + Copy>(m: &DMatrix<D>) -> DMatrix<D> {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[(r0, c0)] * m[(r1, c1)] - m[(r0, c1)] * m[(r1, c0)]
    };
    let det = m[(0, 0)] * c(0, 0) + m[(0, 1)] * c(0, 1) + m[(0, 2)] * c(0, 2);
    DMatrix::from_fn(3, 3, |i, j| c(j, i) / det)
}

fn cross(a: &DVector<f64>, b: &DVector<f64>) -> DVector<f64> {
    DVector::from_column_slice(&[
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ])
}

// ---------------------------------------------------------------------------------------------
// The random 3-DOF model.

struct Random3Ref {
    p: random3::Random3Params,
    u: [f64; 3],
}

impl LagrangianModel for Random3Ref {
    fn dof(&self) -> usize {
        3
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let p = &self.p;
        let g = DMatrix::from_fn(3, 3, |i, j| (q[j] + p.c[i]).sin() * p.b[i][j] + p.a[i][j]);
        &g * g.transpose() + DMatrix::<D>::identity(3, 3) * D::from(p.d)
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        let p = &self.p;
        DVector::from_fn(3, |i, _| {
            let mut s = q[i] * q[i] * p.e[i];
            for (qj, kk) in q.iter().zip(&p.kk[i]) {
                s += qj.cos() * *kk;
            }
            s
        })
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        let p = &self.p;
        let mut s = D::from(0.0);
        for i in 0..3 {
            s += q[i].sin() * q[(i + 1) % 3] * p.e[i];
        }
        s + (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) * (0.5 * p.d)
    }
    fn forces(&self, t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let p = &self.p;
        DVector::from_fn(3, |i, _| {
            let mut s = -p.s[i] * q[i] + p.e[i] * t.sin() + self.u[i] + qd[i] * qd[(i + 1) % 3];
            for (v, c) in qd.iter().zip(&p.damp[i]) {
                s -= c * v;
            }
            s
        })
    }
}

fn rmat(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for r in &mut m {
        for x in r.iter_mut() {
            *x = rng.gen_range(lo..hi);
        }
    }
    m
}

fn rvec(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> [f64; 3] {
    [
        rng.gen_range(lo..hi),
        rng.gen_range(lo..hi),
        rng.gen_range(lo..hi),
    ]
}

fn random3_model(rng: &mut ChaCha8Rng) -> (random3::Random3, Random3Ref) {
    let p = random3::Random3Params {
        a: rmat(rng, -1.0, 1.0),
        b: rmat(rng, -1.0, 1.0),
        c: rvec(rng, -3.0, 3.0),
        d: rng.gen_range(0.5..2.0),
        kk: rmat(rng, -1.0, 1.0),
        e: rvec(rng, -1.0, 1.0),
        damp: rmat(rng, -1.0, 1.0),
        s: rvec(rng, -1.0, 1.0),
    };
    let u = rvec(rng, -1.0, 1.0);
    (
        random3::Random3::new(p, random3::Random3Inputs { u }),
        Random3Ref { p, u },
    )
}

// ---------------------------------------------------------------------------------------------
// The spacecraft (CONVENTIONS.md, Eqs. 13–36).

struct SpacecraftRef {
    p: spacecraft::SpacecraftParams,
}

impl SpacecraftRef {
    /// C1 = I + (8S² − 4(1 − s·s)S)/(1 + s·s)².
    fn c1<D: DualNum<f64> + Copy>(s: &[D]) -> DMatrix<D> {
        let sk = skew3(s);
        let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        let den = (ss + 1.0).powi(2);
        DMatrix::<D>::identity(3, 3) + (&sk * &sk * D::from(8.0) - &sk * ((-ss + 1.0) * 4.0)) / den
    }
    /// B' = A'⁻¹ with A' from Eq. (18), by the adjugate (not the closed form of build.rs).
    fn bp<D: DualNum<f64> + Copy>(s: &[D]) -> DMatrix<D> {
        let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        let sv = DVector::from_column_slice(&s[..3]);
        let ap = (DMatrix::<D>::identity(3, 3) * (-ss + 1.0)
            + skew3(s) * D::from(2.0)
            + &sv * sv.transpose() * D::from(2.0))
            * D::from(0.25);
        inverse3(&ap)
    }
    fn wbar<D: DualNum<f64> + Copy>(&self, s: &[D]) -> DVector<D> {
        Self::c1(s).column(2).into_owned() * D::from(self.p.n)
    }
}

impl LagrangianModel for SpacecraftRef {
    fn dof(&self) -> usize {
        6
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let b = Self::bp(&q[..3]);
        let jr = b.transpose() * lift::<D>(&mat3(&self.p.jp)) * &b;
        let mut j = DMatrix::<D>::identity(6, 6) * D::from(self.p.mass);
        j.view_mut((0, 0), (3, 3)).copy_from(&jr);
        j
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        let b = Self::bp(&q[..3]);
        let kr = b.transpose() * lift::<D>(&mat3(&self.p.jp)) * self.wbar(&q[..3]);
        let mut k = DVector::from_element(6, D::from(0.0));
        k.rows_mut(0, 3).copy_from(&kr);
        k
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        let w = self.wbar(&q[..3]);
        (w.transpose() * lift::<D>(&mat3(&self.p.jp)) * &w)[(0, 0)] * 0.5
    }
    fn forces(&self, _t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let p = &self.p;
        let (s, x, sd, v) = (&q[..3], &q[3..], &qd[..3], &qd[3..]);
        let x = DVector::from_column_slice(x);
        let v = DVector::from_column_slice(v);
        let r = x.norm();
        let a1 = &x / r;
        let h = cross(&x, &v);
        let a3 = &h / h.norm();
        let a2 = cross(&a3, &a1);
        let c2 = DMatrix::from_rows(&[a1.transpose(), a2.transpose(), a3.transpose()]);
        let a = Self::c1(s) * c2 * &x / r;
        let jp = mat3(&p.jp);
        let b = Self::bp(s);
        let wp = &b * DVector::from_column_slice(sd) + self.wbar(s);
        let torque = cross(&a, &(&jp * &a)) * (3.0 * p.mu / r.powi(3)) - wp * p.kd;
        let fm = b.transpose() * torque;
        let force = &x * (-p.mu * p.mass / r.powi(3));
        DVector::from_iterator(6, fm.iter().chain(force.iter()).copied())
    }
}

fn spacecraft_params(rng: &mut ChaCha8Rng) -> spacecraft::SpacecraftParams {
    let mu = 398600.4415 / 6378.0f64.powi(3);
    let rad = 8000.0 / 6378.0;
    let (o1, o2, o3) = (
        rng.gen_range(-10.0..10.0),
        rng.gen_range(-10.0..10.0),
        rng.gen_range(-10.0..10.0),
    );
    spacecraft::SpacecraftParams {
        jp: [[100.0, o1, o2], [o1, 200.0, o3], [o2, o3, 200.0]],
        mass: rng.gen_range(50.0..500.0),
        mu,
        n: (mu / (rad * rad * rad)).sqrt(),
        kd: 0.1,
    }
}

// ---------------------------------------------------------------------------------------------
// The momentum wheels (CONVENTIONS.md, Eqs. 37–44).

struct WheelsRef {
    p: wheels::WheelsParams,
    inp: wheels::WheelsInputs,
}

impl WheelsRef {
    fn bp<D: DualNum<f64> + Copy>(q: &[D]) -> DMatrix<D> {
        let qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        (DMatrix::<D>::identity(3, 3) - skew3(q)) * ((qq + 1.0).recip() * 2.0)
    }
}

impl LagrangianModel for WheelsRef {
    fn dof(&self) -> usize {
        6
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let p = &self.p;
        let b = Self::bp(&q[..3]);
        let jprime = mat3(&p.jb) + DMatrix::identity(3, 3) * (p.ja + 2.0 * p.jt);
        let mut j = DMatrix::<D>::identity(6, 6) * D::from(p.ja);
        j.view_mut((0, 0), (3, 3))
            .copy_from(&(b.transpose() * lift::<D>(&jprime) * &b));
        j.view_mut((0, 3), (3, 3))
            .copy_from(&(b.transpose() * D::from(p.ja)));
        j.view_mut((3, 0), (3, 3)).copy_from(&(&b * D::from(p.ja)));
        j
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(6, D::from(0.0))
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        D::from(0.0)
    }
    fn forces(&self, _t: f64, q: &[f64], _qd: &[f64]) -> DVector<f64> {
        let fm = Self::bp(&q[..3]).transpose() * DVector::from_column_slice(&self.inp.m_ext);
        DVector::from_iterator(6, fm.iter().chain(self.inp.u.iter()).copied())
    }
}

// ---------------------------------------------------------------------------------------------
// The comparisons.

/// Everything the generated type exposes, for one state.
struct GenOut {
    rhs: Vec<f64>,
    rhs_table2: Vec<f64>,
    lagrange: Vec<f64>,
    qdot: Vec<f64>,
    omega_back: Vec<f64>,
    t: f64,
    t1: f64,
    p: Vec<f64>,
    g: Vec<f64>,
    gyro: Vec<f64>,
}

fn compare<R: LagrangianModel>(
    name: &str,
    reference: &R,
    t: f64,
    q: &[f64],
    w: &[f64],
    gen: &GenOut,
) {
    let (qdot_ref, wdot_ref) = cayley_rhs(reference, t, q, w).unwrap();
    let mut y_ref = qdot_ref.as_slice().to_vec();
    y_ref.extend_from_slice(wdot_ref.as_slice());
    assert_close(
        &gen.rhs,
        &y_ref,
        &format!("{name}: rhs vs reference Cayley RHS"),
    );
    assert_close(
        &gen.rhs_table2,
        &y_ref,
        &format!("{name}: rhs_table2 vs reference Cayley RHS"),
    );
    assert_close(
        &gen.rhs,
        &gen.rhs_table2,
        &format!("{name}: rhs vs rhs_table2"),
    );
    // The Lagrange RHS converted through A: ω̇ = A⁻¹(q̈ − Ȧω).
    let qdot = qdot_from_omega(q, w).unwrap();
    let qdd = lagrange_qddot(reference, t, q, qdot.as_slice()).unwrap();
    let adw = a_dot(q, qdot.as_slice()).unwrap() * DVector::from_column_slice(w);
    let wdot_lag = omega_from_qdot(q, (qdd.clone() - adw).as_slice()).unwrap();
    let m = q.len();
    assert_close(
        &gen.rhs[m..],
        wdot_lag.as_slice(),
        &format!("{name}: rhs vs Lagrange through A"),
    );
    assert_close(
        &gen.rhs_table2[m..],
        wdot_lag.as_slice(),
        &format!("{name}: rhs_table2 vs Lagrange through A"),
    );
    assert_close(
        &gen.lagrange[m..],
        qdd.as_slice(),
        &format!("{name}: lagrange_rhs vs reference"),
    );
    assert_close(
        &gen.lagrange[..m],
        qdot.as_slice(),
        &format!("{name}: lagrange_rhs q̇"),
    );
    assert_close(
        &gen.qdot,
        qdot.as_slice(),
        &format!("{name}: qdot_from_omega"),
    );
    assert_close(
        &gen.omega_back,
        w,
        &format!("{name}: omega_from_qdot(qdot_from_omega(ω))"),
    );
    let t_ref = rf::kinetic_energy(reference, q, qdot.as_slice()).unwrap();
    assert_close(&[gen.t], &[t_ref], &format!("{name}: kinetic_energy"));
    assert_close(
        &[gen.t1],
        &[t1(reference, q, w).unwrap()],
        &format!("{name}: T1"),
    );
    let p_ref = momentum(reference, q, w).unwrap();
    assert_close(&gen.p, p_ref.as_slice(), &format!("{name}: momentum"));
    let g_ref = generalized_force(reference, t, q, w).unwrap();
    assert_close(
        &gen.g,
        g_ref.as_slice(),
        &format!("{name}: generalized_force"),
    );
    let gy_ref = gyroscopic(w, p_ref.as_slice()).unwrap();
    assert_close(&gen.gyro, gy_ref.as_slice(), &format!("{name}: gyroscopic"));
}

/// Evaluates every generated function of `$model` (M = `$m`) at (t, q, ω).
macro_rules! gen_out {
    ($model:expr, $m:literal, $t:expr, $q:expr, $w:expr) => {{
        let (model, t, q, w): (_, f64, [f64; $m], [f64; $m]) = (&$model, $t, $q, $w);
        let mut y = [0.0; 2 * $m];
        y[..$m].copy_from_slice(&q);
        y[$m..].copy_from_slice(&w);
        let (mut d1, mut d2, mut d3) = ([0.0; 2 * $m], [0.0; 2 * $m], [0.0; 2 * $m]);
        model.rhs(t, &y, &mut d1).unwrap();
        model.rhs_table2(t, &y, &mut d2).unwrap();
        let qdot = model.qdot_from_omega(&q, &w);
        let mut yl = [0.0; 2 * $m];
        yl[..$m].copy_from_slice(&q);
        yl[$m..].copy_from_slice(&qdot);
        model.lagrange_rhs(t, &yl, &mut d3).unwrap();
        GenOut {
            rhs: d1.to_vec(),
            rhs_table2: d2.to_vec(),
            lagrange: d3.to_vec(),
            qdot: qdot.to_vec(),
            omega_back: model.omega_from_qdot(&q, &qdot).to_vec(),
            t: model.kinetic_energy(&q, &qdot),
            t1: model.kinetic_energy_cayley(&q, &w),
            p: model.momentum(&q, &w).to_vec(),
            g: model.generalized_force(t, &q, &w).to_vec(),
            gyro: model.gyroscopic(&q, &w).to_vec(),
        }
    }};
}

/// ω for a Lagrange velocity q̇ (reference Eq. 7).
fn omega_of<const M: usize>(q: &[f64; M], qdot: &[f64; M]) -> [f64; M] {
    omega_from_qdot(q, qdot)
        .unwrap()
        .as_slice()
        .try_into()
        .unwrap()
}

#[test]
fn random3_matches_reference_at_100_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..100 {
        let (gen, reference) = random3_model(&mut rng);
        let q = rvec(&mut rng, -1.0, 1.0);
        let w = rvec(&mut rng, -1.0, 1.0);
        let t = rng.gen_range(0.0..10.0);
        let out = gen_out!(gen, 3, t, q, w);
        compare("random3", &reference, t, &q, &w, &out);
    }
}

fn spacecraft_state(rng: &mut ChaCha8Rng, mu: f64) -> ([f64; 6], [f64; 6]) {
    let s = rvec(rng, -0.4, 0.4);
    let dir = rvec(rng, -1.0, 1.0);
    let nd = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let r = rng.gen_range(1.1..1.5);
    let x = [r * dir[0] / nd, r * dir[1] / nd, r * dir[2] / nd];
    let vc = (mu / r).sqrt();
    let v = rvec(rng, -vc, vc);
    let sd = rvec(rng, -2e-3, 2e-3);
    let q = [s[0], s[1], s[2], x[0], x[1], x[2]];
    let qdot = [sd[0], sd[1], sd[2], v[0], v[1], v[2]];
    (q, omega_of(&q, &qdot))
}

#[test]
fn spacecraft_matches_reference_at_100_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..100 {
        let p = spacecraft_params(&mut rng);
        let gen = spacecraft::Spacecraft::new(p, spacecraft::SpacecraftInputs {});
        let reference = SpacecraftRef { p };
        let (q, w) = spacecraft_state(&mut rng, p.mu);
        let t = rng.gen_range(0.0..7000.0);
        let out = gen_out!(gen, 6, t, q, w);
        compare("spacecraft", &reference, t, &q, &w, &out);
    }
}

#[test]
fn wheels_match_reference_at_100_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..100 {
        let (o1, o2, o3) = (
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
        );
        let p = wheels::WheelsParams {
            jb: [[100.0, o1, o2], [o1, 120.0, o3], [o2, o3, 90.0]],
            ja: rng.gen_range(5.0..15.0),
            jt: rng.gen_range(0.5..2.0),
        };
        let inp = wheels::WheelsInputs {
            m_ext: rvec(&mut rng, -1.0, 1.0),
            u: rvec(&mut rng, -5.0, 5.0),
        };
        let gen = wheels::Wheels::new(p, inp);
        let reference = WheelsRef { p, inp };
        let qp = rvec(&mut rng, -1.0, 1.0);
        let th = rvec(&mut rng, -3.0, 3.0);
        let q = [qp[0], qp[1], qp[2], th[0], th[1], th[2]];
        let qd: Vec<f64> = (0..6).map(|_| rng.gen_range(-0.5..0.5)).collect();
        let w = omega_of(&q, &qd.try_into().unwrap());
        let t = rng.gen_range(0.0..10.0);
        let out = gen_out!(gen, 6, t, q, w);
        compare("wheels", &reference, t, &q, &w, &out);
    }
}

#[test]
fn random3_indefinite_mass_matrix_is_a_typed_error() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let (mut gen, _) = random3_model(&mut rng);
    // J = G Gᵀ + d I with G = 0 and d < 0: every pivot is d.
    gen.params.a = [[0.0; 3]; 3];
    gen.params.b = [[0.0; 3]; 3];
    gen.params.d = -1.0;
    let y = [0.1, 0.2, 0.3, 0.1, 0.0, -0.1];
    let mut dy = [5.0; 6];
    for rhs in [
        random3::Random3::rhs,
        random3::Random3::rhs_table2,
        random3::Random3::lagrange_rhs,
    ] {
        match rhs(&gen, 0.0, &y, &mut dy) {
            Err(RhsError::NotPositiveDefinite {
                pivot: 0, value, ..
            }) => assert!(value <= 0.0),
            other => panic!("expected NotPositiveDefinite, got {other:?}"),
        }
        assert_eq!(dy, [5.0; 6]);
    }
    // J = diag(3, −1, −1): the first pivot is fine, the second is not. The fast route and the
    // Lagrange RHS factor J itself and report pivot 1; Table 2 factors AᵀJA (congruent to J, so
    // also indefinite) and reports whichever of its pivots fails first.
    gen.params.a[0][0] = 2.0;
    for rhs in [random3::Random3::rhs, random3::Random3::lagrange_rhs] {
        match rhs(&gen, 0.0, &y, &mut dy) {
            Err(RhsError::NotPositiveDefinite {
                pivot: 1,
                value,
                coordinate,
            }) => {
                assert!((value + 1.0).abs() < 1e-12, "pivot value {value}");
                // J is structurally dense: eliminated in the order 0..M, pivot 1 is `q2`'s.
                assert_eq!(coordinate, Some("q2"));
            }
            other => panic!("expected NotPositiveDefinite at pivot 1, got {other:?}"),
        }
    }
    // Table 2's pivots are named by the quasi velocities.
    match gen.rhs_table2(0.0, &y, &mut dy) {
        Err(RhsError::NotPositiveDefinite {
            coordinate: Some(c),
            ..
        }) => assert!(["w0", "w1", "w2"].contains(&c), "{c}"),
        other => panic!("expected NotPositiveDefinite, got {other:?}"),
    }
    assert_eq!(dy, [5.0; 6]);
    // And an SPD J (d > 0) evaluates.
    gen.params.d = 1.0;
    assert!(gen.rhs(0.0, &y, &mut dy).is_ok());
}

/// The 2-DOF model of `tests/build.rs` as the runtime sees it: M = 2, padded by the reference
/// itself (`Padded`) to N = 3.
struct Padded2Ref {
    p: padded2::Padded2Params,
    u: f64,
}

impl LagrangianModel for Padded2Ref {
    fn dof(&self) -> usize {
        2
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let p = &self.p;
        let j01 = q[0] * q[1] * p.c;
        DMatrix::from_row_slice(
            2,
            2,
            &[q[1] * q[1] * p.c + p.m1, j01, j01, q[0] * q[0] * p.c + p.m2],
        )
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        DVector::from_column_slice(&[q[1] * self.p.k, D::from(0.0)])
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        q[0] * q[0] * (0.5 * self.p.k)
    }
    fn forces(&self, _t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(&[-self.p.s * q[0] - qd[0], -self.p.s * q[1] + self.u])
    }
}

#[test]
fn padded_model_matches_reference_and_keeps_the_fictitious_coordinate_at_rest() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..100 {
        let p = padded2::Padded2Params {
            m1: rng.gen_range(0.5..3.0),
            m2: rng.gen_range(0.5..3.0),
            c: rng.gen_range(0.0..2.0),
            k: rng.gen_range(-1.0..1.0),
            s: rng.gen_range(-1.0..1.0),
        };
        let u = rng.gen_range(-1.0..1.0);
        let gen = padded2::Padded2::new(p, padded2::Padded2Inputs { u });
        let inner = Padded2Ref { p, u };
        // The reference's own padding (M = 2 → 3), so that the Lagrange-side reference functions
        // accept the padded state too.
        let reference = rf::Padded::new(&inner).unwrap();
        // Real coordinates anywhere, the fictitious one at rest at zero.
        let q = [rng.gen_range(-2.0..2.0), rng.gen_range(-2.0..2.0), 0.0];
        let qdot = [rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.0];
        let w = omega_of(&q, &qdot);
        let t = rng.gen_range(0.0..10.0);
        let out = gen_out!(gen, 3, t, q, w);
        compare("padded2", &reference, t, &q, &w, &out);
        // q̈ of the fictitious coordinate is exactly zero.
        assert_eq!(out.lagrange[5], 0.0);
    }
}

/// Ten oscillators, J = diag(m), f = −k q (the N = 5 model of `tests/build.rs`).
struct Free5Ref {
    p: free5::Free5Params,
}

impl LagrangianModel for Free5Ref {
    fn dof(&self) -> usize {
        10
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DMatrix<D> {
        DMatrix::from_fn(10, 10, |i, j| {
            D::from(if i == j { self.p.m[i] } else { 0.0 })
        })
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(10, D::from(0.0))
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        D::from(0.0)
    }
    fn forces(&self, _t: f64, q: &[f64], _qd: &[f64]) -> DVector<f64> {
        DVector::from_iterator(10, q.iter().map(|x| -self.p.k * x))
    }
}

#[test]
fn n5_model_matches_reference_at_100_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..100 {
        let mut m = [0.0; 10];
        m.iter_mut().for_each(|x| *x = rng.gen_range(0.5..3.0));
        let p = free5::Free5Params {
            m,
            k: rng.gen_range(0.1..2.0),
        };
        let gen = free5::Free5::new(p, free5::Free5Inputs {});
        let reference = Free5Ref { p };
        let mut q = [0.0; 10];
        let mut qdot = [0.0; 10];
        q.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
        qdot.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
        let w = omega_of(&q, &qdot);
        let out = gen_out!(gen, 10, 0.0, q, w);
        compare("free5", &reference, 0.0, &q, &w, &out);
    }
}
