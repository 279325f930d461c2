//! The straight-line program after CSE/DCE evaluates to the same values as the DAG, and its op
//! counts are those of the lowered instructions.

use cayley_codegen::expr::{Graph, Id, SymbolKind};
use cayley_codegen::program::Program;
use proptest::prelude::*;

/// A random DAG: each new node combines two earlier nodes (so sharing is heavy).
fn random_dag(ops: &[(u8, usize, usize, i8)]) -> (Graph, Vec<Id>) {
    let mut g = Graph::new();
    let mut nodes: Vec<Id> = (0..3).map(|i| g.sym(SymbolKind::Coord, "x", i)).collect();
    nodes.push(g.num(0.5));
    for &(op, a, b, k) in ops {
        let (a, b) = (nodes[a % nodes.len()], nodes[b % nodes.len()]);
        let n = match op % 8 {
            0 => g.add(a, b),
            1 => g.sub(a, b),
            2 => g.mul(a, b),
            3 => {
                // a / (1 + b²): shared denominators without poles.
                let one = g.one();
                let b2 = g.powi(b, 2);
                let d = g.add(one, b2);
                g.div(a, d)
            }
            4 => g.powi(a, i32::from(k % 4)),
            5 => g.sin(a),
            6 => g.scale(f64::from(k) * 0.25, a),
            _ => g.cos(b),
        };
        nodes.push(n);
    }
    let outs = nodes[nodes.len().saturating_sub(5)..].to_vec();
    (g, outs)
}

/// For every node, a bound on the magnitude of the intermediate values its evaluation goes through
/// (sums of absolute values of terms), which scales the rounding error.
fn magnitudes(g: &Graph, x: &[f64]) -> Vec<f64> {
    use cayley_codegen::expr::Node;
    let env = |s: &cayley_codegen::expr::Symbol| x[s.index as usize];
    let mut val = Vec::with_capacity(g.len());
    let mut mag: Vec<f64> = Vec::with_capacity(g.len());
    for node in g.nodes() {
        let v = g.eval_node(node, &|c| val[c.index()], &env);
        let m = match node {
            Node::Const(_) | Node::Sym(_) => v.abs(),
            Node::Add { constant, terms } => terms.iter().fold(constant.0.abs(), |acc, &(t, k)| {
                acc + k.0.abs() * mag[t.index()]
            }),
            Node::Mul { factors } => factors.iter().fold(1.0, |acc, &(b, e)| {
                if e > 0 {
                    acc * mag[b.index()].powi(e)
                } else {
                    // Relative error of a denominator is amplified by mag/|value|.
                    let vb: f64 = val[b.index()];
                    acc * vb.abs().powi(e) * (mag[b.index()] / vb.abs()).powi(-e)
                }
            }),
            Node::Unary(_, a) => 1.0 + mag[a.index()],
            Node::Atan2(y, xx) => 1.0 + mag[y.index()] + mag[xx.index()],
        };
        val.push(v);
        mag.push(m.max(v.abs()));
    }
    mag
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn program_equals_dag(ops in proptest::collection::vec((0u8..8, 0usize..64, 0usize..64, -8i8..8), 1..40),
                          x in proptest::collection::vec(-1.5f64..1.5, 3)) {
        let (g, outs) = random_dag(&ops);
        let p = Program::build(&g, &outs);
        let env = |s: &cayley_codegen::expr::Symbol| x[s.index as usize];
        let want = g.eval_many(&outs, &env);
        let got = p.eval(&env);
        let mags = magnitudes(&g, &x);
        for ((a, b), o) in got.iter().zip(&want).zip(&outs) {
            let m = mags[o.index()];
            if b.is_finite() && m.is_finite() && m < 1e12 {
                // The program shares reciprocals and power chains, so it rounds differently from
                // the DAG interpreter: the error scale is the magnitude of the computation.
                prop_assert!((a - b).abs() <= 1e-13 * (1.0 + m), "{a} vs {b} (magnitude {m})");
            }
        }
        // DCE: never more instructions than DAG nodes plus power chains / reciprocals.
        prop_assert!(p.instrs().len() <= 3 * g.dag_size(&outs));
    }
}

#[test]
fn op_counts_of_a_known_program() {
    // y0 = (a + b)·c, y1 = (a + b)²/c, y2 = sin(a + b)
    let mut g = Graph::new();
    let a = g.sym(SymbolKind::Coord, "x", 0);
    let b = g.sym(SymbolKind::Coord, "x", 1);
    let c = g.sym(SymbolKind::Coord, "x", 2);
    let s = g.add(a, b);
    let y0 = g.mul(s, c);
    let s2 = g.powi(s, 2);
    let y1 = g.div(s2, c);
    let y2 = g.sin(s);
    let p = Program::build(&g, &[y0, y1, y2]);
    let k = p.op_counts();
    // one add (shared a + b), muls: s·c, s·s, then s²/c is one div, one sin.
    assert_eq!((k.add, k.mul, k.div, k.trig), (1, 2, 1, 1), "{k}");
    assert_eq!(k.flops(), 5);
    let v = p.eval(&|s| [1.0, 2.0, 4.0][s.index as usize]);
    assert_eq!(v, vec![12.0, 9.0 / 4.0, 3f64.sin()]);
}

#[test]
fn outputs_may_be_inputs_or_constants() {
    let mut g = Graph::new();
    let a = g.sym(SymbolKind::Coord, "x", 0);
    let z = g.num(-2.5);
    let p = Program::build(&g, &[a, z]);
    assert!(p.instrs().is_empty());
    assert_eq!(p.eval(&|_| 7.0), vec![7.0, -2.5]);
}
