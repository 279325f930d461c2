//! The generated state maps of `angles` and `mrp` declarations (`cayley_model!`): after
//! `map_state` the declared coordinates are in their charts, the physical velocity is the original
//! one mapped by the chart change (checked with the test's own formulas and, for the MRPs, with
//! the body rate of an independent B(s)), the energy is unchanged, mapping again does nothing,
//! the fictitious coordinates of a padded model are left alone, and both the Lagrange and the
//! Cayley right-hand sides give the same physical acceleration at the mapped state.
//!
//! The variational systems `…WithStm` / `…LagrangeWithStm` (issue 12) carry Φ through the map:
//! Φ ← (∂map/∂y) Φ, with ∂map/∂y checked against central differences of the model's own
//! `map_state` / `lagrange_map_state` (1e-7 relative; steps of 1e-6 stay inside one branch of
//! the map). On the Cayley state even a bare angle wrap is not the identity (A(q) is not
//! 2π-periodic), which the test also shows.

use cayley_macros::cayley_model;
use cayley_runtime::OdeSystem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

cayley_model! {
    /// A double pendulum in its joint angles (padded to N = 3: one fictitious coordinate).
    pub struct Pendulum2;
    coords: [th1, th2];
    angles: [th1, th2];
    params: { m1: f64, m2: f64, l1: f64, l2: f64, g: f64 }
    kinetic_energy: 0.5 * (m1 + m2) * l1 * l1 * der(th1) * der(th1)
        + m2 * l1 * l2 * cos(th1 - th2) * der(th1) * der(th2)
        + 0.5 * m2 * l2 * l2 * der(th2) * der(th2);
    forces: vec(-(m1 + m2) * g * l1 * sin(th1), -m2 * g * l2 * sin(th2));
}

cayley_model! {
    /// A rigid body in MRPs with a wheel about its third axis (padded to N = 4: two fictitious
    /// coordinates), a body torque, rate damping and wheel friction.
    pub struct MrpWheel;
    coords: [s1, s2, s3, th];
    mrp: [s1, s2, s3];
    angles: [th];
    params: { jb: Sym3, ja: f64, tau: Vec3, c: f64, d: f64 }
    let s = vec3(s1, s2, s3);
    let n = dot(s, s);
    let k = 4.0 / ((1.0 + n) * (1.0 + n));
    let w = k * ((1.0 - n) * der(s) - 2.0 * cross(s, der(s)) + 2.0 * dot(s, der(s)) * s);
    let v = tau - c * w;
    kinetic_energy: 0.5 * dot(w, jb * w) + 0.5 * ja * (w[2] + der(th)) * (w[2] + der(th));
    forces: concat(k * ((1.0 - n) * v + 2.0 * cross(s, v) + 2.0 * dot(s, v) * s), -d * der(th));
}

fn pendulum() -> Pendulum2 {
    Pendulum2::new(
        Pendulum2Params {
            m1: 1.3,
            m2: 0.7,
            l1: 1.1,
            l2: 0.8,
            g: 9.81,
        },
        Pendulum2Inputs {},
    )
}

fn mrp_wheel() -> MrpWheel {
    MrpWheel::new(
        MrpWheelParams {
            jb: [[3.0, 0.2, -0.1], [0.2, 2.5, 0.3], [-0.1, 0.3, 1.8]],
            ja: 0.05,
            tau: [0.1, -0.2, 0.05],
            c: 0.3,
            d: 0.02,
        },
        MrpWheelInputs {},
    )
}

/// max |a − b| / max(|a|, |b|) over the entries.
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().chain(b).fold(0.0f64, |m, v| m.max(v.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if scale == 0.0 {
        err
    } else {
        err / scale
    }
}

fn wrapped(x: f64) -> f64 {
    // Independent of `wrap_angle`: the representative of x modulo 2π in (−π, π].
    let r = x.rem_euclid(2.0 * PI);
    if r > PI {
        r - 2.0 * PI
    } else {
        r
    }
}

/// The shadow map of (s, ṡ, s̈): s′ = −s/n, ṡ′ = dṡ′/dt, s̈′ = d²s′/dt² (n = s·s).
fn shadow(s: [f64; 3], sd: [f64; 3], sdd: [f64; 3]) -> [[f64; 3]; 3] {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (n, a, b, e) = (dot(s, s), dot(s, sd), dot(sd, sd), dot(s, sdd));
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        out[0][i] = -s[i] / n;
        out[1][i] = -sd[i] / n + 2.0 * s[i] * a / (n * n);
        out[2][i] = -sdd[i] / n
            + 2.0 * s[i] * e / (n * n)
            + 4.0 * sd[i] * a / (n * n)
            + 2.0 * s[i] * b / (n * n)
            - 8.0 * s[i] * a * a / (n * n * n);
    }
    out
}

/// The shadow map's derivatives above against central differences along s(t) = s + tṡ + ½t²s̈.
#[test]
fn the_second_order_shadow_map_is_the_derivative_of_the_first() {
    let (s, sd, sdd) = ([0.9, -1.1, 0.4], [0.3, 0.7, -0.2], [-0.5, 0.1, 0.8]);
    let at = |t: f64| {
        let p = |i: usize| s[i] + t * sd[i] + 0.5 * t * t * sdd[i];
        let v = |i: usize| sd[i] + t * sdd[i];
        shadow([p(0), p(1), p(2)], [v(0), v(1), v(2)], sdd)
    };
    let h = 1e-5;
    let (p, m, c) = (at(h), at(-h), at(0.0));
    for i in 0..3 {
        let d1 = (p[0][i] - m[0][i]) / (2.0 * h);
        let d2 = (p[1][i] - m[1][i]) / (2.0 * h);
        assert!((d1 - c[1][i]).abs() < 1e-8, "ṡ′ {i}: {d1} vs {}", c[1][i]);
        assert!((d2 - c[2][i]).abs() < 1e-8, "s̈′ {i}: {d2} vs {}", c[2][i]);
    }
}

/// q̈ of the Cayley form at y = [q; ω]: d/dε A(q + εq̇)(ω + εω̇) at ε = 0 with ω̇ from `rhs`; the
/// product is a cubic polynomial in ε, so the five-point stencil is exact up to rounding.
fn cayley_qdd<const M: usize, const D: usize>(
    y: &[f64; D],
    rhs: impl Fn(&[f64; D]) -> [f64; D],
    qdot: impl Fn(&[f64; M], &[f64; M]) -> [f64; M],
) -> [f64; M] {
    let dy = rhs(y);
    let at = |e: f64| {
        let q: [f64; M] = std::array::from_fn(|i| y[i] + e * dy[i]);
        let w: [f64; M] = std::array::from_fn(|i| y[M + i] + e * dy[M + i]);
        qdot(&q, &w)
    };
    let h = 1e-2;
    let (p1, m1, p2, m2) = (at(h), at(-h), at(2.0 * h), at(-2.0 * h));
    std::array::from_fn(|i| (8.0 * (p1[i] - m1[i]) - (p2[i] - m2[i])) / (12.0 * h))
}

#[test]
fn pendulum_angles_are_wrapped_keeping_the_motion() {
    let sys = pendulum();
    assert_eq!(Pendulum2::ANGLES, [0, 1]);
    assert_eq!(Pendulum2::MRP_BLOCKS.len(), 0);
    assert_eq!(Pendulum2::CYCLIC.len(), 0);
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let (mut worst_qd, mut worst_e, mut worst_acc) = (0.0f64, 0.0f64, 0.0f64);
    for case in 0..50 {
        let q = [rng.gen_range(-40.0..40.0), rng.gen_range(-40.0..40.0), 0.0];
        let w: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let y = [q[0], q[1], q[2], w[0], w[1], w[2]];
        let qd = sys.qdot_from_omega(&q, &w);
        let mut y2 = y;
        let inside = q[..2].iter().all(|&x| x > -PI && x <= PI);
        assert_eq!(
            OdeSystem::map_state(&sys, 0.0, &mut y2),
            !inside,
            "case {case}"
        );
        let (q2, w2) = ([y2[0], y2[1], y2[2]], [y2[3], y2[4], y2[5]]);
        for i in 0..2 {
            assert!(q2[i] > -PI && q2[i] <= PI, "case {case}: θ{i} = {}", q2[i]);
            assert!((q2[i] - wrapped(q[i])).abs() < 1e-12 * (1.0 + q[i].abs()));
        }
        assert_eq!(q2[2], q[2], "the fictitious coordinate is left alone");
        worst_qd = worst_qd.max(rel(&sys.qdot_from_omega(&q2, &w2), &qd));
        let (e1, e2) = (
            sys.kinetic_energy_cayley(&q, &w),
            sys.kinetic_energy_cayley(&q2, &w2),
        );
        worst_e = worst_e.max((e1 - e2).abs() / e1.abs());
        let mut y3 = y2;
        assert!(
            !sys.map_state(0.0, &mut y3) && y3 == y2,
            "a second map does nothing"
        );
        // The Lagrange state maps alike.
        let mut l = [q[0], q[1], q[2], qd[0], qd[1], qd[2]];
        assert_eq!(sys.lagrange_map_state(0.0, &mut l), !inside);
        assert!(rel(&l[..3], &q2) < 1e-15 && l[3..] == qd[..]);
        // Same acceleration: Lagrange at both states, and the Cayley form at the mapped one.
        let lag = |s: &[f64; 6]| {
            let mut d = [0.0; 6];
            sys.lagrange_rhs(0.0, s, &mut d).unwrap();
            [d[3], d[4], d[5]]
        };
        let qdd = lag(&[q[0], q[1], q[2], qd[0], qd[1], qd[2]]);
        let qdd2 = lag(&l);
        worst_acc = worst_acc.max(rel(&qdd, &qdd2));
        let rhs = |s: &[f64; 6]| {
            let mut d = [0.0; 6];
            sys.rhs(0.0, s, &mut d).unwrap();
            d
        };
        let qddc = cayley_qdd(&y2, rhs, |q, w| sys.qdot_from_omega(q, w));
        assert!(rel(&qddc, &qdd) < 1e-10, "case {case}: {qddc:?} vs {qdd:?}");
    }
    println!("pendulum: q̇ {worst_qd:.1e}, T1 {worst_e:.1e}, q̈ {worst_acc:.1e}");
    assert!(worst_qd < 1e-12 && worst_e < 1e-12 && worst_acc < 1e-12);
}

/// ω = B(s) ṡ, B = 4/(1 + s·s)² ((1 − s·s) I − 2[s×] + 2 s sᵀ) (Schaub & Junkins), by hand.
fn body_rate(s: &[f64], sd: &[f64]) -> [f64; 3] {
    let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let a = s[0] * sd[0] + s[1] * sd[1] + s[2] * sd[2];
    let cross = [
        s[1] * sd[2] - s[2] * sd[1],
        s[2] * sd[0] - s[0] * sd[2],
        s[0] * sd[1] - s[1] * sd[0],
    ];
    let k = 4.0 / ((1.0 + n) * (1.0 + n));
    std::array::from_fn(|i| k * ((1.0 - n) * sd[i] - 2.0 * cross[i] + 2.0 * a * s[i]))
}

#[test]
fn mrp_blocks_switch_to_the_shadow_set_keeping_the_motion() {
    let sys = mrp_wheel();
    assert_eq!(MrpWheel::MRP_BLOCKS, [[0, 1, 2]]);
    assert_eq!(MrpWheel::ANGLES, [3]);
    assert_eq!(MrpWheel::CYCLIC, [3], "the wheel angle is cyclic");
    // A cyclic angle is kept within ±64π by whole turns (never wrapped near zero).
    let limit = cayley_runtime::maps::TURNS_LIMIT;
    let mut shifted = 0;
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let (mut worst_qd, mut worst_e, mut worst_acc) = (0.0f64, 0.0f64, 0.0f64);
    for case in 0..50 {
        let r = if case % 5 == 0 {
            0.7
        } else {
            rng.gen_range(1.01..4.0)
        };
        let dir: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let th = if case % 3 == 0 {
            0.5
        } else {
            rng.gen_range(-600.0..600.0)
        };
        let q = [
            r * dir[0] / len,
            r * dir[1] / len,
            r * dir[2] / len,
            th,
            0.0,
            0.0,
        ];
        // A physical velocity of order one (the fictitious coordinates at rest): ω = A(q)⁻¹q̇
        // is small where a wheel angle of hundreds of radians makes A(q) large.
        let qd0: [f64; 6] =
            std::array::from_fn(|i| if i < 4 { rng.gen_range(-1.0..1.0) } else { 0.0 });
        let w = sys.omega_from_qdot(&q, &qd0);
        let mut y = [0.0; 12];
        y[..6].copy_from_slice(&q);
        y[6..].copy_from_slice(&w);
        let qd = sys.qdot_from_omega(&q, &w);
        let inside = r <= 1.0 && th.abs() <= limit;
        let mut y2 = y;
        assert_eq!(
            OdeSystem::map_state(&sys, 0.0, &mut y2),
            !inside,
            "case {case}"
        );
        let q2: [f64; 6] = std::array::from_fn(|i| y2[i]);
        let w2: [f64; 6] = std::array::from_fn(|i| y2[6 + i]);
        let n2 = q2[0] * q2[0] + q2[1] * q2[1] + q2[2] * q2[2];
        assert!(n2 <= 1.0 + 1e-15 && q2[3].abs() <= limit, "case {case}");
        if th.abs() > limit {
            // Shifted by whole turns, with its sign, to about 32π.
            let turns = (th - q2[3]) / (2.0 * PI);
            assert!(
                (turns - turns.round()).abs() < 1e-12,
                "case {case}: {turns}"
            );
            assert!(
                q2[3] * th > 0.0 && q2[3].abs() >= 0.5 * limit - PI,
                "case {case}"
            );
            shifted += 1;
        } else {
            assert_eq!(q2[3], th, "case {case}: inside its chart");
        }
        assert_eq!(q2[4..], q[4..], "the fictitious coordinates are left alone");
        // The expected image of (q, q̇, q̈) under the chart change, by the test's own formulas.
        let mut d = [0.0; 12];
        sys.lagrange_rhs(0.0, &concat(&q, &qd), &mut d).unwrap();
        let qdd: [f64; 6] = std::array::from_fn(|i| d[6 + i]);
        let (mut eq, mut eqd, mut eqdd) = (q, qd, qdd);
        eq[3] = q2[3];
        if r > 1.0 {
            let sh = shadow(
                [q[0], q[1], q[2]],
                [qd[0], qd[1], qd[2]],
                [qdd[0], qdd[1], qdd[2]],
            );
            eq[..3].copy_from_slice(&sh[0]);
            eqd[..3].copy_from_slice(&sh[1]);
            eqdd[..3].copy_from_slice(&sh[2]);
        }
        assert!(rel(&q2, &eq) < 1e-12, "case {case}: {q2:?} vs {eq:?}");
        let qd2 = sys.qdot_from_omega(&q2, &w2);
        worst_qd = worst_qd.max(rel(&qd2, &eqd));
        // The same body rate through an independent B(s) (the physical velocity).
        let rates = (body_rate(&q[..3], &qd[..3]), body_rate(&q2[..3], &qd2[..3]));
        assert!(rel(&rates.0, &rates.1) < 1e-12, "case {case}: {rates:?}");
        let (e1, e2) = (
            sys.kinetic_energy_cayley(&q, &w),
            sys.kinetic_energy_cayley(&q2, &w2),
        );
        worst_e = worst_e.max((e1 - e2).abs() / e1.abs());
        let mut y3 = y2;
        assert!(
            !sys.map_state(0.0, &mut y3) && y3 == y2,
            "a second map does nothing"
        );
        let mut l = concat(&q, &qd);
        assert_eq!(sys.lagrange_map_state(0.0, &mut l), !inside);
        assert!(rel(&l[..6], &eq) < 1e-12 && rel(&l[6..], &eqd) < 1e-12);
        // The acceleration at the mapped state: Lagrange, and the Cayley form.
        sys.lagrange_rhs(0.0, &l, &mut d).unwrap();
        worst_acc = worst_acc.max(rel(&d[6..], &eqdd));
        let rhs = |s: &[f64; 12]| {
            let mut d = [0.0; 12];
            sys.rhs(0.0, s, &mut d).unwrap();
            d
        };
        let qddc = cayley_qdd(&y2, rhs, |q, w| sys.qdot_from_omega(q, w));
        assert!(
            rel(&qddc, &eqdd) < 1e-10,
            "case {case}: {qddc:?} vs {eqdd:?}"
        );
    }
    println!("mrp wheel: q̇ {worst_qd:.1e}, T1 {worst_e:.1e}, q̈ {worst_acc:.1e}, {shifted} shifted");
    assert!(
        shifted >= 10,
        "only {shifted} cases shifted the wheel angle"
    );
    assert!(worst_qd < 1e-12 && worst_e < 1e-12 && worst_acc < 1e-12);
}

fn concat(a: &[f64; 6], b: &[f64; 6]) -> [f64; 12] {
    std::array::from_fn(|i| if i < 6 { a[i] } else { b[i - 6] })
}

/// ∂map/∂y by central differences of `map` (which must map every perturbed state), times `phi0`.
fn map_jacobian_times<const D: usize>(
    map: impl Fn(&mut [f64; D]) -> bool,
    y: &[f64; D],
    phi0: &[[f64; D]; D],
) -> [[f64; D]; D] {
    let mut jm = [[0.0; D]; D];
    for j in 0..D {
        let h = 1e-6 * y[j].abs().max(0.1);
        let (mut yp, mut ym) = (*y, *y);
        yp[j] += h;
        ym[j] -= h;
        assert!(
            map(&mut yp) && map(&mut ym),
            "a perturbed state was not mapped"
        );
        for i in 0..D {
            jm[i][j] = (yp[i] - ym[i]) / (2.0 * h);
        }
    }
    std::array::from_fn(|i| std::array::from_fn(|j| (0..D).map(|k| jm[i][k] * phi0[k][j]).sum()))
}

macro_rules! check_stm_map {
    ($what:expr, $stm:ty, $sys:expr, $map:expr, $y:expr, $d:literal, $e:literal, $rng:expr) => {{
        let y: [f64; $d] = $y;
        let phi0: [[f64; $d]; $d] =
            std::array::from_fn(|_| std::array::from_fn(|_| $rng.gen_range(-1.0..1.0)));
        let want = map_jacobian_times(|s: &mut [f64; $d]| $map(s), &y, &phi0);
        let mut z: [f64; $e] = cayley_runtime::variational::pack(&y, &phi0);
        let mut y1 = y;
        assert!($map(&mut y1));
        assert!(OdeSystem::map_state(&<$stm>::new($sys), 0.0, &mut z));
        assert_eq!(<$stm>::state(&z), y1, "{}: state part", $what);
        let got = <$stm>::stm(&z);
        let flat = |m: &[[f64; $d]; $d]| m.iter().flatten().copied().collect::<Vec<_>>();
        let r = rel(&flat(&got), &flat(&want));
        assert!(
            r < 1e-7,
            "{}: Φ after the map vs differences, relative {r:e}",
            $what
        );
        rel(&flat(&got), &flat(&phi0))
    }};
}

#[test]
fn stm_systems_carry_phi_through_the_state_maps() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (p, m) = (pendulum(), mrp_wheel());
    for case in 0..6 {
        // Pendulum: both angles outside (−π, π], away from the branch points.
        let th = [4.0 + 0.1 * case as f64, -7.5 + 0.2 * case as f64];
        let w: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let y = [th[0], th[1], 0.0, w[0], w[1], w[2]];
        let moved = check_stm_map!(
            "pendulum, Cayley",
            Pendulum2WithStm,
            p,
            |s: &mut [f64; 6]| p.map_state(0.0, s),
            y,
            6,
            42,
            rng
        );
        // A bare angle wrap is not the identity on [q; ω].
        assert!(
            moved > 1e-3,
            "pendulum: Φ unchanged by the wrap ({moved:e})"
        );
        let qd = p.qdot_from_omega(&[y[0], y[1], y[2]], &[y[3], y[4], y[5]]);
        let yl = [th[0], th[1], 0.0, qd[0], qd[1], qd[2]];
        let moved = check_stm_map!(
            "pendulum, Lagrange",
            Pendulum2LagrangeWithStm,
            p,
            |s: &mut [f64; 6]| p.lagrange_map_state(0.0, s),
            yl,
            6,
            42,
            rng
        );
        assert_eq!(moved, 0.0, "an angle wrap of [q; q̇] is the identity");

        // MRP wheel: |s| in 1.2..3 (switched), the wheel angle outside (−π, π].
        let r = rng.gen_range(1.2..3.0);
        let dir: [f64; 3] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        let w: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let q = [
            r * dir[0] / len,
            r * dir[1] / len,
            r * dir[2] / len,
            5.0,
            0.0,
            0.0,
        ];
        let y = concat(&q, &w);
        check_stm_map!(
            "mrp wheel, Cayley",
            MrpWheelWithStm,
            m,
            |s: &mut [f64; 12]| m.map_state(0.0, s),
            y,
            12,
            156,
            rng
        );
        let qd = m.qdot_from_omega(&q, &w);
        check_stm_map!(
            "mrp wheel, Lagrange",
            MrpWheelLagrangeWithStm,
            m,
            |s: &mut [f64; 12]| m.lagrange_map_state(0.0, s),
            concat(&q, &qd),
            12,
            156,
            rng
        );
    }
    // Inside the charts nothing is mapped, Φ included.
    let mut z =
        MrpWheelWithStm::initial(&[0.1, 0.2, 0.3, 0.5, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    let z0 = z;
    assert!(!OdeSystem::map_state(&MrpWheelWithStm::new(m), 0.0, &mut z));
    assert_eq!(z, z0);
}
