//! Pythagorean identities applied to sums at construction: cos²a + sin²a = 1, cosh²a − sinh²a = 1.
//!
//! Pendulum and rigid-body models written from Cartesian positions (x = l sin θ, y = −l cos θ)
//! produce, after the squares of their velocities are formed and after differentiation, sums with
//! terms `k₁·U·cos²a` and `k₂·U·sin²a` sharing the rest factor `U` (any monomial, `U = 1`
//! included): `½ m (l² θ̇² cos²θ + l² θ̇² sin²θ)`, or `2·(l² cos²θ + l² sin²θ)` in the mass matrix.
//! [`Graph::linear_combination`] hands every collected sum to [`Graph::pythagorean_step`] until it
//! finds nothing more to do, so every sum of the DAG benefits: the model's T, J, K, T0 and f as
//! lowered, and every derivative the generator takes of them.
//!
//! # The rule
//!
//! With `s² = α + β·c²` (circular: `sin² = 1 − cos²`, α = 1, β = −1; hyperbolic:
//! `sinh² = cosh² − 1`, α = −1, β = 1),
//!
//! `k₁·U·c² + k₂·U·s²  →  α·k₂·U + (k₁ + β·k₂)·U·c²`,
//!
//! applied only when it removes a term of the sum: when `k₁ + β·k₂ = 0` exactly (`k₁ = k₂` for
//! cos/sin, `k₁ = −k₂` for cosh/sinh: both terms become `k·U`), or when `U` merges with a term
//! already in the sum (or with its constant, for `U = 1`). Otherwise the sum keeps its two terms:
//! trading `sin²` for `cos²` then costs as much as it saves. Higher powers are covered
//! (`cos⁴a·U` is `cos²a·(cos²a·U)`), and each rewrite lowers the total degree of the trigonometric
//! squares of the sum, so repeated application ends (it is also capped at [`MAX_ROUNDS`]).
//! Exact algebra: values change only by the rounding of the constant coefficients.
//!
//! The partner `U·s²` is looked up in the hash-consing table without creating nodes, so a sum
//! without a pair costs one scan of its factors and a few hash look-ups.
//!
//! # What was measured and left out
//!
//! `cos a·cos b + sin a·sin b → cos(a − b)` (the coupling of a double pendulum) saves one
//! multiplication per occurrence in flops but adds a trigonometric call, which costs ten to forty
//! times a multiplication, and its derivatives add more (`sin(a − b)`); the sines and cosines of
//! every angle are needed anyway. It is not applied.

use super::{Func, Graph, Id, Node, Real};

/// The most rewrites applied to one sum (each one lowers the trigonometric degree of the sum, so
/// this is only a guard).
pub const MAX_ROUNDS: usize = 256;

/// The partner of a squared function in a Pythagorean identity `s² = α + β·c²`: `(s, α, β)`.
fn partner(f: Func) -> Option<(Func, f64, f64)> {
    match f {
        Func::Cos => Some((Func::Sin, 1.0, -1.0)),
        Func::Cosh => Some((Func::Sinh, -1.0, 1.0)),
        _ => None,
    }
}

/// `factors` with the exponent of `base` raised by `de` (factors sorted by base, zero exponents
/// dropped).
fn with_exponent(factors: &[(Id, i32)], base: Id, de: i32) -> Vec<(Id, i32)> {
    let mut out = factors.to_vec();
    match out.binary_search_by_key(&base, |f| f.0) {
        Ok(i) => {
            out[i].1 += de;
            if out[i].1 == 0 {
                out.remove(i);
            }
        }
        Err(i) => out.insert(i, (base, de)),
    }
    out
}

/// One Pythagorean rewrite found in a collected sum.
struct Rewrite {
    /// Positions in the term list of `U·c²` and of `U·s²`.
    c_term: usize,
    s_term: usize,
    /// The rest factor `U` (its canonical factors; empty for `U = 1`).
    rest: Vec<(Id, i32)>,
    /// The coefficients of `U` and of `U·c²` after the rewrite.
    k_rest: f64,
    k_c: f64,
}

impl Graph {
    /// The node of the canonical product `Π bᵢ^eᵢ` (bases sorted, exponents non-zero), if it
    /// exists; `None` for the empty product (the constant 1).
    fn find_product(&self, factors: &[(Id, i32)]) -> Option<Id> {
        match factors {
            [] => None,
            [(b, 1)] => Some(*b),
            _ => self
                .memo
                .get(&Node::Mul {
                    factors: factors.to_vec(),
                })
                .copied(),
        }
    }

    /// The first rewrite that pays in the sum `Σ kᵢ·tᵢ` (`terms` sorted by `Id`, as collected by
    /// [`Graph::linear_combination`]).
    fn find_rewrite(&self, terms: &[(Id, Real)]) -> Option<Rewrite> {
        let position = |id: Id| terms.binary_search_by_key(&id, |t| t.0).ok();
        for (i, &(t, k1)) in terms.iter().enumerate() {
            let Node::Mul { factors } = self.node(t) else {
                continue;
            };
            for &(c, e) in factors {
                if e < 2 {
                    continue;
                }
                let Node::Unary(f, a) = *self.node(c) else {
                    continue;
                };
                let Some((pf, alpha, beta)) = partner(f) else {
                    continue;
                };
                let Some(&s) = self.memo.get(&Node::Unary(pf, a)) else {
                    continue;
                };
                let rest = with_exponent(factors, c, -2);
                let s_factors = with_exponent(&rest, s, 2);
                let Some(j) = self.find_product(&s_factors).and_then(position) else {
                    continue;
                };
                let k2 = terms[j].1 .0;
                let k_c = k1.0 + beta * k2;
                let merges =
                    rest.is_empty() || self.find_product(&rest).and_then(position).is_some();
                if k_c == 0.0 || merges {
                    return Some(Rewrite {
                        c_term: i,
                        s_term: j,
                        rest,
                        k_rest: alpha * k2,
                        k_c,
                    });
                }
            }
        }
        None
    }

    /// One Pythagorean rewrite of the collected sum `constant + Σ kᵢ·tᵢ` (`terms` sorted by `Id`,
    /// unique, non-zero coefficients), when one pays (see the [module docs](self)): the new constant
    /// and the new, not yet collected, terms. `None` when the sum has nothing to rewrite.
    pub(super) fn pythagorean_step(
        &mut self,
        constant: f64,
        terms: &[(Id, Real)],
    ) -> Option<(f64, Vec<(Id, f64)>)> {
        if terms.len() < 2 {
            return None;
        }
        let r = self.find_rewrite(terms)?;
        let mut c = constant;
        let mut out: Vec<(Id, f64)> = terms
            .iter()
            .enumerate()
            .filter(|&(i, _)| i != r.c_term && i != r.s_term)
            .map(|(_, &(t, k))| (t, k.0))
            .collect();
        if r.rest.is_empty() {
            c += r.k_rest;
        } else {
            let u = self.product_pow(&r.rest);
            out.push((u, r.k_rest));
        }
        if r.k_c != 0.0 {
            out.push((terms[r.c_term].0, r.k_c));
        }
        Some((c, out))
    }

    /// The sums reachable from `roots` that still hold a Pythagorean pair `k₁·U·c²`, `k₂·U·s²`
    /// (cos/sin or cosh/sinh of the same argument, any coefficients): what a test asserts is gone.
    pub fn pythagorean_pairs(&self, roots: &[Id]) -> Vec<Id> {
        self.reachable(roots)
            .into_iter()
            .filter(|&id| match self.node(id) {
                Node::Add { terms, .. } => self.has_pair(terms),
                _ => false,
            })
            .collect()
    }

    /// True when the sum's terms hold a pair `U·c²`, `U·s²` (any coefficients).
    fn has_pair(&self, terms: &[(Id, Real)]) -> bool {
        terms.iter().any(|&(t, _)| {
            let Node::Mul { factors } = self.node(t) else {
                return false;
            };
            factors.iter().any(|&(c, e)| {
                let Node::Unary(f, a) = *self.node(c) else {
                    return false;
                };
                let Some(&s) = partner(f).and_then(|(pf, ..)| self.memo.get(&Node::Unary(pf, a)))
                else {
                    return false;
                };
                e >= 2
                    && self
                        .find_product(&with_exponent(&with_exponent(factors, c, -2), s, 2))
                        .is_some_and(|p| terms.binary_search_by_key(&p, |t| t.0).is_ok())
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::{Graph, Node};

    /// `input` rewritten by construction is `expected` (the same node, hence the same text).
    #[track_caller]
    fn rw(input: &str, expected: &str) {
        let mut g = Graph::new();
        let a = g.parse_sexpr(input).unwrap();
        let b = g.parse_sexpr(expected).unwrap();
        assert_eq!(
            g.display(a).to_string(),
            g.display(b).to_string(),
            "{input}"
        );
        assert_eq!(a, b);
    }

    /// `input` (a sum of two terms) is left a sum of two terms.
    #[track_caller]
    fn stays(input: &str) {
        let mut g = Graph::new();
        let a = g.parse_sexpr(input).unwrap();
        assert!(
            matches!(g.node(a), Node::Add { constant, terms } if constant.0 == 0.0 && terms.len() == 2),
            "{input} became {}",
            g.display(a)
        );
    }

    const C: &str = "(cos coord:q:0)";
    const S: &str = "(sin coord:q:0)";

    #[test]
    fn cos2_plus_sin2() {
        rw(&format!("(+ (^ {C} 2) (^ {S} 2))"), "1");
    }

    #[test]
    fn with_rest_factor_and_coefficient() {
        rw(
            &format!("(* 2 (+ (* param:l:0 (^ {C} 2)) (* param:l:0 (^ {S} 2))))"),
            "(* 2 param:l:0)",
        );
        rw(
            &format!("(+ (* 3 (^ vel:qd:0 2) (^ {C} 2)) (* 3 (^ vel:qd:0 2) (^ {S} 2)) coord:q:1)"),
            "(+ (* 3 (^ vel:qd:0 2)) coord:q:1)",
        );
    }

    #[test]
    fn the_pendulum_energy() {
        rw(
            "(* 0.5 param:m:0 (+ (* (^ vel:qd:0 2) (^ param:l:0 2) (^ (cos coord:q:0) 2)) \
             (* (^ vel:qd:0 2) (^ param:l:0 2) (^ (sin coord:q:0) 2))))",
            "(* 0.5 param:m:0 (^ vel:qd:0 2) (^ param:l:0 2))",
        );
    }

    #[test]
    fn unequal_coefficients_merge_with_the_constant() {
        // 3c² + 2s² + 1 = 3 + c²
        rw(
            &format!("(+ 1 (* 3 (^ {C} 2)) (* 2 (^ {S} 2)))"),
            &format!("(+ 3 (^ {C} 2))"),
        );
    }

    #[test]
    fn unequal_coefficients_merge_with_the_rest() {
        // x·c² + 2x·s² + x = 3x − x·c²
        rw(
            &format!("(+ (* coord:q:1 (^ {C} 2)) (* 2 coord:q:1 (^ {S} 2)) coord:q:1)"),
            &format!("(+ (* 3 coord:q:1) (* -1 coord:q:1 (^ {C} 2)))"),
        );
    }

    #[test]
    fn unequal_coefficients_alone_stay() {
        stays(&format!(
            "(+ (* coord:q:1 (^ {C} 2)) (* 2 coord:q:1 (^ {S} 2)))"
        ));
    }

    #[test]
    fn nested_angles_of_the_spherical_pendulum() {
        // c²θ c²φ + c²θ s²φ + s²θ = 1
        rw(
            "(+ (* (^ (cos coord:q:0) 2) (^ (cos coord:q:1) 2)) \
             (* (^ (cos coord:q:0) 2) (^ (sin coord:q:1) 2)) (^ (sin coord:q:0) 2))",
            "1",
        );
    }

    #[test]
    fn higher_powers() {
        // c⁴ + c²s² = c², 2x·c²s³ + 2x·s⁵ = 2x·s³
        rw(
            &format!("(+ (^ {C} 4) (* (^ {C} 2) (^ {S} 2)))"),
            &format!("(^ {C} 2)"),
        );
        rw(
            &format!("(+ (* 2 coord:q:1 (^ {C} 2) (^ {S} 3)) (* 2 coord:q:1 (^ {S} 5)))"),
            &format!("(* 2 coord:q:1 (^ {S} 3))"),
        );
    }

    #[test]
    fn compound_argument() {
        let a = "(+ coord:q:0 (* -1 coord:q:1))";
        rw(&format!("(+ (^ (cos {a}) 2) (^ (sin {a}) 2))"), "1");
    }

    #[test]
    fn different_arguments_stay() {
        stays("(+ (^ (cos coord:q:0) 2) (^ (sin coord:q:1) 2))");
        stays("(+ (^ (cos coord:q:0) 2) (^ (sin (* 2 coord:q:0)) 2))");
    }

    #[test]
    fn different_rests_stay() {
        stays(&format!(
            "(+ (* param:a:0 (^ {C} 2)) (* param:b:0 (^ {S} 2)))"
        ));
        stays(&format!("(+ (* param:a:0 (^ {C} 2)) (^ {S} 2))"));
        stays(&format!("(+ (^ {C} 2) (^ {S} 3))"));
    }

    #[test]
    fn hyperbolic() {
        let (ch, sh) = ("(cosh coord:q:0)", "(sinh coord:q:0)");
        rw(&format!("(+ (^ {ch} 2) (* -1 (^ {sh} 2)))"), "1");
        rw(
            &format!("(+ (* 2 param:m:0 (^ {ch} 2)) (* -2 param:m:0 (^ {sh} 2)))"),
            "(* 2 param:m:0)",
        );
        // with U = 1 the term U merges with the constant: cosh² + sinh² = 2 cosh² − 1,
        // cos² − sin² = 2 cos² − 1
        rw(
            &format!("(+ (^ {ch} 2) (^ {sh} 2))"),
            &format!("(+ -1 (* 2 (^ {ch} 2)))"),
        );
        rw(
            &format!("(+ (^ {C} 2) (* -1 (^ {S} 2)))"),
            &format!("(+ -1 (* 2 (^ {C} 2)))"),
        );
    }

    #[test]
    fn negative_angle_folds_first() {
        // sin(−x)² = sin(x)², cos(−x)² = cos(x)²
        rw(
            "(+ (^ (cos (- coord:q:0)) 2) (^ (sin (- coord:q:0)) 2))",
            "1",
        );
    }

    #[test]
    fn pairs_are_reported() {
        let mut g = Graph::new();
        let e = g
            .parse_sexpr(&format!(
                "(+ (* coord:q:1 (^ {C} 2)) (* 2 coord:q:1 (^ {S} 2)))"
            ))
            .unwrap();
        assert_eq!(g.pythagorean_pairs(&[e]), vec![e]);
        let f = g.parse_sexpr(&format!("(+ (^ {C} 2) coord:q:1)")).unwrap();
        assert!(g.pythagorean_pairs(&[f]).is_empty());
    }
}
