//! A structured fuzz suite of the model front ends (issue 14), on stable Rust.
//!
//! Inputs:
//! - random models built by the test from its own expression trees ([`E`]), written both as a
//!   TOML model file and as a `cayley_model!` body (with random spacing, parentheses and
//!   call-vs-method syntax);
//! - the same texts and the paper's model files with random mutations (deleted, duplicated and
//!   swapped ranges, inserted tokens from a hostile vocabulary);
//! - random raw bytes, as a model file and (when they lex) as a macro body.
//!
//! Properties:
//! - **no panic and no hang**: every input runs on its own thread (2 MiB stack) under
//!   `catch_unwind`, and must answer within [`TIME_LIMIT`];
//! - **every rejection is located**: each error of a file has a byte location (rendered as
//!   `path:line:column`), each error of a macro body a token span, and every message is one
//!   non-empty line;
//! - **every random model is accepted and means what was written**, checked against the test's
//!   own evaluator of the trees (independent of the parser, the lowering, the DAG and the
//!   program passes), at random points: f evaluated through the straight-line program
//!   (`Program::build` + `Program::eval`) equals the tree's value; ½q̇ᵀJq̇ + q̇ᵀK + T0, with J,
//!   K and T0 split from T by symbolic differentiation and evaluated through the program, equals
//!   the tree's kinetic energy (a quadratic in q̇, so this is exact up to rounding); both front
//!   ends lower to the same values; and for a few models the whole generator runs and both front
//!   ends produce byte-identical code. (The generated Rust of random models of the same kind is
//!   compiled and compared with the runtime reference at random states by the cross-crate corpus
//!   test, `tests/build/fuzz.rs` and `fuzz_model!` in `tests/tests/corpus.rs`; here it is not
//!   compiled.)
//!
//! `cargo test` runs about 1 800 inputs (1 640 hostile, 150 random models, 6 generations) in
//! under 20 s of a debug build. The long run,
//! `CAYLEY_FUZZ_CASES=200000 cargo test -p cayley-codegen --test model_fuzz -- --ignored`, runs
//! the same properties on `CAYLEY_FUZZ_CASES` inputs of each kind (default 20 000) from a seed in
//! `CAYLEY_FUZZ_SEED` (default: the time), printing the seed so that a failure can be replayed.

use std::str::FromStr;
use std::sync::mpsc;
use std::time::Duration;

use cayley_codegen::compile::{generate_model_str, generate_tokens};
use cayley_codegen::expr::Symbol;
use cayley_codegen::model::{lower_model_str, lower_tokens, Loc, ModelErrors, SymbolicModel};
use cayley_codegen::program::Program;
use proc_macro2::TokenStream;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Longest time one input may take (a debug build on a loaded 2-core machine).
const TIME_LIMIT: Duration = Duration::from_secs(30);

/// A scalar expression of the test's own: printed as model text, evaluated directly.
#[derive(Clone, Debug)]
enum E {
    Num(f64),
    Coord(usize),
    Param,
    Let,
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    /// `a / (2 + b²)`: never a division by zero.
    Div(Box<E>, Box<E>),
    Neg(Box<E>),
    Func(&'static str, Box<E>),
    Powi(Box<E>, i32),
    /// `vec3(a, b, c)[i]`.
    Pick(Box<E>, Box<E>, Box<E>, usize),
}

/// Values at a point: coordinates, the parameter `a`, the `let` value.
struct Point {
    q: Vec<f64>,
    a: f64,
    w: f64,
}

impl E {
    fn eval(&self, p: &Point) -> f64 {
        match self {
            E::Num(v) => *v,
            E::Coord(i) => p.q[*i],
            E::Param => p.a,
            E::Let => p.w,
            E::Add(a, b) => a.eval(p) + b.eval(p),
            E::Sub(a, b) => a.eval(p) - b.eval(p),
            E::Mul(a, b) => a.eval(p) * b.eval(p),
            E::Div(a, b) => a.eval(p) / (2.0 + b.eval(p).powi(2)),
            E::Neg(a) => -a.eval(p),
            E::Func(f, a) => {
                let x = a.eval(p);
                match *f {
                    "sin" => x.sin(),
                    "cos" => x.cos(),
                    "atan" => x.atan(),
                    _ => x.tanh(),
                }
            }
            E::Powi(a, k) => a.eval(p).powi(*k),
            E::Pick(a, b, c, i) => [a, b, c][*i].eval(p),
        }
    }

    /// Model text; `style` bits choose spacing, parentheses and call or method syntax.
    fn print(&self, style: u64) -> String {
        let s = |k: u64| style.rotate_left(k as u32 * 7) & 1 == 1;
        let sp = if s(1) { " " } else { "" };
        match self {
            E::Num(v) => format!("{v:?}"),
            E::Coord(i) => format!("q{i}"),
            E::Param => "a".into(),
            E::Let => "w".into(),
            E::Add(a, b) => format!("({}{sp}+{sp}{})", a.print(style ^ 3), b.print(style ^ 5)),
            E::Sub(a, b) => format!("({} - {})", a.print(style ^ 7), b.print(style ^ 9)),
            E::Mul(a, b) => format!("{}{sp}*{sp}{}", paren(a, style ^ 11), paren(b, style ^ 13)),
            E::Div(a, b) => format!(
                "{} / (2.0 + {})",
                paren(a, style ^ 15),
                if s(2) {
                    format!("{}.powi(2)", paren(b, style ^ 17))
                } else {
                    format!("powi({}, 2)", b.print(style ^ 17))
                }
            ),
            E::Neg(a) => format!("-{}", paren(a, style ^ 19)),
            E::Func(f, a) if s(3) => format!("{}.{f}()", paren(a, style ^ 21)),
            E::Func(f, a) => format!("{f}({})", a.print(style ^ 21)),
            E::Powi(a, k) => format!("powi({}, {k})", a.print(style ^ 23)),
            E::Pick(a, b, c, i) => format!(
                "vec3({}, {}, {})[{i}]",
                a.print(style ^ 25),
                b.print(style ^ 27),
                c.print(style ^ 29)
            ),
        }
    }
}

/// `e` printed as an operand of `*`, `/` or unary minus (parenthesized unless atomic).
fn paren(e: &E, style: u64) -> String {
    match e {
        E::Num(v) if *v >= 0.0 => e.print(style),
        E::Coord(_) | E::Param | E::Let | E::Func(..) | E::Powi(..) | E::Pick(..) => e.print(style),
        _ => format!("({})", e.print(style)),
    }
}

fn expr(m: usize, with_let: bool) -> impl Strategy<Value = E> {
    let leaf = prop_oneof![
        (-3i32..=3).prop_map(|k| E::Num(f64::from(k) * 0.5)),
        (0..m).prop_map(E::Coord),
        Just(E::Param),
        Just(if with_let { E::Let } else { E::Param }),
    ];
    leaf.prop_recursive(4, 24, 3, |inner| {
        let b = |f: fn(Box<E>, Box<E>) -> E| {
            (inner.clone(), inner.clone()).prop_map(move |(x, y)| f(Box::new(x), Box::new(y)))
        };
        prop_oneof![
            b(E::Add),
            b(E::Sub),
            b(E::Mul),
            b(E::Div),
            inner.clone().prop_map(|x| E::Neg(Box::new(x))),
            (
                prop::sample::select(vec!["sin", "cos", "atan", "tanh"]),
                inner.clone()
            )
                .prop_map(|(f, x)| E::Func(f, Box::new(x))),
            (inner.clone(), 0..=3i32).prop_map(|(x, k)| E::Powi(Box::new(x), k)),
            (inner.clone(), inner.clone(), inner, 0..3usize).prop_map(|(x, y, z, i)| E::Pick(
                Box::new(x),
                Box::new(y),
                Box::new(z),
                i
            )),
        ]
    })
}

/// A random model: T = Σ ½(1 + eᵢ²) q̇ᵢ² + b·q̇₀ + c, f = (f₀, …), one `let w`.
#[derive(Clone, Debug)]
struct Model {
    m: usize,
    inertia: Vec<E>,
    b: E,
    c: E,
    w: E,
    f: Vec<E>,
    style: u64,
}

fn model() -> impl Strategy<Value = Model> {
    (1usize..=3).prop_flat_map(|m| {
        (
            prop::collection::vec(expr(m, true), m),
            expr(m, true),
            expr(m, true),
            expr(m, false),
            prop::collection::vec(expr(m, true), m),
            any::<u64>(),
        )
            .prop_map(move |(inertia, b, c, w, f, style)| Model {
                m,
                inertia,
                b,
                c,
                w,
                f,
                style,
            })
    })
}

impl Model {
    fn energy_text(&self) -> String {
        let mut terms: Vec<String> = (0..self.m)
            .map(|i| {
                let e = self.inertia[i].print(self.style ^ i as u64);
                format!("0.5 * (1.0 + ({e}).powi(2)) * der(q{i}) * der(q{i})")
            })
            .collect();
        terms.push(format!("({}) * der(q0)", self.b.print(self.style ^ 31)));
        terms.push(self.c.print(self.style ^ 33));
        terms.join(" + ")
    }

    fn forces_text(&self) -> String {
        let f: Vec<String> = self
            .f
            .iter()
            .enumerate()
            .map(|(i, e)| e.print(self.style ^ (40 + i as u64)))
            .collect();
        if self.m == 1 {
            f[0].clone()
        } else {
            format!("vec({})", f.join(", "))
        }
    }

    fn coords(&self) -> Vec<String> {
        (0..self.m).map(|i| format!("q{i}")).collect()
    }

    fn toml(&self) -> String {
        let coords: Vec<String> = self.coords().iter().map(|c| format!("\"{c}\"")).collect();
        format!(
            "name = \"Fuzz\"\ncoords = [{}]\n[params]\na = \"f64\"\n[let]\nw = \"{}\"\n\
             [dynamics]\nkinetic_energy = \"{}\"\nforces = \"{}\"\n",
            coords.join(", "),
            self.w.print(self.style ^ 35),
            self.energy_text(),
            self.forces_text()
        )
    }

    fn body(&self) -> String {
        format!(
            "pub struct Fuzz;\ncoords: [{}];\nparams: {{ a: f64 }}\nlet w = {};\n\
             kinetic_energy: {};\nforces: {};\n",
            self.coords().join(", "),
            self.w.print(self.style ^ 35),
            self.energy_text(),
            self.forces_text()
        )
    }

    fn energy(&self, p: &Point, qd: &[f64]) -> f64 {
        let mut t = 0.0;
        for (i, e) in self.inertia.iter().enumerate() {
            t += 0.5 * (1.0 + e.eval(p).powi(2)) * qd[i] * qd[i];
        }
        t + self.b.eval(p) * qd[0] + self.c.eval(p)
    }
}

/// The value of a lowered model's symbols at a point (padded coordinates and velocities 0).
fn env<'a>(m: &'a SymbolicModel, p: &'a Point, qd: &'a [f64]) -> impl Fn(&Symbol) -> f64 + 'a {
    move |s: &Symbol| {
        for (i, (&q, &v)) in m.q.iter().zip(&m.qdot).enumerate() {
            if m.graph.as_symbol(q) == Some(s) {
                return p.q.get(i).copied().unwrap_or(0.0);
            }
            if m.graph.as_symbol(v) == Some(s) {
                return qd.get(i).copied().unwrap_or(0.0);
            }
        }
        if s.name == "a" {
            p.a
        } else {
            0.0
        }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-11 * a.abs().max(b.abs()).max(1.0)
}

/// f and ½q̇ᵀJq̇ + q̇ᵀK + T0 of a lowered model through the program interpreter.
fn f_and_energy(m: &SymbolicModel, p: &Point, qd: &[f64]) -> (Vec<f64>, f64) {
    let n = m.j.rows();
    let mut outputs: Vec<_> = m.f.data()[..m.m].to_vec();
    outputs.extend_from_slice(m.j.data());
    outputs.extend_from_slice(m.k.data());
    outputs.push(m.t0);
    let prog = Program::build(&m.graph, &outputs);
    let v = prog.eval(&env(m, p, qd));
    let (f, rest) = v.split_at(m.m);
    let (j, rest) = rest.split_at(n * n);
    let qd_at = |i: usize| qd.get(i).copied().unwrap_or(0.0);
    let mut t = rest[n];
    for r in 0..n {
        t += qd_at(r) * rest[r];
        for c in 0..n {
            t += 0.5 * qd_at(r) * j[r * n + c] * qd_at(c);
        }
    }
    (f.to_vec(), t)
}

/// Checks that a random model is accepted by both front ends and means what was written.
fn check_model(model: &Model, generate: bool, rng: &mut ChaCha8Rng) -> Result<(), String> {
    let toml = model.toml();
    let a = lower_model_str(&toml, "fuzz.toml").map_err(|e| format!("{e}\n{toml}"))?;
    let body = model.body();
    let b = lower_tokens(TokenStream::from_str(&body).map_err(|e| e.to_string())?)
        .map_err(|e| format!("{e}\n{body}"))?;
    for _ in 0..4 {
        let q: Vec<f64> = (0..model.m).map(|_| rng.gen_range(-1.5..1.5)).collect();
        let qd: Vec<f64> = (0..model.m).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let mut p = Point {
            q,
            a: rng.gen_range(-1.0..1.0),
            w: 0.0,
        };
        p.w = model.w.eval(&p);
        let want_f: Vec<f64> = model.f.iter().map(|e| e.eval(&p)).collect();
        let want_t = model.energy(&p, &qd);
        for (what, lowered) in [("file", &a), ("macro", &b)] {
            let (f, t) = f_and_energy(lowered, &p, &qd);
            let ok = f.iter().zip(&want_f).all(|(x, y)| close(*x, *y));
            if !ok || !close(t, want_t) {
                return Err(format!(
                    "{what}: f = {f:?} (want {want_f:?}), T = {t} (want {want_t})\n{toml}"
                ));
            }
        }
    }
    if generate {
        let ga = generate_model_str(&toml, "fuzz.toml").map_err(|e| e.to_string())?;
        let gb =
            generate_tokens(TokenStream::from_str(&body).unwrap()).map_err(|e| e.to_string())?;
        if ga.code != gb.code {
            return Err(format!("the front ends generate different code\n{toml}"));
        }
    }
    Ok(())
}

/// What one input did (the checks of a rejection run inside the worker thread).
enum Outcome {
    Accepted,
    Rejected,
}

/// Runs `f` on its own thread with a 2 MiB stack: a panic or a time-out is an error.
fn guarded(
    what: &str,
    input: &str,
    f: impl FnOnce() -> Result<Outcome, String> + Send + 'static,
) -> Outcome {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
            let _ = tx.send(r);
        })
        .unwrap();
    let show = || input.chars().take(2000).collect::<String>();
    match rx.recv_timeout(TIME_LIMIT) {
        Ok(Ok(Ok(o))) => o,
        Ok(Ok(Err(e))) => panic!("{what}: {e}\ninput:\n{}", show()),
        Ok(Err(_)) => panic!("{what}: the front end panicked on:\n{}", show()),
        Err(_) => panic!("{what}: no answer within {TIME_LIMIT:?} for:\n{}", show()),
    }
}

/// Every error of a rejected file is located and one line.
fn file_errors_located(e: &ModelErrors) -> Result<(), String> {
    for (i, err) in e.errors.iter().enumerate() {
        if !matches!(err.loc, Loc::File(..)) || e.line_col(i).is_none() {
            return Err(format!("unlocated file error: {}", err.message));
        }
        if err.message.is_empty() || err.message.contains('\n') {
            return Err(format!("not a one-line message: {:?}", err.message));
        }
    }
    let text = e.to_string();
    let headers = text.lines().filter(|l| l.starts_with("in.toml:")).count();
    if headers != e.errors.len() {
        return Err(format!(
            "{} errors but {headers} `path:line:column` lines:\n{text}",
            e.errors.len()
        ));
    }
    Ok(())
}

/// Every error of a rejected macro body is at a token span and one line.
fn token_errors_located(e: &ModelErrors) -> Result<(), String> {
    for err in &e.errors {
        if !matches!(err.loc, Loc::Tokens(..)) {
            return Err(format!("unlocated macro error: {}", err.message));
        }
        if err.message.is_empty() || err.message.contains('\n') {
            return Err(format!("not a one-line message: {:?}", err.message));
        }
    }
    Ok(())
}

/// One hostile input as a model file: no panic, no hang, located errors.
fn fuzz_file(text: String) -> Outcome {
    let shown = text.clone();
    guarded("model file", &shown, move || {
        match lower_model_str(&text, "in.toml") {
            Ok(_) => Ok(Outcome::Accepted),
            Err(e) => file_errors_located(&e).map(|()| Outcome::Rejected),
        }
    })
}

/// One hostile input as a macro body (if it lexes at all).
fn fuzz_body(text: String) -> Outcome {
    let shown = text.clone();
    guarded("macro body", &shown, move || {
        let Ok(ts) = TokenStream::from_str(&text) else {
            return Ok(Outcome::Rejected); // rustc would not call the macro
        };
        match lower_tokens(ts) {
            Ok(_) => Ok(Outcome::Accepted),
            Err(e) => token_errors_located(&e).map(|()| Outcome::Rejected),
        }
    })
}

/// Pieces inserted by [`mutate`]: delimiters, operators, quotes, keys, huge and odd numbers.
const VOCABULARY: &[&str] = &[
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    "\"",
    "'",
    "'''",
    "+",
    "-",
    "*",
    "/",
    "^",
    "%",
    "=",
    "==",
    ";",
    ":",
    "::",
    ",",
    ".",
    ".sin()",
    ".t()",
    "[0]",
    "[(0, 1)]",
    "\n",
    "#",
    "//",
    "/*",
    "x",
    "q0",
    "der(",
    "powi(",
    "1e309",
    "99999999999",
    "0.0",
    "-0",
    "NaN",
    "inf",
    "1_000",
    "0x1f",
    "r#x",
    "let ",
    "[let]",
    "[dynamics]",
    "forces",
    "mass_matrix",
    "kinetic_energy",
    "name",
    "\\u{0}",
    "é",
    "\u{0}",
    "\t",
    "block([[",
    "]])",
    "inv(",
    "zeros(0)",
    "eye(65)",
    "n = 11",
    "coords",
];

/// `text` with 1 to 4 random mutations.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for _ in 0..rng.gen_range(1..=4) {
        let len = chars.len().max(1);
        let at = rng.gen_range(0..len).min(chars.len());
        match rng.gen_range(0..5) {
            0 => {
                let end = (at + rng.gen_range(1..8)).min(chars.len());
                chars.drain(at..end);
            }
            1 => {
                let end = (at + rng.gen_range(1..40)).min(chars.len());
                let copy: Vec<char> = chars[at..end].to_vec();
                let to = rng.gen_range(0..=chars.len());
                chars.splice(to..to, copy);
            }
            2 if chars.len() > 1 => {
                let b = rng.gen_range(0..chars.len());
                let a = at.min(chars.len() - 1);
                chars.swap(a, b);
            }
            _ => {
                let piece = VOCABULARY[rng.gen_range(0..VOCABULARY.len())];
                chars.splice(at..at, piece.chars());
            }
        }
    }
    chars.into_iter().collect()
}

fn random_bytes(rng: &mut ChaCha8Rng) -> String {
    let n = rng.gen_range(0..200);
    let bytes: Vec<u8> = (0..n)
        .map(|_| {
            if rng.gen_bool(0.7) {
                b" \n=[]{}()\"'#.,+-*/abcdefqxyz0123456789_:;"[rng.gen_range(0..41)]
            } else {
                rng.gen()
            }
        })
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

fn paper_models() -> Vec<(String, String)> {
    let dir = env!("CARGO_MANIFEST_DIR");
    ["spacecraft", "wheels"]
        .iter()
        .map(|n| {
            (
                std::fs::read_to_string(format!("{dir}/../models/models/{n}.toml")).unwrap(),
                std::fs::read_to_string(format!("{dir}/tests/model_fixtures/{n}.body")).unwrap(),
            )
        })
        .collect()
}

/// The mutation and raw-byte properties over `cases` inputs of each kind from `seed`.
fn hostile_inputs(cases: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let runner_model = model();
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let (mut accepted, mut rejected) = (0usize, 0usize);
    let mut count = |o: Outcome| match o {
        Outcome::Accepted => accepted += 1,
        Outcome::Rejected => rejected += 1,
    };
    for _ in 0..cases {
        count(fuzz_file(random_bytes(&mut rng)));
        count(fuzz_body(random_bytes(&mut rng)));
        let m = runner_model.new_tree(&mut runner).unwrap().current();
        count(fuzz_file(mutate(&m.toml(), &mut rng)));
        count(fuzz_body(mutate(&m.body(), &mut rng)));
    }
    for (toml, body) in paper_models() {
        for _ in 0..(cases / 40).max(2) {
            count(fuzz_file(mutate(&toml, &mut rng)));
            count(fuzz_body(mutate(&body, &mut rng)));
        }
    }
    eprintln!("seed {seed}: {accepted} accepted, {rejected} rejected (all errors located)");
    assert!(
        rejected > cases,
        "the mutations should mostly break the models"
    );
}

#[test]
fn hostile_inputs_never_crash_hang_or_go_unlocated() {
    hostile_inputs(400, 14);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, failure_persistence: None, ..ProptestConfig::default() })]

    /// Random valid models are accepted and mean what was written (both front ends).
    #[test]
    fn random_models_mean_what_they_say(m in model(), seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let shown = m.toml();
        let r = guarded("random model", &shown, move || {
            check_model(&m, false, &mut rng).map(|()| Outcome::Accepted)
        });
        prop_assert!(matches!(r, Outcome::Accepted));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, failure_persistence: None, ..ProptestConfig::default() })]

    /// The whole generator on random models: no panic, identical code from both front ends.
    #[test]
    fn random_models_generate_identically_from_both_front_ends(m in model(), seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let shown = m.toml();
        guarded("generation", &shown, move || check_model(&m, true, &mut rng).map(|()| Outcome::Accepted));
    }
}

/// The long run (see the module docs): `CAYLEY_FUZZ_CASES` inputs of each kind.
#[test]
#[ignore]
fn long_fuzz_run() {
    let cases = std::env::var("CAYLEY_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    let seed = std::env::var("CAYLEY_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs())
        });
    eprintln!("CAYLEY_FUZZ_SEED={seed}");
    hostile_inputs(cases, seed);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: (cases / 20) as u32,
        ..ProptestConfig::default()
    });
    runner
        .run(&(model(), any::<u64>()), |(m, s)| {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            check_model(&m, false, &mut rng).map_err(TestCaseError::fail)
        })
        .unwrap();
}
