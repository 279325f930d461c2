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
