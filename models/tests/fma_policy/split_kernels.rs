//! Splitting a generated function into parts changes no arithmetic: the wheel satellite generated
//! with parts of at most 60 statements (`build.rs`, `OUT_DIR/split/wheels.rs`; every kernel, the
//! fused right-hand sides included, then has several parts that exchange values through the spill
//! array) gives bit for bit the results of the unsplit code, for every generated function, at
//! random states, with and without hardware multiply-adds.
//!
//! This is its own test binary: it changes the process-wide FMA policy.

#[allow(dead_code)]
mod split {
    include!(concat!(env!("OUT_DIR"), "/split/wheels.rs"));
}

use cayley_models::generated::wheels as whole;
use cayley_runtime::fma::{self, FmaPolicy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SPLIT_SOURCE: &str = include_str!(concat!(env!("OUT_DIR"), "/split/wheels.rs"));

fn params() -> (whole::WheelsParams, split::WheelsParams) {
    let jb = [[86.0, -3.0, 1.5], [-3.0, 85.0, 2.0], [1.5, 2.0, 113.0]];
    (
        whole::WheelsParams {
            jb,
            ja: 0.05,
            jt: 0.03,
        },
        split::WheelsParams {
            jb,
            ja: 0.05,
            jt: 0.03,
        },
    )
}

fn random(rng: &mut ChaCha8Rng, scale: f64) -> [f64; 6] {
    std::array::from_fn(|_| scale * rng.gen_range(-1.0..1.0))
}

/// Every function of both variants at 30 random states.
fn compare_all() {
    let (pw, ps) = params();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..30 {
        let (u, m_ext) = (random(&mut rng, 0.1), random(&mut rng, 0.01));
        let a = whole::Wheels::new(
            pw,
            whole::WheelsInputs {
                u: [u[0], u[1], u[2]],
                m_ext: [m_ext[0], m_ext[1], m_ext[2]],
            },
        );
        let b = split::Wheels::new(
            ps,
            split::WheelsInputs {
                u: [u[0], u[1], u[2]],
                m_ext: [m_ext[0], m_ext[1], m_ext[2]],
            },
        );
        let q = random(&mut rng, 0.8);
        let w = random(&mut rng, 3.0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&a.qdot_from_omega(&q, &w)),
            bits(&b.qdot_from_omega(&q, &w))
        );
        assert_eq!(
            bits(&a.omega_from_qdot(&q, &w)),
            bits(&b.omega_from_qdot(&q, &w))
        );
        assert_eq!(bits(&a.momentum(&q, &w)), bits(&b.momentum(&q, &w)));
        assert_eq!(bits(&a.gyroscopic(&q, &w)), bits(&b.gyroscopic(&q, &w)));
        assert_eq!(
            bits(&a.generalized_force(0.3, &q, &w)),
            bits(&b.generalized_force(0.3, &q, &w))
        );
        assert_eq!(
            a.kinetic_energy(&q, &w).to_bits(),
            b.kinetic_energy(&q, &w).to_bits()
        );
        assert_eq!(
            a.kinetic_energy_cayley(&q, &w).to_bits(),
            b.kinetic_energy_cayley(&q, &w).to_bits()
        );
        let mut y = [0.0; 12];
        y[..6].copy_from_slice(&q);
        y[6..].copy_from_slice(&w);
        for f in [
            |m: &whole::Wheels, y: &[f64; 12], d: &mut [f64; 12]| m.rhs(0.0, y, d),
            |m: &whole::Wheels, y: &[f64; 12], d: &mut [f64; 12]| m.rhs_table2(0.0, y, d),
            |m: &whole::Wheels, y: &[f64; 12], d: &mut [f64; 12]| m.lagrange_rhs(0.0, y, d),
        ]
        .into_iter()
        .zip([
            |m: &split::Wheels, y: &[f64; 12], d: &mut [f64; 12]| m.rhs(0.0, y, d),
            |m: &split::Wheels, y: &[f64; 12], d: &mut [f64; 12]| m.rhs_table2(0.0, y, d),
            |m: &split::Wheels, y: &[f64; 12], d: &mut [f64; 12]| m.lagrange_rhs(0.0, y, d),
        ]) {
            let (mut da, mut db) = ([0.0; 12], [0.0; 12]);
            f.0(&a, &y, &mut da).unwrap();
            f.1(&b, &y, &mut db).unwrap();
            assert_eq!(bits(&da), bits(&db));
        }
    }
}

#[test]
fn split_kernels_equal_the_unsplit_ones_bit_for_bit() {
    let _policy = crate::lock_policy();
    // The split variant really is split, the fused right-hand sides included.
    for needle in [
        "fn rhs_unfused_part1(",
        "fn rhs_fused_part1<F",
        "struct RhsFusedGroup0",
        "struct RhsFusedGroup1",
        "rhs_fused_part1::<F>(",
        "spill[0]",
    ] {
        assert!(
            SPLIT_SOURCE.contains(needle),
            "`{needle}` not in split/wheels.rs"
        );
    }
    assert!(SPLIT_SOURCE.contains("fn momentum_part1("));
    fma::set_policy(FmaPolicy::Never);
    compare_all();
    fma::set_policy(FmaPolicy::Auto);
    compare_all();
}
