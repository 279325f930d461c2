//! The Cayley form (the generated code, and the runtime's generic Table 2 path on the models' J, K,
//! T0, f) and the hand-written traditional equations agree to 1e-9 relative in q and ω: one orbit of the
//! spacecraft and 10 s of the wheel satellite, DOP853 at RelTol = AbsTol = 1e-12, compared at 201
//! common output times (dense output).

use cayley_models::run::{simulate_with, CayleyImpl, Formulation, Trajectory};
use cayley_models::scenario::{Method, ModelKind, Scenario};

fn tight(kind: ModelKind) -> Scenario {
    let mut sc = Scenario::builtin(kind);
    sc.integrator.method = Method::Dop853;
    sc.integrator.rtol = 1e-12;
    sc.integrator.atol = 1e-12;
    sc.output.times = Some((0..=200).map(|i| sc.duration * i as f64 / 200.0).collect());
    sc
}

/// Largest |a − b| over the run relative to the largest magnitude of the physical 3-vector the
/// component belongs to (q: attitude parameters, then position or wheel angles; ω: its two halves;
/// traditional states: their four 3-vectors).
fn worst_relative(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    let m = a[0].len();
    (0..m / 3)
        .map(|blk| {
            let idx = 3 * blk..3 * blk + 3;
            let scale = a
                .iter()
                .flat_map(|r| r[idx.clone()].iter())
                .fold(0.0f64, |x, v| x.max(v.abs()));
            let diff = a.iter().zip(b).fold(0.0f64, |x, (ra, rb)| {
                idx.clone().fold(x, |x, i| x.max((ra[i] - rb[i]).abs()))
            });
            diff / scale
        })
        .fold(0.0, f64::max)
}

fn check(kind: ModelKind, imp: CayleyImpl) -> (Trajectory, Trajectory) {
    let sc = tight(kind);
    let c = simulate_with(&sc, Formulation::Cayley, imp).unwrap();
    let t = simulate_with(&sc, Formulation::Traditional, imp).unwrap();
    assert_eq!(c.t, t.t);
    let (rq, rw) = (worst_relative(&c.q, &t.q), worst_relative(&c.w, &t.w));
    assert!(rq < 1e-9, "{kind:?} {imp:?}: q differs by {rq:e} relative");
    assert!(rw < 1e-9, "{kind:?} {imp:?}: ω differs by {rw:e} relative");
    let rt = worst_relative(&c.traditional, &t.traditional);
    assert!(
        rt < 1e-9,
        "{kind:?} {imp:?}: traditional state differs by {rt:e}"
    );
    (c, t)
}

#[test]
fn spacecraft_formulations_agree_over_one_orbit() {
    check(ModelKind::Spacecraft, CayleyImpl::Generated);
    check(ModelKind::Spacecraft, CayleyImpl::Generic);
}

#[test]
fn wheel_formulations_agree_over_ten_seconds() {
    check(ModelKind::Wheels, CayleyImpl::Generated);
    check(ModelKind::Wheels, CayleyImpl::Generic);
}

#[test]
fn the_streamed_comparison_equals_the_collected_one() {
    use cayley_models::run::{differences, simulate_into, Control, QwCompare, QwStore};
    let mut sc = Scenario::builtin(ModelKind::Wheels);
    sc.output.times = Some((0..=20).map(|i| 0.5 * i as f64).collect());
    let a = simulate_with(&sc, Formulation::Cayley, CayleyImpl::Generated).unwrap();
    let b = simulate_with(&sc, Formulation::Traditional, CayleyImpl::Generated).unwrap();
    let mut store = QwStore::default();
    let (f, imp, ctl) = (
        Formulation::Cayley,
        CayleyImpl::Generated,
        Control::default(),
    );
    simulate_into(&sc, f, imp, &mut store, ctl).unwrap();
    let mut cmp = QwCompare::new(&store);
    simulate_into(&sc, Formulation::Traditional, imp, &mut cmp, ctl).unwrap();
    let expected = differences(&a, &b);
    assert_eq!(cmp.result(), expected);
    assert!(expected.0 > 0.0 && expected.2 > 0.0, "{expected:?}");
    // A stored run shorter than the compared one is an error, not a silent partial comparison.
    let short = QwStore {
        t: store.t[..3].to_vec(),
        q: store.q[..18].to_vec(),
        w: store.w[..18].to_vec(),
    };
    let mut cmp = QwCompare::new(&short);
    assert!(simulate_into(&sc, Formulation::Traditional, imp, &mut cmp, ctl).is_err());
}
