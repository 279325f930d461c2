//! The model language means what the same text means in Rust: expressions are lowered by both
//! front ends and evaluated by the interpreter, and compared with Rust's own evaluation of the very
//! same source text (`stringify!` of an expression that is also compiled), and with random
//! expression trees evaluated directly.

use std::str::FromStr;

use cayley_codegen::expr::{Symbol, SymbolKind};
use cayley_codegen::model::{lower_model_str, lower_tokens, SymbolicModel};
use proc_macro2::TokenStream;
use proptest::prelude::*;

// The free functions of the model language, so that the same text compiles as Rust.
fn sin(x: f64) -> f64 {
    x.sin()
}
fn cos(x: f64) -> f64 {
    x.cos()
}
fn exp(x: f64) -> f64 {
    x.exp()
}
fn ln(x: f64) -> f64 {
    x.ln()
}
fn sqrt(x: f64) -> f64 {
    x.sqrt()
}
fn atan2(y: f64, x: f64) -> f64 {
    y.atan2(x)
}
fn powi(x: f64, k: i32) -> f64 {
    x.powi(k)
}
fn tanh(x: f64) -> f64 {
    x.tanh()
}
#[allow(non_upper_case_globals)]
const pi: f64 = std::f64::consts::PI;

/// Lower `forces: expr` through both front ends; check they agree; return the macro's model.
fn lower_scalar(expr: &str) -> SymbolicModel {
    let body =
        format!("pub struct S; coords: [x, y]; mass_matrix: eye(2); forces: vec({expr}, 0.0);");
    let a = lower_tokens(TokenStream::from_str(&body).unwrap())
        .unwrap_or_else(|e| panic!("{expr}: {e}"));
    let toml = format!(
        "name = \"S\"\ncoords = [\"x\", \"y\"]\n[dynamics]\nmass_matrix = 'eye(2)'\nforces = 'vec({expr}, 0.0)'\n"
    );
    let b = lower_model_str(&toml, "s.toml").unwrap_or_else(|e| panic!("{expr}: {e}"));
    assert_eq!(
        a.graph.display(a.f.at(0)).to_string(),
        b.graph.display(b.f.at(0)).to_string(),
        "front ends differ on {expr}"
    );
    a
}

fn eval(m: &SymbolicModel, x: f64, y: f64) -> f64 {
    let env = |s: &Symbol| match (s.kind, s.index) {
        (SymbolKind::Coord, 0) => x,
        (SymbolKind::Coord, 1) => y,
        _ => panic!("unexpected symbol {s}"),
    };
    m.graph.eval(m.f.at(0), &env)
}

macro_rules! same_as_rust {
    ($x:ident, $y:ident => $($e:expr),* $(,)?) => {{
        let mut cases: Vec<(&str, Box<dyn Fn(f64, f64) -> f64>)> = Vec::new();
        $(cases.push((stringify!($e), Box::new(|$x: f64, $y: f64| { let _ = ($x, $y); $e })));)*
        cases
    }};
}

#[test]
fn precedence_and_functions_are_rusts() {
    let cases = same_as_rust![x, y =>
        -x.powi(2),
        -x * y - -y,
        x - y - 1.0,
        x / y / 2.0,
        x - y * 3.0 / 4.0 + 1.5,
        2.0 * x.sin().cos() + y.exp().ln(),
        -(x + y).powi(3) + (x * y).powi(-2),
        sin(x) * cos(y) - tanh(x * y),
        sqrt(1.0 + x * x) / exp(-y),
        atan2(y, x) + y.atan2(-x),
        powi(x - y, 4) + x.powi(0),
        pi * x + 1e-3 * y + 2.5e2,
        ln(2.0 + y.powi(2)) - -(-x),
    ];
    for (text, f) in cases {
        let m = lower_scalar(text);
        for (x, y) in [(0.7, -1.3), (-2.1, 0.4), (1.9, 2.2)] {
            let (got, want) = (eval(&m, x, y), f(x, y));
            assert!(
                (got - want).abs() <= 1e-14 * want.abs().max(1.0),
                "{text} at ({x}, {y}): {got} vs {want}"
            );
        }
    }
}

/// Random scalar expression trees: rendered as text, lowered, evaluated; the reference evaluates
/// the tree directly.
#[derive(Clone, Debug)]
enum Tree {
    X,
    Y,
    Num(f64),
    Neg(Box<Tree>),
    Add(Box<Tree>, Box<Tree>),
    Sub(Box<Tree>, Box<Tree>),
    Mul(Box<Tree>, Box<Tree>),
    /// a / (2 + b²): never divides by zero.
    Div(Box<Tree>, Box<Tree>),
    Sin(Box<Tree>),
    Cos(Box<Tree>),
    Powi(Box<Tree>, i32),
}

impl Tree {
    fn text(&self) -> String {
        match self {
            Tree::X => "x".into(),
            Tree::Y => "y".into(),
            Tree::Num(v) => format!("{v:?}"),
            Tree::Neg(a) => format!("-({})", a.text()),
            Tree::Add(a, b) => format!("({}) + ({})", a.text(), b.text()),
            Tree::Sub(a, b) => format!("({}) - ({})", a.text(), b.text()),
            Tree::Mul(a, b) => format!("({}) * ({})", a.text(), b.text()),
            Tree::Div(a, b) => format!("({}) / (2.0 + ({}).powi(2))", a.text(), b.text()),
            Tree::Sin(a) => format!("sin({})", a.text()),
            Tree::Cos(a) => format!("({}).cos()", a.text()),
            Tree::Powi(a, k) => format!("powi({}, {k})", a.text()),
        }
    }
    fn eval(&self, x: f64, y: f64) -> f64 {
        match self {
            Tree::X => x,
            Tree::Y => y,
            Tree::Num(v) => *v,
            Tree::Neg(a) => -a.eval(x, y),
            Tree::Add(a, b) => a.eval(x, y) + b.eval(x, y),
            Tree::Sub(a, b) => a.eval(x, y) - b.eval(x, y),
            Tree::Mul(a, b) => a.eval(x, y) * b.eval(x, y),
            Tree::Div(a, b) => a.eval(x, y) / (2.0 + b.eval(x, y).powi(2)),
            Tree::Sin(a) => a.eval(x, y).sin(),
            Tree::Cos(a) => a.eval(x, y).cos(),
            Tree::Powi(a, k) => a.eval(x, y).powi(*k),
        }
    }
    /// A bound on the magnitude of the intermediate values (for the rounding tolerance).
    fn mag(&self, x: f64, y: f64) -> f64 {
        match self {
            Tree::X => x.abs(),
            Tree::Y => y.abs(),
            Tree::Num(v) => v.abs(),
            Tree::Neg(a) => a.mag(x, y),
            Tree::Add(a, b) | Tree::Sub(a, b) => a.mag(x, y) + b.mag(x, y),
            Tree::Mul(a, b) => a.mag(x, y) * b.mag(x, y),
            Tree::Div(a, b) => a.mag(x, y) * (1.0 + b.mag(x, y).powi(2)) / 2.0,
            Tree::Sin(a) | Tree::Cos(a) => 1.0 + a.mag(x, y),
            Tree::Powi(a, k) => {
                (1.0 + a.mag(x, y)).powi(k.abs()) * (1.0 + 1.0 / a.eval(x, y).abs().powi(k.abs()))
            }
        }
    }
}

fn tree() -> impl Strategy<Value = Tree> {
    let leaf = prop_oneof![
        Just(Tree::X),
        Just(Tree::Y),
        (-3.0f64..3.0).prop_map(Tree::Num)
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| Tree::Neg(Box::new(a))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Add(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Sub(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Mul(Box::new(a), Box::new(b))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Tree::Div(Box::new(a), Box::new(b))),
            inner.clone().prop_map(|a| Tree::Sin(Box::new(a))),
            inner.clone().prop_map(|a| Tree::Cos(Box::new(a))),
            (inner, 1i32..4).prop_map(|(a, k)| Tree::Powi(Box::new(a), k)),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn random_expressions_lower_to_their_value(t in tree(), x in -1.5f64..1.5, y in -1.5f64..1.5) {
        let m = lower_scalar(&t.text());
        let (got, want) = (eval(&m, x, y), t.eval(x, y));
        let tol = 1e-13 * t.mag(x, y).max(1.0);
        prop_assert!((got - want).abs() <= tol, "{}: {} vs {} (tol {})", t.text(), got, want, tol);
    }
}
