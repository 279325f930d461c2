//! Test support shared by the `reference_*` tests: random vectors, a random Lagrangian model with
//! q-dependent J (SPD), K and T0, and matrix helpers.

#![allow(dead_code)] // helpers shared by the modules; not every one is used

use cayley_runtime::reference::LagrangianModel;
use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded random number generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random vector with entries uniform in [−scale, scale].
pub fn rand_vec(rng: &mut ChaCha8Rng, len: usize, scale: f64) -> Vec<f64> {
    (0..len).map(|_| rng.gen_range(-scale..scale)).collect()
}

/// Max-abs norm of a matrix difference relative to max(1, max-abs of `b`).
pub fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    let scale = b.amax().max(1.0);
    (a - b).amax() / scale
}

/// Max-abs norm of a vector difference relative to max(1, max-abs of `b`).
pub fn rel_err_v(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.amax().max(1.0);
    (a - b).amax() / scale
}

/// x·w + φ over any scalar.
fn affine<D: DualNum<f64> + Copy>(q: &[D], w: &[f64], phi: f64) -> D {
    q.iter()
        .zip(w)
        .fold(D::from(phi), |acc, (&x, &c)| acc + x * c)
}

/// A random M-DOF model: J(q) = L(q)L(q)ᵀ + c I with L_ab = a_ab + b_ab sin(w_ab·q + φ_ab),
/// K_a(q) = k_a + s_a cos(v_a·q + ψ_a), T0(q) = t0 + Σ_a u_a sin(z_a·q + θ_a), and forces
/// f = −κ q − d q̇ + F cos(t + β_a) + e (q·q̇) (q-, q̇- and t-dependent).
#[derive(Debug, Clone)]
pub struct RandomModel {
    pub m: usize,
    l_a: Vec<f64>,
    l_b: Vec<f64>,
    l_w: Vec<Vec<f64>>,
    l_phi: Vec<f64>,
    c: f64,
    k0: Vec<f64>,
    ks: Vec<f64>,
    kv: Vec<Vec<f64>>,
    kpsi: Vec<f64>,
    t00: f64,
    tu: Vec<f64>,
    tz: Vec<Vec<f64>>,
    ttheta: Vec<f64>,
    kappa: f64,
    damping: f64,
    force: Vec<f64>,
    beta: Vec<f64>,
    e: Vec<f64>,
}

impl RandomModel {
    pub fn new(m: usize, seed: u64) -> Self {
        let mut r = rng(seed);
        let mm = m * m;
        let vecs = |r: &mut ChaCha8Rng, count: usize| -> Vec<Vec<f64>> {
            (0..count).map(|_| rand_vec(r, m, 1.0)).collect()
        };
        let l_w = vecs(&mut r, mm);
        let kv = vecs(&mut r, m);
        let tz = vecs(&mut r, m);
        Self {
            m,
            l_a: rand_vec(&mut r, mm, 1.0),
            l_b: rand_vec(&mut r, mm, 0.5),
            l_w,
            l_phi: rand_vec(&mut r, mm, 3.0),
            c: 0.5,
            k0: rand_vec(&mut r, m, 1.0),
            ks: rand_vec(&mut r, m, 0.5),
            kv,
            kpsi: rand_vec(&mut r, m, 3.0),
            t00: r.gen_range(-1.0..1.0),
            tu: rand_vec(&mut r, m, 0.5),
            tz,
            ttheta: rand_vec(&mut r, m, 3.0),
            kappa: 0.7,
            damping: 0.1,
            force: rand_vec(&mut r, m, 0.5),
            beta: rand_vec(&mut r, m, 3.0),
            e: rand_vec(&mut r, m, 0.3),
        }
    }
}

impl LagrangianModel for RandomModel {
    fn dof(&self) -> usize {
        self.m
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let m = self.m;
        let l = DMatrix::from_fn(m, m, |a, b| {
            let idx = a * m + b;
            affine(q, &self.l_w[idx], self.l_phi[idx]).sin() * self.l_b[idx] + self.l_a[idx]
        });
        &l * l.transpose() + DMatrix::<D>::identity(m, m) * D::from(self.c)
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        DVector::from_fn(self.m, |a, _| {
            affine(q, &self.kv[a], self.kpsi[a]).cos() * self.ks[a] + self.k0[a]
        })
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        (0..self.m).fold(D::from(self.t00), |acc, a| {
            acc + affine(q, &self.tz[a], self.ttheta[a]).sin() * self.tu[a]
        })
    }

    fn forces(&self, t: f64, q: &[f64], qdot: &[f64]) -> DVector<f64> {
        let qq: f64 = q.iter().zip(qdot).map(|(a, b)| a * b).sum();
        DVector::from_fn(self.m, |a, _| {
            -self.kappa * q[a] - self.damping * qdot[a]
                + self.force[a] * (t + self.beta[a]).cos()
                + self.e[a] * qq
        })
    }
}

/// Integrates `sys` from `t0` to `tf` with DOP853 at the given tolerances and returns the final
/// state and the number of accepted steps.
pub fn dop853_final<const D: usize, S: cayley_runtime::OdeSystem<D>>(
    sys: &S,
    t0: f64,
    tf: f64,
    y0: [f64; D],
    rtol: f64,
    atol: f64,
) -> ([f64; D], usize) {
    use cayley_runtime::ode::{dop853, Options, Tolerance};
    let opts = Options {
        rtol,
        atol: Tolerance::Scalar(atol),
        output_times: Some(vec![tf]),
        ..Default::default()
    };
    let sol = dop853(sys, t0, tf, y0, &opts).unwrap();
    let (t, y) = sol.last().unwrap();
    assert_eq!(t, tf);
    (*y, sol.stats.accepted_steps)
}
