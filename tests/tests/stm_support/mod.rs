//! The generated variational systems `…WithStm` and `…LagrangeWithStm` (issue 12, item 5), for
//! the spacecraft and the random 3-DOF model of `tests/build.rs` (and the wheels and the padded
//! model where cheap); a module of `dynamics_reference`, which owns the models:
//!
//! - Φ(t0, t0) = I, and Φ(t, t0) against **central differences of the flow**: every column from
//!   two runs of the plain system from y0 ± h_j e_j (DOP853, RelTol 1e-12). Error budget: the
//!   truncation error of the difference is ≈ h²·|∂³y/∂y0³|, the integration error of the two
//!   runs ≈ RelTol·|y|/h; with h_j = 1e-4·σ_j (σ_j a typical magnitude) both are ≲ 1e-8 of
//!   ‖Φ‖, so the bound is 1e-6 relative to the max norm of Φ (a wrong entry of F, a transposed
//!   product or a dropped term is O(1) wrong);
//! - the composition Φ(t2, t0) = Φ(t2, t1) Φ(t1, t0) (three runs, 1e-8 relative);
//! - Liouville's formula det Φ(t) = exp(∫ tr F dt), tr F integrated with the state
//!   (1e-8 relative);
//! - the generated systems against the generic `cayley_runtime::Variational` (loops, every F
//!   entry) at random augmented states: the state part bit-identical, Φ̇ to 1e-12 relative;
//!   Lagrange version too;
//! - `ErrorControl::First(D)`: the state of an STM run is bit-identical to the state-only run.

use cayley_runtime::ode::{dop853, ode45, ErrorControl, Options};
use cayley_runtime::{OdeJacobian, OdeSystem, RhsError, Variational};

use super::*;

/// The Lagrange RHS of a generated model as a system with its Jacobian (for the generic
/// `Variational`).
struct Lagrange<S>(S);

macro_rules! lagrange_system {
    ($ty:ty, $d:literal) => {
        impl OdeSystem<$d> for Lagrange<$ty> {
            fn rhs(&self, t: f64, y: &[f64; $d], dy: &mut [f64; $d]) -> Result<(), RhsError> {
                self.0.lagrange_rhs(t, y, dy)
            }
        }
        impl OdeJacobian<$d> for Lagrange<$ty> {
            fn jacobian(
                &self,
                t: f64,
                y: &[f64; $d],
                jac: &mut [[f64; $d]; $d],
            ) -> Result<(), RhsError> {
                self.0.lagrange_jacobian(t, y, jac)
            }
        }
    };
}
lagrange_system!(spacecraft::Spacecraft, 12);
lagrange_system!(random3::Random3, 6);
lagrange_system!(wheels::Wheels, 12);
lagrange_system!(padded2::Padded2, 6);

/// ‖a − b‖∞ / ‖b‖∞.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn flat<const D: usize>(m: &[[f64; D]; D]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

/// The generated augmented RHS against the generic one at `n` random augmented states around
/// the states `states()` gives: state part bit-identical, Φ part to 1e-12.
macro_rules! compare_with_generic {
    ($name:expr, $gen:expr, $plain:expr, $d:literal, $e:literal, $y:expr, $rng:expr) => {{
        let generic = Variational::<_, $d, $e>::new($plain);
        let y: [f64; $d] = $y;
        let mut z = [0.0; $e];
        z[..$d].copy_from_slice(&y);
        for v in &mut z[$d..] {
            *v = $rng.gen_range(-1.0..1.0);
        }
        let t = $rng.gen_range(0.0..5.0);
        let (mut a, mut b) = ([0.0; $e], [0.0; $e]);
        $gen.rhs(t, &z, &mut a).unwrap();
        generic.rhs(t, &z, &mut b).unwrap();
        assert_eq!(a[..$d], b[..$d], "{}: state part not bit-identical", $name);
        let r = rel(&a[$d..], &b[$d..]);
        assert!(
            r <= 1e-12,
            "{}: generated Φ̇ vs generic, relative {r:e}",
            $name
        );
        r
    }};
}

#[test]
fn generated_stm_systems_match_the_generic_variational_system() {
    let mut rng = ChaCha8Rng::seed_from_u64(61);
    let mut worst = 0.0f64;
    for _ in 0..10 {
        let (gen, _) = random3_model(&mut rng);
        let y = [0.3, -0.5, 0.8, 0.4, -0.2, 0.6];
        let c = random3::Random3WithStm::new(gen);
        worst = worst.max(compare_with_generic!("random3", c, gen, 6, 42, y, rng));
        let l = random3::Random3LagrangeWithStm::new(gen);
        let lag = Lagrange(gen);
        worst = worst.max(compare_with_generic!(
            "random3 Lagrange",
            l,
            lag,
            6,
            42,
            y,
            rng
        ));

        let p = spacecraft_params(&mut rng);
        let gen = spacecraft::Spacecraft::new(p, spacecraft::SpacecraftInputs {});
        let (q, w) = spacecraft_state(&mut rng, p.mu);
        let mut y = [0.0; 12];
        y[..6].copy_from_slice(&q);
        y[6..].copy_from_slice(&w);
        let c = spacecraft::SpacecraftWithStm::new(gen);
        worst = worst.max(compare_with_generic!("spacecraft", c, gen, 12, 156, y, rng));
        let l = spacecraft::SpacecraftLagrangeWithStm::new(gen);
        let lag = Lagrange(gen);
        worst = worst.max(compare_with_generic!(
            "spacecraft Lagrange",
            l,
            lag,
            12,
            156,
            y,
            rng
        ));
    }
    println!("worst relative difference generated vs generic Φ̇: {worst:e}");
}

/// The spacecraft of these tests: one random parameter set, a state on a ~1.3 Earth-radius orbit.
fn spacecraft_case() -> (spacecraft::Spacecraft, [f64; 12], f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(71);
    let p = spacecraft_params(&mut rng);
    let gen = spacecraft::Spacecraft::new(p, spacecraft::SpacecraftInputs {});
    let (q, w) = spacecraft_state(&mut rng, p.mu);
    let mut y = [0.0; 12];
    y[..6].copy_from_slice(&q);
    y[6..].copy_from_slice(&w);
    // A quarter of the orbit period of the ~1.3 radius orbit (in the model's time unit).
    let period = 2.0 * std::f64::consts::PI * (1.3f64.powi(3) / p.mu).sqrt();
    (gen, y, 0.25 * period)
}

fn random3_case() -> (random3::Random3, [f64; 6], f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(72);
    let (gen, _) = random3_model(&mut rng);
    (gen, [0.3, -0.5, 0.8, 0.4, -0.2, 0.6], 2.0)
}

fn tight<const D: usize>() -> Options<D> {
    Options::with_tolerances(1e-12, 1e-12)
}

/// Φ(tf, t0) of the STM system from `y0`, and the state there.
fn stm_run<S: OdeSystem<E>, const D: usize, const E: usize>(
    sys: &S,
    y0: &[f64; D],
    t0: f64,
    tf: f64,
) -> [f64; E] {
    let z0 = Variational::<(), D, E>::initial(y0);
    let mut opts = tight::<E>();
    opts.error_control = ErrorControl::First(D);
    *dop853(sys, t0, tf, z0, &opts).unwrap().y.last().unwrap()
}

/// Φ from central differences of the flow of `plain` (see the module docs).
fn flow_differences<S: OdeSystem<D>, const D: usize>(
    plain: &S,
    y0: &[f64; D],
    sigma: &[f64; D],
    tf: f64,
) -> [[f64; D]; D] {
    let mut phi = [[0.0; D]; D];
    for j in 0..D {
        let h = 1e-4 * sigma[j];
        let (mut yp, mut ym) = (*y0, *y0);
        yp[j] += h;
        ym[j] -= h;
        let fp = *dop853(plain, 0.0, tf, yp, &tight())
            .unwrap()
            .y
            .last()
            .unwrap();
        let fm = *dop853(plain, 0.0, tf, ym, &tight())
            .unwrap()
            .y
            .last()
            .unwrap();
        for i in 0..D {
            phi[i][j] = (fp[i] - fm[i]) / (yp[j] - ym[j]);
        }
    }
    phi
}

#[test]
fn stm_is_identity_at_t0_and_matches_differences_of_the_flow() {
    let (gen, y0, tf) = spacecraft_case();
    type C = spacecraft::SpacecraftWithStm;
    let z0 = C::initial(&y0);
    let eye: [[f64; 12]; 12] = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j)));
    assert_eq!(C::stm(&z0), eye);
    assert_eq!(C::state(&z0), y0);
    let sys = C::new(gen);
    let z = stm_run::<_, 12, 156>(&sys, &y0, 0.0, tf);
    let sigma = [
        0.3, 0.3, 0.3, 1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3,
    ];
    let fd = flow_differences(&gen, &y0, &sigma, tf);
    let r = rel(&flat(&C::stm(&z)), &flat(&fd));
    println!("spacecraft Φ vs differences of the flow: {r:e}");
    assert!(
        r <= 1e-6,
        "spacecraft Φ vs differences of the flow: relative {r:e}"
    );

    let (gen, y0, tf) = random3_case();
    let sys = random3::Random3WithStm::new(gen);
    let z = stm_run::<_, 6, 42>(&sys, &y0, 0.0, tf);
    let fd = flow_differences(&gen, &y0, &[1.0; 6], tf);
    let r = rel(&flat(&random3::Random3WithStm::stm(&z)), &flat(&fd));
    println!("random3 Φ vs differences of the flow: {r:e}");
    assert!(
        r <= 1e-6,
        "random3 Φ vs differences of the flow: relative {r:e}"
    );
    // The Lagrange STM of the same model: Φ of [q; q̇], from the differences of lagrange_rhs.
    let sys = random3::Random3LagrangeWithStm::new(gen);
    let z = stm_run::<_, 6, 42>(&sys, &y0, 0.0, tf);
    let fd = flow_differences(&Lagrange(gen), &y0, &[1.0; 6], tf);
    let r = rel(&flat(&random3::Random3LagrangeWithStm::stm(&z)), &flat(&fd));
    assert!(
        r <= 1e-6,
        "random3 Lagrange Φ vs differences: relative {r:e}"
    );
}

fn matmul<const D: usize>(a: &[[f64; D]; D], b: &[[f64; D]; D]) -> [[f64; D]; D] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..D).map(|k| a[i][k] * b[k][j]).sum()))
}

#[test]
fn stm_composes() {
    let (gen, y0, tf) = spacecraft_case();
    type C = spacecraft::SpacecraftWithStm;
    let sys = C::new(gen);
    let t1 = 0.4 * tf;
    let z1 = stm_run::<_, 12, 156>(&sys, &y0, 0.0, t1);
    let z21 = stm_run::<_, 12, 156>(&sys, &C::state(&z1), t1, tf);
    let z20 = stm_run::<_, 12, 156>(&sys, &y0, 0.0, tf);
    let composed = matmul(&C::stm(&z21), &C::stm(&z1));
    let r = rel(&flat(&composed), &flat(&C::stm(&z20)));
    println!("spacecraft composition: {r:e}");
    assert!(
        r <= 1e-8,
        "spacecraft Φ(t2,t1)Φ(t1,t0) vs Φ(t2,t0): relative {r:e}"
    );
    // The other order is not it (the matrices do not commute): the test can tell.
    let wrong = matmul(&C::stm(&z1), &C::stm(&z21));
    assert!(rel(&flat(&wrong), &flat(&C::stm(&z20))) > 1e-3);

    let (gen, y0, tf) = random3_case();
    type R = random3::Random3WithStm;
    let sys = R::new(gen);
    let z1 = stm_run::<_, 6, 42>(&sys, &y0, 0.0, 0.5 * tf);
    let z21 = stm_run::<_, 6, 42>(&sys, &R::state(&z1), 0.5 * tf, tf);
    let z20 = stm_run::<_, 6, 42>(&sys, &y0, 0.0, tf);
    let r = rel(
        &flat(&matmul(&R::stm(&z21), &R::stm(&z1))),
        &flat(&R::stm(&z20)),
    );
    assert!(r <= 1e-8, "random3 composition: relative {r:e}");
}

/// [z; ∫ tr F dt]: the STM system `sys` with the trace of F (`jac`) integrated alongside.
struct WithTrace<S, J, const D: usize, const E: usize> {
    sys: S,
    jac: J,
}

impl<S, J, const D: usize, const E: usize, const E1: usize> OdeSystem<E1> for WithTrace<S, J, D, E>
where
    S: OdeSystem<E>,
    J: OdeJacobian<D>,
{
    fn rhs(&self, t: f64, z: &[f64; E1], dz: &mut [f64; E1]) -> Result<(), RhsError> {
        let zz: [f64; E] = std::array::from_fn(|i| z[i]);
        let mut d = [0.0; E];
        self.sys.rhs(t, &zz, &mut d)?;
        dz[..E].copy_from_slice(&d);
        let y: [f64; D] = std::array::from_fn(|i| z[i]);
        let mut f = [[0.0; D]; D];
        self.jac.jacobian(t, &y, &mut f)?;
        dz[E] = (0..D).map(|i| f[i][i]).sum();
        Ok(())
    }
}

fn liouville<
    S: OdeSystem<E>,
    J: OdeJacobian<D>,
    const D: usize,
    const E: usize,
    const E1: usize,
>(
    sys: S,
    jac: J,
    y0: &[f64; D],
    tf: f64,
    what: &str,
) {
    let aug = WithTrace::<S, J, D, E> { sys, jac };
    let z0 = Variational::<(), D, E>::initial(y0);
    let mut w0 = [0.0; E1];
    w0[..E].copy_from_slice(&z0);
    let mut opts = tight::<E1>();
    opts.error_control = ErrorControl::First(D);
    let w = *dop853(&aug, 0.0, tf, w0, &opts).unwrap().y.last().unwrap();
    let phi = DMatrix::from_fn(D, D, |i, j| w[D + i * D + j]);
    let (det, want) = (phi.determinant(), w[E].exp());
    let r = (det - want).abs() / want.abs();
    println!("{what}: det Φ = {det:e}, exp(∫ tr F) = {want:e}, relative {r:e}");
    assert!(
        r <= 1e-8,
        "{what}: Liouville: det Φ = {det} vs exp(∫ tr F dt) = {want}"
    );
    // A nontrivial check: the volume did change.
    assert!(
        (want - 1.0).abs() > 1e-6,
        "{what}: tr F integrates to ~0; pick another case"
    );
}

#[test]
fn stm_satisfies_liouvilles_formula() {
    let (gen, y0, tf) = spacecraft_case();
    liouville::<_, _, 12, 156, 157>(
        spacecraft::SpacecraftWithStm::new(gen),
        gen,
        &y0,
        tf,
        "spacecraft",
    );
    let (gen, y0, tf) = random3_case();
    liouville::<_, _, 6, 42, 43>(random3::Random3WithStm::new(gen), gen, &y0, tf, "random3");
    liouville::<_, _, 6, 42, 43>(
        random3::Random3LagrangeWithStm::new(gen),
        Lagrange(gen),
        &y0,
        tf,
        "random3 Lagrange",
    );
}

#[test]
fn first_d_error_control_keeps_the_state_bit_identical() {
    let (gen, y0, _) = spacecraft_case();
    let tf = 2000.0;
    let plain = ode45(&gen, 0.0, tf, y0, &Options::with_tolerances(1e-10, 1e-10)).unwrap();
    type C = spacecraft::SpacecraftWithStm;
    let mut opts = Options::<156>::with_tolerances(1e-10, 1e-10);
    opts.error_control = ErrorControl::First(12);
    let stm = ode45(&C::new(gen), 0.0, tf, C::initial(&y0), &opts).unwrap();
    assert_eq!(plain.t, stm.t, "output times");
    assert_eq!(plain.stats.accepted_steps, stm.stats.accepted_steps);
    assert_eq!(plain.stats.failed_steps, stm.stats.failed_steps);
    for (a, z) in plain.y.iter().zip(&stm.y) {
        assert_eq!(*a, C::state(z), "state part not bit-identical");
    }
}
