//! The one-DOF translation matches the closed form x(t) = x0 + v0 t + ½(f/m)t² in both
//! formulations (the traditional one to rounding, since RK methods integrate a quadratic exactly;
//! the N = 2 Cayley form, whose ω-equation is nonlinear, to the integrator's tolerance).

use cayley_models::run::{simulate, Formulation};
use cayley_models::scenario::{Method, ModelKind, Scenario};
use cayley_models::translation::Translation;

#[test]
fn both_formulations_match_the_closed_form() {
    let mut sc = Scenario::builtin(ModelKind::Translation);
    sc.integrator.method = Method::Dop853;
    sc.integrator.rtol = 1e-13;
    sc.integrator.atol = 1e-13;
    sc.output.times = Some((0..=50).map(|i| 0.2 * i as f64).collect());
    let m = Translation::new(&sc.translation).unwrap();
    for (f, tol) in [
        (Formulation::Traditional, 1e-13),
        (Formulation::Cayley, 1e-10),
    ] {
        let tr = simulate(&sc, f).unwrap();
        assert_eq!(tr.t.len(), 51);
        for (k, &t) in tr.t.iter().enumerate() {
            let [x, v] = m.exact(t);
            let scale = x.abs().max(1.0);
            assert!((tr.q[k][0] - x).abs() < tol * scale, "{f:?} x at t = {t}");
            assert!((tr.qd[k][0] - v).abs() < tol * scale, "{f:?} v at t = {t}");
            // ω = 2v/(1 + x²), the project's sign convention
            let w = 2.0 * v / (1.0 + x * x);
            assert!((tr.w[k][0] - w).abs() < tol * scale, "{f:?} ω at t = {t}");
        }
    }
}

#[test]
fn rk4_is_exact_on_the_traditional_quadratic() {
    let mut sc = Scenario::builtin(ModelKind::Translation);
    sc.integrator.method = Method::Rk4;
    sc.integrator.step = 0.5;
    let m = Translation::new(&sc.translation).unwrap();
    let tr = simulate(&sc, Formulation::Traditional).unwrap();
    let t = *tr.t.last().unwrap();
    assert_eq!(t, 10.0);
    assert!((tr.q.last().unwrap()[0] - m.exact(t)[0]).abs() < 1e-12);
}
