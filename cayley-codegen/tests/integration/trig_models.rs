//! Pendulum models whose kinetic energy is written from Cartesian positions
//! (`tests/trig_models/*.toml`: a single, a double and a spherical pendulum, planar chains of 3
//! and 5 links, a heavy symmetric top in Euler angles): after lowering, T and J equal the
//! hand-derived closed forms at random states (1e-12 relative), no Pythagorean pair
//! `k·U·cos²a, k·U·sin²a` is left in T, J, f or the derivatives of T, and the generated functions need only the trigonometric calls the closed
//! forms need (which they do not without the rewrites of `expr/trig.rs`). The property tests of
//! the rewrites on random sums are in [`properties`] (one test binary for both).

#[path = "../trig_models/properties.rs"]
mod properties;

use cayley_codegen::compile::generate_model_str;
use cayley_codegen::expr::{Graph, Id, Symbol, SymbolKind};
use cayley_codegen::model::{lower_model_str, SymbolicModel};
use cayley_codegen::program::Program;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

fn model_text(name: &str) -> (String, String) {
    let path = format!(
        "{}/tests/trig_models/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    (text, path)
}

fn lower(name: &str) -> SymbolicModel {
    let (text, path) = model_text(name);
    lower_model_str(&text, &path).unwrap_or_else(|e| panic!("{e}"))
}

/// A random state and parameter set: angles in (−π, π), rates in (−2, 2), parameters in
/// (0.5, 2).
struct State {
    values: HashMap<Symbol, f64>,
}

impl State {
    fn random(g: &Graph, roots: &[Id], rng: &mut ChaCha8Rng) -> Self {
        let values = g
            .symbols(roots)
            .into_iter()
            .map(|s| {
                let v = match s.kind {
                    SymbolKind::Coord => rng.gen_range(-3.1..3.1),
                    SymbolKind::Velocity => rng.gen_range(-2.0..2.0),
                    _ => rng.gen_range(0.5..2.0),
                };
                (s, v)
            })
            .collect();
        State { values }
    }

    fn get(&self, kind: SymbolKind, name: &str, index: u32) -> f64 {
        self.values
            .get(&Symbol::new(kind, name, index))
            .copied()
            .unwrap_or(0.0)
    }
    fn q(&self, i: u32) -> f64 {
        self.get(SymbolKind::Coord, "q", i)
    }
    fn qd(&self, i: u32) -> f64 {
        self.get(SymbolKind::Velocity, "qd", i)
    }
    fn p(&self, name: &str) -> f64 {
        self.get(SymbolKind::Param, name, 0)
    }
}

/// The closed-form mass matrix of a model at a state (padded coordinates: unit mass).
type ClosedJ = fn(&State, usize) -> Vec<Vec<f64>>;

/// T and J of `name` (T through the straight-line program the generator would build) equal the
/// closed form ½ q̇ᵀJq̇ at 50 random states, and no Pythagorean pair is left.
fn check_model(name: &str, closed_j: ClosedJ) {
    let model = lower(name);
    let mut g = model.graph.clone();
    let t = model.energy.expect("the model gives kinetic_energy");
    let mp = model.q.len();
    let mut roots = vec![t];
    roots.extend_from_slice(model.j.data());
    roots.extend_from_slice(model.f.data());
    for &v in model.q.iter().chain(&model.qdot) {
        let d = g.diff(t, v);
        roots.push(d);
    }
    let left = g.pythagorean_pairs(&roots);
    assert!(
        left.is_empty(),
        "{name}: a cos²+sin² pair is left in {}",
        g.display(left[0])
    );
    let program = Program::build(&g, &[t]);
    let mut rng = ChaCha8Rng::seed_from_u64(0x7419);
    for _ in 0..50 {
        let s = State::random(&g, &roots, &mut rng);
        let env = |sym: &Symbol| s.values.get(sym).copied().unwrap_or(0.0);
        let j = closed_j(&s, mp);
        let (mut want, mut scale) = (0.0, 0.0);
        for (r, row) in j.iter().enumerate() {
            for (c, &jrc) in row.iter().enumerate() {
                let term = 0.5 * s.qd(r as u32) * jrc * s.qd(c as u32);
                want += term;
                scale += term.abs();
                let got = g.eval(model.j.get(r, c), &env);
                assert!(
                    (got - jrc).abs() <= 1e-12 * (jrc.abs() + 1.0),
                    "{name}: J[{r}][{c}] = {got}, closed form {jrc}"
                );
            }
        }
        let got = program.eval(&env)[0];
        assert!(
            (got - want).abs() <= 1e-12 * scale,
            "{name}: T = {got}, closed form {want}"
        );
    }
}

/// Unit entries for the padded coordinates `m..mp` of a closed-form `m×m` mass matrix.
fn padded(j: Vec<Vec<f64>>, mp: usize) -> Vec<Vec<f64>> {
    let m = j.len();
    (0..mp)
        .map(|r| {
            (0..mp)
                .map(|c| match (r < m, c < m) {
                    (true, true) => j[r][c],
                    _ => f64::from(r == c),
                })
                .collect()
        })
        .collect()
}

/// A planar chain of `n` equal links: J_ij = m l² (n − max(i, j)) cos(θi − θj) (0-based: the
/// bobs at and below both links).
fn chain_j(s: &State, n: usize, mp: usize) -> Vec<Vec<f64>> {
    let (m, l) = (s.p("m"), s.p("l"));
    let j = (0..n)
        .map(|i| {
            (0..n)
                .map(|k| {
                    let bobs = (n - i.max(k)) as f64;
                    m * l * l * bobs * (s.q(i as u32) - s.q(k as u32)).cos()
                })
                .collect()
        })
        .collect();
    padded(j, mp)
}

#[test]
fn single_pendulum_energy_is_half_m_l2_thetadot2() {
    check_model("pendulum", |s, mp| {
        padded(vec![vec![s.p("m") * s.p("l").powi(2)]], mp)
    });
}

#[test]
fn double_pendulum_mass_matrix() {
    check_model("double_pendulum", |s, mp| {
        let (m1, m2, l1, l2) = (s.p("m1"), s.p("m2"), s.p("l1"), s.p("l2"));
        let c = m2 * l1 * l2 * (s.q(0) - s.q(1)).cos();
        padded(
            vec![vec![(m1 + m2) * l1 * l1, c], vec![c, m2 * l2 * l2]],
            mp,
        )
    });
}

#[test]
fn spherical_pendulum_energy() {
    check_model("spherical_pendulum", |s, mp| {
        let ml2 = s.p("m") * s.p("l").powi(2);
        padded(
            vec![vec![ml2, 0.0], vec![0.0, ml2 * s.q(0).sin().powi(2)]],
            mp,
        )
    });
}

#[test]
fn symmetric_top_mass_matrix() {
    // T = ½ i1 (θ̇² + φ̇² sin²θ) + ½ i3 (ψ̇ + φ̇ cos θ)², q = (φ, θ, ψ)
    check_model("symmetric_top", |s, mp| {
        let (i1, i3, th) = (s.p("i1"), s.p("i3"), s.q(1));
        let (c, sn) = (th.cos(), th.sin());
        padded(
            vec![
                vec![i1 * sn * sn + i3 * c * c, 0.0, i3 * c],
                vec![0.0, i1, 0.0],
                vec![i3 * c, 0.0, i3],
            ],
            mp,
        )
    });
}

#[test]
fn chain_of_three_links() {
    check_model("chain3", |s, mp| chain_j(s, 3, mp));
}

#[test]
fn chain_of_five_links() {
    check_model("chain5", |s, mp| chain_j(s, 5, mp));
}

/// The trigonometric calls of the generated function `function` of model `name`.
fn trig_calls(name: &str, function: &str) -> usize {
    let (text, path) = model_text(name);
    let generated = generate_model_str(&text, &path).unwrap_or_else(|e| panic!("{e}"));
    generated
        .ops(function)
        .unwrap_or_else(|| panic!("{name} has no `{function}`"))
        .trig
}

/// The generated code needs the functions of the closed forms only: T = ½ m l² θ̇² none, the
/// pendulum's θ̈ = −(g/l) sin θ one; the spherical pendulum's T = ½ m l² (θ̇² + sin²θ φ̇²) one
/// (sin θ) and its equations θ̈ = sin θ cos θ φ̇² − (g/l) sin θ, φ̈ = −2 cot θ θ̇ φ̇ two. Without
/// the rewrites T and the equations use the sine and cosine of every angle.
#[test]
fn generated_functions_need_only_the_closed_forms_calls() {
    assert_eq!(trig_calls("pendulum", "kinetic_energy"), 0);
    assert_eq!(trig_calls("pendulum", "lagrange_rhs"), 1);
    assert_eq!(trig_calls("pendulum", "rhs"), 1);
    assert_eq!(trig_calls("spherical_pendulum", "kinetic_energy"), 1);
    assert_eq!(trig_calls("spherical_pendulum", "lagrange_rhs"), 2);
    assert_eq!(trig_calls("spherical_pendulum", "rhs"), 2);
    // the top's T and equations need sin θ and cos θ only (no function of φ or ψ)
    assert_eq!(trig_calls("symmetric_top", "kinetic_energy"), 2);
    assert_eq!(trig_calls("symmetric_top", "lagrange_rhs"), 2);
    assert_eq!(trig_calls("symmetric_top", "rhs"), 2);
}
