//! Shared checks of the model corpus (`tests/tests/corpus.rs`): a slice view of a generated model
//! ([`Generated`], implemented by [`impl_generated!`]), the comparison with the runtime's
//! automatic-differentiation reference at random states (and, for the models generated with
//! their Jacobians, those against central differences), both routes integrated with DOP853,
//! energy conservation and the fictitious (padded) coordinates; plus the building blocks of the
//! reference models (Σ m JᵀJ mass matrices, gradients of potentials by dual numbers).

pub mod long_run;

use cayley_runtime::ode::{dop853, Options, Solution};
use cayley_runtime::reference::{
    self as rf, cayley_rhs, lagrange_qddot, omega_from_qdot, LagrangianModel, Padded,
};
use cayley_runtime::{OdeSystem, RhsError};
use nalgebra::{DMatrix, DVector};
use num_dual::{Dual64, DualNum};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Relative tolerance of the generated code against the reference at one state.
pub const TOL: f64 = 1e-12;

/// ‖a − b‖∞ ≤ tol·max(‖b‖∞, floor) (relative in the max norm), with the worst component.
#[track_caller]
pub fn assert_close_tol(a: &[f64], b: &[f64], tol: f64, floor: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(floor, |m, x| m.max(x.abs()));
    let (err, at) = a
        .iter()
        .zip(b)
        .enumerate()
        .fold((0.0f64, 0), |(m, k), (i, (x, y))| {
            let e = (x - y).abs();
            if e > m || e.is_nan() {
                (e, i)
            } else {
                (m, k)
            }
        });
    assert!(
        err <= tol * scale,
        "{what}: relative error {:e} at index {at} (tolerance {tol:e})\n  got       {a:?}\n  expected  {b:?}",
        err / scale
    );
}

/// [`assert_close_tol`] at [`TOL`] with no floor.
#[track_caller]
pub fn assert_close(a: &[f64], b: &[f64], what: &str) {
    assert_close_tol(a, b, TOL, 0.0, what);
}

/// What the corpus tests use of a generated model type, over slices (q, ω, q̇ of length M, the
/// padded count). `D` = 2M is the state length.
pub trait Generated<const D: usize>: OdeSystem<D> {
    /// The number of real (not fictitious) coordinates.
    fn dof(&self) -> usize;
    /// The generated ordinary Lagrange right-hand side, state [q; q̇].
    fn lagrange(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError>;
    /// The generated q̇ = A(q)ω.
    fn qdot(&self, q: &[f64], w: &[f64]) -> Vec<f64>;
    /// The generated T(q, q̇).
    fn kinetic(&self, q: &[f64], qd: &[f64]) -> f64;
    /// The indices of the declared `angles` (the generated `ANGLES`).
    fn angles(&self) -> &'static [usize];
    /// The generated `rhs_jacobian` at y = [q; ω] and `lagrange_jacobian` at yl = [q; q̇], rows
    /// of D; `None` for a model generated without Jacobians.
    fn jacobians(&self, t: f64, y: &[f64; D], yl: &[f64; D]) -> Option<[Vec<Vec<f64>>; 2]>;
}

/// Implements [`Generated`] for a generated model type (by its inherent methods), with
/// `jacobians` for one generated with its Jacobians.
macro_rules! impl_generated {
    ($ty:ty) => {
        impl_generated!(@impl $ty, |_gen: &$ty, _t: f64, _y, _yl| None);
    };
    ($ty:ty, jacobians) => {
        impl_generated!(@impl $ty, |gen: &$ty, t: f64, y, yl| {
            const D: usize = 2 * <$ty>::M;
            let mut jc = [[f64::NAN; D]; D];
            let mut jl = [[f64::NAN; D]; D];
            gen.rhs_jacobian(t, y, &mut jc).unwrap();
            gen.lagrange_jacobian(t, yl, &mut jl).unwrap();
            let rows = |j: &[[f64; D]; D]| j.iter().map(|r| r.to_vec()).collect();
            Some([rows(&jc), rows(&jl)])
        });
    };
    (@impl $ty:ty, $jacobians:expr) => {
        impl $crate::corpus_support::Generated<{ 2 * <$ty>::M }> for $ty {
            fn dof(&self) -> usize {
                <$ty>::DOF
            }
            fn lagrange(
                &self,
                t: f64,
                y: &[f64; 2 * <$ty>::M],
                dydt: &mut [f64; 2 * <$ty>::M],
            ) -> Result<(), ::cayley_runtime::RhsError> {
                <$ty>::lagrange_rhs(self, t, y, dydt)
            }
            fn qdot(&self, q: &[f64], w: &[f64]) -> Vec<f64> {
                <$ty>::qdot_from_omega(self, q.try_into().unwrap(), w.try_into().unwrap()).to_vec()
            }
            fn kinetic(&self, q: &[f64], qd: &[f64]) -> f64 {
                <$ty>::kinetic_energy(self, q.try_into().unwrap(), qd.try_into().unwrap())
            }
            fn angles(&self) -> &'static [usize] {
                &<$ty>::ANGLES
            }
            fn jacobians(
                &self,
                t: f64,
                y: &[f64; 2 * <$ty>::M],
                yl: &[f64; 2 * <$ty>::M],
            ) -> Option<[Vec<Vec<f64>>; 2]> {
                ($jacobians)(self, t, y, yl)
            }
        }
    };
}

/// The generated Lagrange route as an [`OdeSystem`] (state [q; q̇]).
struct LagrangeRoute<'a, G>(&'a G);

impl<const D: usize, G: Generated<D>> OdeSystem<D> for LagrangeRoute<'_, G> {
    fn rhs(&self, t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        self.0.lagrange(t, y, dydt)
    }
}

/// [a; b] as an array of length D.
pub fn join<const D: usize>(a: &[f64], b: &[f64]) -> [f64; D] {
    let mut y = [0.0; D];
    y[..a.len()].copy_from_slice(a);
    y[a.len()..].copy_from_slice(b);
    y
}

/// The generated `rhs` (Cayley form) and `lagrange_rhs` against the reference at one state
/// (t, q, q̇) of the padded coordinates (fictitious ones included, at any value): the Cayley RHS
/// at [q; ω] with ω = A(q)⁻¹q̇ (reference kinematics) against `reference::cayley_rhs`, the
/// Lagrange RHS at [q; q̇] against `reference::lagrange_qddot`, T against the reference T.
pub fn check_state<const D: usize, G: Generated<D>, R: LagrangianModel>(
    name: &str,
    gen: &G,
    reference: &R,
    t: f64,
    q: &[f64],
    qd: &[f64],
) {
    let padded = Padded::new(reference).unwrap();
    assert_eq!(padded.dof() * 2, D, "{name}: padded size");
    let w = omega_from_qdot(q, qd).unwrap();
    let y = join::<D>(q, w.as_slice());
    let mut dy = [0.0; D];
    // Either code loses up to about cond(J)·cond(A)·ε (the solve with J, then ω̇ = A⁻¹(…)): the
    // tolerance is 1e-12 up to cond(J)·cond(A) = 1e-12/ε ≈ 4500 and that bound beyond (the long
    // chains at angles up to π), never looser than 1e-10.
    let cond_of = |m: DMatrix<f64>| {
        let sv = m.singular_values();
        sv.max() / sv.min()
    };
    let cond = cond_of(padded.mass_matrix::<f64>(q)) * cond_of(rf::a_matrix(q).unwrap());
    let tol = TOL.max(cond * f64::EPSILON);
    assert!(
        tol <= 1e-10,
        "{name}: cond(J)·cond(A) = {cond:e}: no meaningful comparison"
    );
    OdeSystem::rhs(gen, t, &y, &mut dy).unwrap();
    let (qdot_ref, wdot_ref) = cayley_rhs(&padded, t, q, w.as_slice()).unwrap();
    let y_ref = join::<D>(qdot_ref.as_slice(), wdot_ref.as_slice());
    let what = format!("{name}: rhs vs reference Cayley RHS (cond J·cond A = {cond:.0})");
    assert_close_tol(&dy, &y_ref, tol, 0.0, &what);
    let yl = join::<D>(q, qd);
    gen.lagrange(t, &yl, &mut dy).unwrap();
    let qdd = lagrange_qddot(&padded, t, q, qd).unwrap();
    let yl_ref = join::<D>(qd, qdd.as_slice());
    let what = format!("{name}: lagrange_rhs vs reference (cond J·cond A = {cond:.0})");
    assert_close_tol(&dy, &yl_ref, tol, 0.0, &what);
    let t_ref = rf::kinetic_energy(&padded, q, qd).unwrap();
    assert_close(
        &[gen.kinetic(q, qd)],
        &[t_ref],
        &format!("{name}: kinetic_energy"),
    );
    let Some([jc, jl]) = gen.jacobians(t, &y, &yl) else {
        return;
    };
    // Differences lose what the right-hand sides lose over the step: 1e-9 relative where the
    // right-hand sides are good to 1e-12, proportionally looser at worse-conditioned states
    // (the worst seen over the corpus at 1e-12: 2.3e-11, double_pendulum_n3).
    let jtol = 1e-9 * tol / TOL;
    let cayley_ref = |y: &[f64]| {
        let (q, w) = y.split_at(D / 2);
        let (qdot, wdot) = cayley_rhs(&padded, t, q, w).unwrap();
        [qdot.as_slice(), wdot.as_slice()].concat()
    };
    let cayley_gen = |y: &[f64]| {
        let mut dy = [0.0; D];
        OdeSystem::rhs(gen, t, y.try_into().unwrap(), &mut dy).unwrap();
        dy.to_vec()
    };
    let lagrange_ref = |y: &[f64]| {
        let (q, qd) = y.split_at(D / 2);
        [qd, lagrange_qddot(&padded, t, q, qd).unwrap().as_slice()].concat()
    };
    let lagrange_gen = |y: &[f64]| {
        let mut dy = [0.0; D];
        gen.lagrange(t, y.try_into().unwrap(), &mut dy).unwrap();
        dy.to_vec()
    };
    let check = |jac: &[Vec<f64>], at: &[f64; D], f: RightHandSide, what: &str| {
        let fd = richardson_jacobian(at, f);
        for (i, (got, want)) in jac.iter().zip(&fd).enumerate() {
            let what = format!("{name}: {what}, row {i} (cond J·cond A = {cond:.0})");
            assert_close_tol(got, want, jtol, 1e-6, &what);
        }
    };
    check(
        &jc,
        &y,
        &cayley_ref,
        "rhs_jacobian vs differences of the reference",
    );
    check(&jc, &y, &cayley_gen, "rhs_jacobian vs differences of rhs");
    check(
        &jl,
        &yl,
        &lagrange_ref,
        "lagrange_jacobian vs differences of the reference",
    );
    check(
        &jl,
        &yl,
        &lagrange_gen,
        "lagrange_jacobian vs differences of lagrange_rhs",
    );
}

/// A right-hand side as a function of the state, for [`richardson_jacobian`].
type RightHandSide<'a> = &'a dyn Fn(&[f64]) -> Vec<f64>;

/// The Jacobian of `f` at `y` (rows of ∂f_i/∂y) by central differences extrapolated once
/// (Richardson: (4 D(h/2) − D(h)) / 3, truncation O(h⁴)), h = ε^(1/5)·max(1, |y_j|) per column.
fn richardson_jacobian(y: &[f64], f: RightHandSide) -> Vec<Vec<f64>> {
    let central = |j: usize, h: f64| {
        let mut p = y.to_vec();
        let mut m = y.to_vec();
        p[j] += h;
        m[j] -= h;
        let (fp, fm) = (f(&p), f(&m));
        let h2 = p[j] - m[j];
        fp.iter()
            .zip(&fm)
            .map(|(a, b)| (a - b) / h2)
            .collect::<Vec<f64>>()
    };
    let cols: Vec<Vec<f64>> = (0..y.len())
        .map(|j| {
            let h = f64::EPSILON.powf(0.2) * y[j].abs().max(1.0);
            let (d1, d2) = (central(j, h), central(j, h / 2.0));
            d1.iter()
                .zip(&d2)
                .map(|(a, b)| (4.0 * b - a) / 3.0)
                .collect()
        })
        .collect();
    (0..cols[0].len())
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect()
}

/// Uniform samples in [lo, hi).
pub fn uniform(rng: &mut ChaCha8Rng, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

/// [`check_state`] at `count` random states: real coordinates from `state`, fictitious ones
/// uniform in [−1, 1), t in [0, 10).
pub fn check_random_states<const D: usize, G: Generated<D>, R: LagrangianModel>(
    name: &str,
    count: usize,
    rng: &mut ChaCha8Rng,
    mut make: impl FnMut(&mut ChaCha8Rng) -> (G, R),
    mut state: impl FnMut(&mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>),
) {
    for _ in 0..count {
        let (gen, reference) = make(rng);
        let (mut q, mut qd) = state(rng);
        let fict = D / 2 - q.len();
        q.extend(uniform(rng, fict, -1.0, 1.0));
        qd.extend(uniform(rng, fict, -1.0, 1.0));
        let t = rng.gen_range(0.0..10.0);
        check_state(name, &gen, &reference, t, &q, &qd);
    }
}

/// The conserved energy of a model: (q, q̇) of its real coordinates → E.
pub type Energy<'a> = &'a dyn Fn(&[f64], &[f64]) -> f64;

/// Both routes from (q0, q̇0) (real coordinates; the fictitious ones start at rest at zero)
/// integrated with DOP853 at rtol = atol = 1e-12 over [0, tf]: the Cayley form from
/// [q0; A(q0)⁻¹q̇0] (reference kinematics; with the model's state map, so declared angles are
/// wrapped) and the Lagrange equations from [q0; q̇0] (unmapped).
/// Checks: the final q (declared angles modulo 2π) and q̇ (the Cayley route's q̇ = A(q)ω) agree
/// to 1e-9·max(1, |x|); along
/// both trajectories the fictitious q and q̇ stay below 1e-10 and, if given, `energy` stays
/// within 1e-10·max(1, |E0|) of its initial value. Returns the number of accepted steps of the
/// Cayley route.
pub fn check_routes<const D: usize, G: Generated<D>>(
    name: &str,
    gen: &G,
    q0: &[f64],
    qd0: &[f64],
    tf: f64,
    energy: Option<Energy<'_>>,
) -> usize {
    let m = D / 2;
    let dof = gen.dof();
    assert_eq!(q0.len(), dof, "{name}: initial state length");
    let mut q = q0.to_vec();
    let mut qd = qd0.to_vec();
    q.resize(m, 0.0);
    qd.resize(m, 0.0);
    let w0 = omega_from_qdot(&q, &qd).unwrap();
    let opts = Options::<D>::with_tolerances(1e-12, 1e-12);
    let cayley = dop853(gen, 0.0, tf, join::<D>(&q, w0.as_slice()), &opts).unwrap();
    let lagrange = dop853(&LagrangeRoute(gen), 0.0, tf, join::<D>(&q, &qd), &opts).unwrap();
    // Every output point as (t, q, q̇).
    let states = |sol: &Solution<D>, cayley_form: bool| -> Vec<(f64, Vec<f64>, Vec<f64>)> {
        sol.t
            .iter()
            .zip(&sol.y)
            .map(|(&t, y)| {
                let qd = if cayley_form {
                    gen.qdot(&y[..m], &y[m..])
                } else {
                    y[m..].to_vec()
                };
                (t, y[..m].to_vec(), qd)
            })
            .collect()
    };
    let sc = states(&cayley, true);
    let sl = states(&lagrange, false);
    let (tc, qc, qdc) = sc.last().unwrap();
    let (tl, ql, qdl) = sl.last().unwrap();
    // The Cayley route wraps its declared angles (its state map), the Lagrange route does not:
    // the angles are compared modulo 2π.
    let mut qc = qc.clone();
    for &i in gen.angles() {
        qc[i] = ql[i] + angle_difference(qc[i], ql[i]);
    }
    assert_eq!((*tc, *tl), (tf, tf), "{name}: both routes reach tf");
    assert_close_tol(
        &qc,
        ql,
        1e-9,
        1.0,
        &format!("{name}: q(tf), Cayley vs Lagrange"),
    );
    assert_close_tol(
        qdc,
        qdl,
        1e-9,
        1.0,
        &format!("{name}: q̇(tf), Cayley vs Lagrange"),
    );
    for (route, states) in [("Cayley", &sc), ("Lagrange", &sl)] {
        let e0 = energy.map(|e| e(&q0[..dof], &qd0[..dof]));
        for (t, q, qd) in states {
            for i in dof..m {
                assert!(
                    q[i].abs() <= 1e-10 && qd[i].abs() <= 1e-10,
                    "{name} ({route} route): fictitious coordinate {i} left zero at t = {t}: q = {:e}, q̇ = {:e}",
                    q[i],
                    qd[i]
                );
            }
            if let (Some(e), Some(e0)) = (energy, e0) {
                let e1 = e(&q[..dof], &qd[..dof]);
                assert!(
                    (e1 - e0).abs() <= 1e-10 * e0.abs().max(1.0),
                    "{name} ({route} route): energy {e1} at t = {t}, {e0} at t = 0"
                );
            }
        }
    }
    cayley.stats.accepted_steps
}

/// a − b reduced modulo 2π into (−π, π] (computed independently of the runtime's `wrap_angle`).
pub fn angle_difference(a: f64, b: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    let r = (a - b).rem_euclid(tau);
    if r > std::f64::consts::PI {
        r - tau
    } else {
        r
    }
}

/// Σ_k m_k J_kᵀ J_k: the mass matrix of point masses m_k whose positions have the Jacobians J_k
/// (rows: Cartesian components, columns: coordinates).
pub fn gram<D: DualNum<f64> + Copy>(parts: &[(f64, DMatrix<D>)]) -> DMatrix<D> {
    let n = parts[0].1.ncols();
    let mut j = DMatrix::from_element(n, n, D::from(0.0));
    for (m, jk) in parts {
        j += jk.transpose() * jk * D::from(*m);
    }
    j
}

/// ∇V(q) by forward-mode dual numbers (one pass per coordinate).
pub fn gradient(v: impl Fn(&[Dual64]) -> Dual64, q: &[f64]) -> DVector<f64> {
    DVector::from_fn(q.len(), |i, _| {
        let x: Vec<Dual64> = q
            .iter()
            .enumerate()
            .map(|(k, &qk)| Dual64::new(qk, if k == i { 1.0 } else { 0.0 }))
            .collect();
        v(&x).eps
    })
}

/// The Jacobi integral ½ q̇ᵀJq̇ − T0 of the reference plus a potential V: the energy conserved
/// by a model whose forces are −∇V (T + V when K = 0 and T0 = 0).
pub fn jacobi_energy<'a, R: LagrangianModel>(
    reference: &'a R,
    v: impl Fn(&[f64]) -> f64 + 'a,
) -> impl Fn(&[f64], &[f64]) -> f64 + 'a {
    move |q, qd| rf::jacobi_integral(reference, q, qd).unwrap() + v(q)
}
