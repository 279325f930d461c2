//! Cayley transform (Eqs. 4–5) and Cayley kinematics (Eqs. 7, 8, 10): A(q) two ways, the
//! closed forms for N = 2, 3, Ω = −Ċ Cᵀ (CONVENTIONS.md), orthogonality, round trips and the
//! AD derivatives of A.

use crate::reference_support;

use cayley_runtime::reference::{
    a_dot, a_matrix, a_matrix_eq8, cayley, cayley_generic, cayley_inverse, da_dq, dof,
    omega_from_qdot, qdot_from_omega, skew, Chi,
};
use nalgebra::{DMatrix, DVector};
use num_dual::Dual64;
use reference_support::{rand_vec, rel_err, rel_err_v, rng};

const EPS: f64 = f64::EPSILON;

#[test]
fn eq8_equals_eq10() {
    let mut r = rng(1);
    for n in 2..=7 {
        for scale in [0.1, 1.0, 3.0] {
            for _ in 0..5 {
                let q = rand_vec(&mut r, dof(n), scale);
                let a10 = a_matrix(&q).unwrap();
                let a8 = a_matrix_eq8(&q).unwrap();
                let e = rel_err(&a10, &a8);
                assert!(e <= 1e-13, "N={n} scale={scale}: {e:e}");
            }
        }
    }
}

#[test]
fn n3_rodrigues_kinematics() {
    let mut r = rng(2);
    for _ in 0..20 {
        let q = rand_vec(&mut r, 3, 2.0);
        let v = DVector::from_column_slice(&q);
        let want = (DMatrix::identity(3, 3) + skew(&q).unwrap() + &v * v.transpose()) * 0.5;
        assert!(rel_err(&a_matrix(&q).unwrap(), &want) <= 4.0 * EPS);
    }
}

#[test]
fn n2_closed_form() {
    for q in [-3.0, -0.4, 0.0, 0.9, 12.0] {
        let a = a_matrix(&[q]).unwrap();
        assert_eq!(a.shape(), (1, 1));
        let want = (1.0 + q * q) / 2.0;
        assert!((a[(0, 0)] - want).abs() <= 2.0 * EPS * want);
    }
}

#[test]
fn cayley_n3_is_the_rodrigues_dcm() {
    let mut r = rng(3);
    for _ in 0..20 {
        let q = rand_vec(&mut r, 3, 2.0);
        let v = DVector::from_column_slice(&q);
        let qq = v.dot(&v);
        let want = (DMatrix::identity(3, 3) * (1.0 - qq) + &v * v.transpose() * 2.0
            - skew(&q).unwrap() * 2.0)
            / (1.0 + qq);
        assert!(rel_err(&cayley(&q).unwrap(), &want) <= 1e-15);
    }
}

/// Orthogonality, det C = +1 and the inverse round trip, with tolerances scaled by the
/// condition number of I + Q (≤ 1 + |q|).
#[test]
fn cayley_orthogonal_and_round_trip() {
    let mut r = rng(4);
    for n in 2..=7 {
        for scale in [0.01, 1.0, 30.0, 1e3] {
            for _ in 0..5 {
                let q = rand_vec(&mut r, dof(n), scale);
                let qn = DVector::from_column_slice(&q).norm();
                let kappa = 1.0 + qn;
                let c = cayley(&q).unwrap();
                let orth = (c.transpose() * &c - DMatrix::identity(n, n)).amax();
                assert!(
                    orth <= 8.0 * n as f64 * EPS * kappa,
                    "N={n} |q|={qn:e}: CᵀC − I = {orth:e}"
                );
                let det = c.clone().determinant();
                assert!(
                    (det - 1.0).abs() <= 8.0 * n as f64 * EPS * kappa,
                    "N={n} |q|={qn:e}: det = {det}"
                );
                let back = cayley_inverse(&c).unwrap();
                let err = (back - DVector::from_column_slice(&q)).amax() / qn.max(1e-300);
                assert!(
                    err <= 16.0 * n as f64 * EPS * kappa * kappa,
                    "N={n} |q|={qn:e}: round trip {err:e}"
                );
            }
        }
    }
}

#[test]
fn cayley_inverse_of_a_half_turn_is_an_error() {
    // Rotation by π in the (0, 1) plane: I + C is singular.
    let mut c = DMatrix::<f64>::identity(3, 3);
    c[(0, 0)] = -1.0;
    c[(1, 1)] = -1.0;
    assert!(cayley_inverse(&c).is_err());
    assert!(cayley_inverse(&DMatrix::zeros(2, 3)).is_err());
}

/// Ω = −Ċ Cᵀ with Ċ = (∂C/∂q) q̇ exact by dual numbers, q̇ = A(q) ω.
#[test]
fn omega_is_minus_cdot_ct_dual() {
    let mut r = rng(5);
    for n in 2..=6 {
        let chi = Chi::new(n).unwrap();
        for _ in 0..5 {
            let q = rand_vec(&mut r, dof(n), 1.5);
            let w = rand_vec(&mut r, dof(n), 1.0);
            let qdot = qdot_from_omega(&q, &w).unwrap();
            let qd: Vec<Dual64> = q
                .iter()
                .zip(qdot.iter())
                .map(|(&a, &b)| Dual64::new(a, b))
                .collect();
            let cd = cayley_generic(&chi, &qd).unwrap();
            let c = cd.map(|x| x.re);
            let cdot = cd.map(|x| x.eps);
            let omega = -&cdot * c.transpose();
            let e = rel_err(&omega, &skew(&w).unwrap());
            assert!(e <= 1e-14, "N={n}: {e:e}");
            // The printed Eq. (6), Ω = C⁻¹Ċ = CᵀĊ = −Cᵀ Ω C, is a different matrix for N ≥ 3
            // (for N = 2 it is just ω → −ω): make sure the test can tell them apart.
            let eq6 = c.transpose() * &cdot;
            if n >= 3 {
                assert!(rel_err(&eq6, &skew(&w).unwrap()) > 1e-3);
            } else {
                assert!(rel_err(&eq6, &-skew(&w).unwrap()) <= 1e-14);
            }
        }
    }
}

/// Along the curve q(t) = a + b sin(t) + c t², with ω(t) = A⁻¹ q̇ from Eq. (7): A ω = q̇ and
/// Ω = −Ċ Cᵀ with Ċ by a fourth-order central difference of C(q(t)).
#[test]
fn omega_is_minus_cdot_ct_along_a_trajectory() {
    let mut r = rng(6);
    for n in 2..=5 {
        let m = dof(n);
        let (a, b, c2) = (
            rand_vec(&mut r, m, 1.0),
            rand_vec(&mut r, m, 1.0),
            rand_vec(&mut r, m, 0.3),
        );
        let q_at = |t: f64| -> Vec<f64> {
            (0..m)
                .map(|i| a[i] + b[i] * t.sin() + c2[i] * t * t)
                .collect()
        };
        let qdot_at =
            |t: f64| -> Vec<f64> { (0..m).map(|i| b[i] * t.cos() + 2.0 * c2[i] * t).collect() };
        for step in 0..10 {
            let t = 0.3 * step as f64;
            let q = q_at(t);
            let qdot = qdot_at(t);
            let w = omega_from_qdot(&q, &qdot).unwrap();
            let back = qdot_from_omega(&q, w.as_slice()).unwrap();
            assert!(rel_err_v(&back, &DVector::from_column_slice(&qdot)) <= 1e-14);
            let h = 1e-3;
            let cf = |dt: f64| cayley(&q_at(t + dt)).unwrap();
            let cdot = (cf(-2.0 * h) - cf(-h) * 8.0 + cf(h) * 8.0 - cf(2.0 * h)) / (12.0 * h);
            let omega = -cdot * cayley(&q).unwrap().transpose();
            let e = rel_err(&omega, &skew(w.as_slice()).unwrap());
            assert!(e <= 1e-9, "N={n} t={t}: {e:e}");
        }
    }
}

#[test]
fn da_dq_matches_central_differences_and_a_dot() {
    let mut r = rng(7);
    for n in 2..=5 {
        let m = dof(n);
        let q = rand_vec(&mut r, m, 1.0);
        let qdot = rand_vec(&mut r, m, 1.0);
        let d = da_dq(&q).unwrap();
        assert_eq!(d.len(), m);
        let mut adot_sum = DMatrix::zeros(m, m);
        for (s, ds) in d.iter().enumerate() {
            let h = 1e-3;
            let af = |dx: f64| {
                let mut qq = q.clone();
                qq[s] += dx;
                a_matrix(&qq).unwrap()
            };
            // A is quadratic in q: the central difference is exact up to rounding.
            let fd = (af(h) - af(-h)) / (2.0 * h);
            assert!(rel_err(ds, &fd) <= 1e-11, "N={n} s={s}");
            adot_sum += ds * qdot[s];
        }
        assert!(rel_err(&a_dot(&q, &qdot).unwrap(), &adot_sum) <= 1e-14);
    }
}

#[test]
fn wrong_lengths_are_errors() {
    assert!(a_matrix(&[1.0, 2.0]).is_err());
    assert!(a_matrix(&[]).is_err());
    assert!(omega_from_qdot(&[1.0, 2.0, 3.0], &[1.0]).is_err());
    assert!(qdot_from_omega(&[1.0, 2.0, 3.0], &[1.0]).is_err());
    assert!(a_dot(&[1.0], &[1.0, 2.0]).is_err());
}
