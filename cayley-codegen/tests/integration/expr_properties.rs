//! Property tests of the expression DAG: simplification at construction never changes a value,
//! s-expressions round-trip, derivatives equal central differences, derivative size stays linear.

use cayley_codegen::expr::{Func, Graph, Id, Symbol, SymbolKind};
use proptest::prelude::*;
use std::collections::HashMap;

/// An unsimplified expression tree, evaluated naively as the independent reference.
#[derive(Clone, Debug)]
enum Ast {
    Num(f64),
    Var(u32),
    Add(Box<Ast>, Box<Ast>),
    Sub(Box<Ast>, Box<Ast>),
    Mul(Box<Ast>, Box<Ast>),
    Div(Box<Ast>, Box<Ast>),
    Neg(Box<Ast>),
    Pow(Box<Ast>, i32),
    Sin(Box<Ast>),
    Cos(Box<Ast>),
    Exp(Box<Ast>),
    Atan2(Box<Ast>, Box<Ast>),
}

const VARS: u32 = 3;

fn ast() -> impl Strategy<Value = Ast> {
    let leaf = prop_oneof![
        (-4i32..=4).prop_map(|v| Ast::Num(f64::from(v) * 0.5)),
        (0..VARS).prop_map(Ast::Var),
    ];
    leaf.prop_recursive(5, 48, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Add(a.into(), b.into())),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Sub(a.into(), b.into())),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Mul(a.into(), b.into())),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Ast::Div(a.into(), b.into())),
            inner.clone().prop_map(|a| Ast::Neg(a.into())),
            (inner.clone(), -3i32..=3).prop_map(|(a, n)| Ast::Pow(a.into(), n)),
            inner.clone().prop_map(|a| Ast::Sin(a.into())),
            inner.clone().prop_map(|a| Ast::Cos(a.into())),
            inner
                .clone()
                .prop_map(|a| Ast::Exp(Box::new(Ast::Sin(a.into())))),
            (inner.clone(), inner).prop_map(|(a, b)| Ast::Atan2(a.into(), b.into())),
        ]
    })
}

/// Naive evaluation: (value, magnitude) where magnitude bounds the rounding-error scale. Signed
/// zeros are normalized to +0 after every operation (the DAG does not distinguish them).
fn eval(a: &Ast, x: &[f64]) -> (f64, f64) {
    let (v, m) = eval_raw(a, x);
    (v + 0.0, m)
}

fn eval_raw(a: &Ast, x: &[f64]) -> (f64, f64) {
    match a {
        Ast::Num(v) => (*v, v.abs()),
        Ast::Var(i) => (x[*i as usize], x[*i as usize].abs()),
        Ast::Add(p, q) => {
            let ((a, ma), (b, mb)) = (eval(p, x), eval(q, x));
            (a + b, ma + mb)
        }
        Ast::Sub(p, q) => {
            let ((a, ma), (b, mb)) = (eval(p, x), eval(q, x));
            (a - b, ma + mb)
        }
        Ast::Mul(p, q) => {
            let ((a, ma), (b, mb)) = (eval(p, x), eval(q, x));
            (a * b, ma * mb)
        }
        Ast::Div(p, q) => {
            let ((a, ma), (b, _)) = (eval(p, x), eval(q, x));
            (a / b, ma / b.abs())
        }
        Ast::Neg(p) => {
            let (a, m) = eval(p, x);
            (-a, m)
        }
        Ast::Pow(p, n) => {
            let (a, m) = eval(p, x);
            (a.powi(*n), m.powi(*n).max(a.abs().powi(*n)))
        }
        // Functions: the argument's rounding error propagates with the derivative bound 1 (sin,
        // cos), |exp| ≤ e for arguments in [−1, 1]; atan2 with 1/|(x, y)|.
        Ast::Sin(p) => {
            let (a, m) = eval(p, x);
            (a.sin(), 1.0 + m)
        }
        Ast::Cos(p) => {
            let (a, m) = eval(p, x);
            (a.cos(), 1.0 + m)
        }
        Ast::Exp(p) => {
            let (a, m) = eval(p, x);
            (a.exp(), a.exp() * (1.0 + m))
        }
        Ast::Atan2(p, q) => {
            let ((a, ma), (b, mb)) = (eval(p, x), eval(q, x));
            (a.atan2(b), 1.0 + (ma + mb) / a.hypot(b))
        }
    }
}

fn build(g: &mut Graph, a: &Ast) -> Id {
    match a {
        Ast::Num(v) => g.num(*v),
        Ast::Var(i) => g.sym(SymbolKind::Coord, "x", *i),
        Ast::Add(p, q) => {
            let (a, b) = (build(g, p), build(g, q));
            g.add(a, b)
        }
        Ast::Sub(p, q) => {
            let (a, b) = (build(g, p), build(g, q));
            g.sub(a, b)
        }
        Ast::Mul(p, q) => {
            let (a, b) = (build(g, p), build(g, q));
            g.mul(a, b)
        }
        Ast::Div(p, q) => {
            let (a, b) = (build(g, p), build(g, q));
            g.div(a, b)
        }
        Ast::Neg(p) => {
            let a = build(g, p);
            g.neg(a)
        }
        Ast::Pow(p, n) => {
            let a = build(g, p);
            g.powi(a, *n)
        }
        Ast::Sin(p) => {
            let a = build(g, p);
            g.sin(a)
        }
        Ast::Cos(p) => {
            let a = build(g, p);
            g.cos(a)
        }
        Ast::Exp(p) => {
            let a = build(g, p);
            g.exp(a)
        }
        Ast::Atan2(p, q) => {
            let (a, b) = (build(g, p), build(g, q));
            g.atan2(a, b)
        }
    }
}

fn env(x: &[f64]) -> impl Fn(&Symbol) -> f64 + '_ {
    move |s: &Symbol| x[s.index as usize]
}

fn point() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-2.0f64..2.0, VARS as usize)
}

/// Values agree up to rounding, scaled by the magnitude of the naive computation. Points where
/// the naive value is not finite, or the magnitude explodes (near a pole), are skipped.
fn close(a: f64, b: f64, mag: f64) -> bool {
    if !b.is_finite() || !mag.is_finite() || mag > 1e8 {
        return true;
    }
    (a - b).abs() <= 1e-11 * (1.0 + mag)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn simplification_never_changes_a_value(a in ast(), x in point()) {
        let mut g = Graph::new();
        let e = build(&mut g, &a);
        let (want, mag) = eval(&a, &x);
        let got = g.eval(e, &env(&x));
        prop_assert!(close(got, want, mag), "{} : got {got}, want {want}", g.display(e));
    }

    #[test]
    fn sexpr_round_trip_gives_the_same_id(a in ast()) {
        let mut g = Graph::new();
        let e = build(&mut g, &a);
        let text = g.display(e).to_string();
        let back = g.parse_sexpr(&text).unwrap();
        prop_assert_eq!(back, e, "{}", text);
    }

    #[test]
    fn sexpr_round_trip_into_a_fresh_graph_keeps_the_value(a in ast(), x in point()) {
        let mut g = Graph::new();
        let e = build(&mut g, &a);
        let mut h = Graph::new();
        let f = h.parse_sexpr(&g.display(e).to_string()).unwrap();
        // A fresh graph numbers nodes differently, so operands are summed in another order: equal
        // up to rounding (bit-for-bit equality holds only within one graph, tested above).
        let (u, v) = (g.eval(e, &env(&x)), h.eval(f, &env(&x)));
        let (_, mag) = eval(&a, &x);
        prop_assert!(close(v, u, mag) || (u.is_nan() && v.is_nan()), "{u} vs {v}");
    }

    #[test]
    fn derivative_equals_central_difference(a in ast(), x in point(), var in 0..VARS) {
        let mut g = Graph::new();
        let e = build(&mut g, &a);
        let xv = g.sym(SymbolKind::Coord, "x", var);
        let d = g.diff(e, xv);
        let h = 1e-5;
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[var as usize] += h;
        xm[var as usize] -= h;
        let (fp, mp) = eval(&a, &xp);
        let (fm, mm) = eval(&a, &xm);
        let (_, m0) = eval(&a, &x);
        let fd = (fp - fm) / (2.0 * h);
        let got = g.eval(d, &env(&x));
        // Skip points near poles or kinks (where finite differences are meaningless).
        let mag = mp.max(mm).max(m0);
        if fd.is_finite() && got.is_finite() && mag < 1e3 && (fp - fm).abs() < 1e2 {
            // Check against a second step size to detect curvature-dominated points.
            let h2 = 2e-5;
            let mut xp2 = x.clone();
            let mut xm2 = x.clone();
            xp2[var as usize] += h2;
            xm2[var as usize] -= h2;
            let fd2 = (eval(&a, &xp2).0 - eval(&a, &xm2).0) / (2.0 * h2);
            if (fd - fd2).abs() <= 1e-6 * (1.0 + fd.abs()) {
                prop_assert!((got - fd).abs() <= 1e-5 * (1.0 + fd.abs()), "{}: d={got} fd={fd}", g.display(e));
            }
        }
    }

    #[test]
    fn substitution_equals_evaluation_at_the_substituted_point(a in ast(), x in point()) {
        // e(x0 → x1 + 1) at x equals e at (x1 + 1, x1, x2).
        let mut g = Graph::new();
        let e = build(&mut g, &a);
        let x0 = g.sym(SymbolKind::Coord, "x", 0);
        let x1 = g.sym(SymbolKind::Coord, "x", 1);
        let one = g.one();
        let r = g.add(x1, one);
        let map = HashMap::from([(x0, r)]);
        let s = g.substitute(e, &map);
        let mut y = x.clone();
        y[0] = x[1] + 1.0;
        let (want, mag) = eval(&a, &y);
        let got = g.eval(s, &env(&x));
        prop_assert!(close(got, want, mag));
    }
}

#[test]
fn derivative_of_deep_shared_expression_grows_linearly() {
    // e_{k+1} = sin(e_k)·e_k + x: as a tree its derivative is exponential in k, on the DAG linear.
    let sizes: Vec<usize> = [10usize, 20, 40, 80]
        .iter()
        .map(|&depth| {
            let mut g = Graph::new();
            let x = g.sym(SymbolKind::Coord, "x", 0);
            let mut e = x;
            for _ in 0..depth {
                let s = g.sin(e);
                let p = g.mul(s, e);
                e = g.add(p, x);
            }
            let d = g.diff(e, x);
            let size = g.dag_size(&[d]);
            assert!(
                size <= 12 * depth,
                "depth {depth}: derivative has {size} nodes"
            );
            size
        })
        .collect();
    // Doubling the depth at most doubles the size (plus a constant).
    for w in sizes.windows(2) {
        assert!(w[1] <= 2 * w[0] + 10, "{sizes:?}");
    }
}

#[test]
fn diff_is_memoized_across_calls() {
    let mut g = Graph::new();
    let x = g.sym(SymbolKind::Coord, "x", 0);
    let s = g.sin(x);
    let e = g.mul(s, x);
    let d1 = g.diff(e, x);
    let len = g.len();
    let d2 = g.diff(e, x);
    assert_eq!(d1, d2);
    assert_eq!(g.len(), len, "second diff must not add nodes");
}

#[test]
fn all_functions_differentiate_correctly() {
    for f in Func::ALL {
        let mut g = Graph::new();
        let x = g.sym(SymbolKind::Coord, "x", 0);
        let e = g.unary(f, x);
        let d = g.diff(e, x);
        let x0 = 0.37;
        let h = 1e-6;
        let fd = (f.apply(x0 + h) - f.apply(x0 - h)) / (2.0 * h);
        let got = g.eval(d, &|_| x0);
        assert!((got - fd).abs() < 1e-8, "{f:?}: {got} vs {fd}");
    }
}
