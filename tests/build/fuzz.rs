//! Random models whose generated Rust is compiled and run (issue 14's fuzz suite, the part that
//! `cayley-codegen`'s `model_fuzz` test cannot do: it checks the lowered DAG, not the emitted
//! code).
//!
//! [`models`] draws, from a fixed seed, models of 1 to 6 coordinates (N = 2 to 4) whose pieces
//! are random expression trees ([`E`]) of the coordinates q, the velocities q̇ (forces only) and a
//! parameter `a`:
//!
//! T = ½ Σᵢ (3/2 + sin dᵢ) q̇ᵢ² + ½ (Σᵢ tanh(cᵢ) q̇ᵢ)² + Σᵢ bᵢ q̇ᵢ + t0,  f = (f₀, …),
//!
//! so J = diag(3/2 + sin dᵢ) + ccᵀ is positive definite with cond(J) ≤ 2(5/2 + M) for any
//! trees, K = b and T0 = t0 are arbitrary. Each model is written twice from the same trees:
//! - as a model file ([`FuzzModel::toml`]), which `build.rs` compiles through the `Builder`
//!   like the corpus chains, without Table 2 (parser, lowering, the symbolic split of T into J,
//!   K, T0, differentiation, CSE, fusion, emission);
//! - as plain Rust over num-dual scalars ([`FuzzModel::reference`]): J, K, T0 and f in closed
//!   form, evaluated by the test's `cayley_runtime::reference::LagrangianModel`, which takes every
//!   derivative by dual numbers. None of the generator's code is involved in it.
//!
//! `tests/tests/corpus.rs` compares the two at random states (`fuzz_models!`).

use std::fmt::Write as _;

/// The number of random models compiled (model 8 is the one whose fused code had `x − x`).
pub const COUNT: usize = 10;

/// The seed of the model draws (fixed, so the generated code is deterministic).
const SEED: u64 = 0x5eed_f022;

/// SplitMix64: a few lines of well-known generator, enough for drawing test trees.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n.
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A scalar expression tree.
enum E {
    Num(f64),
    Coord(usize),
    /// q̇ᵢ (`der(qi)`): only in forces.
    Vel(usize),
    Param,
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    /// `a / (2 + b²)`: never a division by zero.
    Div(Box<E>, Box<E>),
    Neg(Box<E>),
    Func(&'static str, Box<E>),
    Powi(Box<E>, i32),
}

impl E {
    /// A random tree of depth at most `depth` over `m` coordinates (velocities if `vel`).
    fn random(rng: &mut Rng, m: usize, depth: usize, vel: bool) -> E {
        let leaf = depth == 0 || rng.below(4) == 0;
        if leaf {
            return match rng.below(if vel { 4 } else { 3 }) {
                0 => E::Num((rng.below(7) as f64 - 3.0) * 0.5),
                1 => E::Coord(rng.below(m)),
                2 => E::Param,
                _ => E::Vel(rng.below(m)),
            };
        }
        let sub = |rng: &mut Rng| Box::new(E::random(rng, m, depth - 1, vel));
        match rng.below(7) {
            0 => E::Add(sub(rng), sub(rng)),
            1 => E::Sub(sub(rng), sub(rng)),
            2 => E::Mul(sub(rng), sub(rng)),
            3 => E::Div(sub(rng), sub(rng)),
            4 => E::Neg(sub(rng)),
            5 => {
                let f = ["sin", "cos", "atan", "tanh"][rng.below(4)];
                E::Func(f, sub(rng))
            }
            _ => {
                let k = rng.below(4) as i32;
                E::Powi(sub(rng), k)
            }
        }
    }

    /// The tree in the model language.
    fn model_text(&self) -> String {
        match self {
            E::Num(v) => format!("({v:?})"),
            E::Coord(i) => format!("q{i}"),
            E::Vel(i) => format!("der(q{i})"),
            E::Param => "a".into(),
            E::Add(x, y) => format!("({} + {})", x.model_text(), y.model_text()),
            E::Sub(x, y) => format!("({} - {})", x.model_text(), y.model_text()),
            E::Mul(x, y) => format!("({} * {})", x.model_text(), y.model_text()),
            E::Div(x, y) => format!("({} / (2.0 + {}.powi(2)))", x.model_text(), y.model_text()),
            E::Neg(x) => format!("(-{})", x.model_text()),
            E::Func(f, x) => format!("{f}({})", x.model_text()),
            E::Powi(x, k) => format!("{}.powi({k})", x.model_text()),
        }
    }

    /// The tree as a Rust expression over `D: DualNum<f64>` (`q`, `qd`: `&[D]`, `a`: `f64`).
    fn rust(&self) -> String {
        match self {
            E::Num(v) => format!("D::from({v:?})"),
            E::Coord(i) => format!("q[{i}]"),
            E::Vel(i) => format!("qd[{i}]"),
            E::Param => "D::from(a)".into(),
            E::Add(x, y) => format!("({} + {})", x.rust(), y.rust()),
            E::Sub(x, y) => format!("({} - {})", x.rust(), y.rust()),
            E::Mul(x, y) => format!("({} * {})", x.rust(), y.rust()),
            E::Div(x, y) => format!("({} / (D::from(2.0) + {}.powi(2)))", x.rust(), y.rust()),
            E::Neg(x) => format!("(-{})", x.rust()),
            E::Func(f, x) => format!("{}.{f}()", x.rust()),
            E::Powi(x, k) => format!("{}.powi({k})", x.rust()),
        }
    }
}

/// One random model (see the module docs for its form).
pub struct FuzzModel {
    m: usize,
    d: Vec<E>,
    c: Vec<E>,
    b: Vec<E>,
    t0: E,
    f: Vec<E>,
}

/// The `COUNT` models of the fixed seed, M = 1, 2, …, 6, 1, 2, ….
pub fn models() -> Vec<FuzzModel> {
    let mut rng = Rng(SEED);
    (0..COUNT)
        .map(|k| {
            let m = k % 6 + 1;
            let trees = |rng: &mut Rng, vel: bool| -> Vec<E> {
                (0..m).map(|_| E::random(rng, m, 3, vel)).collect()
            };
            let d = trees(&mut rng, false);
            let c = trees(&mut rng, false);
            let b = trees(&mut rng, false);
            let f = trees(&mut rng, true);
            let t0 = E::random(&mut rng, m, 3, false);
            FuzzModel { m, d, c, b, t0, f }
        })
        .collect()
}

impl FuzzModel {
    /// M, the number of coordinates.
    pub fn dof(&self) -> usize {
        self.m
    }

    /// The model file of model number `k` (type `Fuzz{k}`).
    pub fn toml(&self, k: usize) -> String {
        let coords: Vec<String> = (0..self.m).map(|i| format!("\"q{i}\"")).collect();
        let diag: Vec<String> = (0..self.m)
            .map(|i| {
                format!(
                    "(1.5 + sin({})) * der(q{i}).powi(2)",
                    self.d[i].model_text()
                )
            })
            .collect();
        let coupling: Vec<String> = (0..self.m)
            .map(|i| format!("tanh({}) * der(q{i})", self.c[i].model_text()))
            .collect();
        let gyric: Vec<String> = (0..self.m)
            .map(|i| format!("{} * der(q{i})", self.b[i].model_text()))
            .collect();
        let forces: Vec<String> = self.f.iter().map(E::model_text).collect();
        let forces = if self.m == 1 {
            forces[0].clone()
        } else {
            format!("vec({})", forces.join(", "))
        };
        format!(
            "# Generated by tests/build.rs (build/fuzz.rs): random model {k}.\n\
             name = \"Fuzz{k}\"\n\
             docs = [\"Random model {k} of the compiled fuzz test.\"]\n\
             coords = [{}]\n\n[params]\na = \"f64\"\n\n[let]\n\
             coupling = \"{}\"\n\n[dynamics]\n\
             kinetic_energy = \"0.5 * ({}) + 0.5 * coupling * coupling + {} + {}\"\n\
             forces = \"{forces}\"\n",
            coords.join(", "),
            coupling.join(" + "),
            diag.join(" + "),
            gyric.join(" + "),
            self.t0.model_text(),
        )
    }

    /// The reference of model number `k`: `pub struct FuzzRef{k} { pub a: f64 }` implementing
    /// `LagrangianModel` with the trees in plain Rust.
    pub fn reference(&self, k: usize) -> String {
        let m = self.m;
        let mut s = format!(
            "/// The reference of random model {k} (J, K, T0, f of its trees, in closed form).\n\
             pub struct FuzzRef{k} {{\n    pub a: f64,\n}}\n\n\
             impl LagrangianModel for FuzzRef{k} {{\n    fn dof(&self) -> usize {{\n        {m}\n    }}\n\n"
        );
        let list = |trees: &[E], method: &str| -> String {
            trees
                .iter()
                .map(|e| format!("{}{method}", e.rust()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        // J = diag(3/2 + sin dᵢ) + c cᵀ with cᵢ = tanh(treeᵢ).
        writeln!(
            s,
            "    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {{\n        \
             let a = self.a;\n        let _ = (a, q);\n        \
             let d: [D; {m}] = [{}];\n        let c: [D; {m}] = [{}];\n        \
             DMatrix::from_fn({m}, {m}, |i, j| {{\n            \
             let diag = if i == j {{ D::from(1.5) + d[i].sin() }} else {{ D::from(0.0) }};\n            \
             diag + c[i] * c[j]\n        }})\n    }}\n",
            list(&self.d, ""),
            list(&self.c, ".tanh()"),
        )
        .unwrap();
        writeln!(
            s,
            "    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {{\n        \
             let a = self.a;\n        let _ = (a, q);\n        \
             DVector::from_vec(vec![{}])\n    }}\n",
            list(&self.b, ""),
        )
        .unwrap();
        writeln!(
            s,
            "    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {{\n        \
             let a = self.a;\n        let _ = (a, q);\n        {}\n    }}\n",
            self.t0.rust(),
        )
        .unwrap();
        writeln!(
            s,
            "    fn forces(&self, _t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {{\n        \
             fn at<D: DualNum<f64> + Copy>(q: &[D], qd: &[D], a: f64) -> Vec<D> {{\n            \
             let _ = (q, qd, a);\n            vec![{}]\n        }}\n        \
             DVector::from_vec(at(&q[..{m}], &qd[..{m}], self.a))\n    }}\n}}\n",
            list(&self.f, ""),
        )
        .unwrap();
        s
    }
}
