//! Without the damper, the attitude motion in a circular orbit has a Jacobi integral in the LVLH
//! frame (rotating at n about â3):
//! h = ½ ω̌ᵀJ'ω̌ − ½ n² cᵀJ'c + (3/2) n² aᵀJ'a, with ω̌ = ω' − n c, a = C1 â1, c = C1 â3.
//! It must stay constant along both formulations (an independent check of the gravity-gradient
//! torque, the LVLH kinematics and, through the Cayley form, the generated equations). (The damper
//! acts on the inertial rate ω', not on ω̌, so with it h is not monotone: it drags the body behind
//! LVLH, the paper's 60-minute lag.)

use cayley_models::kinematics::mrp_dcm;
use cayley_models::run::{simulate, Formulation};
use cayley_models::scenario::{Method, ModelKind, Scenario};
use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use nalgebra::Vector3;

fn jacobi(sc: &Spacecraft, y: &[f64]) -> f64 {
    let s = Vector3::new(y[0], y[1], y[2]);
    let w = Vector3::new(y[3], y[4], y[5]);
    let c1 = mrp_dcm(&s);
    let (a, c) = (c1.column(0).into_owned(), c1.column(2).into_owned());
    let n = sc.mean_motion;
    let wr = w - c * n;
    let j = &sc.inertia;
    0.5 * wr.dot(&(j * wr)) - 0.5 * n * n * c.dot(&(j * c)) + 1.5 * n * n * a.dot(&(j * a))
}

fn run(params: SpacecraftParams, f: Formulation) -> (Spacecraft, Vec<f64>) {
    let sc = Spacecraft::new(&params).unwrap();
    let mut s = Scenario::builtin(ModelKind::Spacecraft);
    s.spacecraft = params;
    s.integrator.method = Method::Dop853;
    s.integrator.rtol = 1e-13;
    s.integrator.atol = 1e-15;
    let tr = simulate(&s, f).unwrap();
    let h = tr.traditional.iter().map(|y| jacobi(&sc, y)).collect();
    (sc, h)
}

#[test]
fn jacobi_integral_is_conserved_without_damping() {
    let params = SpacecraftParams {
        damping: 0.0,
        attitude_mrp: [0.05, -0.1, -0.2],
        rate_lvlh: [2e-4, -1e-4, 3e-4],
        ..SpacecraftParams::default()
    };
    for f in [Formulation::Traditional, Formulation::Cayley] {
        let (_, h) = run(params.clone(), f);
        let spread = h.iter().fold(0.0f64, |m, v| m.max((v - h[0]).abs()));
        assert!(
            spread < 1e-9 * h[0].abs(),
            "{f:?}: h varies by {spread:e} (h0 = {:e})",
            h[0]
        );
    }
}

#[test]
fn the_models_conserved_quantities_match_this_jacobi_integral_and_are_conserved() {
    // `Spacecraft::conserved` (what the CLI's divergence check follows) against the independent
    // `jacobi` above and the two-body integrals written here, along an undamped run.
    let params = SpacecraftParams {
        damping: 0.0,
        attitude_mrp: [0.05, -0.1, -0.2],
        rate_lvlh: [2e-4, -1e-4, 3e-4],
        ..SpacecraftParams::default()
    };
    let (sc, h) = run(params.clone(), Formulation::Cayley);
    let mut s = Scenario::builtin(ModelKind::Spacecraft);
    s.spacecraft = params;
    s.integrator.method = Method::Dop853;
    let tr = simulate(&s, Formulation::Cayley).unwrap();
    let y0 = &tr.traditional[0];
    let c0 = sc.conserved(y0.as_slice().try_into().unwrap());
    assert_eq!(
        c0.iter().map(|c| c.name).collect::<Vec<_>>(),
        [
            "orbital energy",
            "orbital angular momentum",
            "Jacobi integral"
        ]
    );
    assert!(
        (c0[2].value - h[0]).abs() <= 1e-12 * h[0].abs(),
        "{} vs {}",
        c0[2].value,
        h[0]
    );
    let x = Vector3::new(y0[6], y0[7], y0[8]);
    let v = Vector3::new(y0[9], y0[10], y0[11]);
    let energy = 0.5 * v.norm_squared() - sc.mu / x.norm();
    assert!((c0[0].value - energy).abs() <= 1e-14 * energy.abs());
    assert!((c0[1].value - x.cross(&v).norm()).abs() <= 1e-14 * x.cross(&v).norm());
    for y in &tr.traditional {
        let c = sc.conserved(y.as_slice().try_into().unwrap());
        for (a, b) in c.iter().zip(&c0) {
            assert!(
                (a.value - b.value).abs() < 1e-9 * b.scale,
                "{}: {} vs {}",
                a.name,
                a.value,
                b.value
            );
        }
    }
    // With the damper the Jacobi integral is not conserved, so it is not offered.
    let damped = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    assert_eq!(damped.conserved(&damped.initial).len(), 2);
}
