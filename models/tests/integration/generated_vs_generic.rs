//! The generated Cayley-form code of the paper's models — the spacecraft and the translation
//! through `cayley_model!`, the wheel satellite through build.rs from `models/wheels.toml` —
//! against the runtime's generic path (Table 2 with automatic differentiation on the hand-written
//! `LagrangianModel`s): the fast `rhs`, the faithful `rhs_table2`, p, the ω ↔ q̇ maps and the
//! energies agree to 1e-12 relative at random states.

use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_models::translation::{Translation, TranslationParams};
use cayley_models::wheels::{Wheels, WheelsParams};
use cayley_runtime::reference::{
    kinetic_energy, momentum, omega_from_qdot, qdot_from_omega, CayleyRhs, LagrangianModel,
};
use cayley_runtime::OdeSystem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    let scale = b
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: {x} vs {y} (scale {scale:e})"
        );
    }
}

/// A random Cayley state: attitude parameters in (−0.5, 0.5), the rest scaled per model.
fn state(rng: &mut ChaCha8Rng, pos: f64, rate: f64) -> [f64; 12] {
    let mut z = [0.0; 12];
    for (i, v) in z.iter_mut().enumerate() {
        let u: f64 = rng.gen_range(-1.0..1.0);
        *v = match i {
            0..=2 => 0.5 * u,
            3..=5 => pos * (1.0 + u),
            _ => rate * u,
        };
    }
    z
}

fn compare<M, G>(model: &M, generated: &G, z: &[f64; 12])
where
    M: LagrangianModel + Clone,
    G: OdeSystem<12>,
{
    let generic = CayleyRhs::<M, 12>::new(model.clone()).unwrap();
    let (mut a, mut b) = ([0.0; 12], [0.0; 12]);
    generated.rhs(0.0, z, &mut a).unwrap();
    generic.rhs(0.0, z, &mut b).unwrap();
    close(&a[..6], &b[..6], 1e-12, "qdot");
    close(&a[6..], &b[6..], 1e-12, "omega_dot");
}

#[test]
fn spacecraft_generated_matches_generic() {
    let m = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let g = m.generated();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let z = state(&mut rng, 1.0, 2e-3);
        compare(&m, &g, &z);
        let (q, w): ([f64; 6], [f64; 6]) = (z[..6].try_into().unwrap(), z[6..].try_into().unwrap());
        // the faithful Table 2 assembly equals the fast route
        let (mut fast, mut t2) = ([0.0; 12], [0.0; 12]);
        g.rhs(0.0, &z, &mut fast).unwrap();
        g.rhs_table2(0.0, &z, &mut t2).unwrap();
        close(&t2[6..], &fast[6..], 1e-12, "rhs_table2 vs rhs");
        // p, kinematics and energy against the reference
        close(
            &g.momentum(&q, &w),
            momentum(&m, &q, &w).unwrap().as_slice(),
            1e-12,
            "p",
        );
        let qd = g.qdot_from_omega(&q, &w);
        close(
            &qd,
            qdot_from_omega(&q, &w).unwrap().as_slice(),
            1e-13,
            "qdot_from_omega",
        );
        close(&g.omega_from_qdot(&q, &qd), &w, 1e-12, "omega_from_qdot");
        close(
            &g.omega_from_qdot(&q, &qd),
            omega_from_qdot(&q, &qd).unwrap().as_slice(),
            1e-12,
            "Eq. 7",
        );
        let t = kinetic_energy(&m, &q, &qd).unwrap();
        assert!((g.kinetic_energy(&q, &qd) - t).abs() < 1e-12 * t.abs());
    }
}

#[test]
fn wheels_generated_matches_generic() {
    let p = WheelsParams {
        external_torque: [0.3, -0.2, 0.1],
        wheel_torque: [1.0, 5.0, -2.0],
        ..WheelsParams::default()
    };
    let m = Wheels::new(&p).unwrap();
    let g = m.generated();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..20 {
        let z = state(&mut rng, 3.0, 1.0);
        compare(&m, &g, &z);
        let (mut fast, mut t2) = ([0.0; 12], [0.0; 12]);
        g.rhs(0.0, &z, &mut fast).unwrap();
        g.rhs_table2(0.0, &z, &mut t2).unwrap();
        close(&t2[6..], &fast[6..], 1e-12, "rhs_table2 vs rhs");
    }
}

#[test]
fn translation_generated_matches_the_closed_form_rhs() {
    // N = 2: q̇ = ω(1 + q²)/2, ω̇ = 2f/[m(1 + q²)] − ω²q (CONVENTIONS.md)
    let m = Translation::new(&TranslationParams::default()).unwrap();
    let g = m.generated();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let z = [rng.gen_range(-3.0..3.0), rng.gen_range(-2.0..2.0)];
        let mut d = [0.0; 2];
        g.rhs(0.0, &z, &mut d).unwrap();
        let (q, w) = (z[0], z[1]);
        let expect = [
            w * (1.0 + q * q) / 2.0,
            2.0 * m.force / (m.mass * (1.0 + q * q)) - w * w * q,
        ];
        close(&d, &expect, 1e-14, "translation");
        let generic = CayleyRhs::<Translation, 2>::new(m).unwrap();
        let mut e = [0.0; 2];
        generic.rhs(0.0, &z, &mut e).unwrap();
        close(&d, &e, 1e-13, "translation generic");
    }
}
