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

// ---- issue 12: the map Jacobians and Φ of the traditional state through them ----

use cayley_models::map_jacobians::{mat_mul, StateMap};
use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
use cayley_models::wheels::{Attitude, Wheels, WheelsParams};
use cayley_models::wheels_mrp::WheelsMrp;
use cayley_runtime::ode::{dop853, Options};

type Mat = [[f64; 12]; 12];

/// Typical magnitudes of the components of [attitude, rate, position/angle, velocity/rate]
/// (traditional) and of [q; ω] (Cayley): a Jacobian J is compared as D_out⁻¹ J D_in, unit-free.
const TRAD_SCALE: [f64; 4] = [1.0, 1e-3, 1.0, 1e-3];
const CAYLEY_SCALE: [f64; 4] = [1.0, 1.0, 1e-3, 1e-3];

fn scale(blocks: &[f64; 4], i: usize) -> f64 {
    blocks[i / 3]
}

/// max_ij |a_ij − b_ij| · in_j / out_i.
fn normalized_diff(a: &Mat, b: &Mat, out: &[f64; 4], inp: &[f64; 4]) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..12 {
        for j in 0..12 {
            worst = worst.max((a[i][j] - b[i][j]).abs() * scale(inp, j) / scale(out, i));
        }
    }
    worst
}

/// Central differences of `f` at `x`, steps 1e-6 of each component's typical magnitude.
fn central(f: impl Fn(&[f64; 12]) -> [f64; 12], x: &[f64; 12], inp: &[f64; 4]) -> Mat {
    let mut jac = [[0.0; 12]; 12];
    for j in 0..12 {
        let h = 1e-6 * scale(inp, j);
        let (mut p, mut m) = (*x, *x);
        p[j] += h;
        m[j] -= h;
        let (fp, fm) = (f(&p), f(&m));
        for i in 0..12 {
            jac[i][j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

/// The three paper models at a state away from every special point, with their own
/// (nalgebra, LU) conversions.
fn models() -> Vec<(&'static str, StateMap, [f64; 12], MapFns)> {
    // (The wheels' rates are of order 0.1–1, and so are all their components.)
    let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let mut ys = sc.initial;
    ys[0..6].copy_from_slice(&[0.1, -0.2, 0.15, 1e-3, -2e-3, 5e-4]);
    let w = Wheels::new(&WheelsParams::default()).unwrap();
    let wm = WheelsMrp::new(&WheelsParams {
        attitude: Attitude::Mrp,
        ..WheelsParams::default()
    })
    .unwrap();
    let yw = [
        0.2, -0.1, 0.4, 0.1, 0.03, -0.05, 0.5, 1.0, -0.3, 0.2, 0.7, -0.1,
    ];
    let (s1, s2, w1, w2, m1, m2) = (sc.clone(), sc.clone(), w.clone(), w, wm.clone(), wm);
    vec![
        (
            "spacecraft",
            StateMap::spacecraft(&s1),
            ys,
            (
                Box::new(move |y| s1.to_cayley(y)),
                Box::new(move |z| s2.from_cayley(z)),
            ),
        ),
        (
            "wheels (CRP)",
            StateMap::WheelsCrp,
            yw,
            (
                Box::new(move |y| w1.to_cayley(y)),
                Box::new(move |z| w2.from_cayley(z)),
            ),
        ),
        (
            "wheels (MRP)",
            StateMap::WheelsMrp,
            yw,
            (
                Box::new(move |y| m1.to_cayley(y)),
                Box::new(move |z| m2.from_cayley(z)),
            ),
        ),
    ]
}

type MapFns = (
    Box<dyn Fn(&[f64; 12]) -> [f64; 12]>,
    Box<dyn Fn(&[f64; 12]) -> [f64; 12]>,
);

#[test]
fn map_jacobians_match_central_differences_and_invert_each_other() {
    for (name, map, y, (to_c, from_c)) in models() {
        let ones = [1.0; 4];
        let (trad_scale, cayley_scale) = match map {
            StateMap::Spacecraft { .. } => (TRAD_SCALE, CAYLEY_SCALE),
            _ => (ones, ones),
        };
        let (ts, cs) = (&trad_scale, &cayley_scale);
        let z = to_c(&y);
        // The generic conversion is the models' own at f64 (independent code: nalgebra, LU).
        let (zg, yg) = (map.to_cayley(&y), map.from_cayley(&z));
        for i in 0..12 {
            let (si, ti) = (scale(cs, i), scale(ts, i));
            let (dz, dy) = ((zg[i] - z[i]).abs(), (yg[i] - y[i]).abs());
            assert!(
                dz < 1e-14 * si.max(z[i].abs()),
                "{name}: z{i} off by {dz:e}"
            );
            assert!(
                dy < 1e-14 * ti.max(y[i].abs()),
                "{name}: y{i} off by {dy:e}"
            );
        }
        let m = map.trad_from_cayley(&z);
        let n = map.cayley_from_trad(&y);
        let m_fd = central(&from_c, &z, cs);
        let n_fd = central(&to_c, &y, ts);
        let em = normalized_diff(&m, &m_fd, ts, cs);
        let en = normalized_diff(&n, &n_fd, cs, ts);
        eprintln!("{name}: M vs central differences {em:.2e}, N {en:.2e}");
        assert!(
            em < 1e-8,
            "{name}: M differs from central differences by {em:e}"
        );
        assert!(
            en < 1e-8,
            "{name}: N differs from central differences by {en:e}"
        );
        // M(z) N(y) = I and N(y) M(z) = I, to 1e-12 of the terms' size.
        for (label, a, b) in [("M N", &m, &n), ("N M", &n, &m)] {
            let p = mat_mul(a, b);
            for i in 0..12 {
                for j in 0..12 {
                    let size: f64 = (0..12).map(|k| (a[i][k] * b[k][j]).abs()).sum();
                    let e = (p[i][j] - if i == j { 1.0 } else { 0.0 }).abs();
                    assert!(
                        e <= 1e-12 * size.max(1.0),
                        "{name}: ({label})[{i}][{j}] = {}",
                        p[i][j]
                    );
                }
            }
        }
    }
}

#[test]
fn the_traditional_stm_is_the_cayley_stm_through_the_map_jacobians() {
    // The spacecraft without damper over a quarter orbit (1780 s): Φ of the traditional state by
    // central differences of the hand-written traditional flow (DOP853, RelTol = AbsTol = 1e-13,
    // steps 1e-6 of each component's typical size) against M(t) Φ_cayley N0, Φ_cayley from the
    // generated variational equations SpacecraftWithStm (DOP853, 1e-12, error control on all
    // 156 components). Compared unit-free (D⁻¹ΦD) relative to its largest entry: the tolerance
    // 1e-8 bounds the differences' integration noise (the flow is accurate to ~1e-12, divided by
    // the step 1e-6) and truncation (h² ~ 1e-12); measured 2.8e-10 (1.1e-9 of entries up to 4.1).
    let sc = Spacecraft::new(&SpacecraftParams {
        damping: 0.0,
        rate_lvlh: [1e-4, -2e-4, 1e-4],
        ..SpacecraftParams::default()
    })
    .unwrap();
    let map = StateMap::spacecraft(&sc);
    let (y0, tf) = (sc.initial, 1780.0);
    let tight = |tol: f64| Options::<12>::with_tolerances(tol, tol);
    let flow = |y: &[f64; 12]| {
        *dop853(&sc, 0.0, tf, *y, &tight(1e-13))
            .unwrap()
            .y
            .last()
            .unwrap()
    };
    let phi_trad = central(flow, &y0, &TRAD_SCALE);
    type V = cayley_models::generated::spacecraft::SpacecraftWithStm;
    let sys = V::new(sc.generated());
    let z0 = sc.to_cayley(&y0);
    let opts = Options::<156>::with_tolerances(1e-12, 1e-12);
    let end = *dop853(&sys, 0.0, tf, V::initial(&z0), &opts)
        .unwrap()
        .y
        .last()
        .unwrap();
    let (z, phi_c) = (V::state(&end), V::stm(&end));
    let through = mat_mul(
        &mat_mul(&map.trad_from_cayley(&z), &phi_c),
        &map.cayley_from_trad(&y0),
    );
    let e = normalized_diff(&through, &phi_trad, &TRAD_SCALE, &TRAD_SCALE);
    let size = normalized_diff(&through, &[[0.0; 12]; 12], &TRAD_SCALE, &TRAD_SCALE);
    eprintln!(
        "M Φ N0 vs central differences of the traditional flow: {e:.2e} (entries up to {size:.2e})"
    );
    assert!(e < 1e-8 * size, "differs by {e:e} (entries up to {size:e})");
    // And it is not the identity: the test would notice a Φ that is not propagated.
    assert!(
        normalized_diff(
            &through,
            &V::stm(&V::initial(&z0)),
            &TRAD_SCALE,
            &TRAD_SCALE
        ) > 1e-2
    );
}
