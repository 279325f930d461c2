//! Property tests of the Pythagorean rewrites (`expr/trig.rs`): random sums of monomials times
//! powers of sin, cos, sinh, cosh of a few shared angles, with planted pairs `k·R·cos²a + k·R·sin²a`,
//! `k·R·cosh²a − k·R·sinh²a` and rotated squares `R·((u cos a − v sin a)² + (u sin a + v cos a)²)`,
//! built term by term on the DAG (where the rewrites happen) and evaluated by the interpreter,
//! against a naive `f64` evaluation of the same terms that never goes through the DAG.

use cayley_codegen::expr::{Graph, Id, Node, Symbol, SymbolKind};
use proptest::prelude::*;

const VARS: usize = 4;

/// The angles the terms share (so that pairs meet): `x0`, `x1`, `x0 + x1`, `x0 − x1`, `2·x2`, `−x0`.
const ANGLES: usize = 6;

fn angle_value(i: usize, x: &[f64]) -> f64 {
    match i {
        0 => x[0],
        1 => x[1],
        2 => x[0] + x[1],
        3 => x[0] - x[1],
        4 => 2.0 * x[2],
        _ => -x[0],
    }
}

fn angle(g: &mut Graph, i: usize, v: &[Id]) -> Id {
    match i {
        0 => v[0],
        1 => v[1],
        2 => g.add(v[0], v[1]),
        3 => g.sub(v[0], v[1]),
        4 => g.scale(2.0, v[2]),
        _ => g.neg(v[0]),
    }
}

/// sin, cos, sinh, cosh.
const FUNCS: usize = 4;

fn func_value(f: usize, a: f64) -> f64 {
    [a.sin(), a.cos(), a.sinh(), a.cosh()][f]
}

fn func(g: &mut Graph, f: usize, a: Id) -> Id {
    match f {
        0 => g.sin(a),
        1 => g.cos(a),
        2 => g.unary(cayley_codegen::expr::Func::Sinh, a),
        _ => g.unary(cayley_codegen::expr::Func::Cosh, a),
    }
}

/// A term `k · Π xᵢ^eᵢ · Π fⱼ(aⱼ)^pⱼ · piece`.
#[derive(Clone, Debug)]
struct Term {
    k: f64,
    mono: Vec<(usize, i32)>,
    trig: Vec<(usize, usize, i32)>,
    /// `Some((u, v, a, sign))`: the square `(x_u cos a + sign·x_v sin a)²`.
    square: Option<(usize, usize, usize, f64)>,
}

impl Term {
    fn value(&self, x: &[f64]) -> f64 {
        let mut v = self.k;
        for &(i, e) in &self.mono {
            v *= x[i].powi(e);
        }
        for &(f, a, p) in &self.trig {
            v *= func_value(f, angle_value(a, x)).powi(p);
        }
        if let Some((u, w, a, sign)) = self.square {
            let t = angle_value(a, x);
            v *= (x[u] * t.cos() + sign * x[w] * t.sin()).powi(2);
        }
        v
    }

    fn build(&self, g: &mut Graph, vars: &[Id]) -> Id {
        let mut factors: Vec<(Id, i32)> = self.mono.iter().map(|&(i, e)| (vars[i], e)).collect();
        for &(f, a, p) in &self.trig {
            let a = angle(g, a, vars);
            factors.push((func(g, f, a), p));
        }
        if let Some((u, w, a, sign)) = self.square {
            let a = angle(g, a, vars);
            let (c, s) = (g.cos(a), g.sin(a));
            let uc = g.mul(vars[u], c);
            let ws = g.mul(vars[w], s);
            let sum = g.linear_combination(0.0, &[(uc, 1.0), (ws, sign)]);
            factors.push((sum, 2));
        }
        let p = g.product_pow(&factors);
        g.scale(self.k, p)
    }
}

/// Coefficients that add exactly (halves and small integers), so that planted pairs keep equal
/// coefficients in any order of accumulation.
fn coefficient() -> impl Strategy<Value = f64> {
    prop_oneof![(-6i32..=6).prop_filter("non-zero", |&k| k != 0)].prop_map(|k| f64::from(k) * 0.5)
}

fn monomial() -> impl Strategy<Value = Vec<(usize, i32)>> {
    prop::collection::vec((0..VARS, 1i32..=2), 0..3)
}

/// A planted pair: `k·R·T·cos²a + k·R·T·sin²a` or `k·R·T·cosh²a − k·R·T·sinh²a` (T a further power
/// of a trigonometric function, possibly of the same angle), or a rotated square pair.
fn planted(extras: bool) -> impl Strategy<Value = Vec<Term>> {
    let extra = prop::collection::vec((0..FUNCS, 0..ANGLES, 1i32..=2), 0..1 + usize::from(extras));
    (
        coefficient(),
        monomial(),
        extra,
        0..ANGLES,
        0..3usize,
        (0..VARS, 0..VARS),
    )
        .prop_map(|(k, mono, extra, a, kind, (u, w))| {
            let pair = |f1: usize, f2: usize, k2: f64| {
                let term = |f: usize, k: f64| {
                    let mut trig = extra.clone();
                    trig.push((f, a, 2));
                    Term {
                        k,
                        mono: mono.clone(),
                        trig,
                        square: None,
                    }
                };
                vec![term(f1, k), term(f2, k2)]
            };
            match kind {
                0 => pair(1, 0, k),
                1 => pair(3, 2, -k),
                _ => {
                    let sq = |square| Term {
                        k,
                        mono: mono.clone(),
                        trig: Vec::new(),
                        square: Some(square),
                    };
                    vec![sq((u, w, a, -1.0)), sq((w, u, a, 1.0))]
                }
            }
        })
}

/// A noise term: any powers (1..=4) of the functions, so that unequal and accidental pairs occur.
fn noise() -> impl Strategy<Value = Term> {
    (
        coefficient(),
        monomial(),
        prop::collection::vec((0..FUNCS, 0..ANGLES, 1i32..=4), 1..3),
    )
        .prop_map(|(k, mono, trig)| Term {
            k,
            mono,
            trig,
            square: None,
        })
}

fn point() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.5f64..1.5, VARS)
}

/// The terms summed on the DAG one by one in the given order (each `add` a construction).
fn build_sum(g: &mut Graph, terms: &[Term], order: &[usize]) -> (Id, Vec<Id>) {
    let vars: Vec<Id> = (0..VARS)
        .map(|i| g.sym(SymbolKind::Coord, "x", i as u32))
        .collect();
    let mut s = g.zero();
    for &i in order {
        let t = terms[i % terms.len()].build(g, &vars);
        s = g.add(s, t);
    }
    (s, vars)
}

fn env(x: &[f64]) -> impl Fn(&Symbol) -> f64 + '_ {
    |s: &Symbol| x[s.index as usize]
}

/// The naive value and the magnitude scale Σ |termᵢ| of the terms in `order`.
fn reference(terms: &[Term], order: &[usize], x: &[f64]) -> (f64, f64) {
    order.iter().fold((0.0, 0.0), |(v, m), &i| {
        let t = terms[i % terms.len()].value(x);
        (v + t, m + t.abs())
    })
}

fn order(n: usize) -> impl Strategy<Value = Vec<usize>> {
    Just((0..n).collect::<Vec<_>>()).prop_shuffle()
}

/// Planted pairs and noise in a random order, with the permutation drawn for their count.
fn mixed() -> impl Strategy<Value = (Vec<Term>, Vec<usize>)> {
    (
        prop::collection::vec(planted(true), 1..4),
        prop::collection::vec(noise(), 0..5),
    )
        .prop_flat_map(|(p, n)| {
            let terms: Vec<Term> = p.into_iter().flatten().chain(n).collect();
            let len = terms.len();
            (Just(terms), order(len))
        })
}

/// Planted pairs without extra factors, in a random order. (With extra factors a pair can be
/// left behind legitimately: `k₂·R·sin²a` from a collapsed `k₂·R·sin²a·(cos²b + sin²b)` merges
/// with one half of a later `k₁·R·(cos²a + sin²a)`, leaving `k₁·R·cos²a + (k₁ + k₂)·R·sin²a`,
/// which no rewrite shortens.)
fn planted_only() -> impl Strategy<Value = (Vec<Term>, Vec<usize>)> {
    prop::collection::vec(planted(false), 1..5).prop_flat_map(|p| {
        let terms: Vec<Term> = p.into_iter().flatten().collect();
        let len = terms.len();
        (Just(terms), order(len))
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The rewritten sum has the value of the terms (1e-12 relative to Σ |termᵢ|) at random points.
    #[test]
    fn rewrites_keep_the_value((terms, order) in mixed(), x in point()) {
        let mut g = Graph::new();
        let (s, _) = build_sum(&mut g, &terms, &order);
        let (want, scale) = reference(&terms, &order, &x);
        let got = g.eval(s, &env(&x));
        prop_assert!(
            (got - want).abs() <= 1e-12 * scale.max(1e-300),
            "{} = {got}, terms give {want} (scale {scale})", g.display(s)
        );
    }

    /// Sums of planted pairs alone lose every pair, and with them every function: what is left
    /// is a polynomial in the variables.
    #[test]
    fn planted_pairs_vanish((terms, order) in planted_only(), x in point()) {
        let mut g = Graph::new();
        let (s, _) = build_sum(&mut g, &terms, &order);
        prop_assert!(g.pythagorean_pairs(&[s]).is_empty(), "pair left in {}", g.display(s));
        let funcs = g
            .reachable(&[s])
            .into_iter()
            .filter(|&id| matches!(g.node(id), Node::Unary(..)))
            .count();
        prop_assert_eq!(funcs, 0, "{}", g.display(s));
        let (want, scale) = reference(&terms, &order, &x);
        let got = g.eval(s, &env(&x));
        prop_assert!((got - want).abs() <= 1e-12 * scale.max(1e-300));
    }
}
