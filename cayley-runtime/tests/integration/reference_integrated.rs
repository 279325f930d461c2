//! The Cayley-form equations of motion integrated equal the Lagrange equations integrated
//! (converted through A(q)) for random models with q-dependent J, K, T0 at N = 2, 3, 4, and the
//! Jacobi integral of a force-free model is conserved in both.

use crate::reference_support;

use cayley_runtime::reference::{
    cayley_state, dof, jacobi_integral, jacobi_integral_omega, lagrange_state, CayleyRhs,
    LagrangeRhs, LagrangianModel,
};
use cayley_runtime::OdeSystem;
use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;
use reference_support::{dop853_final, rand_vec, rel_err_v, rng, RandomModel};

/// Integrates `sys` from `t0` to `tf` with DOP853 at rtol = 1e-13, atol = 1e-14.
fn integrate<const D: usize, S: OdeSystem<D>>(sys: &S, t0: f64, tf: f64, y0: [f64; D]) -> [f64; D] {
    let (y, steps) = dop853_final(sys, t0, tf, y0, 1e-13, 1e-14);
    eprintln!("DOP853: {steps} accepted steps (D = {D})");
    y
}

fn compare<const M: usize, const D: usize>(seed: u64) {
    assert_eq!(2 * M, D);
    let model = RandomModel::new(M, seed);
    assert_eq!(dof(model.n()), M);
    let mut r = rng(seed + 1000);
    let q0 = rand_vec(&mut r, M, 0.5);
    let qd0 = rand_vec(&mut r, M, 0.5);
    let (qc, wc) = cayley_state(&model, &q0, &qd0).unwrap();
    let mut yl = [0.0; D];
    yl[..M].copy_from_slice(&q0);
    yl[M..].copy_from_slice(&qd0);
    let mut yc = [0.0; D];
    yc[..M].copy_from_slice(qc.as_slice());
    yc[M..].copy_from_slice(wc.as_slice());
    let (t0, tf) = (0.0, 5.0);
    let lag = LagrangeRhs::<_, D>::new(model.clone()).unwrap();
    let cay = CayleyRhs::<_, D>::new(model.clone()).unwrap();
    let yl1 = integrate(&lag, t0, tf, yl);
    let yc1 = integrate(&cay, t0, tf, yc);
    let (q1, qd1) = lagrange_state(&model, &yc1[..M], &yc1[M..]).unwrap();
    let want = DVector::from_column_slice(&yl1);
    let got = DVector::from_iterator(D, q1.iter().chain(qd1.iter()).copied());
    let e = rel_err_v(&got, &want);
    eprintln!("M={M} seed={seed}: Cayley vs Lagrange at t = {tf}: {e:e}");
    assert!(e <= 1e-10, "M={M} seed={seed}: {e:e}");
    // the motion is not trivial
    assert!(rel_err_v(&want, &DVector::from_column_slice(&yl)) > 1e-2);
}

#[test]
fn cayley_and_lagrange_trajectories_agree_n2() {
    compare::<1, 2>(61);
    compare::<1, 2>(62);
}

#[test]
fn cayley_and_lagrange_trajectories_agree_n3() {
    compare::<3, 6>(63);
}

#[test]
fn cayley_and_lagrange_trajectories_agree_n4() {
    compare::<6, 12>(64);
}

/// A force-free model with q-dependent J, K, T0 (the random model's kinetic energy).
struct ForceFree(RandomModel);

impl LagrangianModel for ForceFree {
    fn dof(&self) -> usize {
        self.0.dof()
    }
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        self.0.mass_matrix(q)
    }
    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        self.0.gyric(q)
    }
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        self.0.kinetic_t0(q)
    }
    fn forces(&self, _t: f64, _q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        DVector::zeros(self.0.dof())
    }
}

#[test]
fn jacobi_integral_is_conserved_n3() {
    let model = ForceFree(RandomModel::new(3, 71));
    let mut r = rng(72);
    let q0 = rand_vec(&mut r, 3, 0.5);
    let qd0 = rand_vec(&mut r, 3, 0.5);
    let (qc, wc) = cayley_state(&model, &q0, &qd0).unwrap();
    let mut yc = [0.0; 6];
    yc[..3].copy_from_slice(qc.as_slice());
    yc[3..].copy_from_slice(wc.as_slice());
    let h0 = jacobi_integral(&model, &q0, &qd0).unwrap();
    assert!((jacobi_integral_omega(&model, &yc[..3], &yc[3..]).unwrap() - h0).abs() <= 1e-14);
    let cay = CayleyRhs::<_, 6>::new(model).unwrap();
    let y1 = integrate(&cay, 0.0, 5.0, yc);
    let h1 = jacobi_integral_omega(cay.model(), &y1[..3], &y1[3..]).unwrap();
    eprintln!("Jacobi integral {h0} → {h1}");
    assert!((h1 - h0).abs() <= 1e-10 * h0.abs().max(1.0), "{h0} → {h1}");
}
