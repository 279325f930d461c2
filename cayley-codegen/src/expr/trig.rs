//! Pythagorean identities applied to sums at construction: cos²a + sin²a = 1, cosh²a − sinh²a = 1.
//!
//! Pendulum and rigid-body models written from Cartesian positions (x = l sin θ, y = −l cos θ)
//! produce, after the squares of their velocities are formed and after differentiation, sums with
//! terms `k₁·U·cos²a` and `k₂·U·sin²a` sharing the rest factor `U` (any monomial, `U = 1`
//! included): `½ m (l² θ̇² cos²θ + l² θ̇² sin²θ)`, or `2·(l² cos²θ + l² sin²θ)` in the mass matrix.
//! [`Graph::linear_combination`] hands every collected sum to [`Graph::pythagorean_step`] until it
//! finds nothing more to do, then to [`Graph::expand_trig_sums`], so every sum of the DAG benefits:
//! the model's T, J, K, T0 and f as lowered, and every derivative the generator takes of them.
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
//! already in the sum (or with its constant, for `U = 1`: `cos² − sin² = 2cos² − 1`). Otherwise
//! the sum keeps its two terms: trading `sin²` for `cos²` then costs as much as it saves. Higher
//! powers are covered (`cos⁴a·U` is `cos²a·(cos²a·U)`), and each rewrite lowers the total degree
//! of the trigonometric squares of the sum, so repeated application ends (it is also capped at
//! [`MAX_ROUNDS`]). Exact algebra: values change only by the rounding of the constant
//! coefficients.
//!
//! The partner `U·s²` is looked up in the hash-consing table without creating nodes, so a sum
//! without a pair costs one scan of its factors and a few hash look-ups.
//!
//! # Expansion
//!
//! The squares of velocities are squares of sums when a position is a sum
//! (`ẋ = l cθ θ̇ − l sθ sφ φ̇` for the spherical pendulum, `ẋ₂ = l₁ c₁ θ̇₁ + l₂ c₂ θ̇₂` for a double
//! pendulum), and so are the products the derivatives of T make (`ẋ·l c₁`). A sum with terms whose
//! factors include a sum of sines and cosines (to the power 1 or 2, at most [`EXPAND_TERM_LIMIT`]
//! monomials per term and [`EXPAND_SUM_LIMIT`] per sum) is tried distributed one level, the
//! monomials collected and rewritten as above; the expansion is kept when it has no more terms
//! than the sum had (the cross terms cancelled and the squares combined), otherwise the sum stays
//! as built. When distributing every such term gives more terms, each is left out in turn and
//! stays out when that gives no more (`i₁ω₁² + i₁ω₂² + i₃ω₃²` of a symmetric top: ω₁² and ω₂²
//! combine, ω₃² = (φ̇ cos θ + ψ̇)² stays a square). Sums without a sine, cosine, sinh or cosh among their factors' terms (the paper's
//! models) never try. Measured on pendulum models (`tests/trig_models.rs`): keeping the expansion
//! only when it lowers an estimate of the flops (one level of factor sums counted) made the 5-link
//! chain worse (its velocity sums are shared between T and its derivatives), distributing only
//! squares lost most of the double pendulum's gain; "no more terms" was best on every model.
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
pub(super) const MAX_ROUNDS: usize = 256;

/// The largest power of a sum that [`Graph::expand_trig_sums`] distributes.
const EXPAND_POWER_LIMIT: i32 = 2;

/// The most monomials one term may expand into.
const EXPAND_TERM_LIMIT: usize = 64;

/// The most monomials an expanded sum may have.
const EXPAND_SUM_LIMIT: usize = 512;

/// The most distributable terms of one sum that [`Graph::expand_trig_sums`] tries to leave out
/// one by one.
const LEAVE_OUT_LIMIT: usize = 8;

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

/// The factors `(base, exponent)` of a product.
type Factors = Vec<(Id, i32)>;

/// A monomial of an expansion: its factors and its coefficient.
type Monomial = (Factors, f64);

/// One Pythagorean rewrite found in a collected sum.
struct Rewrite {
    /// Positions in the term list of `U·c²` and of `U·s²`.
    c_term: usize,
    s_term: usize,
    /// The rest factor `U` (its canonical factors; empty for `U = 1`).
    rest: Factors,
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
            if !k1.0.is_finite() {
                continue;
            }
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
                if !k2.is_finite() {
                    continue;
                }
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

    /// True for a sin/cos/sinh/cosh node and for a product with one as a factor.
    fn has_trig_factor(&self, id: Id) -> bool {
        let trig = |b: Id| {
            matches!(
                self.node(b),
                Node::Unary(Func::Sin | Func::Cos | Func::Sinh | Func::Cosh, _)
            )
        };
        match self.node(id) {
            Node::Mul { factors } => factors.iter().any(|&(b, _)| trig(b)),
            _ => trig(id),
        }
    }

    /// True when `b` is a sum some of whose terms carry a sin/cos/sinh/cosh factor.
    fn is_trig_sum(&self, b: Id) -> bool {
        matches!(self.node(b), Node::Add { constant, terms } if terms.len() <= EXPAND_TERM_LIMIT
            && constant.0.is_finite()
            && terms.iter().all(|&(_, k)| k.0.is_finite())
            && terms.iter().any(|&(u, _)| self.has_trig_factor(u)))
    }

    /// True when `(b, e)` is a factor [`Graph::expand_term`] distributes.
    fn is_expandable_factor(&self, (b, e): (Id, i32)) -> bool {
        (1..=EXPAND_POWER_LIMIT).contains(&e) && self.is_trig_sum(b)
    }

    /// True when the term `k·t` has a factor [`Graph::expand_term`] distributes (and a finite
    /// coefficient: distributing an infinite one could turn `inf·0` into NaN).
    fn is_expandable_term(&self, t: Id, k: f64) -> bool {
        k.is_finite()
            && matches!(self.node(t), Node::Mul { factors }
                if factors.iter().any(|&f| self.is_expandable_factor(f)))
    }

    /// The factors of `t` (`[(t, 1)]` for a node that is not a product).
    fn factors_of(&self, t: Id) -> Vec<(Id, i32)> {
        match self.node(t) {
            Node::Mul { factors } => factors.clone(),
            _ => vec![(t, 1)],
        }
    }

    /// The monomials `(factors, coefficient)` of `k·t` with its trigonometric sum factors
    /// (positive powers up to [`EXPAND_POWER_LIMIT`]) distributed, or `None` when `t` has none or
    /// the expansion would exceed [`EXPAND_TERM_LIMIT`] monomials.
    fn expand_term(&self, t: Id, k: f64) -> Option<Vec<Monomial>> {
        if !self.is_expandable_term(t, k) {
            return None;
        }
        let Node::Mul { factors } = self.node(t) else {
            return None;
        };
        let (sums, rest): (Factors, Factors) =
            factors.iter().partition(|&&f| self.is_expandable_factor(f));
        let mut out = vec![(rest, k)];
        for &(b, e) in &sums {
            let Node::Add { constant, terms } = self.node(b) else {
                continue;
            };
            for _ in 0..e {
                let n = out.len() * (terms.len() + usize::from(constant.0 != 0.0));
                if n > EXPAND_TERM_LIMIT {
                    return None;
                }
                let mut next = Vec::with_capacity(n);
                for (fs, kk) in &out {
                    if constant.0 != 0.0 {
                        next.push((fs.clone(), kk * constant.0));
                    }
                    for &(u, ku) in terms {
                        let mut f = fs.clone();
                        f.extend(self.factors_of(u));
                        next.push((f, kk * ku.0));
                    }
                }
                out = next;
            }
        }
        Some(out)
    }

    /// The collected sum `constant + Σ kᵢ·tᵢ` with the sums of sines and cosines among the factors
    /// of its terms distributed (one level), when after the Pythagorean rewrites and the
    /// cancellations this enables it has no more terms than before (`(l cθ θ̇)² + (l sθ θ̇)²`,
    /// `(a cθ − b sθ)² + (a sθ + b cθ)²`); `None` when nothing is expandable or the expansion
    /// does not pay. When distributing every such term gives more terms, each is left out in turn
    /// (at most [`LEAVE_OUT_LIMIT`] of them) and stays out when that does not give more terms:
    /// `i₁ω₁² + i₁ω₂² + i₃ω₃²` of a symmetric top distributes ω₁² and ω₂² only.
    pub(super) fn expand_trig_sums(
        &mut self,
        constant: f64,
        terms: &[(Id, Real)],
    ) -> Option<(f64, Vec<(Id, Real)>)> {
        let mut chosen: Vec<bool> = terms
            .iter()
            .map(|&(t, k)| self.is_expandable_term(t, k.0))
            .collect();
        let candidates: Vec<usize> = (0..terms.len()).filter(|&i| chosen[i]).collect();
        if candidates.is_empty() {
            return None;
        }
        let count = |(c, t): &(f64, Vec<(Id, Real)>)| t.len() + usize::from(*c != 0.0);
        let limit = terms.len() + usize::from(constant != 0.0);
        let mut best = self.expand_chosen(constant, terms, &chosen)?;
        if count(&best) > limit && candidates.len() > 1 && candidates.len() <= LEAVE_OUT_LIMIT {
            for &i in &candidates {
                chosen[i] = false;
                match self.expand_chosen(constant, terms, &chosen) {
                    Some(r) if count(&r) <= count(&best) => best = r,
                    _ => chosen[i] = true,
                }
            }
        }
        (count(&best) <= limit).then_some(best)
    }

    /// The sum with the terms marked in `chosen` distributed ([`Graph::expand_term`]), collected
    /// and rewritten; `None` when no term was distributed.
    fn expand_chosen(
        &mut self,
        constant: f64,
        terms: &[(Id, Real)],
        chosen: &[bool],
    ) -> Option<(f64, Vec<(Id, Real)>)> {
        let mut monomials: Vec<Monomial> = Vec::new();
        let mut expanded = false;
        for (&(t, k), &expand) in terms.iter().zip(chosen) {
            match self.expand_term(t, k.0).filter(|_| expand) {
                Some(m) if monomials.len() + m.len() <= EXPAND_SUM_LIMIT => {
                    monomials.extend(m);
                    expanded = true;
                }
                _ => monomials.push((vec![(t, 1)], k.0)),
            }
        }
        if !expanded {
            return None;
        }
        let flat: Vec<(Id, f64)> = monomials
            .iter()
            .map(|(fs, k)| (self.product_pow(fs), *k))
            .collect();
        let (mut c, mut new) = self.collect_terms(constant, &flat);
        for _ in 0..MAX_ROUNDS {
            let Some((c2, t2)) = self.pythagorean_step(c, &new) else {
                break;
            };
            (c, new) = self.collect_terms(c2, &t2);
        }
        Some((c, new))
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
        // cos a cos b + sin a sin b is not turned into cos(a − b) (see the module docs)
        stays("(+ (* (cos coord:q:0) (cos coord:q:1)) (* (sin coord:q:0) (sin coord:q:1)))");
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
    fn expansion_of_the_spherical_pendulum_energy() {
        // (l cθ cφ θ̇ − l sθ sφ φ̇)² + (l cθ sφ θ̇ + l sθ cφ φ̇)² + l² sθ² θ̇² = l² θ̇² + l² sθ² φ̇²
        let (ct, st) = ("(cos coord:q:0)", "(sin coord:q:0)");
        let (cp, sp) = ("(cos coord:q:1)", "(sin coord:q:1)");
        let (l, td, pd) = ("param:l:0", "vel:qd:0", "vel:qd:1");
        rw(
            &format!(
                "(+ (^ (- (* {l} {ct} {cp} {td}) (* {l} {st} {sp} {pd})) 2) \
                 (^ (+ (* {l} {ct} {sp} {td}) (* {l} {st} {cp} {pd})) 2) \
                 (* (^ {l} 2) (^ {st} 2) (^ {td} 2)))"
            ),
            &format!("(+ (* (^ {l} 2) (^ {td} 2)) (* (^ {l} 2) (^ {st} 2) (^ {pd} 2)))"),
        );
    }

    #[test]
    fn expansion_of_a_rotated_vector() {
        // |R(a)·(u, v)|² = u² + v²
        let (u, v) = ("coord:q:1", "coord:q:2");
        rw(
            &format!("(+ (^ (- (* {u} {C}) (* {v} {S})) 2) (^ (+ (* {u} {S}) (* {v} {C})) 2))"),
            &format!("(+ (^ {u} 2) (^ {v} 2))"),
        );
        // and its derivative-like products: (u c − v s)·c + (u s + v c)·s = u
        rw(
            &format!("(+ (* (- (* {u} {C}) (* {v} {S})) {C}) (* (+ (* {u} {S}) (* {v} {C})) {S}))"),
            u,
        );
    }

    #[test]
    fn expansion_of_a_symmetric_top() {
        // i1 ω1² + i1 ω2² + i3 ω3² with ω1 = φ̇ sθ sψ + θ̇ cψ, ω2 = φ̇ sθ cψ − θ̇ sψ,
        // ω3 = φ̇ cθ + ψ̇: ω1² + ω2² = φ̇² sθ² + θ̇², ω3² stays
        let (st, ct) = ("(sin coord:q:1)", "(cos coord:q:1)");
        let (sp, cp) = ("(sin coord:q:2)", "(cos coord:q:2)");
        let (phd, thd, psd) = ("vel:qd:0", "vel:qd:1", "vel:qd:2");
        let (i1, i3) = ("param:i1:0", "param:i3:0");
        let w3 = format!("(+ (* {phd} {ct}) {psd})");
        rw(
            &format!(
                "(+ (* {i1} (^ (+ (* {phd} {st} {sp}) (* {thd} {cp})) 2)) \
                 (* {i1} (^ (- (* {phd} {st} {cp}) (* {thd} {sp})) 2)) (* {i3} (^ {w3} 2)))"
            ),
            &format!(
                "(+ (* {i1} (^ {phd} 2) (^ {st} 2)) (* {i1} (^ {thd} 2)) (* {i3} (^ {w3} 2)))"
            ),
        );
    }

    #[test]
    fn expansion_that_does_not_pay_is_not_kept() {
        // x + (c + s)² would become 1 + x + 2cs: more terms
        stays(&format!("(+ coord:q:1 (^ (+ {C} {S}) 2))"));
        // sums without sines and cosines are never expanded
        stays("(+ (^ (+ coord:q:1 coord:q:2) 2) (* -1 (^ coord:q:1 2)))");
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
