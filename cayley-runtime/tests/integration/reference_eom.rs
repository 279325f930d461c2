//! The Cayley-form equations of motion (Table 2) for a general Lagrangian model, checked
//! pointwise against the ordinary Lagrange equations of the same model, against finite
//! differences of T1 and p, and against the N = 2 closed form of CONVENTIONS.md.

use crate::reference_support;

use cayley_runtime::reference::{
    a_dot, a_matrix, cayley_mass_matrix, cayley_rhs, cayley_state, dof, dt1_dq, dt_dq,
    generalized_force, gyroscopic, jacobi_integral, jacobi_integral_omega, kinetic_energy,
    lagrange_qddot, lagrange_state, momentum, momentum_rate_q, omega_dot, t1, CayleyRhs,
    LagrangeRhs, LagrangianModel, ReferenceError,
};
use cayley_runtime::{OdeSystem, RhsError};
use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;
use reference_support::{rand_vec, rel_err_v, rng, RandomModel};

/// d/dt(A ω) = Ȧ ω + A ω̇ from the Cayley right-hand side, for q̇ = A ω.
fn qddot_from_cayley<Mdl: LagrangianModel>(
    model: &Mdl,
    t: f64,
    q: &[f64],
    w: &[f64],
) -> DVector<f64> {
    let (qdot, wdot) = cayley_rhs(model, t, q, w).unwrap();
    let wv = DVector::from_column_slice(w);
    a_dot(q, qdot.as_slice()).unwrap() * wv + a_matrix(q).unwrap() * wdot
}

#[test]
fn cayley_equals_lagrange_pointwise() {
    let mut r = rng(31);
    for (n, seeds) in [(2, 0..6u64), (3, 10..16), (4, 20..26)] {
        let m = dof(n);
        for seed in seeds {
            let model = RandomModel::new(m, seed);
            let q = rand_vec(&mut r, m, 0.8);
            let w = rand_vec(&mut r, m, 1.0);
            let t = r.gen_range(0.0..3.0);
            let qdot = a_matrix(&q).unwrap() * DVector::from_column_slice(&w);
            let lag = lagrange_qddot(&model, t, &q, qdot.as_slice()).unwrap();
            let cay = qddot_from_cayley(&model, t, &q, &w);
            let e = rel_err_v(&cay, &lag);
            assert!(e <= 1e-12, "N={n} seed={seed}: {e:e}");
            // the energies agree too: T1(q, ω) = T(q, Aω)
            let (t1v, tv) = (
                t1(&model, &q, &w).unwrap(),
                kinetic_energy(&model, &q, qdot.as_slice()).unwrap(),
            );
            assert!((t1v - tv).abs() <= 1e-14 * tv.abs().max(1.0));
            let (h1, h) = (
                jacobi_integral_omega(&model, &q, &w).unwrap(),
                jacobi_integral(&model, &q, qdot.as_slice()).unwrap(),
            );
            assert!((h1 - h).abs() <= 1e-13 * h.abs().max(1.0));
        }
    }
}

use rand::Rng;

/// ∂T1/∂q must be taken at fixed ω: the same formula with ∂T/∂q at fixed q̇ is measurably wrong
/// (so the pointwise test above would catch that mistake).
#[test]
fn fixed_qdot_derivative_is_wrong() {
    let mut r = rng(32);
    let model = RandomModel::new(3, 3);
    let q = rand_vec(&mut r, 3, 0.8);
    let w = rand_vec(&mut r, 3, 1.0);
    let a = a_matrix(&q).unwrap();
    let qdot = &a * DVector::from_column_slice(&w);
    let fixed_w = dt1_dq(&model, &q, &w).unwrap();
    let fixed_qdot = dt_dq(&model, &q, qdot.as_slice()).unwrap();
    assert!(rel_err_v(&fixed_w, &fixed_qdot) > 1e-3);
}

/// Padded models (M < N(N−1)/2): the physical coordinates follow Lagrange's equations and the
/// fictitious ones do not accelerate.
#[test]
fn padded_models_equal_lagrange() {
    let mut r = rng(33);
    for (m, seed) in [(2usize, 40u64), (4, 41), (5, 42)] {
        let model = RandomModel::new(m, seed);
        let n = model.n();
        let mc = dof(n);
        assert!(mc > m);
        let q = rand_vec(&mut r, m, 0.8);
        let qdot = rand_vec(&mut r, m, 1.0);
        let (qc, wc) = cayley_state(&model, &q, &qdot).unwrap();
        assert_eq!(qc.len(), mc);
        let (qb, qdb) = lagrange_state(&model, qc.as_slice(), wc.as_slice()).unwrap();
        assert!(rel_err_v(&qb, &DVector::from_column_slice(&q)) == 0.0);
        assert!(rel_err_v(&qdb, &DVector::from_column_slice(&qdot)) <= 1e-14);
        let lag = lagrange_qddot(&model, 0.7, &q, &qdot).unwrap();
        let cay = qddot_from_cayley(&model, 0.7, qc.as_slice(), wc.as_slice());
        let e = rel_err_v(&cay.rows(0, m).into_owned(), &lag);
        assert!(e <= 1e-12, "M={m}: {e:e}");
        assert!(cay.rows(m, mc - m).amax() <= 1e-13 * lag.amax().max(1.0));
    }
}

/// p = ∂T1/∂ω, ∂T1/∂q (fixed ω) and (∂p/∂q) q̇ against central differences.
#[test]
fn pieces_match_finite_differences() {
    let mut r = rng(34);
    for (m, seed) in [(1usize, 50u64), (3, 51), (6, 52)] {
        let model = RandomModel::new(m, seed);
        let q = rand_vec(&mut r, m, 0.8);
        let w = rand_vec(&mut r, m, 1.0);
        let p = momentum(&model, &q, &w).unwrap();
        let dq = dt1_dq(&model, &q, &w).unwrap();
        let h = 1e-4;
        for s in 0..m {
            let shifted = |x: &[f64], d: f64| {
                let mut y = x.to_vec();
                y[s] += d;
                y
            };
            // T1 is quadratic in ω: its central difference is exact up to rounding.
            let fd_w = (t1(&model, &q, &shifted(&w, h)).unwrap()
                - t1(&model, &q, &shifted(&w, -h)).unwrap())
                / (2.0 * h);
            assert!(
                (fd_w - p[s]).abs() <= 1e-9 * p.amax().max(1.0),
                "M={m} s={s}"
            );
            let fd_q = (t1(&model, &shifted(&q, h), &w).unwrap()
                - t1(&model, &shifted(&q, -h), &w).unwrap())
                / (2.0 * h);
            assert!(
                (fd_q - dq[s]).abs() <= 1e-7 * dq.amax().max(1.0),
                "M={m} s={s}"
            );
        }
        let qdot = a_matrix(&q).unwrap() * DVector::from_column_slice(&w);
        let along =
            |d: f64| -> Vec<f64> { q.iter().zip(qdot.iter()).map(|(a, b)| a + d * b).collect() };
        let fd_p = (momentum(&model, &along(h), &w).unwrap()
            - momentum(&model, &along(-h), &w).unwrap())
            / (2.0 * h);
        let pr = momentum_rate_q(&model, &q, &w).unwrap();
        assert!(rel_err_v(&fd_p, &pr) <= 1e-7, "M={m}");
        // the full balance: (AᵀJA) ω̇ + (∂p/∂q) q̇ + gyroscopic = g
        let wdot = omega_dot(&model, 0.2, &q, &w).unwrap();
        let lhs = cayley_mass_matrix(&model, &q).unwrap() * wdot
            + pr
            + gyroscopic(&w, p.as_slice()).unwrap();
        let g = generalized_force(&model, 0.2, &q, &w).unwrap();
        assert!(rel_err_v(&lhs, &g) <= 1e-13);
    }
}

/// One mass m on a line under a constant force f (N = 2, M = 1).
struct PointMass {
    mass: f64,
    force: f64,
}

impl LagrangianModel for PointMass {
    fn dof(&self) -> usize {
        1
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DMatrix<D> {
        DMatrix::from_element(1, 1, D::from(self.mass))
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(1, D::from(0.0))
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        D::from(0.0)
    }
    fn forces(&self, _t: f64, _q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        DVector::from_element(1, self.force)
    }
}

#[test]
fn n2_one_dof_closed_form() {
    let model = PointMass {
        mass: 2.5,
        force: -0.8,
    };
    assert_eq!(model.n(), 2);
    let sys = CayleyRhs::<_, 2>::new(model).unwrap();
    let (m, f) = (2.5, -0.8);
    for (q, w) in [(0.0, 1.0), (0.7, -0.3), (-2.0, 0.5), (10.0, 0.01)] {
        let mut dy = [0.0; 2];
        sys.rhs(0.0, &[q, w], &mut dy).unwrap();
        let qdot = w * (1.0 + q * q) / 2.0;
        let wdot = 2.0 * f / (m * (1.0 + q * q)) - w * w * q;
        assert!((dy[0] - qdot).abs() <= 4.0 * f64::EPSILON * qdot.abs().max(1e-300));
        assert!(
            (dy[1] - wdot).abs() <= 1e-14 * wdot.abs(),
            "{} vs {}",
            dy[1],
            wdot
        );
    }
}

/// A model whose mass matrix is indefinite.
struct Indefinite;

impl LagrangianModel for Indefinite {
    fn dof(&self) -> usize {
        3
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DMatrix<D> {
        DMatrix::from_diagonal(&DVector::from_vec(vec![
            D::from(1.0),
            D::from(-1.0),
            D::from(2.0),
        ]))
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(3, D::from(0.0))
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        D::from(0.0)
    }
    fn forces(&self, _t: f64, _q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        DVector::zeros(3)
    }
}

#[test]
fn indefinite_mass_matrix_is_a_typed_error() {
    let y = [0.0, 0.0, 0.0, 0.1, 0.2, 0.3];
    let mut dy = [0.0; 6];
    let lag = LagrangeRhs::<_, 6>::new(Indefinite).unwrap();
    assert!(matches!(
        lag.rhs(0.0, &y, &mut dy),
        Err(RhsError::NotPositiveDefinite { pivot: 1, .. })
    ));
    let cay = CayleyRhs::<_, 6>::new(Indefinite).unwrap();
    assert!(matches!(
        cay.rhs(0.0, &y, &mut dy),
        Err(RhsError::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        omega_dot(&Indefinite, 0.0, &[0.0; 3], &[0.1, 0.2, 0.3]),
        Err(ReferenceError::NotPositiveDefinite { .. })
    ));
}

#[test]
fn state_length_is_checked_at_construction() {
    assert!(matches!(
        CayleyRhs::<_, 5>::new(RandomModel::new(3, 1)),
        Err(ReferenceError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        LagrangeRhs::<_, 4>::new(RandomModel::new(3, 1)),
        Err(ReferenceError::DimensionMismatch { .. })
    ));
    // M = 2 pads to N = 3: the Cayley state has 2·3 components, the Lagrange state 2·2.
    assert!(CayleyRhs::<_, 6>::new(RandomModel::new(2, 1)).is_ok());
    assert!(LagrangeRhs::<_, 4>::new(RandomModel::new(2, 1)).is_ok());
    assert!(momentum(&RandomModel::new(3, 1), &[0.0; 2], &[0.0; 2]).is_err());
}

#[test]
fn non_finite_state_is_a_typed_error() {
    let mut dy = [0.0; 6];
    let y = [0.1, f64::NAN, 0.0, 0.1, 0.2, 0.3];
    let cay = CayleyRhs::<_, 6>::new(RandomModel::new(3, 2)).unwrap();
    assert!(matches!(
        cay.rhs(0.0, &y, &mut dy),
        Err(RhsError::Domain(_))
    ));
    let lag = LagrangeRhs::<_, 6>::new(RandomModel::new(3, 2)).unwrap();
    assert!(matches!(
        lag.rhs(0.0, &y, &mut dy),
        Err(RhsError::Domain(_))
    ));
    assert!(matches!(
        lagrange_qddot(&RandomModel::new(3, 2), 0.0, &y[..3], &y[3..]),
        Err(ReferenceError::NonFinite(_))
    ));
}
