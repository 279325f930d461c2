//! Table 2: the vector form (literal χ contraction), the Hamel form (Eq. 11) and the Lax matrix
//! form L̇ = [L, Ω] + G of the gyroscopic term agree, and reduce to Euler's ω × p for N = 3.

use crate::reference_support;

use cayley_runtime::reference::{
    dof, gyroscopic, gyroscopic_commutator, hamel, lax_ldot, skew, vec,
};
use nalgebra::{DVector, Vector3};
use reference_support::{rand_vec, rel_err_v, rng};

#[test]
fn vector_hamel_and_lax_forms_agree() {
    let mut r = rng(21);
    for n in 2..=7 {
        let m = dof(n);
        let h = hamel(n).unwrap();
        assert_eq!(h.dof(), m);
        for _ in 0..5 {
            let p = rand_vec(&mut r, m, 2.0);
            let w = rand_vec(&mut r, m, 2.0);
            let g = rand_vec(&mut r, m, 2.0);
            let gv = DVector::from_column_slice(&g);
            // ṗ in the three forms
            let pdot_vector = &gv - gyroscopic(&w, &p).unwrap();
            let pdot_hamel = &gv - h.gyroscopic(&w, &p).unwrap();
            let ldot =
                lax_ldot(&skew(&p).unwrap(), &skew(&w).unwrap(), &skew(&g).unwrap()).unwrap();
            let pdot_lax = vec(&ldot).unwrap();
            assert!(rel_err_v(&pdot_vector, &pdot_hamel) <= 1e-14, "N={n}");
            assert!(rel_err_v(&pdot_vector, &pdot_lax) <= 1e-14, "N={n}");
            // L̇ from the vector form is skew, and the commutator identity of CONVENTIONS.md
            assert!(
                rel_err_v(
                    &gyroscopic_commutator(&w, &p).unwrap(),
                    &gyroscopic(&w, &p).unwrap()
                ) <= 1e-14
            );
            assert!((&ldot + ldot.transpose()).amax() <= 1e-14);
        }
    }
}

#[test]
fn hamel_coefficients_are_structure_constants() {
    for n in 2..=6 {
        let m = dof(n);
        let h = hamel(n).unwrap();
        let mut nonzero = 0;
        for a in 0..m {
            for v in 0..m {
                for rr in 0..m {
                    // antisymmetric in the lower indices, values in {0, ±1/2·k}
                    assert_eq!(h.get(a, v, rr), -h.get(a, rr, v));
                    if h.get(a, v, rr) != 0.0 {
                        nonzero += 1;
                    }
                }
            }
        }
        // so(N): [E_ij, E_jk] = E_ik: every ordered pair of components sharing exactly one index
        // gives one nonzero: M · 2(N − 2) of them.
        assert_eq!(nonzero, m * 2 * (n - 2), "N={n}");
    }
}

#[test]
fn n3_reduces_to_euler() {
    let mut r = rng(22);
    for _ in 0..10 {
        let p = rand_vec(&mut r, 3, 2.0);
        let w = rand_vec(&mut r, 3, 2.0);
        let cross = Vector3::from_column_slice(&w).cross(&Vector3::from_column_slice(&p));
        let gy = gyroscopic(&w, &p).unwrap();
        for i in 0..3 {
            assert!((gy[i] - cross[i]).abs() <= 1e-14 * (1.0 + cross[i].abs()));
        }
    }
}

#[test]
fn n2_has_no_gyroscopic_term() {
    assert_eq!(gyroscopic(&[1.3], &[-0.4]).unwrap()[0], 0.0);
    assert_eq!(hamel(2).unwrap().get(0, 0, 0), 0.0);
}

#[test]
fn wrong_lengths_are_errors() {
    assert!(gyroscopic(&[1.0, 2.0, 3.0], &[1.0]).is_err());
    assert!(hamel(3)
        .unwrap()
        .gyroscopic(&[1.0], &[1.0, 2.0, 3.0])
        .is_err());
    assert!(hamel(1).is_err());
}
