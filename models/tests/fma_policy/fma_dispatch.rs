//! The generated right-hand sides run with hardware fused multiply-adds when the CPU has them
//! (`cayley_runtime::fma`): both variants agree with the generic AD path to 1e-12 relative, and
//! with each other to rounding, and on an FMA machine the default really takes the fused variant
//! (its results differ from `FmaPolicy::Never` in the last bits at some state).
//!
//! This is its own test binary: it changes the process-wide policy.

use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_models::wheels::{Wheels, WheelsParams};
use cayley_runtime::fma::{self, FmaPolicy};
use cayley_runtime::reference::{CayleyRhs, LagrangianModel};
use cayley_runtime::OdeSystem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest |a − b| relative to the largest |b| of each half (q̇ and ω̇).
fn rel_diff(a: &[f64; 12], b: &[f64; 12]) -> f64 {
    [0..6, 6..12]
        .into_iter()
        .map(|r| {
            let scale = b[r.clone()]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                .max(f64::MIN_POSITIVE);
            a[r.clone()]
                .iter()
                .zip(&b[r])
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs() / scale))
        })
        .fold(0.0, f64::max)
}

fn eval(sys: &impl OdeSystem<12>, z: &[f64; 12], policy: FmaPolicy) -> [f64; 12] {
    fma::set_policy(policy);
    let mut out = [0.0; 12];
    sys.rhs(0.0, z, &mut out).unwrap();
    fma::set_policy(FmaPolicy::Auto);
    out
}

fn check<M: LagrangianModel + Clone>(model: &M, generated: &impl OdeSystem<12>, pos: f64) {
    let generic = CayleyRhs::<M, 12>::new(model.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut differ = 0;
    for _ in 0..50 {
        let mut z = [0.0; 12];
        for (i, v) in z.iter_mut().enumerate() {
            let u: f64 = rng.gen_range(-1.0..1.0);
            *v = match i {
                0..=2 => 0.5 * u,
                3..=5 => pos * (1.0 + u),
                _ => 2e-3 * u,
            };
        }
        let mut reference = [0.0; 12];
        generic.rhs(0.0, &z, &mut reference).unwrap();
        let auto = eval(generated, &z, FmaPolicy::Auto);
        let never = eval(generated, &z, FmaPolicy::Never);
        assert!(
            rel_diff(&auto, &reference) <= 1e-12,
            "fused vs generic at {z:?}"
        );
        assert!(
            rel_diff(&never, &reference) <= 1e-12,
            "unfused vs generic at {z:?}"
        );
        assert!(
            rel_diff(&auto, &never) <= 1e-13,
            "fused vs unfused at {z:?}"
        );
        differ += usize::from(auto != never);
    }
    if fma::hardware_fma() {
        assert!(differ > 0, "the default policy never took the fused kernel");
    } else {
        assert_eq!(
            differ, 0,
            "without hardware FMA both policies run the same code"
        );
    }
}

#[test]
fn both_variants_agree_with_the_generic_path() {
    let _policy = crate::lock_policy();
    assert!(fma::fused() == fma::hardware_fma());
    let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    check(&sc, &sc.generated(), 1.0);
    let wh = Wheels::new(&WheelsParams::default()).unwrap();
    check(&wh, &wh.generated(), 1.0);
}
