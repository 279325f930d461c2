//! The compiled, build.rs-generated N = 4 kinematics equal the runtime's generic reference.

use cayley_example_kinematics::kinematics_n4 as k;
use cayley_runtime::reference as r;
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rel(got: &[f64], want: &[f64]) -> f64 {
    let num: f64 = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let den: f64 = want.iter().map(|b| b * b).sum::<f64>().sqrt();
    num / den
}

fn flat<const R: usize, const C: usize>(m: &[[f64; C]; R]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect()
}

#[test]
fn n4_functions_match_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    assert_eq!((k::N, k::M), (4, 6));
    for &scale in &[0.1, 1.0, 10.0] {
        for _ in 0..20 {
            let q: [f64; 6] = std::array::from_fn(|_| scale * rng.gen_range(-1.0..1.0));
            let w: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            let p: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            assert!(
                rel(
                    &flat(&k::a_matrix(&q)),
                    &row_major(&r::a_matrix(&q).unwrap())
                ) <= 1e-13
            );
            assert!(rel(&flat(&k::cayley(&q)), &row_major(&r::cayley(&q).unwrap())) <= 1e-13);
            assert!(rel(&flat(&k::skew(&q)), &row_major(&r::skew(&q).unwrap())) == 0.0);
            let qd = k::qdot_from_omega(&q, &w);
            assert!(rel(&qd, r::qdot_from_omega(&q, &w).unwrap().as_slice()) <= 1e-13);
            let w2 = k::omega_from_qdot(&q, &qd);
            assert!(rel(&w2, r::omega_from_qdot(&q, &qd).unwrap().as_slice()) <= 1e-13);
            assert!(rel(&w2, &w) <= 1e-13);
            let c = k::cayley(&q);
            let qi = k::cayley_inverse(&c);
            let c_ref = DMatrix::from_row_slice(4, 4, &flat(&c));
            assert!(rel(&qi, r::cayley_inverse(&c_ref).unwrap().as_slice()) <= 1e-13);
            assert!(
                rel(
                    &k::gyroscopic(&w, &p),
                    r::gyroscopic(&w, &p).unwrap().as_slice()
                ) <= 1e-13
            );
            let da = k::da_dq(&q);
            let da_ref = r::da_dq(&q).unwrap();
            for rr in 0..6 {
                assert!(rel(&flat(&da[rr]), &row_major(&da_ref[rr])) <= 1e-13);
            }
        }
    }
    let h = r::hamel(4).unwrap();
    for a in 0..6 {
        for b in 0..6 {
            for c in 0..6 {
                assert_eq!(k::HAMEL[a][b][c], h.get(a, b, c));
            }
        }
    }
}

#[test]
fn other_dimensions_match_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    macro_rules! check {
        ($m:ident, $dof:expr) => {{
            let q: [f64; $dof] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            let w: [f64; $dof] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            let a = cayley_example_kinematics::$m::a_matrix(&q);
            assert!(rel(&flat(&a), &row_major(&r::a_matrix(&q).unwrap())) <= 1e-13);
            let qd = cayley_example_kinematics::$m::qdot_from_omega(&q, &w);
            assert!(rel(&qd, r::qdot_from_omega(&q, &w).unwrap().as_slice()) <= 1e-13);
        }};
    }
    check!(kinematics_n3, 3);
    check!(kinematics_n5, 10);
    check!(kinematics_n6, 15);
    check!(kinematics_n7, 21);
    check!(kinematics_n8, 28);
}

#[test]
fn c_files_are_written_next_to_the_rust() {
    let dir = env!("OUT_DIR");
    for f in ["kinematics_n4.rs", "kinematics_n4.h", "kinematics_n4.c"] {
        assert!(std::path::Path::new(dir).join(f).exists(), "{f}");
    }
}
