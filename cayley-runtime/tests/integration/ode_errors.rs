//! Typed errors instead of panics or silent NaN: non-finite values, blow-up, the step limit,
//! right-hand-side errors and invalid input.

use cayley_runtime::ode::{
    dop853, ode45, rk4, Dop853, IntegrationError, Ode45, Options, Stepper, Tolerance,
};
use cayley_runtime::{FnSystem, OdeSystem, RhsError};

/// y' = −y, returning NaN once t passes `t_bad`.
struct NanAfter(f64);

impl OdeSystem<1> for NanAfter {
    fn rhs(&self, t: f64, y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = if t > self.0 { f64::NAN } else { -y[0] };
        Ok(())
    }
}

/// y' = y², y(0) = 1: y = 1/(1 − t) blows up at t = 1.
struct BlowUp;

impl OdeSystem<1> for BlowUp {
    fn rhs(&self, _t: f64, y: &[f64; 1], dydt: &mut [f64; 1]) -> Result<(), RhsError> {
        dydt[0] = y[0] * y[0];
        Ok(())
    }
}

#[test]
fn nan_derivative_is_non_finite_with_its_time() {
    let opts = Options::<1>::default();
    for result in [
        ode45(&NanAfter(0.5), 0.0, 1.0, [1.0], &opts),
        dop853(&NanAfter(0.5), 0.0, 1.0, [1.0], &opts),
        rk4(&NanAfter(0.5), 0.0, 1.0, [1.0], 0.01),
    ] {
        match result {
            Err(IntegrationError::NonFinite { t }) => assert!(t > 0.5 && t <= 1.0, "t = {t}"),
            other => panic!("expected NonFinite, got {other:?}"),
        }
    }
    // NaN already at t0: reported by the set-up.
    assert_eq!(
        ode45(&NanAfter(-1.0), 0.0, 1.0, [1.0], &opts).unwrap_err(),
        IntegrationError::NonFinite { t: 0.0 }
    );
}

#[test]
fn blow_up_is_an_error_not_a_panic() {
    let opts = Options::<1>::with_tolerances(1e-6, 1e-9);
    for (name, result) in [
        ("ode45", ode45(&BlowUp, 0.0, 2.0, [1.0], &opts)),
        ("dop853", dop853(&BlowUp, 0.0, 2.0, [1.0], &opts)),
    ] {
        match result {
            Err(IntegrationError::StepSizeUnderflow { t, h }) => {
                assert!(
                    (t - 1.0).abs() < 1e-3 && h < 1e-6,
                    "{name}: t = {t}, h = {h}"
                );
            }
            Err(IntegrationError::NonFinite { t }) => {
                assert!((t - 1.0).abs() < 1e-3, "{name}: t = {t}");
            }
            other => panic!("{name}: expected an error near t = 1, got {other:?}"),
        }
    }
    // RK4 with a fixed step overflows to infinity: NonFinite, not a NaN in the output.
    assert!(matches!(
        rk4(&BlowUp, 0.0, 2.0, [1.0], 0.01),
        Err(IntegrationError::NonFinite { .. })
    ));
}

#[test]
fn step_limit_is_max_steps_exceeded() {
    let opts = Options {
        max_steps: 20,
        ..Options::<1>::with_tolerances(1e-10, 1e-12)
    };
    let decay = FnSystem(|_t: f64, y: &[f64; 1], dy: &mut [f64; 1]| {
        dy[0] = -y[0];
        Ok(())
    });
    for result in [
        ode45(&decay, 0.0, 10.0, [1.0], &opts),
        dop853(&decay, 0.0, 100.0, [1.0], &opts),
    ] {
        match result {
            Err(IntegrationError::MaxStepsExceeded { t, steps }) => {
                assert_eq!(steps, 20);
                assert!(t > 0.0);
            }
            other => panic!("expected MaxStepsExceeded, got {other:?}"),
        }
    }
}

#[test]
fn rhs_error_is_propagated_with_its_time() {
    // y' = −y fails once y < 0.5, i.e. after t = ln 2.
    let sys = FnSystem(|_t: f64, y: &[f64; 1], dy: &mut [f64; 1]| {
        if y[0] < 0.5 {
            return Err(RhsError::Domain("y below 0.5"));
        }
        dy[0] = -y[0];
        Ok(())
    });
    let err = ode45(&sys, 0.0, 2.0, [1.0], &Options::default()).unwrap_err();
    match err {
        IntegrationError::Rhs { t, source } => {
            assert_eq!(source, RhsError::Domain("y below 0.5"));
            assert!(t > 0.5 && t < 1.0, "t = {t}");
        }
        other => panic!("expected Rhs, got {other:?}"),
    }
}

#[test]
fn invalid_input_is_rejected() {
    let sys = NanAfter(f64::INFINITY);
    let d = Options::<1>::default();
    let bad_options = [
        Options {
            rtol: 0.0,
            ..d.clone()
        },
        Options {
            rtol: -1e-3,
            ..d.clone()
        },
        Options {
            rtol: f64::NAN,
            ..d.clone()
        },
        Options {
            atol: Tolerance::Scalar(0.0),
            ..d.clone()
        },
        Options {
            atol: Tolerance::Vector([f64::NAN]),
            ..d.clone()
        },
        Options {
            refine: 0,
            ..d.clone()
        },
        Options {
            max_steps: 0,
            ..d.clone()
        },
        Options {
            max_step: Some(0.0),
            ..d.clone()
        },
        Options {
            initial_step: Some(-1.0),
            ..d.clone()
        },
        Options {
            output_times: Some(vec![0.0, 0.5, 0.5]),
            ..d.clone()
        },
        Options {
            output_times: Some(vec![0.5, 0.2]),
            ..d.clone()
        },
        Options {
            output_times: Some(vec![0.5, 1.5]),
            ..d.clone()
        },
        Options {
            output_times: Some(vec![f64::NAN]),
            ..d.clone()
        },
    ];
    for opts in &bad_options {
        assert!(
            matches!(
                ode45(&sys, 0.0, 1.0, [1.0], opts),
                Err(IntegrationError::InvalidInput(_))
            ),
            "ode45 accepted {opts:?}"
        );
        assert!(
            matches!(
                dop853(&sys, 0.0, 1.0, [1.0], opts),
                Err(IntegrationError::InvalidInput(_))
            ),
            "dop853 accepted {opts:?}"
        );
    }
    let invalid =
        |r: Result<_, IntegrationError>| matches!(r, Err(IntegrationError::InvalidInput(_)));
    assert!(invalid(ode45(&sys, 0.0, 0.0, [1.0], &d)), "t0 == tf");
    assert!(invalid(ode45(&sys, f64::NAN, 1.0, [1.0], &d)));
    assert!(invalid(ode45(&sys, 0.0, f64::INFINITY, [1.0], &d)));
    assert!(invalid(ode45(&sys, 0.0, 1.0, [f64::NAN], &d)));
    assert!(invalid(dop853(
        &sys,
        0.0,
        1.0,
        [1.0],
        &Options {
            rtol: 1e-16,
            ..d.clone()
        }
    )));
    assert!(invalid(rk4(&sys, 0.0, 1.0, [1.0], 0.0)));
    assert!(invalid(rk4(&sys, 0.0, 1.0, [1.0], f64::NAN)));
    assert!(invalid(rk4(&sys, 0.0, 0.0, [1.0], 0.1)));
    // Output times in a backward integration must decrease.
    let backward = Options {
        output_times: Some(vec![1.0, 0.5, 0.0]),
        ..d.clone()
    };
    assert!(ode45(&sys, 1.0, 0.0, [1.0], &backward).is_ok());
    assert!(invalid(ode45(&sys, 0.0, 1.0, [1.0], &backward)));
}

#[test]
fn stepping_past_the_end_is_an_error() {
    let sys = NanAfter(f64::INFINITY);
    let mut a = Ode45::new(&sys, 0.0, 1.0, [1.0], &Options::default()).unwrap();
    let mut b = Dop853::new(&sys, 0.0, 1.0, [1.0], &Options::default()).unwrap();
    while !a.is_finished() {
        a.step().unwrap();
    }
    while !b.is_finished() {
        b.step().unwrap();
    }
    assert_eq!(a.t(), 1.0);
    assert_eq!(b.t(), 1.0);
    assert!(matches!(a.step(), Err(IntegrationError::InvalidInput(_))));
    assert!(matches!(b.step(), Err(IntegrationError::InvalidInput(_))));
}
