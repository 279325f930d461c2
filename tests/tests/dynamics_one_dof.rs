//! The generated one-DOF model (N = 2, m q̈ = f) against CONVENTIONS.md's closed form
//! q̇ = ω(1 + q²)/2, ω̇ = 2f/[m(1 + q²)] − ω²q, and the typed error for a non-positive mass.

#[allow(dead_code)]
mod generated {
    include!(concat!(env!("OUT_DIR"), "/one_dof.rs"));
}

use cayley_runtime::{OdeSystem, RhsError};
use generated::{OneDof, OneDofInputs, OneDofParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
}

#[test]
fn closed_form_at_random_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..100 {
        let (mass, f) = (rng.gen_range(0.1..10.0), rng.gen_range(-5.0..5.0));
        let (q, w) = (rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
        let model = OneDof::new(OneDofParams { mass }, OneDofInputs { force: f });
        let qdot = w * (1.0 + q * q) / 2.0;
        let wdot = 2.0 * f / (mass * (1.0 + q * q)) - w * w * q;
        for rhs in [OneDof::rhs, OneDof::rhs_table2] {
            let mut dy = [0.0; 2];
            rhs(&model, 0.0, &[q, w], &mut dy).unwrap();
            assert!(close(dy[0], qdot), "qdot {} vs {}", dy[0], qdot);
            assert!(close(dy[1], wdot), "wdot {} vs {}", dy[1], wdot);
        }
        let mut dy = [0.0; 2];
        OdeSystem::rhs(&model, 0.0, &[q, w], &mut dy).unwrap();
        assert!(close(dy[1], wdot));
        // ω ↔ q̇ and the Lagrange RHS: q̈ = f/m.
        assert!(close(model.omega_from_qdot(&[q], &[qdot])[0], w));
        assert!(close(model.qdot_from_omega(&[q], &[w])[0], qdot));
        model.lagrange_rhs(0.0, &[q, qdot], &mut dy).unwrap();
        assert!(close(dy[1], f / mass));
        // T = ½ m q̇², p = ∂T1/∂ω = m q̇ (1 + q²)/2.
        assert!(close(
            model.kinetic_energy(&[q], &[qdot]),
            0.5 * mass * qdot * qdot
        ));
        assert!(close(
            model.momentum(&[q], &[w])[0],
            mass * qdot * (1.0 + q * q) / 2.0
        ));
    }
}

#[test]
fn non_positive_mass_is_a_typed_error() {
    for mass in [0.0, -2.0, f64::NAN] {
        let model = OneDof::new(OneDofParams { mass }, OneDofInputs { force: 1.0 });
        let mut dy = [7.0; 2];
        for rhs in [OneDof::rhs, OneDof::rhs_table2, OneDof::lagrange_rhs] {
            match rhs(&model, 0.0, &[0.3, 0.2], &mut dy) {
                Err(RhsError::NotPositiveDefinite { pivot: 0, .. }) => {}
                other => panic!("mass {mass}: expected NotPositiveDefinite, got {other:?}"),
            }
            assert_eq!(dy, [7.0; 2], "dydt must be left untouched");
        }
    }
}
