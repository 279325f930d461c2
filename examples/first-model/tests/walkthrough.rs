//! Checks the README's "Your first model" walkthrough: the README shows this crate's files
//! verbatim, and the generated double pendulum is right — its Lagrange right-hand side against
//! the textbook closed form, both routes (Cayley form and ordinary Lagrange equations) integrated
//! to the same motion, energy conserved and the fictitious coordinate held at zero.

use cayley_example_first_model::{DoublePendulum, DoublePendulumInputs, DoublePendulumParams};
use cayley_runtime::ode::{ode45, Options};
use cayley_runtime::{OdeSystem, RhsError};
use rand::{Rng, SeedableRng};

const PARAMS: DoublePendulumParams = DoublePendulumParams {
    m1: 1.0,
    m2: 0.5,
    l1: 1.0,
    l2: 0.8,
    g: 9.81,
};

fn model() -> DoublePendulum {
    DoublePendulum::new(PARAMS, DoublePendulumInputs {})
}

#[test]
fn the_readme_shows_this_crates_files_verbatim() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/../../README.md")).expect("README.md");
    for file in ["pendulum.toml", "build.rs", "src/lib.rs", "src/main.rs"] {
        let text = std::fs::read_to_string(format!("{root}/{file}")).expect(file);
        assert!(
            readme.contains(&text),
            "README.md's walkthrough does not show examples/first-model/{file} as it is"
        );
    }
}

/// θ̈ of the double pendulum (absolute angles) from the textbook equations
/// (m1 + m2) l1² θ̈1 + m2 l1 l2 cos Δ θ̈2 = −m2 l1 l2 sin Δ θ̇2² − (m1 + m2) g l1 sin θ1,
/// m2 l1 l2 cos Δ θ̈1 + m2 l2² θ̈2 = m2 l1 l2 sin Δ θ̇1² − m2 g l2 sin θ2, Δ = θ1 − θ2,
/// solved by Cramer's rule.
fn closed_form(th: [f64; 2], thd: [f64; 2]) -> [f64; 2] {
    let DoublePendulumParams { m1, m2, l1, l2, g } = PARAMS;
    let (s, c) = (th[0] - th[1]).sin_cos();
    let (a, b, d) = ((m1 + m2) * l1 * l1, m2 * l1 * l2 * c, m2 * l2 * l2);
    let r1 = -m2 * l1 * l2 * s * thd[1] * thd[1] - (m1 + m2) * g * l1 * th[0].sin();
    let r2 = m2 * l1 * l2 * s * thd[0] * thd[0] - m2 * g * l2 * th[1].sin();
    let det = a * d - b * b;
    [(r1 * d - b * r2) / det, (a * r2 - b * r1) / det]
}

#[test]
fn lagrange_rhs_matches_the_closed_form_at_50_states() {
    let m = model();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..50 {
        let th = [rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0)];
        let thd = [rng.gen_range(-4.0..4.0), rng.gen_range(-4.0..4.0)];
        let y = [th[0], th[1], 0.0, thd[0], thd[1], 0.0];
        let mut dy = [0.0; 6];
        m.lagrange_rhs(0.0, &y, &mut dy).expect("positive definite");
        let want = closed_form(th, thd);
        let scale = want[0].abs().max(want[1].abs()).max(1.0);
        for k in 0..2 {
            assert!((dy[k] - thd[k]).abs() == 0.0, "q̇ is the state's velocity");
            assert!(
                (dy[3 + k] - want[k]).abs() <= 1e-12 * scale,
                "θ̈{} at {y:?}: generated {} vs closed form {}",
                k + 1,
                dy[3 + k],
                want[k]
            );
        }
        assert_eq!(
            (dy[2], dy[5]),
            (0.0, 0.0),
            "the fictitious coordinate is at rest"
        );
    }
}

/// The ordinary Lagrange equations as an `OdeSystem` (state [q; q̇]).
struct Lagrange(DoublePendulum);

impl OdeSystem<6> for Lagrange {
    fn rhs(&self, t: f64, y: &[f64; 6], dydt: &mut [f64; 6]) -> Result<(), RhsError> {
        self.0.lagrange_rhs(t, y, dydt)
    }
}

fn wrapped(a: f64) -> f64 {
    a.sin().atan2(a.cos())
}

#[test]
fn both_routes_agree_conserve_energy_and_keep_the_padding_at_zero() {
    let m = model();
    let (q, qdot) = ([0.5, -0.3, 0.0], [0.0, 1.0, 0.0]);
    let w = m.omega_from_qdot(&q, &qdot);
    let y0 = [q[0], q[1], q[2], w[0], w[1], w[2]];
    let opts = Options::with_tolerances(1e-11, 1e-11);
    let cayley = ode45(&m, 0.0, 20.0, y0, &opts).expect("Cayley form");
    let lagrange = ode45(
        &Lagrange(m),
        0.0,
        20.0,
        [q[0], q[1], 0.0, qdot[0], qdot[1], 0.0],
        &opts,
    )
    .expect("Lagrange equations");
    let (_, yc) = cayley.last().unwrap();
    let (_, yl) = lagrange.last().unwrap();
    let qd = m.qdot_from_omega(&[yc[0], yc[1], yc[2]], &[yc[3], yc[4], yc[5]]);
    for k in 0..2 {
        assert!(
            wrapped(yc[k] - yl[k]).abs() < 1e-7,
            "θ{} after 20 s: {} vs {}",
            k + 1,
            yc[k],
            yl[k]
        );
        assert!(
            (qd[k] - yl[3 + k]).abs() < 1e-6,
            "θ̇{} after 20 s: {} vs {}",
            k + 1,
            qd[k],
            yl[3 + k]
        );
    }
    let e0 = m.energy(&y0);
    for y in &cayley.y {
        // Analytically q̇3 = 0; numerically only rounding moves it (a random walk of ~1e-16 per step).
        assert!(
            y[2].abs() < 1e-10,
            "the fictitious coordinate left zero: {}",
            y[2]
        );
        assert!(
            (m.energy(y) - e0).abs() < 1e-8 * e0.abs(),
            "energy {} vs {e0}",
            m.energy(y)
        );
    }
}
