//! The generated `rhs_param_jacobian` (∂ẏ/∂p, issue 12) against two independent computations,
//! for the random 3-DOF model, the spacecraft and the wheels of `tests/build.rs`:
//!
//! - **Dual numbers on the parameters** (1e-12 relative): the reference models re-written here
//!   with their parameters and inputs as num-dual scalars (the runtime's `LagrangianModel` keeps
//!   them `f64`, so its generic path cannot carry a parameter tangent), the Cayley RHS
//!   ω̇ = A⁻¹(q̈ − Ȧω), q̈ = J⁻¹(f + ∂T/∂q − J̇q̇ − K̇) evaluated over them (inner derivatives ∂/∂q_s
//!   by a nested dual number, A and Ȧ by the runtime's `a_matrix_generic`), column j by seeding
//!   parameter component j in the documented order (declaration order, matrices row-major; the
//!   flattening below is written from that rule, not read from the generated code). J is read
//!   from its lower triangle, the generator's documented contract (a non-symmetric perturbation
//!   of an inertia matrix J' gives a non-symmetric B'ᵀJ'B').
//! - **Central differences** of the generated `rhs` in each parameter component (1e-8
//!   relative). The step h_j = ε^(1/3)·max(|p_j|, σ_j) makes truncation (∝ h²) and rounding
//!   (∝ ε/h) both ≈ ε^(2/3) ≈ 4e-11 times the ratio of the third derivative to the row's size;
//!   the parameters enter rationally (1/m, μ/r³, entries of J⁻¹), where that ratio stays below
//!   ~100 for the sampled values, so 1e-8 holds with margin while a wrong column (a sign, a
//!   missing term, a permuted order) is off at order one.
//!
//! Columns are compared scaled by max(|p_j|, σ_j) (the sensitivity to a relative change of each
//! parameter), row by row in the max norm: the columns of one row differ by orders of magnitude
//! in raw units (∂ω̇/∂n against ∂ω̇/∂J' for the spacecraft).

use nalgebra::{DMatrix, DVector};
use num_dual::{Dual, Dual64, DualNum};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{assert_rows, cross_d, inner, norm_d, solve_d};
use super::{random3, spacecraft, wheels, SpacecraftRef, WheelsRef};
use super::{random3_model, rvec, spacecraft_params, spacecraft_state};
use cayley_runtime::reference::{a_matrix_generic, Chi};

/// The scalar of the inner derivatives ∂/∂q_s.
type Dd = Dual<Dual64, f64>;

/// A scalar a parameter (a `Dual64` carrying the parameter tangent) is lifted into.
trait Lift: DualNum<f64> + Copy {
    fn from_param(p: Dual64) -> Self;
}

impl Lift for Dual64 {
    fn from_param(p: Dual64) -> Self {
        p
    }
}

impl Lift for Dd {
    fn from_param(p: Dual64) -> Self {
        Dual::from_re(p)
    }
}

/// A reference model whose parameters and inputs are dual numbers.
trait ParamModel {
    fn mass<D: Lift>(&self, q: &[D]) -> DMatrix<D>;
    fn gyric<D: Lift>(&self, q: &[D]) -> DVector<D>;
    fn t0<D: Lift>(&self, q: &[D]) -> D;
    fn forces<D: Lift>(&self, t: f64, q: &[D], qd: &[D]) -> DVector<D>;
}

fn mat<D: Lift>(m: &[Dual64]) -> DMatrix<D> {
    DMatrix::from_fn(3, 3, |i, j| D::from_param(m[3 * i + j]))
}

/// The lower triangle of `j` mirrored (what the generator reads of J).
fn lower<D: DualNum<f64> + Copy>(j: DMatrix<D>) -> DMatrix<D> {
    DMatrix::from_fn(j.nrows(), j.ncols(), |i, k| j[(i.max(k), i.min(k))])
}

/// q̈ = J⁻¹(f + ∂T/∂q − J̇q̇ − K̇) over the parameter duals (state constant).
fn qddot_p<R: ParamModel>(r: &R, t: f64, q: &[Dual64], qd: &[Dual64]) -> DVector<Dual64> {
    let m = q.len();
    let qdv = DVector::from_column_slice(qd);
    let mut h = r.forces(t, q, qd);
    for s in 0..m {
        let e: Vec<Dual64> = (0..m)
            .map(|k| Dual64::from(if k == s { 1.0 } else { 0.0 }))
            .collect();
        let qs: Vec<Dd> = inner(q, &e);
        let js = lower(r.mass(&qs)).map(|x| x.eps);
        let ks = r.gyric(&qs).map(|x| x.eps);
        let t0s = r.t0(&qs).eps;
        let quad = (qdv.transpose() * &js * &qdv)[(0, 0)];
        h[s] += quad * 0.5 + qdv.dot(&ks) + t0s;
        h -= (&js * &qdv + ks) * qd[s];
    }
    solve_d(&lower(r.mass(q)), &h)
}

/// ω̇ = A⁻¹(q̈ − Ȧω) of the Cayley RHS (q̇ = Aω does not depend on the parameters).
fn wdot_p<R: ParamModel>(r: &R, t: f64, y: &[f64]) -> Vec<Dual64> {
    let m = y.len() / 2;
    let chi = Chi::for_dof(m).unwrap();
    let yd: Vec<Dual64> = y.iter().map(|&x| Dual64::from(x)).collect();
    let (q, w) = (&yd[..m], DVector::from_column_slice(&yd[m..]));
    let a = a_matrix_generic(&chi, q).unwrap();
    let qd = &a * &w;
    let qdd = qddot_p(r, t, q, qd.as_slice());
    let adot = a_matrix_generic(&chi, &inner(q, qd.as_slice()))
        .unwrap()
        .map(|x| x.eps);
    solve_d(&a, &(qdd - adot * &w)).iter().copied().collect()
}

/// The flat parameter and input components with component `j` seeded.
fn seeded(flat: &[f64], j: usize) -> Vec<Dual64> {
    flat.iter()
        .enumerate()
        .map(|(k, &x)| Dual64::new(x, if k == j { 1.0 } else { 0.0 }))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The random 3-DOF model: a, b (3×3), c (3), d, kk (3×3), e (3), damp (3×3), s (3); u (3).

fn random3_flat(p: &random3::Random3Params, u: &[f64; 3]) -> Vec<f64> {
    let mut v: Vec<f64> = Vec::new();
    v.extend(p.a.iter().flatten());
    v.extend(p.b.iter().flatten());
    v.extend(&p.c);
    v.push(p.d);
    v.extend(p.kk.iter().flatten());
    v.extend(&p.e);
    v.extend(p.damp.iter().flatten());
    v.extend(&p.s);
    v.extend(u);
    v
}

fn m3(v: &[f64]) -> [[f64; 3]; 3] {
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

fn v3(v: &[f64]) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn random3_unflat(v: &[f64]) -> random3::Random3 {
    let p = random3::Random3Params {
        a: m3(&v[0..9]),
        b: m3(&v[9..18]),
        c: v3(&v[18..21]),
        d: v[21],
        kk: m3(&v[22..31]),
        e: v3(&v[31..34]),
        damp: m3(&v[34..43]),
        s: v3(&v[43..46]),
    };
    random3::Random3::new(p, random3::Random3Inputs { u: v3(&v[46..49]) })
}

/// The random 3-DOF model over dual parameters (`p`: the flat components).
struct Random3P(Vec<Dual64>);

impl Random3P {
    fn at<D: Lift>(&self, k: usize) -> D {
        D::from_param(self.0[k])
    }
}

impl ParamModel for Random3P {
    fn mass<D: Lift>(&self, q: &[D]) -> DMatrix<D> {
        let (a, b) = (mat::<D>(&self.0[0..9]), mat::<D>(&self.0[9..18]));
        let g = DMatrix::from_fn(3, 3, |i, j| {
            (q[j] + self.at::<D>(18 + i)).sin() * b[(i, j)] + a[(i, j)]
        });
        &g * g.transpose() + DMatrix::<D>::identity(3, 3) * self.at::<D>(21)
    }
    fn gyric<D: Lift>(&self, q: &[D]) -> DVector<D> {
        let kk = mat::<D>(&self.0[22..31]);
        DVector::from_fn(3, |i, _| {
            let mut s = q[i] * q[i] * self.at::<D>(31 + i);
            for (j, qj) in q.iter().enumerate() {
                s += qj.cos() * kk[(i, j)];
            }
            s
        })
    }
    fn t0<D: Lift>(&self, q: &[D]) -> D {
        let mut s = D::from(0.0);
        for i in 0..3 {
            s += q[i].sin() * q[(i + 1) % 3] * self.at::<D>(31 + i);
        }
        s + (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) * self.at::<D>(21) * 0.5
    }
    fn forces<D: Lift>(&self, t: f64, q: &[D], qd: &[D]) -> DVector<D> {
        let damp = mat::<D>(&self.0[34..43]);
        DVector::from_fn(3, |i, _| {
            let mut s = -q[i] * self.at::<D>(43 + i)
                + self.at::<D>(31 + i) * t.sin()
                + self.at::<D>(46 + i)
                + qd[i] * qd[(i + 1) % 3];
            for (j, &v) in qd.iter().enumerate() {
                s -= v * damp[(i, j)];
            }
            s
        })
    }
}

// ---------------------------------------------------------------------------------------------
// The spacecraft: jp (3×3), mass, mu, n, kd; no inputs.

fn spacecraft_flat(p: &spacecraft::SpacecraftParams) -> Vec<f64> {
    let mut v: Vec<f64> = p.jp.iter().flatten().copied().collect();
    v.extend([p.mass, p.mu, p.n, p.kd]);
    v
}

fn spacecraft_unflat(v: &[f64]) -> spacecraft::Spacecraft {
    let p = spacecraft::SpacecraftParams {
        jp: m3(&v[0..9]),
        mass: v[9],
        mu: v[10],
        n: v[11],
        kd: v[12],
    };
    spacecraft::Spacecraft::new(p, spacecraft::SpacecraftInputs {})
}

struct SpacecraftP(Vec<Dual64>);

impl SpacecraftP {
    fn at<D: Lift>(&self, k: usize) -> D {
        D::from_param(self.0[k])
    }
    fn wbar<D: Lift>(&self, s: &[D]) -> DVector<D> {
        SpacecraftRef::c1(s).column(2).into_owned() * self.at::<D>(11)
    }
}

impl ParamModel for SpacecraftP {
    fn mass<D: Lift>(&self, q: &[D]) -> DMatrix<D> {
        let b = SpacecraftRef::bp(&q[..3]);
        let jr = b.transpose() * mat::<D>(&self.0[0..9]) * &b;
        let mut j = DMatrix::<D>::identity(6, 6) * self.at::<D>(9);
        j.view_mut((0, 0), (3, 3)).copy_from(&jr);
        j
    }
    fn gyric<D: Lift>(&self, q: &[D]) -> DVector<D> {
        let b = SpacecraftRef::bp(&q[..3]);
        let kr = b.transpose() * mat::<D>(&self.0[0..9]) * self.wbar(&q[..3]);
        let mut k = DVector::from_element(6, D::from(0.0));
        k.rows_mut(0, 3).copy_from(&kr);
        k
    }
    fn t0<D: Lift>(&self, q: &[D]) -> D {
        let w = self.wbar(&q[..3]);
        (w.transpose() * mat::<D>(&self.0[0..9]) * &w)[(0, 0)] * 0.5
    }
    fn forces<D: Lift>(&self, _t: f64, q: &[D], qd: &[D]) -> DVector<D> {
        let (mass, mu, kd) = (self.at::<D>(9), self.at::<D>(10), self.at::<D>(12));
        let (s, sd) = (&q[..3], &qd[..3]);
        let x = DVector::from_column_slice(&q[3..]);
        let v = DVector::from_column_slice(&qd[3..]);
        let r = norm_d(&x);
        let a1 = &x / r;
        let h = cross_d(&x, &v);
        let a3 = &h / norm_d(&h);
        let a2 = cross_d(&a3, &a1);
        let c2 = DMatrix::from_rows(&[a1.transpose(), a2.transpose(), a3.transpose()]);
        let a = SpacecraftRef::c1(s) * c2 * &x / r;
        let jp = mat::<D>(&self.0[0..9]);
        let b = SpacecraftRef::bp(s);
        let wp = &b * DVector::from_column_slice(sd) + self.wbar(s);
        let torque = cross_d(&a, &(&jp * &a)) * (r.powi(3).recip() * mu * 3.0) - wp * kd;
        let fm = b.transpose() * torque;
        let force = &x * (r.powi(3).recip() * (-mu * mass));
        DVector::from_iterator(6, fm.iter().chain(force.iter()).copied())
    }
}

// ---------------------------------------------------------------------------------------------
// The wheels: jb (3×3), ja, jt; inputs m_ext (3), u (3).

fn wheels_flat(p: &wheels::WheelsParams, inp: &wheels::WheelsInputs) -> Vec<f64> {
    let mut v: Vec<f64> = p.jb.iter().flatten().copied().collect();
    v.extend([p.ja, p.jt]);
    v.extend(&inp.m_ext);
    v.extend(&inp.u);
    v
}

fn wheels_unflat(v: &[f64]) -> wheels::Wheels {
    let p = wheels::WheelsParams {
        jb: m3(&v[0..9]),
        ja: v[9],
        jt: v[10],
    };
    let inp = wheels::WheelsInputs {
        m_ext: v3(&v[11..14]),
        u: v3(&v[14..17]),
    };
    wheels::Wheels::new(p, inp)
}

struct WheelsP(Vec<Dual64>);

impl ParamModel for WheelsP {
    fn mass<D: Lift>(&self, q: &[D]) -> DMatrix<D> {
        let (ja, jt) = (D::from_param(self.0[9]), D::from_param(self.0[10]));
        let b = WheelsRef::bp(&q[..3]);
        let jprime = mat::<D>(&self.0[0..9]) + DMatrix::identity(3, 3) * (ja + jt * 2.0);
        let mut j = DMatrix::<D>::identity(6, 6) * ja;
        j.view_mut((0, 0), (3, 3))
            .copy_from(&(b.transpose() * jprime * &b));
        j.view_mut((0, 3), (3, 3)).copy_from(&(b.transpose() * ja));
        j.view_mut((3, 0), (3, 3)).copy_from(&(&b * ja));
        j
    }
    fn gyric<D: Lift>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(6, D::from(0.0))
    }
    fn t0<D: Lift>(&self, _q: &[D]) -> D {
        D::from(0.0)
    }
    fn forces<D: Lift>(&self, _t: f64, q: &[D], _qd: &[D]) -> DVector<D> {
        let m_ext = DVector::from_iterator(3, self.0[11..14].iter().map(|&x| D::from_param(x)));
        let fm = WheelsRef::bp(&q[..3]).transpose() * m_ext;
        let u = self.0[14..17].iter().map(|&x| D::from_param(x));
        DVector::from_iterator(6, fm.iter().copied().chain(u))
    }
}

// ---------------------------------------------------------------------------------------------
// The checks.

/// The column names the documented order gives for declarations `(name, rows, cols)` (a scalar
/// 0 × 0, a vector n × 0).
fn expected_columns(decls: &[(&str, usize, usize)]) -> Vec<String> {
    let mut out = Vec::new();
    for &(n, r, c) in decls {
        match (r, c) {
            (0, _) => out.push(n.to_string()),
            (r, 0) => out.extend((0..r).map(|i| format!("{n}[{i}]"))),
            (r, c) => {
                for i in 0..r {
                    out.extend((0..c).map(|j| format!("{n}[{i}][{j}]")));
                }
            }
        }
    }
    out
}

/// Checks `jac` (the generated ∂ẏ/∂p at (t, y), D × P) against the dual-number reference built by
/// `model(seeded flat)` and central differences of `rhs(flat)`; returns the worst relative
/// errors (AD, differences).
#[allow(clippy::too_many_arguments)]
fn check<R: ParamModel>(
    what: &str,
    jac: &[Vec<f64>],
    flat: &[f64],
    sigma: &[f64],
    t: f64,
    y: &[f64],
    model: impl Fn(Vec<Dual64>) -> R,
    rhs: impl Fn(&[f64]) -> Vec<f64>,
) -> (f64, f64) {
    let (d, m, p) = (y.len(), y.len() / 2, flat.len());
    let scale: Vec<f64> = (0..p).map(|j| flat[j].abs().max(sigma[j])).collect();
    let scaled = |cols: &[Vec<f64>]| -> Vec<Vec<f64>> {
        (0..d)
            .map(|i| (0..p).map(|j| cols[j][i] * scale[j]).collect())
            .collect()
    };
    let gen: Vec<Vec<f64>> = (0..p).map(|j| jac.iter().map(|r| r[j]).collect()).collect();
    let gen = scaled(&gen);
    let ad: Vec<Vec<f64>> = (0..p)
        .map(|j| {
            let wd = wdot_p(&model(seeded(flat, j)), t, y);
            let mut col = vec![0.0; m];
            col.extend(wd.iter().map(|x| x.eps));
            col
        })
        .collect();
    let ad_err = assert_rows(&gen, &scaled(&ad), 1e-12, &format!("{what}: vs AD"));
    let fd: Vec<Vec<f64>> = (0..p)
        .map(|j| {
            let h = f64::EPSILON.cbrt() * scale[j];
            let (mut fp, mut fm) = (flat.to_vec(), flat.to_vec());
            fp[j] += h;
            fm[j] -= h;
            let step = fp[j] - fm[j];
            let (a, b) = (rhs(&fp), rhs(&fm));
            a.iter().zip(&b).map(|(x, y)| (x - y) / step).collect()
        })
        .collect();
    let fd_err = assert_rows(&gen, &scaled(&fd), 1e-8, &format!("{what}: vs differences"));
    (ad_err, fd_err)
}

fn rows<const P: usize, const D: usize>(j: &[[f64; P]; D]) -> Vec<Vec<f64>> {
    j.iter().map(|r| r.to_vec()).collect()
}

#[test]
fn random3_param_jacobian_matches_dual_numbers_and_differences() {
    let cols = expected_columns(&[
        ("a", 3, 3),
        ("b", 3, 3),
        ("c", 3, 0),
        ("d", 0, 0),
        ("kk", 3, 3),
        ("e", 3, 0),
        ("damp", 3, 3),
        ("s", 3, 0),
        ("u", 3, 0),
    ]);
    assert_eq!(random3::Random3::PARAM_JACOBIAN_COLUMNS.to_vec(), cols);
    let mut rng = ChaCha8Rng::seed_from_u64(131);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let (gen, r) = random3_model(&mut rng);
        let flat = random3_flat(&gen.params, &r.u);
        let q = rvec(&mut rng, -1.0, 1.0);
        let w = rvec(&mut rng, -1.0, 1.0);
        let y = [q[0], q[1], q[2], w[0], w[1], w[2]];
        let t = rng.gen_range(0.0..10.0);
        let mut jac = [[f64::NAN; 49]; 6];
        gen.rhs_param_jacobian(t, &y, &mut jac).unwrap();
        let e = check(
            "random3",
            &rows(&jac),
            &flat,
            &[0.3; 49],
            t,
            &y,
            Random3P,
            |v| {
                let mut out = [0.0; 6];
                random3_unflat(v).rhs(t, &y, &mut out).unwrap();
                out.to_vec()
            },
        );
        worst = (worst.0.max(e.0), worst.1.max(e.1));
    }
    println!("random3 ∂ẏ/∂p worst relative errors (AD, differences): {worst:?}");
}

#[test]
fn spacecraft_param_jacobian_matches_dual_numbers_and_differences() {
    let cols = expected_columns(&[
        ("jp", 3, 3),
        ("mass", 0, 0),
        ("mu", 0, 0),
        ("n", 0, 0),
        ("kd", 0, 0),
    ]);
    assert_eq!(
        spacecraft::Spacecraft::PARAM_JACOBIAN_COLUMNS.to_vec(),
        cols
    );
    let mut rng = ChaCha8Rng::seed_from_u64(141);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let p = spacecraft_params(&mut rng);
        let gen = spacecraft::Spacecraft::new(p, spacecraft::SpacecraftInputs {});
        let flat = spacecraft_flat(&p);
        let (q, w) = spacecraft_state(&mut rng, p.mu);
        let mut y = [0.0; 12];
        y[..6].copy_from_slice(&q);
        y[6..].copy_from_slice(&w);
        let t = rng.gen_range(0.0..7000.0);
        let mut jac = [[f64::NAN; 13]; 12];
        gen.rhs_param_jacobian(t, &y, &mut jac).unwrap();
        // Inertias ~100, off-diagonal products ~1; n ~1e-3 and kd 0.1 at their own size.
        let mut sigma = [1.0; 13];
        sigma[11] = 1e-4;
        sigma[12] = 1e-2;
        let e = check(
            "spacecraft",
            &rows(&jac),
            &flat,
            &sigma,
            t,
            &y,
            SpacecraftP,
            |v| {
                let mut out = [0.0; 12];
                spacecraft_unflat(v).rhs(t, &y, &mut out).unwrap();
                out.to_vec()
            },
        );
        worst = (worst.0.max(e.0), worst.1.max(e.1));
    }
    println!("spacecraft ∂ẏ/∂p worst relative errors (AD, differences): {worst:?}");
}

#[test]
fn wheels_param_jacobian_matches_dual_numbers_and_differences() {
    let cols = expected_columns(&[
        ("jb", 3, 3),
        ("ja", 0, 0),
        ("jt", 0, 0),
        ("m_ext", 3, 0),
        ("u", 3, 0),
    ]);
    assert_eq!(wheels::Wheels::PARAM_JACOBIAN_COLUMNS.to_vec(), cols);
    let mut rng = ChaCha8Rng::seed_from_u64(151);
    let mut worst = (0.0f64, 0.0f64);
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
        let flat = wheels_flat(&p, &inp);
        let mut y = [0.0; 12];
        for (k, x) in y.iter_mut().enumerate() {
            *x = match k {
                0..=2 => rng.gen_range(-1.0..1.0),
                3..=5 => rng.gen_range(-3.0..3.0),
                _ => rng.gen_range(-0.5..0.5),
            };
        }
        let t = rng.gen_range(0.0..10.0);
        let mut jac = [[f64::NAN; 17]; 12];
        gen.rhs_param_jacobian(t, &y, &mut jac).unwrap();
        let e = check(
            "wheels",
            &rows(&jac),
            &flat,
            &[1.0; 17],
            t,
            &y,
            WheelsP,
            |v| {
                let mut out = [0.0; 12];
                wheels_unflat(v).rhs(t, &y, &mut out).unwrap();
                out.to_vec()
            },
        );
        worst = (worst.0.max(e.0), worst.1.max(e.1));
    }
    println!("wheels ∂ẏ/∂p worst relative errors (AD, differences): {worst:?}");
}
