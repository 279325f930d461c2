//! χ tensor (Eq. 3), skew/vec (Eqs. 1–2) and the Table 1 identities as corrected in
//! CONVENTIONS.md, for N = 2..7.

use crate::reference_support;

use cayley_runtime::reference::{
    chi_one_based, dof, exact_n, n_for_dof, skew, vec, Chi, ReferenceError,
};
use nalgebra::DMatrix;
use reference_support::{rand_vec, rng};

fn delta(a: usize, b: usize) -> f64 {
    if a == b {
        1.0
    } else {
        0.0
    }
}

/// Dense χ[j][i][k] straight from Eq. (3) (1-based formula, shifted to 0-based).
fn dense(n: usize) -> Vec<Vec<Vec<f64>>> {
    let m = dof(n);
    (0..m)
        .map(|j| {
            (0..n)
                .map(|i| {
                    (0..n)
                        .map(|k| f64::from(chi_one_based(n, j + 1, i + 1, k + 1)))
                        .collect()
                })
                .collect()
        })
        .collect()
}

#[test]
fn sizes() {
    assert_eq!(dof(2), 1);
    assert_eq!(dof(3), 3);
    assert_eq!(dof(4), 6);
    assert_eq!(dof(7), 21);
    assert_eq!(n_for_dof(1), 2);
    assert_eq!(n_for_dof(2), 3);
    assert_eq!(n_for_dof(6), 4);
    assert_eq!(n_for_dof(7), 5);
    assert_eq!(exact_n(10), Some(5));
    assert_eq!(exact_n(11), None);
    assert!(matches!(
        Chi::for_dof(4),
        Err(ReferenceError::NotTriangular(4))
    ));
    assert!(matches!(
        Chi::new(1),
        Err(ReferenceError::DimensionTooSmall(1))
    ));
    assert!(skew(&[1.0, 2.0]).is_err());
    assert!(vec(&DMatrix::zeros(2, 3)).is_err());
}

#[test]
fn table_lookup_matches_formula_and_is_a_bijection() {
    for n in 2..=7 {
        let chi = Chi::new(n).unwrap();
        let d = dense(n);
        let m = dof(n);
        assert_eq!(chi.dof(), m);
        for (j, dj) in d.iter().enumerate() {
            for (i, row) in dj.iter().enumerate() {
                for (k, &v) in row.iter().enumerate() {
                    assert_eq!(chi.get(j, i, k), v, "N={n} j={j} i={i} k={k}");
                }
            }
            // Each j sits at exactly one pair i < k.
            let count = (0..n)
                .flat_map(|i| (i + 1..n).map(move |k| (i, k)))
                .filter(|&(i, k)| dj[i][k] != 0.0)
                .count();
            assert_eq!(count, 1, "N={n} j={j}");
        }
        assert_eq!(chi.nonzeros().count(), 2 * m);
        for e in chi.nonzeros() {
            assert_eq!(d[e.j][e.i][e.k], e.value);
        }
    }
}

#[test]
fn table1_identities() {
    for n in 2..=7 {
        let d = dense(n);
        let m = dof(n);
        // χ^j_ik = −χ^j_ki and χ^j_ii = 0
        for dj in &d {
            for (i, row) in dj.iter().enumerate() {
                for (k, &v) in row.iter().enumerate() {
                    assert_eq!(v, -dj[k][i]);
                }
            }
        }
        // upper-index identity χ^j_ik χ^l_ik = 2 δ_jl
        for j in 0..m {
            for l in 0..m {
                let s: f64 = (0..n)
                    .flat_map(|i| (0..n).map(move |k| (i, k)))
                    .map(|(i, k)| d[j][i][k] * d[l][i][k])
                    .sum();
                assert_eq!(s, 2.0 * delta(j, l), "N={n}");
            }
        }
        // χ–δ identity χ^i_jk χ^i_mn = δ_jm δ_kn − δ_jn δ_km (lower indices 0..N)
        for a in 0..n {
            for b in 0..n {
                for c in 0..n {
                    for e in 0..n {
                        let s: f64 = (0..m).map(|i| d[i][a][b] * d[i][c][e]).sum();
                        let want = delta(a, c) * delta(b, e) - delta(a, e) * delta(b, c);
                        assert_eq!(s, want, "N={n} {a}{b}{c}{e}");
                    }
                }
            }
        }
        // corrected lower-index identity χ^i_jk χ^i_jn = (N − 1) δ_kn
        for k in 0..n {
            for nn in 0..n {
                let s: f64 = (0..m)
                    .flat_map(|i| (0..n).map(move |j| (i, j)))
                    .map(|(i, j)| d[i][j][k] * d[i][j][nn])
                    .sum();
                assert_eq!(s, (n as f64 - 1.0) * delta(k, nn), "N={n}");
            }
        }
    }
}

#[test]
fn skew_vec_round_trip() {
    let mut r = rng(11);
    for n in 2..=7 {
        let m = dof(n);
        let u = rand_vec(&mut r, m, 2.0);
        let s = skew(&u).unwrap();
        assert_eq!(s.shape(), (n, n));
        assert_eq!(&s + s.transpose(), DMatrix::zeros(n, n));
        let back = vec(&s).unwrap();
        assert_eq!(back.as_slice(), u.as_slice());
        // vec of a skew matrix built independently, then skew of it.
        let mut w = DMatrix::zeros(n, n);
        for i in 0..n {
            for k in i + 1..n {
                let x = r.gen_range(-1.0..1.0);
                w[(i, k)] = x;
                w[(k, i)] = -x;
            }
        }
        assert_eq!(skew(vec(&w).unwrap().as_slice()).unwrap(), w);
    }
}

use rand::Rng;

#[test]
fn n3_is_the_cross_product_matrix() {
    let mut r = rng(3);
    for _ in 0..20 {
        let q = rand_vec(&mut r, 3, 3.0);
        let x = rand_vec(&mut r, 3, 3.0);
        let s = skew(&q).unwrap();
        let y = s * nalgebra::DVector::from_column_slice(&x);
        let cross = nalgebra::Vector3::from_column_slice(&q)
            .cross(&nalgebra::Vector3::from_column_slice(&x));
        for i in 0..3 {
            assert!((y[i] - cross[i]).abs() <= 1e-14 * (1.0 + cross[i].abs()));
        }
    }
}

#[test]
fn n2_and_n4_explicit_matrices() {
    let q2 = skew(&[0.7]).unwrap();
    assert_eq!(q2, DMatrix::from_row_slice(2, 2, &[0.0, -0.7, 0.7, 0.0]));

    let q = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    #[rustfmt::skip]
    let want = DMatrix::from_row_slice(4, 4, &[
        0.0, -q[5], q[4], -q[3],
        q[5], 0.0, -q[2], q[1],
        -q[4], q[2], 0.0, -q[0],
        q[3], -q[1], q[0], 0.0,
    ]);
    assert_eq!(skew(&q).unwrap(), want);
}
