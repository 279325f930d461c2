//! The paper's step counts, exactly: one orbit of the default spacecraft with ode45 at
//! RelTol = AbsTol = 1e-10 (MATLAB's Refine = 4) gives 769 output points (192 accepted steps) for
//! the traditional formulation and 989 (247 steps) for the Cayley form — with the generated code
//! and with the runtime's generic path alike.

use cayley_models::run::{simulate_with, CayleyImpl, Formulation};
use cayley_models::scenario::{ModelKind, Scenario};

fn counts(f: Formulation, imp: CayleyImpl) -> (usize, usize) {
    let sc = Scenario::builtin(ModelKind::Spacecraft);
    let tr = simulate_with(&sc, f, imp).unwrap();
    assert_eq!(tr.t.len(), tr.stats.output_points);
    assert_eq!(*tr.t.last().unwrap(), sc.duration);
    (tr.stats.output_points, tr.stats.accepted_steps)
}

#[test]
fn traditional_one_orbit_is_769_points_192_steps() {
    assert_eq!(
        counts(Formulation::Traditional, CayleyImpl::Generated),
        (769, 192)
    );
}

#[test]
fn generated_cayley_one_orbit_is_989_points_247_steps() {
    assert_eq!(
        counts(Formulation::Cayley, CayleyImpl::Generated),
        (989, 247)
    );
}

#[test]
fn generic_cayley_one_orbit_is_989_points_247_steps() {
    assert_eq!(counts(Formulation::Cayley, CayleyImpl::Generic), (989, 247));
}
