//! Lowering is right: J, K, T0 and f of the paper's wheel and spacecraft models (as written in
//! `models/models/*.toml` and the macro fixtures) evaluated by the interpreter at random points
//! equal an independent nalgebra computation of the paper's formulas (CONVENTIONS.md) to 1e-13.
//! The model files and the macro fixtures `<model>.body` give T itself (`kinetic_energy`; J, K,
//! T0 derived from it), the fixtures `<model>_parts.body` give J, K and T0: both forms are
//! checked against the same formulas, and T against ½ q̇ᵀJq̇ + q̇ᵀK + T0 of the nalgebra J, K, T0.

use std::collections::HashMap;
use std::str::FromStr;

use cayley_codegen::expr::{Id, Symbol, SymbolKind};
use cayley_codegen::model::{lower_model_file, lower_tokens, SymbolicModel};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use proc_macro2::TokenStream;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn toml_model(name: &str) -> SymbolicModel {
    let p = format!(
        "{}/../models/models/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    lower_model_file(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn macro_model(name: &str) -> SymbolicModel {
    let p = format!(
        "{}/tests/model_fixtures/{name}.body",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(p).unwrap();
    lower_tokens(TokenStream::from_str(&text).unwrap()).unwrap_or_else(|e| panic!("{e}"))
}

/// Values of every symbol: coordinates, velocities, time, parameter and input elements.
#[derive(Default)]
struct Env {
    q: Vec<f64>,
    qd: Vec<f64>,
    t: f64,
    named: HashMap<(SymbolKind, String), Vec<f64>>,
}

impl Env {
    fn get(&self, s: &Symbol) -> f64 {
        match s.kind {
            SymbolKind::Coord => self.q[s.index as usize],
            SymbolKind::Velocity => self.qd[s.index as usize],
            SymbolKind::Time => self.t,
            k => self.named[&(k, s.name.clone())][s.index as usize],
        }
    }
    fn set(&mut self, kind: SymbolKind, name: &str, v: Vec<f64>) {
        self.named.insert((kind, name.to_string()), v);
    }
}

fn eval_mat(m: &SymbolicModel, ids: &[Id], rows: usize, env: &Env) -> DMatrix<f64> {
    let v = m.graph.eval_many(ids, &|s| env.get(s));
    DMatrix::from_row_slice(rows, ids.len() / rows, &v)
}

fn assert_close(what: &str, got: &DMatrix<f64>, want: &DMatrix<f64>) {
    assert_eq!(got.shape(), want.shape(), "{what}: shape");
    let scale = want.amax().max(1.0);
    let err = (got - want).amax();
    assert!(
        err <= 1e-13 * scale,
        "{what}: error {err:e} (scale {scale:e})\n got {got}\nwant {want}"
    );
}

fn sym3(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    let a = Matrix3::from_fn(|_, _| rng.gen_range(-1.0..1.0));
    a * a.transpose() + Matrix3::identity() * 50.0
}

fn flat(m: &Matrix3<f64>) -> Vec<f64> {
    (0..9).map(|k| m[(k / 3, k % 3)]).collect()
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    v.cross_matrix()
}

fn check_wheels(model: &SymbolicModel) {
    assert_eq!((model.m, model.n, model.m_padded()), (6, 4, 6));
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    for _ in 0..50 {
        let q = Vector3::from_fn(|_, _| rng.gen_range(-1.5..1.5));
        let th = Vector3::from_fn(|_, _| rng.gen_range(-3.0..3.0));
        let jb = sym3(&mut rng);
        let (ja, jt) = (rng.gen_range(1.0..20.0), rng.gen_range(0.5..2.0));
        let u = Vector3::from_fn(|_, _| rng.gen_range(-5.0..5.0));
        let mext = Vector3::from_fn(|_, _| rng.gen_range(-5.0..5.0));
        let qd: Vec<f64> = (0..6).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut env = Env {
            q: q.iter().chain(th.iter()).copied().collect(),
            qd: qd.clone(),
            ..Env::default()
        };
        env.set(SymbolKind::Param, "jb", flat(&jb));
        env.set(SymbolKind::Param, "ja", vec![ja]);
        env.set(SymbolKind::Param, "jt", vec![jt]);
        env.set(SymbolKind::Input, "u", u.iter().copied().collect());
        env.set(SymbolKind::Input, "m_ext", mext.iter().copied().collect());
        // Independent: CRP kinematics A' = ½(I + [q×] + q qᵀ), B' = A'⁻¹ (numerical inverse).
        let a = 0.5 * (Matrix3::identity() + skew(&q) + q * q.transpose());
        let b = a.try_inverse().unwrap();
        let jp = jb + (ja + 2.0 * jt) * Matrix3::identity();
        let mut j = DMatrix::zeros(6, 6);
        j.view_mut((0, 0), (3, 3))
            .copy_from(&(b.transpose() * jp * b));
        j.view_mut((0, 3), (3, 3)).copy_from(&(ja * b.transpose()));
        j.view_mut((3, 0), (3, 3)).copy_from(&(ja * b));
        j.view_mut((3, 3), (3, 3))
            .copy_from(&(ja * Matrix3::identity()));
        let mut f = DMatrix::zeros(6, 1);
        f.view_mut((0, 0), (3, 1))
            .copy_from(&(b.transpose() * mext));
        f.view_mut((3, 0), (3, 1)).copy_from(&u);
        assert_close("wheels J", &eval_mat(model, model.j.data(), 6, &env), &j);
        assert_close(
            "wheels K",
            &eval_mat(model, model.k.data(), 6, &env),
            &DMatrix::zeros(6, 1),
        );
        assert_close(
            "wheels T0",
            &eval_mat(model, &[model.t0], 1, &env),
            &DMatrix::zeros(1, 1),
        );
        assert_close("wheels f", &eval_mat(model, model.f.data(), 6, &env), &f);
        if let Some(t) = model.energy {
            let qd = DVector::from_vec(qd);
            let want = 0.5 * qd.dot(&(&j * &qd));
            assert_close(
                "wheels T",
                &eval_mat(model, &[t], 1, &env),
                &DMatrix::from_element(1, 1, want),
            );
        }
    }
}

fn check_spacecraft(model: &SymbolicModel) {
    assert_eq!((model.m, model.n), (6, 4));
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..50 {
        let s = Vector3::from_fn(|_, _| rng.gen_range(-0.6..0.6));
        let x = Vector3::from_fn(|_, _| rng.gen_range(-2.0..2.0)) + Vector3::new(1.3, 0.0, 0.0);
        let sd = Vector3::from_fn(|_, _| rng.gen_range(-0.01..0.01));
        let v = Vector3::from_fn(|_, _| rng.gen_range(-0.002..0.002));
        let jp = sym3(&mut rng);
        let (m, mu, n, k) = (
            rng.gen_range(1.0..500.0),
            rng.gen_range(1e-3..2e-3),
            rng.gen_range(1e-4..1e-3),
            rng.gen_range(0.01..0.2),
        );
        let mut env = Env {
            q: s.iter().chain(x.iter()).copied().collect(),
            qd: sd.iter().chain(v.iter()).copied().collect(),
            t: rng.gen_range(0.0..100.0),
            ..Env::default()
        };
        env.set(SymbolKind::Param, "jp", flat(&jp));
        env.set(SymbolKind::Param, "m", vec![m]);
        env.set(SymbolKind::Param, "mu", vec![mu]);
        env.set(SymbolKind::Param, "mean_motion", vec![n]);
        env.set(SymbolKind::Param, "damping", vec![k]);
        // Eq. (18) entry by entry, B' = A'⁻¹ numerically (Eq. (19)).
        let (s1, s2, s3) = (s[0], s[1], s[2]);
        #[rustfmt::skip]
        let a = 0.25 * Matrix3::new(
            1.0 + s1 * s1 - s2 * s2 - s3 * s3, 2.0 * (s1 * s2 - s3), 2.0 * (s1 * s3 + s2),
            2.0 * (s1 * s2 + s3), 1.0 - s1 * s1 + s2 * s2 - s3 * s3, 2.0 * (s2 * s3 - s1),
            2.0 * (s1 * s3 - s2), 2.0 * (s2 * s3 + s1), 1.0 - s1 * s1 - s2 * s2 + s3 * s3,
        );
        let b = a.try_inverse().unwrap();
        // C1 from CONVENTIONS.md; ω̄' = n C1 [0, 0, 1].
        let ss = s.dot(&s);
        let sm = skew(&s);
        let c1 = Matrix3::identity() + (8.0 * sm * sm - 4.0 * (1.0 - ss) * sm) / (1.0 + ss).powi(2);
        assert!(
            (c1 * c1.transpose() - Matrix3::identity()).amax() < 1e-14,
            "C1 is a rotation"
        );
        let wbar = n * c1 * Vector3::z();
        // Eq. (21).
        let mut j = DMatrix::zeros(6, 6);
        j.view_mut((0, 0), (3, 3))
            .copy_from(&(b.transpose() * jp * b));
        j.view_mut((3, 3), (3, 3))
            .copy_from(&(m * Matrix3::identity()));
        let mut kk = DMatrix::zeros(6, 1);
        kk.view_mut((0, 0), (3, 1))
            .copy_from(&(b.transpose() * jp * wbar));
        let t0 = 0.5 * wbar.dot(&(jp * wbar));
        // Eqs. (32)–(36) with the full C2 (inertial → LVLH) built from r and v.
        let r = x.norm();
        let a1 = x / r;
        let a3 = x.cross(&v).normalize();
        let a2 = a3.cross(&a1);
        let c2 = Matrix3::from_rows(&[a1.transpose(), a2.transpose(), a3.transpose()]);
        let av = c1 * c2 * x / r;
        let w = b * sd + wbar;
        let torque = 3.0 * mu / r.powi(3) * av.cross(&(jp * av)) - k * w;
        let force = -mu * m / r.powi(3) * x;
        let mut f = DMatrix::zeros(6, 1);
        f.view_mut((0, 0), (3, 1))
            .copy_from(&(b.transpose() * torque));
        f.view_mut((3, 0), (3, 1)).copy_from(&force);
        assert_close(
            "spacecraft J",
            &eval_mat(model, model.j.data(), 6, &env),
            &j,
        );
        assert_close(
            "spacecraft K",
            &eval_mat(model, model.k.data(), 6, &env),
            &kk,
        );
        assert_close(
            "spacecraft T0",
            &eval_mat(model, &[model.t0], 1, &env),
            &DMatrix::from_element(1, 1, t0),
        );
        assert_close(
            "spacecraft f",
            &eval_mat(model, model.f.data(), 6, &env),
            &f,
        );
        if let Some(t) = model.energy {
            let qd = DVector::from_iterator(6, sd.iter().chain(v.iter()).copied());
            let want = 0.5 * qd.dot(&(&j * &qd)) + qd.dot(&kk) + t0;
            assert_close(
                "spacecraft T",
                &eval_mat(model, &[t], 1, &env),
                &DMatrix::from_element(1, 1, want),
            );
        }
    }
}

#[test]
fn wheels_file_lowers_to_the_papers_j_and_f() {
    let model = toml_model("wheels");
    assert!(model.energy.is_some(), "the file gives T");
    check_wheels(&model);
}

#[test]
fn wheels_macro_lowers_to_the_papers_j_and_f() {
    let model = macro_model("wheels");
    assert!(model.energy.is_some(), "the fixture gives T");
    check_wheels(&model);
    let model = macro_model("wheels_parts");
    assert!(model.energy.is_none(), "the fixture gives J");
    check_wheels(&model);
}

#[test]
fn spacecraft_file_lowers_to_the_papers_j_k_t0_and_f() {
    let model = toml_model("spacecraft");
    assert!(model.energy.is_some(), "the file gives T");
    check_spacecraft(&model);
}

#[test]
fn spacecraft_macro_lowers_to_the_papers_j_k_t0_and_f() {
    let model = macro_model("spacecraft");
    assert!(model.energy.is_some(), "the fixture gives T");
    check_spacecraft(&model);
    let model = macro_model("spacecraft_parts");
    assert!(model.energy.is_none(), "the fixture gives J, K and T0");
    check_spacecraft(&model);
}

/// The same padded model with T given as `kinetic_energy`: T gains ½ q̇₆² for the fictitious
/// coordinate, J its unit mass, and the generator accepts T as consistent with J, K and T0.
#[test]
fn padding_a_kinetic_energy_adds_the_fictitious_coordinates_energy() {
    let body = "pub struct Five; coords: [a, b, c, d, e]; params: { k: f64 }
        let v = der(vec(a, b, c, d, e));
        kinetic_energy: 0.5 * dot(v, diag(1.0 + a * a, 2.0, 3.0, 4.0, 5.0) * v) + a * der(a);
        forces: -k * vec(a, b, c, d, e) - v;";
    let m = lower_tokens(TokenStream::from_str(body).unwrap()).unwrap();
    let mut env = Env {
        q: vec![0.3, 0.1, 0.2, 0.4, 0.5, 0.0],
        qd: vec![1.0, 2.0, 3.0, 4.0, 5.0, 7.0],
        ..Env::default()
    };
    env.set(SymbolKind::Param, "k", vec![2.0]);
    let j = eval_mat(&m, m.j.data(), 6, &env);
    let want = DMatrix::from_diagonal(&DVector::from_vec(vec![1.09, 2.0, 3.0, 4.0, 5.0, 1.0]));
    assert_close("padded J from T", &j, &want);
    let k = eval_mat(&m, m.k.data(), 6, &env);
    let kw = DMatrix::from_column_slice(6, 1, &[0.3, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_close("padded K from T", &k, &kw);
    // ½ Σ Jᵢᵢ q̇ᵢ² + a ȧ with the fictitious ½ · 7².
    let t = m.graph.eval(m.energy.unwrap(), &|s| env.get(s));
    let tw = 0.5 * (1.09 + 8.0 + 27.0 + 64.0 + 125.0 + 49.0) + 0.3;
    assert!((t - tw).abs() <= 1e-13 * tw, "{t} vs {tw}");
    assert!(cayley_codegen::dynamics::generate(&m).is_ok());
}

/// A 5-coordinate model is padded to N = 4 (M = 6): unit mass, zero K and f on the fictitious
/// coordinate, which nothing depends on.
#[test]
fn padding_adds_a_unit_mass_fictitious_coordinate_and_tells_the_user() {
    let body = "pub struct Five; coords: [a, b, c, d, e]; params: { k: f64 }
        mass_matrix: diag(1.0 + a * a, 2.0, 3.0, 4.0, 5.0);
        gyroscopic: vec(a, 0.0, 0.0, 0.0, 0.0);
        forces: -k * vec(a, b, c, d, e) - der(vec(a, b, c, d, e));";
    let m = lower_tokens(TokenStream::from_str(body).unwrap()).unwrap();
    assert_eq!(
        (m.m, m.n, m.m_padded(), m.q.len(), m.qdot.len()),
        (5, 4, 6, 6, 6)
    );
    let mut env = Env {
        q: vec![0.3, 0.1, 0.2, 0.4, 0.5, 0.0],
        qd: vec![1.0, 2.0, 3.0, 4.0, 5.0, 0.0],
        ..Env::default()
    };
    env.set(SymbolKind::Param, "k", vec![2.0]);
    let j = eval_mat(&m, m.j.data(), 6, &env);
    let want = DMatrix::from_diagonal(&DVector::from_vec(vec![1.09, 2.0, 3.0, 4.0, 5.0, 1.0]));
    assert_close("padded J", &j, &want);
    let f = eval_mat(&m, m.f.data(), 6, &env);
    let fw = DMatrix::from_column_slice(6, 1, &[-1.6, -2.2, -3.4, -4.8, -6.0, 0.0]);
    assert_close("padded f", &f, &fw);
    assert_eq!(m.graph.eval(m.k.at(5), &|s| env.get(s)), 0.0);
    let roots: Vec<Id> =
        m.j.data()
            .iter()
            .chain(m.k.data())
            .chain(m.f.data())
            .copied()
            .chain([m.t0])
            .collect();
    for s in m.graph.symbols(&roots) {
        assert!(
            s.index < 5 || !matches!(s.kind, SymbolKind::Coord | SymbolKind::Velocity),
            "{s} is fictitious"
        );
    }
    assert_eq!(m.notes.len(), 1);
    assert!(
        m.notes[0].contains("padded with 1 fictitious coordinate"),
        "{}",
        m.notes[0]
    );
    assert!(m.docs.last().unwrap().contains("held at zero"));
}

/// `der` is the total time derivative: for x(q, t) it is Σ ∂x/∂qᵢ q̇ᵢ + ∂x/∂t (checked against a
/// central finite difference along q(t) = q0 + t·q̇).
#[test]
fn der_is_the_total_time_derivative() {
    let body = "pub struct D; coords: [a, b]; params: { c: f64 }
        let e = sin(a * b) + c * a.powi(3) + t * b;
        mass_matrix: eye(2);
        forces: vec(der(e), der(a));";
    let m = lower_tokens(TokenStream::from_str(body).unwrap()).unwrap();
    let (q0, qd, c, t0) = ([0.4, -0.7], [1.3, 0.9], 2.5, 0.6);
    let e = |tt: f64| {
        let (a, b) = (q0[0] + (tt - t0) * qd[0], q0[1] + (tt - t0) * qd[1]);
        (a * b).sin() + c * a.powi(3) + tt * b
    };
    let h = 1e-5;
    let fd = (e(t0 + h) - e(t0 - h)) / (2.0 * h);
    let mut env = Env {
        q: q0.to_vec(),
        qd: qd.to_vec(),
        t: t0,
        ..Env::default()
    };
    env.set(SymbolKind::Param, "c", vec![c]);
    let got = m.graph.eval(m.f.at(0), &|s| env.get(s));
    assert!((got - fd).abs() < 1e-8, "{got} vs {fd}");
    assert_eq!(m.graph.eval(m.f.at(1), &|s| env.get(s)), qd[0]);
}

/// `inv` (adjugate / determinant), `det`, `trace`, indexing and `block` with inferred zero blocks
/// evaluate to nalgebra's values.
#[test]
fn small_matrix_functions_match_nalgebra() {
    let body = "pub struct S; coords: [a]; params: { p: Mat3, w: Vec3 }
        let mi = inv(p);
        mass_matrix: 1.0 + mi[(0, 1)].powi(2) + det(p).powi(2) + trace(p) * w[2] + norm(w);
        forces: block([[w.t() * p * w, 0], [0, 1.0]])[(0, 0)] + (p.inverse() * w)[1];";
    let m = lower_tokens(TokenStream::from_str(body).unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let p = Matrix3::from_fn(|_, _| rng.gen_range(-2.0..2.0));
    let w = Vector3::from_fn(|_, _| rng.gen_range(-2.0..2.0));
    let mut env = Env {
        q: vec![0.0, 0.0, 0.0],
        qd: vec![0.0; 3],
        ..Env::default()
    };
    env.set(SymbolKind::Param, "p", flat(&p));
    env.set(SymbolKind::Param, "w", w.iter().copied().collect());
    let pi = p.try_inverse().unwrap();
    let want_j = 1.0 + pi[(0, 1)].powi(2) + p.determinant().powi(2) + p.trace() * w[2] + w.norm();
    let want_f = (w.transpose() * p * w)[(0, 0)] + (pi * w)[1];
    let got_j = m.graph.eval(m.j.get(0, 0), &|s| env.get(s));
    let got_f = m.graph.eval(m.f.at(0), &|s| env.get(s));
    assert!(
        (got_j - want_j).abs() <= 1e-13 * want_j.abs().max(1.0),
        "{got_j} vs {want_j}"
    );
    assert!(
        (got_f - want_f).abs() <= 1e-13 * want_f.abs().max(1.0),
        "{got_f} vs {want_f}"
    );
    assert_eq!((m.m, m.n), (1, 2));
}

/// A `Vec1` (and a `Mat1`, and a scalar: all 1 × 1) is indexed with 0: `m[0]`, `k[(0, 0)]` and
/// `s[0]` are the values themselves; index 1 is out of range, reported at the index.
#[test]
fn vec1_and_mat1_parameters_are_indexed_with_zero() {
    let body = "pub struct S; coords: [x]; params: { m: Vec1, k: Mat1, s: f64 }
        mass_matrix: m[0];
        forces: -k[(0, 0)] * x + s[0];";
    let m = lower_tokens(TokenStream::from_str(body).unwrap()).unwrap_or_else(|e| panic!("{e}"));
    let mut env = Env {
        q: vec![0.7, 0.0, 0.0],
        qd: vec![0.0; 3],
        ..Env::default()
    };
    env.set(SymbolKind::Param, "m", vec![2.5]);
    env.set(SymbolKind::Param, "k", vec![4.0]);
    env.set(SymbolKind::Param, "s", vec![0.25]);
    assert_eq!(m.graph.eval(m.j.get(0, 0), &|s| env.get(s)), 2.5);
    assert_eq!(m.graph.eval(m.f.at(0), &|s| env.get(s)), -4.0 * 0.7 + 0.25);
    for (expr, want) in [
        (
            "m[1]",
            "index 1 is out of range for a scalar or Vec1 (0-based, at most 0)",
        ),
        (
            "k[(0, 1)]",
            "index (0, 1) is out of range for a scalar (0-based)",
        ),
    ] {
        let body = format!(
            "pub struct S; coords: [x]; params: {{ m: Vec1, k: Mat1 }} mass_matrix: 1.0; forces: {expr};"
        );
        let e = match lower_tokens(TokenStream::from_str(&body).unwrap()) {
            Ok(_) => panic!("`{expr}` accepted"),
            Err(e) => e,
        };
        let msgs: Vec<&str> = e.errors.iter().map(|e| e.message.as_str()).collect();
        assert_eq!(msgs, [want], "{expr}");
    }
}

/// An explicit `n` larger than needed pads accordingly; the real block is unchanged.
#[test]
fn explicit_n_pads_three_coordinates_to_six() {
    let body = "pub struct Three; n: 4; coords: [a, b, c]; mass_matrix: diag(1.0, 2.0, 3.0) + outer(vec3(a, b, c), vec3(a, b, c)); forces: -vec3(a, b, c);";
    let m = lower_tokens(TokenStream::from_str(body).unwrap()).unwrap();
    assert_eq!((m.m, m.n, m.q.len()), (3, 4, 6));
    let env = Env {
        q: vec![0.5, -1.0, 2.0, 0.0, 0.0, 0.0],
        qd: vec![0.0; 6],
        ..Env::default()
    };
    let q = [0.5, -1.0, 2.0];
    let want = DMatrix::from_fn(6, 6, |i, j| match (i < 3, j < 3) {
        (true, true) => q[i] * q[j] + if i == j { (i + 1) as f64 } else { 0.0 },
        _ => f64::from(u8::from(i == j)),
    });
    assert_close("J", &eval_mat(&m, m.j.data(), 6, &env), &want);
    assert!(
        m.notes[0].contains("padded with 3 fictitious coordinates"),
        "{}",
        m.notes[0]
    );
}
