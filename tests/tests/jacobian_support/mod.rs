//! The generated `rhs_jacobian` and `lagrange_jacobian` (issue 12; `rhs_param_jacobian` in
//! [`param`]) against two independent
//! computations, for the random 3-DOF model, the spacecraft, the wheels and the padded 2-DOF model
//! of `tests/build.rs` (a module of `dynamics_reference`, which owns the reference models):
//!
//! - **Dual numbers** (1e-12 relative, max norm of each row): the Cayley and Lagrange RHS written
//!   here over num-dual scalars from the reference models' J, K, T0 (`LagrangianModel`, generic)
//!   and forces re-written generically below (the trait's forces are `f64` only): q̈ = J⁻¹(f +
//!   ∂T/∂q − J̇q̇ − K̇) with the inner derivatives ∂/∂q_s by a nested dual number, ω̇ = A⁻¹(q̈ − Ȧω)
//!   with A from the runtime's `a_matrix_generic` (Eq. 10); the Jacobian column j by seeding y_j.
//!   No symbolic derivative and no generated code is involved.
//! - **Central differences** of the generated `rhs` / `lagrange_rhs` (1e-7 relative, max norm of
//!   each row). The step h_j = ε^(1/3)·max(|y_j|, σ_j) (ε = 2.2e-16, σ_j a typical magnitude of
//!   the component in the sampled states) balances the truncation error ∝ h² against rounding
//!   ∝ ε/h: both are then ≈ ε^(2/3) ≈ 4e-11 relative to the row's scale times the ratio of the
//!   third derivative to the row's size, which the 1e-7 bound leaves room for on these models.

mod param;

use cayley_runtime::reference::{a_matrix_generic, Chi, LagrangianModel, Padded};
use nalgebra::{DMatrix, DVector};
use num_dual::{Dual, Dual64, DualNum};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// The forces of a reference model over any num-dual scalar (same formulas as its `forces`).
trait DualForces: LagrangianModel {
    fn forces_d<D: DualNum<f64> + Copy>(&self, t: f64, q: &[D], qd: &[D]) -> DVector<D>;
}

impl DualForces for Random3Ref {
    fn forces_d<D: DualNum<f64> + Copy>(&self, t: f64, q: &[D], qd: &[D]) -> DVector<D> {
        let p = &self.p;
        DVector::from_fn(3, |i, _| {
            let mut s = q[i] * (-p.s[i]) + p.e[i] * t.sin() + self.u[i] + qd[i] * qd[(i + 1) % 3];
            for (&v, c) in qd.iter().zip(&p.damp[i]) {
                s -= v * *c;
            }
            s
        })
    }
}

fn cross_d<D: DualNum<f64> + Copy>(a: &DVector<D>, b: &DVector<D>) -> DVector<D> {
    DVector::from_column_slice(&[
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ])
}

fn norm_d<D: DualNum<f64> + Copy>(a: &DVector<D>) -> D {
    a.iter().fold(D::from(0.0), |s, &x| s + x * x).sqrt()
}

impl DualForces for SpacecraftRef {
    fn forces_d<D: DualNum<f64> + Copy>(&self, _t: f64, q: &[D], qd: &[D]) -> DVector<D> {
        let p = &self.p;
        let (s, sd) = (&q[..3], &qd[..3]);
        let x = DVector::from_column_slice(&q[3..]);
        let v = DVector::from_column_slice(&qd[3..]);
        let r = norm_d(&x);
        let a1 = &x / r;
        let h = cross_d(&x, &v);
        let a3 = &h / norm_d(&h);
        let a2 = cross_d(&a3, &a1);
        let c2 = DMatrix::from_rows(&[a1.transpose(), a2.transpose(), a3.transpose()]);
        let a = Self::c1(s) * c2 * &x / r;
        let jp = lift::<D>(&mat3(&p.jp));
        let b = Self::bp(s);
        let wp = &b * DVector::from_column_slice(sd) + self.wbar(s);
        let torque =
            cross_d(&a, &(&jp * &a)) * (r.powi(3).recip() * (3.0 * p.mu)) - wp * D::from(p.kd);
        let fm = b.transpose() * torque;
        let force = &x * (r.powi(3).recip() * (-p.mu * p.mass));
        DVector::from_iterator(6, fm.iter().chain(force.iter()).copied())
    }
}

impl DualForces for WheelsRef {
    fn forces_d<D: DualNum<f64> + Copy>(&self, _t: f64, q: &[D], _qd: &[D]) -> DVector<D> {
        let m_ext = DVector::from_iterator(3, self.inp.m_ext.iter().map(|&x| D::from(x)));
        let fm = Self::bp(&q[..3]).transpose() * m_ext;
        let u = self.inp.u.iter().map(|&x| D::from(x));
        DVector::from_iterator(6, fm.iter().copied().chain(u))
    }
}

/// The padded 2-DOF model at M = 3 (the runtime's `Padded` for J, K, T0; forces padded by a zero).
struct Padded3<'a> {
    padded: Padded<'a, Padded2Ref>,
    inner: &'a Padded2Ref,
}

impl LagrangianModel for Padded3<'_> {
    fn dof(&self) -> usize {
        3
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        self.padded.mass_matrix(q)
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        self.padded.gyric(q)
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        self.padded.kinetic_t0(q)
    }
    fn forces(&self, t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {
        self.padded.forces(t, q, qd)
    }
}

impl DualForces for Padded3<'_> {
    fn forces_d<D: DualNum<f64> + Copy>(&self, _t: f64, q: &[D], qd: &[D]) -> DVector<D> {
        let p = &self.inner.p;
        DVector::from_column_slice(&[
            q[0] * (-p.s) - qd[0],
            q[1] * (-p.s) + self.inner.u,
            D::from(0.0),
        ])
    }
}

/// x solving a·x = b by Gaussian elimination with partial pivoting (on the real parts).
fn solve_d<D: DualNum<f64> + Copy>(a: &DMatrix<D>, b: &DVector<D>) -> DVector<D> {
    let n = b.len();
    let (mut a, mut b) = (a.clone(), b.clone());
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| a[(i, c)].re().abs().total_cmp(&a[(j, c)].re().abs()))
            .unwrap();
        a.swap_rows(c, p);
        b.swap_rows(c, p);
        for r in c + 1..n {
            let f = a[(r, c)] / a[(c, c)];
            for k in c..n {
                let v = a[(c, k)];
                a[(r, k)] -= f * v;
            }
            let v = b[c];
            b[r] -= f * v;
        }
    }
    for c in (0..n).rev() {
        let mut s = b[c];
        for k in c + 1..n {
            s -= a[(c, k)] * b[k];
        }
        b[c] = s / a[(c, c)];
    }
    b
}

/// q with an inner derivative direction: q_k + ε·dir_k.
fn inner<D: DualNum<f64> + Copy>(q: &[D], dir: &[D]) -> Vec<Dual<D, f64>> {
    q.iter().zip(dir).map(|(&x, &d)| Dual::new(x, d)).collect()
}

/// q̈ = J⁻¹(f + ∂T/∂q − J̇q̇ − K̇), every inner derivative by a nested dual number.
fn qddot_d<R: DualForces, D: DualNum<f64> + Copy>(r: &R, t: f64, q: &[D], qd: &[D]) -> DVector<D> {
    let m = q.len();
    let qdv = DVector::from_column_slice(qd);
    let mut h = r.forces_d(t, q, qd);
    for s in 0..m {
        let e: Vec<D> = (0..m)
            .map(|k| D::from(if k == s { 1.0 } else { 0.0 }))
            .collect();
        let qs = inner(q, &e);
        let js = r.mass_matrix(&qs).map(|x| x.eps);
        let ks = r.gyric(&qs).map(|x| x.eps);
        let t0s = r.kinetic_t0(&qs).eps;
        // ∂T/∂q_s = ½ q̇ᵀ ∂J/∂q_s q̇ + q̇ᵀ ∂K/∂q_s + ∂T0/∂q_s.
        let quad = (qdv.transpose() * &js * &qdv)[(0, 0)];
        h[s] += quad * 0.5 + qdv.dot(&ks) + t0s;
        // −(J̇q̇ + K̇) = −Σ_s (∂J/∂q_s q̇ + ∂K/∂q_s) q̇_s.
        h -= (&js * &qdv + ks) * qd[s];
    }
    solve_d(&r.mass_matrix(q), &h)
}

/// The Cayley RHS [A(q)ω; A⁻¹(q̈ − Ȧω)] over dual numbers.
fn cayley_rhs_d<R: DualForces, D: DualNum<f64> + Copy>(r: &R, t: f64, y: &[D]) -> Vec<D> {
    let m = y.len() / 2;
    let chi = Chi::for_dof(m).unwrap();
    let (q, w) = (&y[..m], DVector::from_column_slice(&y[m..]));
    let a = a_matrix_generic(&chi, q).unwrap();
    let qd = &a * &w;
    let qdd = qddot_d(r, t, q, qd.as_slice());
    // Ȧω = (d/dε) A(q + ε q̇) ω.
    let adot = a_matrix_generic(&chi, &inner(q, qd.as_slice()))
        .unwrap()
        .map(|x| x.eps);
    let wdot = solve_d(&a, &(qdd - adot * &w));
    qd.iter().chain(wdot.iter()).copied().collect()
}

/// The Lagrange RHS [q̇; q̈] over dual numbers.
fn lagrange_rhs_d<R: DualForces, D: DualNum<f64> + Copy>(r: &R, t: f64, y: &[D]) -> Vec<D> {
    let m = y.len() / 2;
    let qdd = qddot_d(r, t, &y[..m], &y[m..]);
    y[m..].iter().copied().chain(qdd.iter().copied()).collect()
}

/// The rows of the matrix whose columns are `cols`.
fn transpose(cols: &[Vec<f64>]) -> Vec<Vec<f64>> {
    (0..cols[0].len())
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect()
}

/// The Jacobian of `f` at `y` by forward-mode dual numbers, row-major.
fn dual_jacobian(y: &[f64], f: impl Fn(&[Dual64]) -> Vec<Dual64>) -> Vec<Vec<f64>> {
    let cols: Vec<Vec<f64>> = (0..y.len())
        .map(|j| {
            let yd: Vec<Dual64> = y
                .iter()
                .enumerate()
                .map(|(k, &x)| Dual64::new(x, if k == j { 1.0 } else { 0.0 }))
                .collect();
            f(&yd).iter().map(|v| v.eps).collect()
        })
        .collect();
    transpose(&cols)
}

/// The Jacobian of `f` at `y` by central differences with the steps `h`, row-major.
fn central_jacobian(y: &[f64], h: &[f64], f: impl Fn(&[f64]) -> Vec<f64>) -> Vec<Vec<f64>> {
    let cols: Vec<Vec<f64>> = (0..y.len())
        .map(|j| {
            let (mut yp, mut ym) = (y.to_vec(), y.to_vec());
            yp[j] += h[j];
            ym[j] -= h[j];
            // The step actually taken (exactly representable difference).
            let step = yp[j] - ym[j];
            let (fp, fm) = (f(&yp), f(&ym));
            fp.iter().zip(&fm).map(|(a, b)| (a - b) / step).collect()
        })
        .collect();
    transpose(&cols)
}

/// Row by row, ‖a_i − b_i‖∞ ≤ tol·‖b_i‖∞ (a zero row must be zero); returns the worst relative
/// error seen.
#[track_caller]
fn assert_rows(a: &[Vec<f64>], b: &[Vec<f64>], tol: f64, what: &str) -> f64 {
    let mut worst = 0.0f64;
    for (i, (ra, rb)) in a.iter().zip(b).enumerate() {
        let scale = rb.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let err = ra
            .iter()
            .zip(rb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        if scale == 0.0 {
            assert!(err == 0.0, "{what}: row {i} should be zero, got {ra:?}");
            continue;
        }
        worst = worst.max(err / scale);
        assert!(
            err <= tol * scale,
            "{what}: row {i} relative error {:e}\n  generated {ra:?}\n  expected  {rb:?}",
            err / scale
        );
    }
    worst
}

fn rows<const D: usize>(j: &[[f64; D]; D]) -> Vec<Vec<f64>> {
    j.iter().map(|r| r.to_vec()).collect()
}

/// Worst relative errors seen: (rhs vs AD, rhs vs differences, lagrange vs AD, lagrange vs
/// differences).
#[derive(Default, Debug)]
struct Worst([f64; 4]);

impl Worst {
    fn max(&mut self, k: usize, v: f64) {
        self.0[k] = self.0[k].max(v);
    }
}

/// Checks both Jacobians of the generated `$gen` (M = `$m`) at (t, y = [q; ω]) against the
/// dual-number Jacobians of `$reference` and central differences with scales `$sigma`.
macro_rules! check_jacobians {
    ($name:expr, $gen:expr, $reference:expr, $m:literal, $t:expr, $y:expr, $sigma:expr, $worst:expr) => {{
        let (gen, reference, t, y): (_, _, f64, [f64; 2 * $m]) = (&$gen, &$reference, $t, $y);
        const D: usize = 2 * $m;
        let sigma: [f64; D] = $sigma;
        let steps = |y: &[f64; D]| -> Vec<f64> {
            (0..D)
                .map(|j| f64::EPSILON.cbrt() * y[j].abs().max(sigma[j]))
                .collect()
        };
        let mut jac = [[f64::NAN; D]; D];
        gen.rhs_jacobian(t, &y, &mut jac).unwrap();
        let fd = central_jacobian(&y, &steps(&y), |yy| {
            let mut out = [0.0; D];
            gen.rhs(t, yy.try_into().unwrap(), &mut out).unwrap();
            out.to_vec()
        });
        let what = format!("{}: rhs_jacobian vs differences", $name);
        $worst.max(1, assert_rows(&rows(&jac), &fd, 1e-7, &what));
        let ad = dual_jacobian(&y, |yd| cayley_rhs_d(reference, t, yd));
        let what = format!("{}: rhs_jacobian vs AD", $name);
        $worst.max(0, assert_rows(&rows(&jac), &ad, 1e-12, &what));
        // The Lagrange state with the same physical velocity.
        let q: [f64; $m] = y[..$m].try_into().unwrap();
        let om: [f64; $m] = y[$m..].try_into().unwrap();
        let qd = gen.qdot_from_omega(&q, &om);
        let mut yl = [0.0; D];
        yl[..$m].copy_from_slice(&q);
        yl[$m..].copy_from_slice(&qd);
        gen.lagrange_jacobian(t, &yl, &mut jac).unwrap();
        let fd = central_jacobian(&yl, &steps(&yl), |yy| {
            let mut out = [0.0; D];
            gen.lagrange_rhs(t, yy.try_into().unwrap(), &mut out)
                .unwrap();
            out.to_vec()
        });
        let what = format!("{}: lagrange_jacobian vs differences", $name);
        $worst.max(3, assert_rows(&rows(&jac), &fd, 1e-7, &what));
        let ad = dual_jacobian(&yl, |yd| lagrange_rhs_d(reference, t, yd));
        let what = format!("{}: lagrange_jacobian vs AD", $name);
        $worst.max(2, assert_rows(&rows(&jac), &ad, 1e-12, &what));
    }};
}

#[test]
fn random3_jacobians_match_dual_numbers_and_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let mut worst = Worst::default();
    for _ in 0..20 {
        let (gen, reference) = random3_model(&mut rng);
        let q = rvec(&mut rng, -1.0, 1.0);
        let w = rvec(&mut rng, -1.0, 1.0);
        let y = [q[0], q[1], q[2], w[0], w[1], w[2]];
        let t = rng.gen_range(0.0..10.0);
        check_jacobians!("random3", gen, reference, 3, t, y, [0.3; 6], worst);
    }
    println!(
        "random3 worst relative errors (AD, differences; Lagrange AD, differences): {worst:?}"
    );
}

#[test]
fn spacecraft_jacobians_match_dual_numbers_and_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut worst = Worst::default();
    for _ in 0..20 {
        let p = spacecraft_params(&mut rng);
        let gen = spacecraft::Spacecraft::new(p, spacecraft::SpacecraftInputs {});
        let reference = SpacecraftRef { p };
        let (q, w) = spacecraft_state(&mut rng, p.mu);
        let mut y = [0.0; 12];
        y[..6].copy_from_slice(&q);
        y[6..].copy_from_slice(&w);
        let t = rng.gen_range(0.0..7000.0);
        // MRPs ~0.3, position ~1.3, the components of ω (attitude and orbit mixed) ~0.3.
        let sigma = [0.3, 0.3, 0.3, 1.0, 1.0, 1.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3];
        check_jacobians!("spacecraft", gen, reference, 6, t, y, sigma, worst);
    }
    println!(
        "spacecraft worst relative errors (AD, differences; Lagrange AD, differences): {worst:?}"
    );
}

#[test]
fn wheels_jacobians_match_dual_numbers_and_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(51);
    let mut worst = Worst::default();
    for _ in 0..20 {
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
        let mut y = [0.0; 12];
        for (k, x) in y.iter_mut().enumerate() {
            *x = match k {
                0..=2 => rng.gen_range(-1.0..1.0),
                3..=5 => rng.gen_range(-3.0..3.0),
                _ => rng.gen_range(-0.5..0.5),
            };
        }
        let t = rng.gen_range(0.0..10.0);
        check_jacobians!("wheels", gen, reference, 6, t, y, [0.5; 12], worst);
    }
    println!("wheels worst relative errors (AD, differences; Lagrange AD, differences): {worst:?}");
}

#[test]
fn padded_jacobians_match_dual_numbers_and_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(61);
    let mut worst = Worst::default();
    for _ in 0..20 {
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
        let reference = Padded3 {
            padded: Padded::new(&inner).unwrap(),
            inner: &inner,
        };
        // The fictitious coordinate and its rate anywhere too: the Jacobian is of the whole RHS.
        let mut y = [0.0; 6];
        y.iter_mut().for_each(|x| *x = rng.gen_range(-1.0..1.0));
        let t = rng.gen_range(0.0..10.0);
        check_jacobians!("padded2", gen, reference, 3, t, y, [0.5; 6], worst);
    }
    println!(
        "padded2 worst relative errors (AD, differences; Lagrange AD, differences): {worst:?}"
    );
}

#[test]
fn jacobian_pivot_check_leaves_jac_untouched() {
    let mut rng = ChaCha8Rng::seed_from_u64(71);
    let (mut gen, _) = random3_model(&mut rng);
    gen.params.a = [[0.0; 3]; 3];
    gen.params.b = [[0.0; 3]; 3];
    gen.params.d = -1.0;
    let y = [0.1, 0.2, 0.3, 0.1, 0.0, -0.1];
    let mut jac = [[5.0; 6]; 6];
    for f in [
        random3::Random3::rhs_jacobian,
        random3::Random3::lagrange_jacobian,
    ] {
        match f(&gen, 0.0, &y, &mut jac) {
            Err(RhsError::NotPositiveDefinite {
                pivot: 0, value, ..
            }) => assert!(value <= 0.0),
            other => panic!("expected NotPositiveDefinite, got {other:?}"),
        }
        assert_eq!(jac, [[5.0; 6]; 6]);
    }
}
