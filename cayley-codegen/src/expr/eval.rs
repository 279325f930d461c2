//! The interpreter: evaluates expressions at numbers (used by tests and by constant tables).
//!
//! Evaluation visits the nodes reachable from the roots once each, in ascending order. Sums and
//! products are evaluated left to right in their canonical operand order; the
//! [`program`](crate::program) interpreter and the emitted code follow their own (documented) order,
//! so results agree to rounding, not bit for bit.

use super::{Graph, Id, Node, Symbol};

impl Graph {
    /// `count` deterministic pseudo-random assignments of the symbols reachable from `roots`,
    /// each value in [0.2, 0.8) (xorshift64 from `seed`): the points at which the generator checks
    /// numerical identities of a model (symmetry of J, T against J, K and T0).
    pub(crate) fn sample_points(
        &self,
        roots: &[Id],
        count: usize,
        seed: u64,
    ) -> Vec<std::collections::HashMap<Symbol, f64>> {
        let symbols = self.symbols(roots);
        let mut state = seed;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            0.2 + 0.6 * ((state >> 11) as f64 / (1u64 << 53) as f64)
        };
        (0..count)
            .map(|_| symbols.iter().map(|s| (s.clone(), rnd())).collect())
            .collect()
    }

    /// The value of `e` when every symbol `s` has the value `env(s)`.
    pub fn eval(&self, e: Id, env: &dyn Fn(&Symbol) -> f64) -> f64 {
        self.eval_many(&[e], env)[0]
    }

    /// The values of several roots, sharing the work on common subexpressions.
    pub fn eval_many(&self, roots: &[Id], env: &dyn Fn(&Symbol) -> f64) -> Vec<f64> {
        let order = self.reachable(roots);
        let mut val: std::collections::HashMap<Id, f64> =
            std::collections::HashMap::with_capacity(order.len());
        for id in order {
            let v = self.eval_node(self.node(id), &|c| val[&c], env);
            val.insert(id, v);
        }
        roots.iter().map(|r| val[r]).collect()
    }

    /// The value of one node given its children's values.
    pub fn eval_node(
        &self,
        node: &Node,
        child: &dyn Fn(Id) -> f64,
        env: &dyn Fn(&Symbol) -> f64,
    ) -> f64 {
        match node {
            Node::Const(v) => v.0,
            Node::Sym(s) => env(s),
            Node::Add { constant, terms } => terms
                .iter()
                .fold(constant.0, |acc, &(t, k)| acc + k.0 * child(t)),
            Node::Mul { factors } => factors
                .iter()
                .fold(1.0, |acc, &(b, e)| acc * child(b).powi(e)),
            Node::Unary(f, a) => f.apply(child(*a)),
            Node::Atan2(y, x) => child(*y).atan2(child(*x)),
        }
    }
}
