//! The free N-dimensional rigid body with constant inertia (L = ΩΛ + ΛΩ): the Lax form, the
//! direct [q; ω] right-hand side and the generic Cayley/Lagrange machinery agree, it reduces to
//! Euler's equations for N = 3, and a long run conserves the energy and the spectrum of L.

use crate::reference_support;

use cayley_runtime::reference::{
    a_dot, a_matrix, dof, lagrange_qddot, CayleyRhs, LagrangianModel, RigidBody, RigidBodyLax,
    RigidBodyRhs,
};
use cayley_runtime::OdeSystem;
use nalgebra::{DMatrix, DVector, Vector3};
use reference_support::{dop853_final, rand_vec, rel_err_v, rng};

fn body(n: usize, seed: u64) -> RigidBody {
    let mut r = rng(seed);
    let lambda: Vec<f64> = rand_vec(&mut r, n, 1.0).iter().map(|x| 1.5 + x).collect();
    RigidBody::new(&lambda).unwrap()
}

/// tr(L^k) for the invariants of the isospectral flow L̇ = [L, Ω].
fn trace_pow(l: &DMatrix<f64>, k: u32) -> f64 {
    let mut p = DMatrix::identity(l.nrows(), l.nrows());
    for _ in 0..k {
        p = &p * l;
    }
    p.trace()
}

fn check_pointwise<const M: usize, const D: usize>(n: usize, seed: u64) {
    assert_eq!(2 * M, D);
    let b = body(n, seed);
    assert_eq!(b.dof(), M);
    let mut r = rng(seed + 100);
    let q = rand_vec(&mut r, M, 0.7);
    let w = rand_vec(&mut r, M, 1.0);
    let mut y = [0.0; D];
    y[..M].copy_from_slice(&q);
    y[M..].copy_from_slice(&w);
    let (mut direct, mut generic) = ([0.0; D], [0.0; D]);
    RigidBodyRhs::<D>::new(b.clone())
        .unwrap()
        .rhs(0.0, &y, &mut direct)
        .unwrap();
    CayleyRhs::<_, D>::new(b.clone())
        .unwrap()
        .rhs(0.0, &y, &mut generic)
        .unwrap();
    let (dv, gv) = (
        DVector::from_column_slice(&direct),
        DVector::from_column_slice(&generic),
    );
    assert!(
        rel_err_v(&gv, &dv) <= 1e-12,
        "N={n}: {:e}",
        rel_err_v(&gv, &dv)
    );
    let mut lax = [0.0; M];
    let mut wa = [0.0; M];
    wa.copy_from_slice(&w);
    RigidBodyLax::<M>::new(b.clone())
        .unwrap()
        .rhs(0.0, &wa, &mut lax)
        .unwrap();
    assert_eq!(&lax[..], &direct[M..]);
    // Lagrange equations of T = ½ q̇ᵀ B ᵀdiag(I) B q̇: q̈ = Ȧω + Aω̇.
    let qdot = a_matrix(&q).unwrap() * DVector::from_column_slice(&w);
    let qdd = lagrange_qddot(&b, 0.0, &q, qdot.as_slice()).unwrap();
    let want = a_dot(&q, qdot.as_slice()).unwrap() * DVector::from_column_slice(&w)
        + a_matrix(&q).unwrap() * DVector::from_column_slice(&direct[M..]);
    assert!(
        rel_err_v(&qdd, &want) <= 1e-11,
        "N={n}: {:e}",
        rel_err_v(&qdd, &want)
    );
}

#[test]
fn direct_generic_and_lagrange_forms_agree() {
    check_pointwise::<1, 2>(2, 1);
    check_pointwise::<3, 6>(3, 2);
    check_pointwise::<6, 12>(4, 3);
    check_pointwise::<10, 20>(5, 4);
}

#[test]
fn n3_is_euler() {
    let b = RigidBody::new(&[1.0, 2.0, 4.0]).unwrap();
    // principal moments J_j = λ_i + λ_k of the pair (i, k) of component j
    let inertia = b.inertia().clone();
    assert_eq!(inertia.as_slice(), &[6.0, 5.0, 3.0]);
    let w = [0.3, -1.1, 0.7];
    let wdot = b.omega_dot(&w).unwrap();
    let wv = Vector3::from_column_slice(&w);
    let jw = Vector3::from_column_slice(inertia.as_slice()).component_mul(&wv);
    let euler = jw
        .cross(&wv)
        .component_div(&Vector3::from_column_slice(inertia.as_slice()));
    for i in 0..3 {
        assert!((wdot[i] - euler[i]).abs() <= 1e-15);
    }
    assert!(RigidBody::new(&[1.0, -1.0, 3.0]).is_err());
    assert!(RigidBody::new(&[1.0]).is_err());
}

fn invariants(b: &RigidBody, w: &[f64]) -> [f64; 3] {
    let l = b.angular_momentum(w).unwrap();
    [b.energy(w).unwrap(), trace_pow(&l, 2), trace_pow(&l, 4)]
}

fn long_run<const M: usize>(n: usize, seed: u64) {
    let b = body(n, seed);
    assert_eq!(dof(n), M);
    let mut r = rng(seed + 7);
    let w0v = rand_vec(&mut r, M, 1.0);
    let mut w0 = [0.0; M];
    w0.copy_from_slice(&w0v);
    let sys = RigidBodyLax::<M>::new(b.clone()).unwrap();
    let before = invariants(&b, &w0);
    let (w1, steps) = dop853_final(&sys, 0.0, 1000.0, w0, 1e-13, 1e-14);
    eprintln!("N={n}: {steps} DOP853 steps over t = 1000");
    let after = invariants(&b, &w1);
    for (k, (a, c)) in before.iter().zip(&after).enumerate() {
        let e = (a - c).abs() / a.abs();
        eprintln!("N={n} invariant {k}: relative change {e:e}");
        assert!(e <= 1e-10, "N={n} invariant {k}: {a} → {c} ({e:e})");
    }
    // the singular values of L (|eigenvalues| of the skew L, in ± pairs) directly
    let sv = |w: &[f64]| {
        let mut v: Vec<f64> = b
            .angular_momentum(w)
            .unwrap()
            .singular_values()
            .iter()
            .copied()
            .collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let (s0, s1) = (sv(&w0), sv(&w1));
    let smax = s0.last().copied().unwrap();
    for (a, c) in s0.iter().zip(&s1) {
        assert!(
            (a - c).abs() <= 1e-10 * smax,
            "N={n}: singular value {a} → {c}"
        );
    }
    // and the motion is not trivial
    assert!(
        rel_err_v(
            &DVector::from_column_slice(&w1),
            &DVector::from_column_slice(&w0)
        ) > 1e-2
    );
}

#[test]
fn long_run_conserves_energy_and_spectrum_n4() {
    long_run::<6>(4, 11);
}

#[test]
fn long_run_conserves_energy_and_spectrum_n5() {
    long_run::<10>(5, 12);
}

/// The generic Cayley-form RHS of the rigid-body model, integrated with its attitude, follows the
/// direct Lax-form RHS and conserves energy and tr(L²), tr(L⁴).
#[test]
fn generic_cayley_run_matches_direct_run_n4() {
    let b = body(4, 13);
    let mut r = rng(14);
    let mut y0 = [0.0; 12];
    y0[..6].copy_from_slice(&rand_vec(&mut r, 6, 0.3));
    y0[6..].copy_from_slice(&rand_vec(&mut r, 6, 0.3));
    let generic = CayleyRhs::<_, 12>::new(b.clone()).unwrap();
    let direct = RigidBodyRhs::<12>::new(b.clone()).unwrap();
    let (yg, _) = dop853_final(&generic, 0.0, 4.0, y0, 1e-13, 1e-14);
    let (yd, _) = dop853_final(&direct, 0.0, 4.0, y0, 1e-13, 1e-14);
    let e = rel_err_v(
        &DVector::from_column_slice(&yg),
        &DVector::from_column_slice(&yd),
    );
    eprintln!("generic vs direct rigid-body run: {e:e}");
    assert!(e <= 1e-10, "{e:e}");
    let (before, after) = (invariants(&b, &y0[6..]), invariants(&b, &yg[6..]));
    for (a, c) in before.iter().zip(&after) {
        assert!((a - c).abs() <= 1e-10 * a.abs());
    }
}
