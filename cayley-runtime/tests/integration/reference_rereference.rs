//! The free N-D rigid body without limit ([`RereferencedRigidBody`]): its right-hand side is the
//! direct Lax-form one, the body rate does not depend on the reference rotation (so ω survives a
//! re-reference), the map keeps the attitude, and runs of N = 4 and N = 5 to t = 1000 keep the
//! invariants, an orthogonal attitude that agrees with an independent integration of Ċ = −ΩC,
//! and the conserved spatial angular momentum CᵀLC — while the same runs without the map fail.

use crate::reference_support;

use cayley_runtime::ode::{dop853, IntegrationError, Options, Solution};
use cayley_runtime::reference::{
    a_matrix, cayley, cayley_generic, skew, Chi, RereferencedRigidBody, RigidBody, RigidBodyRhs,
};
use cayley_runtime::{OdeSystem, RhsError, Unmapped};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
use reference_support::{rand_vec, rel_err, rng};

fn body(n: usize, seed: u64) -> RigidBody {
    let mut r = rng(seed);
    let lambda: Vec<f64> = rand_vec(&mut r, n, 1.0).iter().map(|x| 1.5 + x).collect();
    RigidBody::new(&lambda).unwrap()
}

fn to_dmatrix<const N: usize>(c: &[[f64; N]; N]) -> DMatrix<f64> {
    DMatrix::from_fn(N, N, |i, j| c[i][j])
}

fn to_array<const N: usize>(c: &DMatrix<f64>) -> [[f64; N]; N] {
    std::array::from_fn(|i| std::array::from_fn(|j| c[(i, j)]))
}

/// A random rotation (the Cayley transform of a random q).
fn random_rotation<const N: usize>(seed: u64) -> [[f64; N]; N] {
    let m = N * (N - 1) / 2;
    to_array(&cayley(&rand_vec(&mut rng(seed), m, 1.5)).unwrap())
}

fn pointwise<const N: usize, const D: usize, const D2: usize>(seed: u64) {
    let b = body(N, seed);
    let m = N * (N - 1) / 2;
    let sys = RereferencedRigidBody::<N, D>::new(b.clone()).unwrap();
    let mut r = rng(seed + 1);
    let (q, w) = (rand_vec(&mut r, m, 0.8), rand_vec(&mut r, m, 1.0));
    let y = sys.state(&q, &w, &random_rotation::<N>(seed + 2)).unwrap();
    let mut dy = [0.0; D];
    sys.rhs(0.0, &y, &mut dy).unwrap();
    // The direct [q; ω] right-hand side (q̇ = A(q)ω by the χ contraction of Eq. 10).
    let mut y2 = [0.0; D2];
    y2.copy_from_slice(&y[..2 * m]);
    let mut want = [0.0; D2];
    RigidBodyRhs::<D2>::new(b)
        .unwrap()
        .rhs(0.0, &y2, &mut want)
        .unwrap();
    let scale = want.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    for j in 0..2 * m {
        assert!(
            (dy[j] - want[j]).abs() <= 1e-14 * scale,
            "N={N} [{j}]: {} vs {}",
            dy[j],
            want[j]
        );
    }
    assert!(dy[2 * m..].iter().all(|&v| v == 0.0));
    // Its C(q) is Eq. (4).
    let c = to_dmatrix(&sys.cayley(&q).unwrap());
    assert!(rel_err(&c, &cayley(&q).unwrap()) <= 1e-14);
}

#[test]
fn rhs_is_the_direct_lax_form() {
    pointwise::<4, 28, 12>(1);
    pointwise::<5, 45, 20>(2);
    assert!(RereferencedRigidBody::<4, 27>::new(body(4, 1)).is_err());
    assert!(RereferencedRigidBody::<5, 28>::new(body(4, 1)).is_err());
    let ok = RereferencedRigidBody::<4, 28>::new(body(4, 1)).unwrap();
    assert!(ok.clone().with_threshold(0.0).is_err() && ok.with_threshold(f64::NAN).is_err());
}

/// Ω = −Ċ Cᵀ of C = C(q) C_ref along q̇ = A(q) ω is skew(ω) whatever C_ref is (Ċ(q) exactly by
/// dual numbers), which is why ω is kept by a re-reference.
fn rate_is_reference_free<const N: usize>(seed: u64) {
    let m = N * (N - 1) / 2;
    let chi = Chi::new(N).unwrap();
    let mut r = rng(seed);
    let (q, w) = (rand_vec(&mut r, m, 0.8), rand_vec(&mut r, m, 1.0));
    let qdot = a_matrix(&q).unwrap() * DVector::from_column_slice(&w);
    let qd: Vec<Dual64> = q
        .iter()
        .zip(qdot.iter())
        .map(|(&v, &d)| Dual64::new(v, d))
        .collect();
    let cq = cayley_generic(&chi, &qd).unwrap();
    let (c, cdot) = (cq.map(|x| x.re), cq.map(|x| x.eps));
    for c_ref in [
        DMatrix::identity(N, N),
        to_dmatrix(&random_rotation::<N>(seed + 5)),
    ] {
        let omega = -(&cdot * &c_ref) * (&c * &c_ref).transpose();
        let want = skew(&w).unwrap();
        assert!(
            rel_err(&omega, &want) <= 1e-13,
            "N={N}: {:e}",
            rel_err(&omega, &want)
        );
    }
}

#[test]
fn body_rate_does_not_depend_on_the_reference() {
    rate_is_reference_free::<4>(3);
    rate_is_reference_free::<5>(4);
}

/// The map leaves the attitude and ω alone, zeroes q, and maps only above the threshold.
#[test]
fn rereferencing_keeps_the_attitude() {
    let sys = RereferencedRigidBody::<5, 45>::new(body(5, 5)).unwrap();
    let mut r = rng(6);
    let (q, w) = (rand_vec(&mut r, 10, 1.0), rand_vec(&mut r, 10, 1.0));
    let c_ref = random_rotation::<5>(7);
    let y = sys.state(&q, &w, &c_ref).unwrap();
    assert!(q.iter().map(|v| v * v).sum::<f64>() > 1.0);
    let before = to_dmatrix(&sys.attitude(&y).unwrap());
    let mut z = y;
    assert!(sys.map_state(0.0, &mut z));
    assert!(z[..10].iter().all(|&v| v == 0.0) && z[10..20] == y[10..20]);
    let after = to_dmatrix(&sys.attitude(&z).unwrap());
    assert!(rel_err(&after, &before) <= 1e-14);
    // The independent product C(q) C_ref of Eq. (4).
    let want = cayley(&q).unwrap() * to_dmatrix(&c_ref);
    assert!(rel_err(&after, &want) <= 1e-14);
    assert!(!sys.map_state(0.0, &mut z), "mapping twice must do nothing");
    let small: Vec<f64> = q.iter().map(|v| v * 0.2).collect();
    let mut inside = sys.state(&small, &w, &c_ref).unwrap();
    assert!(!sys.map_state(0.0, &mut inside));
}

/// The independent attitude: [ω; vec(C)] with Ċ = −ΩC (the definition Ω = −ĊCᵀ) and the Lax
/// equation L̇ = LΩ − ΩL written out on arrays (no Cayley parameters, no map, no code of the
/// system under test).
struct MatrixAttitude<const N: usize> {
    lambda: [f64; N],
    /// (i, k, χ^j_ik) of component j.
    pairs: Vec<(usize, usize, f64)>,
}

impl<const N: usize> MatrixAttitude<N> {
    fn new(b: &RigidBody) -> Self {
        let chi = Chi::new(N).unwrap();
        Self {
            lambda: std::array::from_fn(|i| b.lambda()[i]),
            pairs: (0..chi.dof()).map(|j| chi.pair(j).unwrap()).collect(),
        }
    }
}

fn mul<const N: usize>(a: &[[f64; N]; N], b: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            for j in 0..N {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}

impl<const N: usize, const D: usize> OdeSystem<D> for MatrixAttitude<N> {
    fn rhs(&self, _t: f64, y: &[f64; D], dy: &mut [f64; D]) -> Result<(), RhsError> {
        let m = self.pairs.len();
        let (mut om, mut l, mut c) = ([[0.0; N]; N], [[0.0; N]; N], [[0.0; N]; N]);
        for (j, &(i, k, v)) in self.pairs.iter().enumerate() {
            om[i][k] = v * y[j];
            om[k][i] = -v * y[j];
        }
        for i in 0..N {
            for k in 0..N {
                l[i][k] = (self.lambda[i] + self.lambda[k]) * om[i][k];
                c[i][k] = y[m + i * N + k];
            }
        }
        let (lo, ol, oc) = (mul(&l, &om), mul(&om, &l), mul(&om, &c));
        for (j, &(i, k, v)) in self.pairs.iter().enumerate() {
            // ṗ_j = vec(L̇)_j = ½ (χ^j_ik L̇_ik + χ^j_ki L̇_ki), ω̇_j = ṗ_j / (λ_i + λ_k).
            let ldot = |a: usize, b: usize| lo[a][b] - ol[a][b];
            dy[j] = 0.5 * v * (ldot(i, k) - ldot(k, i)) / (self.lambda[i] + self.lambda[k]);
        }
        for i in 0..N {
            for k in 0..N {
                dy[m + i * N + k] = -oc[i][k];
            }
        }
        Ok(())
    }
}

fn trace_pow(l: &DMatrix<f64>, k: u32) -> f64 {
    (0..k)
        .fold(DMatrix::identity(l.nrows(), l.nrows()), |p, _| p * l)
        .trace()
}

const T_END: f64 = 1000.0;
/// Body rates uniform in [−RATE, RATE]: some 30 turns by T_END and hundreds of re-references
/// (what matters is the number of turns, not the time unit; lower rates keep the debug-build
/// test short).
const RATE: f64 = 0.3;
const RTOL: f64 = 1e-12;
const ATOL: f64 = 1e-14;

fn opts<const D: usize>(max_steps: usize) -> Options<D> {
    Options {
        output_times: Some((0..=1000).map(|i| i as f64 * T_END / 1000.0).collect()),
        max_steps,
        ..Options::with_tolerances(RTOL, ATOL)
    }
}

/// Worst errors of a run of the re-referenced body against the invariants and the independent
/// attitude `reference` (output points of both at the same times).
#[derive(Debug, Default)]
struct Errors {
    invariants: [f64; 3],
    spatial_momentum: f64,
    orthogonality: f64,
    attitude: f64,
    max_q: f64,
}

impl Errors {
    fn summary(&self) -> String {
        let [e, t2, t4] = self.invariants;
        format!(
            "invariants {e:.1e} {t2:.1e} {t4:.1e}, spatial momentum {:.1e}, orthogonality \
             {:.1e}, attitude vs Ċ = −ΩC {:.1e}, max |q| {:.2}",
            self.spatial_momentum, self.orthogonality, self.attitude, self.max_q
        )
    }
}

fn errors<const N: usize, const D: usize, const D2: usize>(
    sys: &RereferencedRigidBody<N, D>,
    sol: &Solution<D>,
    reference: &Solution<D2>,
) -> Errors {
    let (b, m) = (sys.body(), sys.dof());
    let inv = |w: &[f64]| {
        let l = b.angular_momentum(w).unwrap();
        (
            [b.energy(w).unwrap(), trace_pow(&l, 2), trace_pow(&l, 4)],
            l,
        )
    };
    let (inv0, l0) = inv(&sol.y[0][m..2 * m]);
    let c0 = to_dmatrix(&sys.attitude(&sol.y[0]).unwrap());
    let s0 = c0.transpose() * &l0 * &c0;
    let mut e = Errors::default();
    for (y, yr) in sol.y.iter().zip(&reference.y) {
        let (invs, l) = inv(&y[m..2 * m]);
        for k in 0..3 {
            e.invariants[k] = e.invariants[k].max((invs[k] - inv0[k]).abs() / inv0[k].abs());
        }
        let c = to_dmatrix(&sys.attitude(y).unwrap());
        let s = c.transpose() * &l * &c;
        e.spatial_momentum = e.spatial_momentum.max((&s - &s0).amax() / s0.amax());
        let ortho = (c.transpose() * &c - DMatrix::identity(N, N)).amax();
        e.orthogonality = e.orthogonality.max(ortho);
        let cr = DMatrix::from_row_slice(N, N, &yr[m..]);
        e.attitude = e.attitude.max((&c - cr).amax());
        e.max_q = e
            .max_q
            .max(y[..m].iter().map(|v| v * v).sum::<f64>().sqrt());
    }
    e
}

fn long_run<const N: usize, const D: usize, const D2: usize>(seed: u64) {
    let start = std::time::Instant::now();
    let b = body(N, seed);
    let sys = RereferencedRigidBody::<N, D>::new(b.clone()).unwrap();
    let m = sys.dof();
    let w0 = rand_vec(&mut rng(seed + 1), m, RATE);
    let eye: [[f64; N]; N] = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j)));
    let y0 = sys.state(&vec![0.0; m], &w0, &eye).unwrap();
    let sol = dop853(&sys, 0.0, T_END, y0, &opts(1_000_000)).unwrap();
    let t_mapped = start.elapsed();
    let mut z0 = [0.0; D2];
    z0[..m].copy_from_slice(&w0);
    for i in 0..N {
        z0[m + i * N + i] = 1.0;
    }
    let indep = MatrixAttitude::<N>::new(&b);
    let reference = dop853(&indep, 0.0, T_END, z0, &opts(1_000_000)).unwrap();
    let e = errors(&sys, &sol, &reference);
    let st = sol.stats;
    eprintln!(
        "N={N}: {} steps, {} re-references, {:.2?} (+ {:.2?} reference run); {}",
        st.accepted_steps,
        st.state_maps,
        t_mapped,
        start.elapsed() - t_mapped,
        e.summary()
    );
    // Bounds at rtol 1e-12 over ~3000 steps. The ω equations do not see the chart, so their
    // invariants (relative, ≤ 1e-11; measured ~1e-14) only check that the ~300 restarts did not
    // disturb them. The attitude C(q) C_ref chains every chart: its spatial momentum CᵀLC
    // (≤ 1e-10 relative to |L|; measured ~1e-12), its orthogonality (≤ 1e-12; ~1e-14) and its
    // distance from the independent Ċ = −ΩC run (≤ 1e-9, that run's own error included;
    // ~4e-11) fail for any wrong re-reference, rate or restart.
    assert!(
        e.invariants.iter().all(|&v| v <= 1e-11),
        "N={N}: {:?}",
        e.invariants
    );
    assert!(
        e.spatial_momentum <= 1e-10,
        "N={N}: {:e}",
        e.spatial_momentum
    );
    assert!(e.orthogonality <= 1e-12, "N={N}: {:e}", e.orthogonality);
    assert!(e.attitude <= 1e-9, "N={N}: {:e}", e.attitude);
    assert!(
        st.state_maps >= 200,
        "N={N}: {} re-references",
        st.state_maps
    );
    // q is re-referenced after the step that takes it past the threshold.
    assert!(
        e.max_q < 2.0 * sys.threshold(),
        "N={N}: max |q| = {}",
        e.max_q
    );
    // Without the map, q runs into the half-turn singularity of the Cayley parameters.
    let limit = 20 * (st.attempted_steps());
    match dop853(&Unmapped(sys.clone()), 0.0, T_END, y0, &opts(limit)) {
        Err(err) => {
            eprintln!("N={N} without re-referencing: {err}");
            let t = match err {
                IntegrationError::StepSizeUnderflow { t, .. }
                | IntegrationError::MaxStepsExceeded { t, .. }
                | IntegrationError::NonFinite { t }
                | IntegrationError::Rhs { t, .. } => t,
                other => panic!("N={N}: unexpected {other}"),
            };
            assert!(t < T_END);
        }
        Ok(plain) => {
            let ep = errors(&sys, &plain, &reference);
            eprintln!(
                "N={N} without re-referencing: {} steps, {}",
                plain.stats.accepted_steps,
                ep.summary()
            );
            assert!(ep.attitude > 1e3 * e.attitude, "N={N}: {ep:?}");
        }
    }
    eprintln!("N={N}: total {:.2?}", start.elapsed());
}

#[test]
fn long_run_without_limit_n4() {
    long_run::<4, 28, 22>(11);
}

#[test]
fn long_run_without_limit_n5() {
    long_run::<5, 45, 35>(12);
}
