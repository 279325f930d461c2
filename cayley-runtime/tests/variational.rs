//! The generic variational system and the error-control option (issue 12):
//!
//! - `Variational` of a linear system ẏ = Ay against the closed form Φ(t) = exp(At) (harmonic
//!   oscillator with damping: rotation and decay), Φ(t0, t0) = I, and the layout helpers;
//! - `ErrorControl::First(D)` on a variational run takes exactly the steps of the state-only run
//!   (state bit-identical, same statistics) for ode45 and DOP853, while `All` does not;
//! - `First(0)` and `First(n > D)` are validation errors, not panics;
//! - the chart-change helpers: `mrp_shadow_stm` against central differences of
//!   `maps::mrp_shadow`, and `lagrange_to_cayley_stm` undoing `cayley_to_lagrange_stm`.

use cayley_runtime::maps::mrp_shadow;
use cayley_runtime::ode::{dop853, ode45, ErrorControl, IntegrationError, Options};
use cayley_runtime::variational::{
    cayley_to_lagrange_stm, lagrange_to_cayley_stm, mrp_shadow_stm, pack,
};
use cayley_runtime::{OdeJacobian, OdeSystem, RhsError, Variational};

/// ẍ = −ω0²x − 2ζω0ẋ (ω0 = 2, ζ = 0.1).
struct Damped;
const W0: f64 = 2.0;
const ZETA: f64 = 0.1;

impl OdeSystem<2> for Damped {
    fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) -> Result<(), RhsError> {
        dy[0] = y[1];
        dy[1] = -W0 * W0 * y[0] - 2.0 * ZETA * W0 * y[1];
        Ok(())
    }
}

impl OdeJacobian<2> for Damped {
    fn jacobian(&self, _t: f64, _y: &[f64; 2], jac: &mut [[f64; 2]; 2]) -> Result<(), RhsError> {
        *jac = [[0.0, 1.0], [-W0 * W0, -2.0 * ZETA * W0]];
        Ok(())
    }
}

/// exp(At) of the damped oscillator in closed form: e^(−ζω0 t)[cos(ωd t) I + sin(ωd t)/ωd (A + ζω0 I)].
fn expm(t: f64) -> [[f64; 2]; 2] {
    let a = ZETA * W0;
    let wd = W0 * (1.0 - ZETA * ZETA).sqrt();
    let (c, s) = ((wd * t).cos(), (wd * t).sin() / wd);
    let e = (-a * t).exp();
    [
        [e * (c + s * a), e * s],
        [e * s * (-W0 * W0), e * (c + s * (-2.0 * a + a))],
    ]
}

/// A nonlinear system (Duffing with forcing) for the step-sequence tests.
struct Duffing;

impl OdeSystem<2> for Duffing {
    fn rhs(&self, t: f64, y: &[f64; 2], dy: &mut [f64; 2]) -> Result<(), RhsError> {
        dy[0] = y[1];
        dy[1] = -y[0] - 0.5 * y[0] * y[0] * y[0] - 0.1 * y[1] + 0.3 * t.cos();
        Ok(())
    }
}

impl OdeJacobian<2> for Duffing {
    fn jacobian(&self, _t: f64, y: &[f64; 2], jac: &mut [[f64; 2]; 2]) -> Result<(), RhsError> {
        *jac = [[0.0, 1.0], [-1.0 - 1.5 * y[0] * y[0], -0.1]];
        Ok(())
    }
}

type DampedVar = Variational<Damped, 2, 6>;

#[test]
fn linear_stm_is_the_matrix_exponential() {
    let z0 = DampedVar::initial(&[0.7, -0.3]);
    assert_eq!(DampedVar::stm(&z0), [[1.0, 0.0], [0.0, 1.0]]);
    assert_eq!(DampedVar::state(&z0), [0.7, -0.3]);
    let opts = Options::with_tolerances(1e-12, 1e-14);
    let sol = ode45(&DampedVar::new(Damped), 0.0, 5.0, z0, &opts).unwrap();
    for (t, z) in sol.t.iter().zip(&sol.y) {
        let (phi, want) = (DampedVar::stm(z), expm(*t));
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (phi[i][j] - want[i][j]).abs() < 1e-9,
                    "t = {t}: Φ[{i}][{j}] = {} vs exp(At) {}",
                    phi[i][j],
                    want[i][j]
                );
            }
        }
        // The state is Φ y0 for a linear system.
        let y = DampedVar::state(z);
        let py = [
            phi[0][0] * 0.7 - phi[0][1] * 0.3,
            phi[1][0] * 0.7 - phi[1][1] * 0.3,
        ];
        assert!((y[0] - py[0]).abs() < 1e-9 && (y[1] - py[1]).abs() < 1e-9);
    }
    assert_eq!(
        pack::<2, 6>(&[1.0, 2.0], &[[3.0, 4.0], [5.0, 6.0]]),
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    );
}

#[test]
fn first_d_error_control_reproduces_the_state_only_steps() {
    type V = Variational<Duffing, 2, 6>;
    let (y0, tf) = ([1.0, 0.0], 30.0);
    let plain_opts = Options::<2>::with_tolerances(1e-8, 1e-10);
    let mut var_opts = Options::<6>::with_tolerances(1e-8, 1e-10);
    var_opts.error_control = ErrorControl::First(2);
    for method in ["ode45", "dop853"] {
        let run2 = |o: &Options<2>| match method {
            "ode45" => ode45(&Duffing, 0.0, tf, y0, o),
            _ => dop853(&Duffing, 0.0, tf, y0, o),
        };
        let run6 = |o: &Options<6>| match method {
            "ode45" => ode45(&V::new(Duffing), 0.0, tf, V::initial(&y0), o),
            _ => dop853(&V::new(Duffing), 0.0, tf, V::initial(&y0), o),
        };
        let plain = run2(&plain_opts).unwrap();
        let var = run6(&var_opts).unwrap();
        assert_eq!(plain.t, var.t, "{method}: output times");
        for (a, z) in plain.y.iter().zip(&var.y) {
            assert_eq!(*a, V::state(z), "{method}: state part not bit-identical");
        }
        assert_eq!(plain.stats.accepted_steps, var.stats.accepted_steps);
        assert_eq!(plain.stats.failed_steps, var.stats.failed_steps);
        // Controlling Φ too (the default) changes the steps: the option is what made them equal.
        let all = run6(&Options::<6>::with_tolerances(1e-8, 1e-10)).unwrap();
        assert_ne!(all.t, plain.t, "{method}: All gave the state-only steps");
    }
}

#[test]
fn invalid_error_control_is_an_option_error() {
    for n in [0, 3, 100] {
        let opts = Options::<2> {
            error_control: ErrorControl::First(n),
            ..Options::default()
        };
        for r in [
            ode45(&Duffing, 0.0, 1.0, [1.0, 0.0], &opts),
            dop853(&Duffing, 0.0, 1.0, [1.0, 0.0], &opts),
        ] {
            match r {
                Err(IntegrationError::InvalidInput(m)) => {
                    assert!(m.contains("error_control"), "{m}")
                }
                other => panic!("First({n}): expected InvalidInput, got {other:?}"),
            }
        }
    }
    let ok = Options::<2> {
        error_control: ErrorControl::First(2),
        ..Options::default()
    };
    assert!(ode45(&Duffing, 0.0, 1.0, [1.0, 0.0], &ok).is_ok());
}

#[test]
fn mrp_shadow_stm_is_the_jacobian_of_the_switch() {
    // Lagrange state of one MRP block embedded at coordinates [1, 2, 3] of M = 4 (D = 8).
    let y: [f64; 8] = [0.2, 0.9, -0.7, 0.6, 0.1, 0.3, 0.2, -0.5];
    let block = [1, 2, 3];
    let map = |y: &[f64; 8]| {
        let mut y = *y;
        let mut s = [y[1], y[2], y[3]];
        let mut sd = [y[5], y[6], y[7]];
        assert!(mrp_shadow(&mut s, &mut sd));
        y[1..4].copy_from_slice(&s);
        y[5..8].copy_from_slice(&sd);
        y
    };
    let mut phi = [[0.0; 8]; 8];
    for (i, row) in phi.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let s = [y[1], y[2], y[3]];
    let sd = [y[5], y[6], y[7]];
    assert!(mrp_shadow_stm::<4, 8>(&s, &sd, block, &mut phi));
    for j in 0..8 {
        let h = 1e-6;
        let (mut yp, mut ym) = (y, y);
        yp[j] += h;
        ym[j] -= h;
        let (fp, fm) = (map(&yp), map(&ym));
        for i in 0..8 {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            assert!(
                (phi[i][j] - fd).abs() < 1e-8,
                "∂map_{i}/∂y_{j}: {} vs differences {fd}",
                phi[i][j]
            );
        }
    }
    // Inside the chart nothing applies.
    let mut id = [[0.0; 8]; 8];
    assert!(!mrp_shadow_stm::<4, 8>(
        &[0.1, 0.2, 0.3],
        &sd,
        block,
        &mut id
    ));
    assert_eq!(id, [[0.0; 8]; 8]);
}

#[test]
fn lagrange_to_cayley_undoes_cayley_to_lagrange() {
    // A kinematic block [K | A] with an invertible A (M = 2, D = 4).
    let kin = [
        [0.3, -0.2, 1.5, 0.4],
        [0.1, 0.7, -0.3, 0.9],
        [9.0, 9.0, 9.0, 9.0],
        [9.0, 9.0, 9.0, 9.0],
    ];
    let (a, b, c, d) = (1.5, 0.4, -0.3, 0.9);
    let det = a * d - b * c;
    let a_inv = |v: &[f64; 2]| [(d * v[0] - b * v[1]) / det, (-c * v[0] + a * v[1]) / det];
    let phi0 = [
        [1.0, 0.2, -0.3, 0.5],
        [0.4, -1.1, 0.6, 0.2],
        [0.3, 0.8, 1.2, -0.7],
        [-0.5, 0.1, 0.4, 0.9],
    ];
    let mut phi = phi0;
    cayley_to_lagrange_stm::<2, 4>(&kin, &mut phi);
    assert_eq!(phi[..2], phi0[..2]);
    // Row 2 is ∂q̇_0/∂y0 = Σ_k kin[0][k] Φ[k].
    let want: f64 = (0..4).map(|k| kin[0][k] * phi0[k][1]).sum();
    assert!((phi[2][1] - want).abs() < 1e-15);
    lagrange_to_cayley_stm::<2, 4>(&kin, a_inv, &mut phi);
    for i in 0..4 {
        for j in 0..4 {
            assert!((phi[i][j] - phi0[i][j]).abs() < 1e-14, "{i}{j}");
        }
    }
}
