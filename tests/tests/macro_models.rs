//! `cayley_model!` end to end: the paper's models written with the macro expand to working types
//! whose kinetic energy and right-hand side match independent formulas; the macro's part size
//! changes nothing but the cut into functions.

use cayley_macros::cayley_model;
// The spacecraft is the `cayley_model!` of the models crate itself (the code the CLI runs).
use cayley_models::generated::spacecraft::{Spacecraft, SpacecraftInputs, SpacecraftParams};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

cayley_model! {
    /// Satellite with three momentum wheels (the paper's second example, Eqs. (37)–(44)).
    pub struct Wheels;
    coords: [q1, q2, q3, th1, th2, th3];
    params: { jb: Sym3, ja: f64, jt: f64 }
    inputs: { u: Vec3, m_ext: Vec3 }
    let q = vec3(q1, q2, q3);
    let b = 2.0 / (1.0 + dot(q, q)) * (eye3() - skew(q));
    let jp = jb + (ja + 2.0 * jt) * eye3();
    mass_matrix: block([[b.t() * jp * b, ja * b.t()], [ja * b, ja * eye3()]]);
    forces: concat(b.t() * m_ext, u);
}

cayley_model! {
    /// One-DOF translation as a planar rotation (N = 2).
    pub(crate) struct OneDof;
    coords: [x];
    params: { m: f64 }
    inputs: { f: f64 }
    mass_matrix: m;
    forces: f;
}

cayley_model! {
    /// Five masses on springs with a damper: padded to N = 4 with one fictitious coordinate.
    struct Five;
    coords: [a, b, c, d, e];
    params: { k: f64, damping: f64 }
    mass_matrix: diag(1.0 + a.powi(2), 2.0, 3.0, 4.0, 5.0);
    forces: -k * vec(a, b, c, d, e) - damping * der(vec(a, b, c, d, e));
}

cayley_model! {
    /// `Five` with parts of at most 25 statements (every longer generated function split).
    struct FiveSplit;
    coords: [a, b, c, d, e];
    params: { k: f64, damping: f64 }
    mass_matrix: diag(1.0 + a.powi(2), 2.0, 3.0, 4.0, 5.0);
    forces: -k * vec(a, b, c, d, e) - damping * der(vec(a, b, c, d, e));
    max_instrs_per_fn: 25;
}

cayley_model! {
    /// A particle in the plane in polar coordinates (r, φ) and two coupled masses (a, b):
    /// J = diag(m r², m) ⊕ [[2, 1], [1, 2]], singular at r = 0, where φ's pivot vanishes.
    /// Padded to N = 4 with two fictitious coordinates.
    struct Polar;
    coords: [phi, r, a, b];
    params: { m: f64 }
    kinetic_energy: der(a) * der(a) + der(a) * der(b) + der(b) * der(b)
        + 0.5 * m * (der(r) * der(r) + r * r * der(phi) * der(phi));
    forces: zeros(4);
}

fn sym3(rng: &mut ChaCha8Rng) -> [[f64; 3]; 3] {
    let a = Matrix3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
    let j = a * a.transpose() + Matrix3::identity() * 50.0;
    [0, 1, 2].map(|i| [0, 1, 2].map(|k| j[(i, k)]))
}

fn to_mat(a: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, k| a[i][k])
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// Eq. (39): T = ½ ω_bᵀ J' ω_b + J_a ω_bᵀ θ̇ + ½ J_a θ̇ᵀ θ̇, ω_b = B' q̇' with B' = A'⁻¹.
#[test]
fn wheels_kinetic_energy_is_eq_39() {
    let mut rng = ChaCha8Rng::seed_from_u64(39);
    for _ in 0..20 {
        let params = WheelsParams {
            jb: sym3(&mut rng),
            ja: rng.gen_range(1.0..20.0),
            jt: rng.gen_range(0.5..2.0),
        };
        let model = Wheels::new(params, WheelsInputs::default());
        let q: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let qd: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        let qv = Vector3::new(q[0], q[1], q[2]);
        let a = 0.5 * (Matrix3::identity() + qv.cross_matrix() + qv * qv.transpose());
        let wb = a.try_inverse().unwrap() * Vector3::new(qd[0], qd[1], qd[2]);
        let thd = Vector3::new(qd[3], qd[4], qd[5]);
        let jp = to_mat(&params.jb) + (params.ja + 2.0 * params.jt) * Matrix3::identity();
        let t =
            0.5 * wb.dot(&(jp * wb)) + params.ja * wb.dot(&thd) + 0.5 * params.ja * thd.dot(&thd);
        let got = model.kinetic_energy(&q, &qd);
        assert!(rel(got, t) < 1e-13, "{got} vs {t}");
    }
}

/// Eqs. (13), (15): T = ½ ω'ᵀ J' ω' + ½ m vᵀ v with ω' = B' ṡ' + n C1 â3.
#[test]
fn spacecraft_kinetic_energy_is_eq_13() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for _ in 0..20 {
        let params = SpacecraftParams {
            jp: sym3(&mut rng),
            m: rng.gen_range(1.0..500.0),
            mu: rng.gen_range(1e-3..2e-3),
            mean_motion: rng.gen_range(1e-4..1e-3),
            damping: 0.1,
        };
        let model = Spacecraft::new(params, SpacecraftInputs::default());
        let q: [f64; 6] =
            std::array::from_fn(|i| rng.gen_range(-0.5..0.5) + if i == 3 { 1.3 } else { 0.0 });
        let qd: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-0.01..0.01));
        let s = Vector3::new(q[0], q[1], q[2]);
        let (s1, s2, s3) = (s[0], s[1], s[2]);
        #[rustfmt::skip]
        let a = 0.25 * Matrix3::new(
            1.0 + s1 * s1 - s2 * s2 - s3 * s3, 2.0 * (s1 * s2 - s3), 2.0 * (s1 * s3 + s2),
            2.0 * (s1 * s2 + s3), 1.0 - s1 * s1 + s2 * s2 - s3 * s3, 2.0 * (s2 * s3 - s1),
            2.0 * (s1 * s3 - s2), 2.0 * (s2 * s3 + s1), 1.0 - s1 * s1 - s2 * s2 + s3 * s3,
        );
        let sm = s.cross_matrix();
        let ss = s.dot(&s);
        let c1 = Matrix3::identity() + (8.0 * sm * sm - 4.0 * (1.0 - ss) * sm) / (1.0 + ss).powi(2);
        let w = a.try_inverse().unwrap() * Vector3::new(qd[0], qd[1], qd[2])
            + params.mean_motion * c1 * Vector3::z();
        let v = Vector3::new(qd[3], qd[4], qd[5]);
        let t = 0.5 * w.dot(&(to_mat(&params.jp) * w)) + 0.5 * params.m * v.dot(&v);
        let got = model.kinetic_energy(&q, &qd);
        assert!(rel(got, t) < 1e-13, "{got} vs {t}");
    }
}

/// CONVENTIONS.md: q̇ = ω(1 + q²)/2, ω̇ = 2f/[m(1 + q²)] − ω²q.
#[test]
fn one_dof_macro_model_reproduces_the_closed_form() {
    let model = OneDof::new(OneDofParams { m: 2.5 }, OneDofInputs { f: 0.7 });
    for (q, w) in [(0.3, -1.2), (-2.0, 0.5), (0.0, 3.0)] {
        let mut dydt = [0.0; 2];
        model.rhs(0.0, &[q, w], &mut dydt).unwrap();
        let qd = w * (1.0 + q * q) / 2.0;
        let wd = 2.0 * 0.7 / (2.5 * (1.0 + q * q)) - w * w * q;
        assert!(
            rel(dydt[0], qd) < 1e-14 && rel(dydt[1], wd) < 1e-13,
            "{dydt:?} vs {qd}, {wd}"
        );
    }
}

/// The fictitious coordinate of a padded model stays at rest at zero: q̇₅ = 0 and q̈₅ = 0.
#[test]
fn padded_model_holds_the_fictitious_coordinate_at_zero() {
    assert_eq!((Five::N, Five::M, Five::DOF), (4, 6, 5));
    let model = Five::new(
        FiveParams {
            k: 3.0,
            damping: 0.2,
        },
        FiveInputs::default(),
    );
    let q = [0.3, -0.2, 0.1, 0.5, -0.4, 0.0];
    let qd = [0.1, 0.2, -0.3, 0.4, 0.5, 0.0];
    let mut dl = [0.0; 12];
    let mut y = [0.0; 12];
    y[..6].copy_from_slice(&q);
    y[6..].copy_from_slice(&qd);
    model.lagrange_rhs(0.0, &y, &mut dl).unwrap();
    assert_eq!(dl[5], 0.0);
    assert_eq!(dl[11], 0.0);
    // Real coordinates: m q̈ = −k q − c q̇ (+ ½ ∂J/∂a a'² − J̇ a' for the first).
    for (i, m) in [(1, 2.0), (2, 3.0), (3, 4.0), (4, 5.0)] {
        let want = (-3.0 * q[i] - 0.2 * qd[i]) / m;
        assert!(rel(dl[6 + i], want) < 1e-14, "{i}: {} vs {want}", dl[6 + i]);
    }
    let w = model.omega_from_qdot(&q, &qd);
    let mut yc = [0.0; 12];
    yc[..6].copy_from_slice(&q);
    yc[6..].copy_from_slice(&w);
    let mut dc = [0.0; 12];
    model.rhs(0.0, &yc, &mut dc).unwrap();
    assert!(dc[5].abs() < 1e-15, "q̇₅ = {}", dc[5]);
}

/// The part size changes how the code is cut into functions, not what it computes: the split
/// `FiveSplit` and `Five` give bit-identical right-hand sides, Jacobians, ω and T at random
/// states.
#[test]
fn a_small_part_size_gives_bit_identical_results() {
    let mut rng = ChaCha8Rng::seed_from_u64(25);
    for _ in 0..20 {
        let (k, damping) = (rng.gen_range(0.5..5.0), rng.gen_range(0.0..1.0));
        let a = Five::new(FiveParams { k, damping }, FiveInputs::default());
        let b = FiveSplit::new(FiveSplitParams { k, damping }, FiveSplitInputs::default());
        let mut y: [f64; 12] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        y[5] = 0.0;
        let (mut da, mut db) = ([0.0; 12], [1.0; 12]);
        a.rhs(0.0, &y, &mut da).unwrap();
        b.rhs(0.0, &y, &mut db).unwrap();
        assert_eq!(da.map(f64::to_bits), db.map(f64::to_bits), "rhs");
        a.lagrange_rhs(0.0, &y, &mut da).unwrap();
        b.lagrange_rhs(0.0, &y, &mut db).unwrap();
        assert_eq!(da.map(f64::to_bits), db.map(f64::to_bits), "lagrange_rhs");
        let (mut ja, mut jb) = ([[0.0; 12]; 12], [[1.0; 12]; 12]);
        a.rhs_jacobian(0.0, &y, &mut ja).unwrap();
        b.rhs_jacobian(0.0, &y, &mut jb).unwrap();
        assert_eq!(
            ja.map(|r| r.map(f64::to_bits)),
            jb.map(|r| r.map(f64::to_bits)),
            "rhs_jacobian"
        );
        a.lagrange_jacobian(0.0, &y, &mut ja).unwrap();
        b.lagrange_jacobian(0.0, &y, &mut jb).unwrap();
        assert_eq!(
            ja.map(|r| r.map(f64::to_bits)),
            jb.map(|r| r.map(f64::to_bits)),
            "lagrange_jacobian"
        );
        let q: [f64; 6] = y[..6].try_into().unwrap();
        let qd: [f64; 6] = y[6..].try_into().unwrap();
        assert_eq!(a.omega_from_qdot(&q, &qd), b.omega_from_qdot(&q, &qd), "ω");
        assert_eq!(
            a.kinetic_energy(&q, &qd).to_bits(),
            b.kinetic_energy(&q, &qd).to_bits(),
            "T"
        );
    }
}

/// A mass matrix singular at a chosen state (r = 0): the error names the coordinate whose pivot
/// failed (`phi`), which J's minimum-degree elimination order does not put at pivot 0, its index
/// (it eliminates r and the fictitious coordinates first, whose diagonals are simpler, and the
/// coupled a, b last), so naming the pivot by its index would name another coordinate.
#[test]
fn a_singular_mass_matrix_names_its_coordinate() {
    assert_eq!(
        Polar::COORDINATES,
        ["phi", "r", "a", "b", "q4 (fictitious)", "q5 (fictitious)"]
    );
    let model = Polar::new(PolarParams { m: 2.0 }, PolarInputs::default());
    // q = (φ = 0.7, r = 0, a = 0.3, b = −0.2, 0, 0), ω arbitrary.
    let mut y = [
        0.7, 0.0, 0.3, -0.2, 0.0, 0.0, 0.1, -0.4, 0.2, 0.5, 0.3, -0.1,
    ];
    for rhs in [Polar::rhs, Polar::lagrange_rhs] {
        let mut dy = [7.0; 12];
        let err = rhs(&model, 0.0, &y, &mut dy).expect_err("J is singular at r = 0");
        let msg = err.to_string();
        match err {
            cayley_runtime::RhsError::NotPositiveDefinite {
                pivot,
                value,
                coordinate,
            } => {
                assert_eq!(coordinate, Some("phi"), "pivot {pivot}");
                assert_ne!(pivot, 0, "phi is not eliminated at its own index");
                assert!(value == 0.0, "pivot value {value}");
                assert!(msg.contains("at coordinate `phi`"), "{msg}");
            }
            other => panic!("expected NotPositiveDefinite, got {other:?}"),
        }
        assert_eq!(dy, [7.0; 12], "dydt must be left untouched");
    }
    // Away from r = 0 every route evaluates.
    y[1] = 0.5;
    let mut dy = [7.0; 12];
    assert!(model.rhs(0.0, &y, &mut dy).is_ok());
    assert!(model.lagrange_rhs(0.0, &y, &mut dy).is_ok());
    assert!(model.rhs_table2(0.0, &y, &mut dy).is_ok());
}
