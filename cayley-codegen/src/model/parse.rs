//! The expression parser of both front ends: token trees in, the whitelisted [`Expr`] out.
//!
//! It reads `proc_macro2` token trees (the macro body as the compiler gives it, or a model file's
//! string lexed by [`proc_macro2::TokenStream::from_str`]) and accepts exactly the formula
//! language: numbers, names, `+ - * /`, unary minus, calls of named functions, method calls,
//! indexing, arrays and parentheses. Precedence climbing is written as two loops (`+ -` over
//! `* /` over unary minus over postfix chains), so a flat sum, product, run of minus signs or
//! chain of method calls of any length is parsed in linear time with constant stack; only
//! delimited groups (parentheses, brackets) recurse, and their nesting is bounded by
//! [`MAX_NESTING`] before anything is parsed ([`nesting_error`]). The AST keeps those chains flat
//! ([`ExprKind::Chain`], [`ExprKind::Neg`], [`ExprKind::Postfix`]), so its depth, and the stack of
//! everything that walks or drops it, is bounded too.
//!
//! Anything outside the language is a [`Reject`] with the location of the offending token. The
//! front ends then re-parse small rejected items with `syn` to report the exact, construct-level
//! diagnostics (`macros are not allowed …` on the whole macro call); large ones, which `syn` would
//! take quadratic time or unbounded stack for, get the [`Reject`] message itself.

use proc_macro2::{Delimiter, Group, Literal, Spacing, Span, TokenStream, TokenTree};

use super::ast::{BinOp, Expr, ExprKind, Link, Name, SpanMap};
use super::error::{Loc, ModelError};

/// Deepest nesting of parentheses, brackets and braces accepted in a model (macro or file).
pub const MAX_NESTING: usize = 64;

/// Items with at most this many tokens (counting nested ones) that the parser rejects are
/// re-parsed by `syn` for its construct-level diagnostics; larger ones keep the parser's message.
pub const SYN_FALLBACK_TOKENS: usize = 512;

/// Why the parser stopped: the offending token's location and a one-line message.
#[derive(Clone, Debug)]
pub struct Reject {
    /// Where.
    pub loc: Loc,
    /// What.
    pub message: String,
}

impl Reject {
    /// As a model error.
    pub fn into_error(self) -> ModelError {
        ModelError::new(self.loc, self.message)
    }
}

/// Rust keywords: never names of the language (`true`/`false` are handled as literals).
const KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref",
    "return", "self", "Self", "static", "struct", "super", "trait", "type", "unsafe", "use",
    "where", "while", "abstract", "become", "box", "do", "final", "gen", "macro", "override",
    "priv", "try", "typeof", "unsized", "virtual", "yield", "_",
];

/// True for a Rust keyword (which the parser does not take as a name).
pub fn is_keyword(s: &str) -> bool {
    KEYWORDS.contains(&s)
}

/// The number of token trees in `tokens`, nested ones included (iterative).
pub fn token_count(tokens: &TokenStream) -> usize {
    let mut n = 0;
    let mut stack = vec![tokens.clone()];
    while let Some(ts) = stack.pop() {
        for tt in ts {
            n += 1;
            if let TokenTree::Group(g) = tt {
                stack.push(g.stream());
            }
        }
    }
    n
}

/// The first group nested deeper than [`MAX_NESTING`] in `tokens` (iterative), as an error at
/// that group.
pub fn nesting_error(tokens: &TokenStream, map: &SpanMap) -> Option<ModelError> {
    let mut stack: Vec<(TokenStream, usize)> = vec![(tokens.clone(), 0)];
    while let Some((ts, depth)) = stack.pop() {
        for tt in ts {
            if let TokenTree::Group(g) = tt {
                if depth + 1 > MAX_NESTING {
                    let s = g.span();
                    return Some(ModelError::new(
                        map(s, s),
                        format!(
                            "expression nested more than {MAX_NESTING} levels deep; use `let` bindings"
                        ),
                    ));
                }
                stack.push((g.stream(), depth + 1));
            }
        }
    }
    None
}

/// Parses one expression from the front of `tokens`; returns it and the index of the first
/// token after it (the caller decides what may follow).
pub fn parse_expr_prefix(tokens: &[TokenTree], map: &SpanMap) -> Result<(Expr, usize), Reject> {
    let mut p = Parser {
        toks: tokens,
        pos: 0,
        map,
        depth: 0,
    };
    let e = p.sum()?;
    Ok((e, p.pos))
}

/// Parses `tokens` as exactly one expression.
pub fn parse_expr_all(tokens: &[TokenTree], map: &SpanMap) -> Result<Expr, Reject> {
    let (e, end) = parse_expr_prefix(tokens, map)?;
    match tokens.get(end) {
        None => Ok(e),
        Some(t) => Err(unexpected(t, map)),
    }
}

/// The rejection of an unexpected token after a complete expression.
pub fn unexpected(t: &TokenTree, map: &SpanMap) -> Reject {
    let s = t.span();
    let loc = map(s, s);
    let message = match t {
        TokenTree::Punct(p) if p.as_char() == '^' => {
            "`^` is not a power (in Rust it is XOR and binds more loosely than `+`); \
             write `x.powi(k)` or `powi(x, k)`"
                .to_string()
        }
        TokenTree::Punct(p) if "%=<>!&|".contains(p.as_char()) => format!(
            "unsupported operator `{}`; model expressions use `+ - * /` only",
            p.as_char()
        ),
        TokenTree::Ident(i) if i == "as" => {
            "casts (`as`) are not supported in model expressions".to_string()
        }
        _ => {
            format!("unexpected `{t}` after a complete expression; expected an operator `+ - * /`")
        }
    };
    Reject { loc, message }
}

struct Parser<'t, 'm> {
    toks: &'t [TokenTree],
    pos: usize,
    map: &'m SpanMap<'m>,
    depth: usize,
}

impl Parser<'_, '_> {
    fn loc(&self, t: &TokenTree) -> Loc {
        let s = t.span();
        (self.map)(s, s)
    }

    fn reject<T>(&self, loc: Loc, message: impl Into<String>) -> Result<T, Reject> {
        Err(Reject {
            loc,
            message: message.into(),
        })
    }

    /// True when the cursor is at `::`.
    fn at_path_sep(&self) -> bool {
        matches!(
            (self.toks.get(self.pos), self.toks.get(self.pos + 1)),
            (Some(TokenTree::Punct(a)), Some(TokenTree::Punct(b)))
                if a.as_char() == ':' && a.spacing() == Spacing::Joint && b.as_char() == ':'
        )
    }

    fn end_loc(&self) -> Loc {
        match self.toks.last() {
            Some(t) => self.loc(t),
            None => {
                let s = Span::call_site();
                (self.map)(s, s)
            }
        }
    }

    /// The binary operator at the cursor if it is one of `ops` (not part of `+=`, `->`, …).
    fn binop(&self, ops: &[(char, BinOp)]) -> Result<Option<BinOp>, Reject> {
        let Some(TokenTree::Punct(p)) = self.toks.get(self.pos) else {
            return Ok(None);
        };
        let Some(&(_, op)) = ops.iter().find(|(c, _)| *c == p.as_char()) else {
            return Ok(None);
        };
        if p.spacing() == Spacing::Joint {
            if let Some(TokenTree::Punct(q)) = self.toks.get(self.pos + 1) {
                if q.as_char() == '=' || (p.as_char() == '-' && q.as_char() == '>') {
                    let loc = self.loc(&self.toks[self.pos]);
                    return self.reject(
                        loc,
                        format!(
                            "unsupported operator `{}{}`; model expressions use `+ - * /` only",
                            p.as_char(),
                            q.as_char()
                        ),
                    );
                }
            }
        }
        Ok(Some(op))
    }

    /// `prod (('+' | '-') prod)*`, one flat chain.
    fn sum(&mut self) -> Result<Expr, Reject> {
        let first = self.prod()?;
        let mut rest = Vec::new();
        while let Some(op) = self.binop(&[('+', BinOp::Add), ('-', BinOp::Sub)])? {
            self.pos += 1;
            rest.push((op, self.prod()?));
        }
        Ok(chain(first, rest))
    }

    /// `unary (('*' | '/') unary)*`, one flat chain.
    fn prod(&mut self) -> Result<Expr, Reject> {
        let first = self.unary()?;
        let mut rest = Vec::new();
        while let Some(op) = self.binop(&[('*', BinOp::Mul), ('/', BinOp::Div)])? {
            self.pos += 1;
            rest.push((op, self.unary()?));
        }
        Ok(chain(first, rest))
    }

    /// `'-'* postfix`, the run of minus signs counted.
    fn unary(&mut self) -> Result<Expr, Reject> {
        let start = self.pos;
        let mut count = 0usize;
        while let Some(TokenTree::Punct(p)) = self.toks.get(self.pos) {
            if p.as_char() != '-' {
                break;
            }
            count += 1;
            self.pos += 1;
        }
        let e = self.postfix()?;
        if count == 0 {
            return Ok(e);
        }
        let loc = self.loc(&self.toks[start]).to(e.loc);
        Ok(Expr {
            kind: ExprKind::Neg(count, Box::new(e)),
            loc,
        })
    }

    /// `primary ('.' name '(' args ')' | '[' index ']')*`, one flat chain.
    fn postfix(&mut self) -> Result<Expr, Reject> {
        let base = self.primary()?;
        let mut links = Vec::new();
        loop {
            match self.toks.get(self.pos) {
                Some(TokenTree::Punct(p)) if p.as_char() == '.' => {
                    let dot = self.loc(&self.toks[self.pos]);
                    let name = match self.toks.get(self.pos + 1) {
                        Some(TokenTree::Ident(i)) if !is_keyword(&i.to_string()) => i.clone(),
                        _ => {
                            return self.reject(
                                dot,
                                "field access is not supported; index vectors as `v[0]` and \
                                 matrices as `m[(0, 1)]`",
                            )
                        }
                    };
                    let Some(TokenTree::Group(g)) = self.toks.get(self.pos + 2) else {
                        let loc = self.loc(&self.toks[self.pos + 1]);
                        return self.reject(
                            loc,
                            "field access is not supported; call methods as `x.f()`",
                        );
                    };
                    if g.delimiter() != Delimiter::Parenthesis {
                        let loc = self.loc(&self.toks[self.pos + 2]);
                        return self.reject(loc, "expected `(` after the method name");
                    }
                    let s = name.span();
                    let name = Name {
                        text: name.to_string(),
                        loc: (self.map)(s, s),
                    };
                    let args = self.list(g)?;
                    let end = (self.map)(g.span(), g.span());
                    self.pos += 3;
                    links.push(Link::Method(name, args, end));
                }
                Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Bracket => {
                    let idx = self.index(g)?;
                    let end = (self.map)(g.span(), g.span());
                    self.pos += 1;
                    links.push(Link::Index(idx, end));
                }
                _ => break,
            }
        }
        if links.is_empty() {
            return Ok(base);
        }
        let loc = base.loc.to(links.last().map_or(base.loc, Link::end));
        Ok(Expr {
            kind: ExprKind::Postfix(Box::new(base), links),
            loc,
        })
    }

    fn primary(&mut self) -> Result<Expr, Reject> {
        let Some(t) = self.toks.get(self.pos) else {
            let loc = self.end_loc();
            return self.reject(loc, "expected an expression");
        };
        let loc = self.loc(t);
        match t {
            TokenTree::Literal(l) => {
                self.pos += 1;
                literal(l, loc)
            }
            TokenTree::Ident(i) => {
                let text = i.to_string();
                if text == "true" || text == "false" {
                    return self.reject(loc, "expected a number, found a boolean");
                }
                // `self` and friends are paths to `syn` (and then unknown names).
                if is_keyword(&text)
                    && !matches!(text.as_str(), "self" | "Self" | "super" | "crate")
                {
                    return self.reject(
                        loc,
                        format!("`{text}` is a keyword, not allowed in model expressions"),
                    );
                }
                self.pos += 1;
                match self.toks.get(self.pos) {
                    Some(TokenTree::Punct(p)) if p.as_char() == '!' || self.at_path_sep() => {
                        let what = if p.as_char() == '!' {
                            "macros are not allowed in model expressions"
                        } else {
                            "paths are not allowed in model expressions; use a plain name"
                        };
                        let loc = self.loc(&self.toks[self.pos]);
                        self.reject(loc, what)
                    }
                    Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Parenthesis => {
                        let args = self.list(g)?;
                        let end = (self.map)(g.span(), g.span());
                        self.pos += 1;
                        let name = Name { text, loc };
                        Ok(Expr {
                            kind: ExprKind::Call(name, args),
                            loc: loc.to(end),
                        })
                    }
                    Some(TokenTree::Group(g)) if g.delimiter() == Delimiter::Brace => {
                        let s = g.span();
                        self.reject(
                            (self.map)(s, s),
                            "struct literals are not allowed in model expressions",
                        )
                    }
                    _ => Ok(Expr {
                        kind: ExprKind::Name(text),
                        loc,
                    }),
                }
            }
            TokenTree::Group(g) => {
                self.pos += 1;
                match g.delimiter() {
                    Delimiter::Parenthesis => {
                        let inner = self.nested(g, |p| p.paren_inner(loc))?;
                        Ok(Expr { loc, ..inner })
                    }
                    Delimiter::Bracket => {
                        let elems = self.list(g)?;
                        Ok(Expr {
                            kind: ExprKind::Array(elems),
                            loc,
                        })
                    }
                    Delimiter::None => self.nested(g, |p| p.all()),
                    Delimiter::Brace => {
                        self.reject(loc, "blocks are not allowed in model expressions")
                    }
                }
            }
            TokenTree::Punct(p) => {
                let msg = match p.as_char() {
                    '|' => "closures are not allowed in model expressions".to_string(),
                    '&' => "references (`&`) are not supported in model expressions".to_string(),
                    '*' => "unsupported operator `*` (dereference)".to_string(),
                    '!' => "unsupported operator `!`".to_string(),
                    c => format!("expected an expression, found `{c}`"),
                };
                self.reject(loc, msg)
            }
        }
    }

    /// The content of `( … )`: one expression (a tuple is rejected).
    fn paren_inner(&mut self, loc: Loc) -> Result<Expr, Reject> {
        if self.toks.is_empty() {
            return self.reject(loc, "expected an expression inside `()`");
        }
        let e = self.sum()?;
        match self.toks.get(self.pos) {
            None => Ok(e),
            Some(TokenTree::Punct(p)) if p.as_char() == ',' => self.reject(
                loc,
                "tuples are not supported (a pair `(i, j)` is only allowed as a matrix index `m[(i, j)]`)",
            ),
            Some(t) => Err(unexpected(t, self.map)),
        }
    }

    /// The whole token list as one expression.
    fn all(&mut self) -> Result<Expr, Reject> {
        let e = self.sum()?;
        match self.toks.get(self.pos) {
            None => Ok(e),
            Some(t) => Err(unexpected(t, self.map)),
        }
    }

    /// Runs `f` on a parser over the content of `g` (one nesting level deeper).
    fn nested<T>(
        &self,
        g: &Group,
        f: impl FnOnce(&mut Parser) -> Result<T, Reject>,
    ) -> Result<T, Reject> {
        if self.depth >= MAX_NESTING {
            let s = g.span();
            return self.reject(
                (self.map)(s, s),
                format!(
                    "expression nested more than {MAX_NESTING} levels deep; use `let` bindings"
                ),
            );
        }
        let toks: Vec<TokenTree> = g.stream().into_iter().collect();
        let mut p = Parser {
            toks: &toks,
            pos: 0,
            map: self.map,
            depth: self.depth + 1,
        };
        f(&mut p)
    }

    /// A comma-separated list of expressions (trailing comma allowed): call arguments, arrays.
    fn list(&self, g: &Group) -> Result<Vec<Expr>, Reject> {
        let gloc = (self.map)(g.span(), g.span());
        self.nested(g, |p| {
            let mut out = Vec::new();
            while p.pos < p.toks.len() {
                out.push(p.sum()?);
                match p.toks.get(p.pos) {
                    None => break,
                    Some(TokenTree::Punct(c)) if c.as_char() == ',' => p.pos += 1,
                    Some(TokenTree::Punct(c)) if c.as_char() == ';' => {
                        let loc = p.loc(&p.toks[p.pos]);
                        return p.reject(loc, "repeat arrays `[x; n]` are not supported");
                    }
                    Some(t) => return Err(unexpected(t, p.map)),
                }
            }
            if out.is_empty() && !p.toks.is_empty() {
                return p.reject(gloc, "expected an expression");
            }
            Ok(out)
        })
    }

    /// The content of `[ … ]` after an expression: one index, or a pair `(i, j)`.
    fn index(&self, g: &Group) -> Result<Vec<Expr>, Reject> {
        let toks: Vec<TokenTree> = g.stream().into_iter().collect();
        if let [TokenTree::Group(inner)] = toks.as_slice() {
            if inner.delimiter() == Delimiter::Parenthesis {
                let has_comma = inner
                    .stream()
                    .into_iter()
                    .any(|t| matches!(&t, TokenTree::Punct(p) if p.as_char() == ','));
                let gloc = (self.map)(g.span(), g.span());
                return self.nested(g, |p| {
                    if has_comma {
                        p.list(inner)
                    } else {
                        p.nested(inner, |q| q.paren_inner(gloc)).map(|e| vec![e])
                    }
                });
            }
        }
        if toks.is_empty() {
            let s = g.span();
            return self.reject((self.map)(s, s), "expected an index");
        }
        self.nested(g, |p| p.all()).map(|e| vec![e])
    }
}

/// `first op₁ x₁ …` as one node (`first` itself without operators).
fn chain(first: Expr, rest: Vec<(BinOp, Expr)>) -> Expr {
    match rest.last() {
        None => first,
        Some((_, last)) => {
            let loc = first.loc.to(last.loc);
            Expr {
                kind: ExprKind::Chain(Box::new(first), rest),
                loc,
            }
        }
    }
}

/// A literal token: numbers only (through `syn`'s literal classification).
fn literal(l: &Literal, loc: Loc) -> Result<Expr, Reject> {
    let mut errors = Vec::new();
    match super::ast::convert_lit(&syn::Lit::new(l.clone()), loc, &mut errors) {
        Some(e) => Ok(e),
        None => {
            let e = errors
                .pop()
                .unwrap_or_else(|| ModelError::new(loc, "expected a number"));
            Err(Reject {
                loc: e.loc,
                message: e.message,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    //! Differential tests: on random small expressions (valid and not), this parser and the
    //! `syn` route ([`convert_expr`](super::super::ast::convert_expr)) accept exactly the same
    //! strings and build the same AST, locations included.

    use std::str::FromStr;

    use proc_macro2::{Span, TokenStream, TokenTree};
    use proptest::prelude::*;

    use super::super::ast::convert_expr;
    use super::super::error::Loc;
    use super::*;

    fn map(a: Span, b: Span) -> Loc {
        Loc::File(a.byte_range().start, b.byte_range().end)
    }

    /// `Some(Debug of the AST)` when the parser accepts `text`.
    fn ours(text: &str) -> Option<String> {
        let ts = TokenStream::from_str(text).ok()?;
        let toks: Vec<TokenTree> = ts.into_iter().collect();
        parse_expr_all(&toks, &map).ok().map(|e| format!("{e:?}"))
    }

    /// `Some(Debug of the AST)` when `syn` and `convert_expr` accept `text`.
    fn theirs(text: &str) -> Option<String> {
        let e = syn::parse_str::<syn::Expr>(text).ok()?;
        let mut errors = Vec::new();
        convert_expr(&e, &map, &mut errors).map(|e| format!("{e:?}"))
    }

    fn expr_text() -> impl Strategy<Value = String> {
        let atom = prop::sample::select(vec![
            "x",
            "y1",
            "2",
            "0.5",
            "1e-3",
            "2f64",
            "7u8",
            "pi",
            "t",
            "true",
            "'c'",
            "\"s\"",
            "1.0f32",
            "std::f64::consts::PI",
            "r#x",
            "self",
            "match",
            "()",
            "_",
            "1.",
            "0x10",
        ])
        .prop_map(str::to_string);
        atom.prop_recursive(4, 24, 3, |inner| {
            let bin = prop::sample::select(vec![
                " + ", " - ", " * ", " / ", "^", " % ", " == ", "+", "-", "*-", " - -", " += ",
                " && ", " as ", " ",
            ]);
            prop_oneof![
                (inner.clone(), bin, inner.clone()).prop_map(|(a, o, b)| format!("{a}{o}{b}")),
                (
                    prop::sample::select(vec!["-", "- -", "--", "!", "&", "*", "-(", "|z| "]),
                    inner.clone()
                )
                    .prop_map(|(u, a)| if u.ends_with('(') {
                        format!("{u}{a})")
                    } else {
                        format!("{u}{a}")
                    }),
                inner.clone().prop_map(|a| format!("({a})")),
                (
                    prop::sample::select(vec!["sin", "f", "vec3", "x!", "a::b", "if"]),
                    prop::collection::vec(inner.clone(), 0..3),
                    any::<bool>()
                )
                    .prop_map(|(f, a, tc)| format!(
                        "{f}({}{})",
                        a.join(", "),
                        if tc && !a.is_empty() { "," } else { "" }
                    )),
                (
                    inner.clone(),
                    prop::sample::select(vec![
                        ".sin()",
                        ".t()",
                        ".powi(2)",
                        "[0]",
                        "[(0, 1)]",
                        "[(1)]",
                        "[(0, 1,)]",
                        "[]",
                        ".0",
                        ".y",
                        ".f::<T>()",
                        "?",
                        ".await",
                        "[0, 1]"
                    ])
                )
                    .prop_map(|(a, p)| format!("{a}{p}")),
                prop::collection::vec(inner.clone(), 0..3)
                    .prop_map(|v| format!("[{}]", v.join(", "))),
                (inner.clone(), inner).prop_map(|(a, b)| format!("{{ {a} }} {b}")),
            ]
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]
        #[test]
        fn same_language_and_ast_as_syn(text in expr_text()) {
            prop_assert_eq!(ours(&text), theirs(&text), "{}", text);
        }
    }

    #[test]
    fn fixed_cases_agree_with_syn() {
        for text in [
            "a + b * c - d / e",
            "-x.sin().cos()[0] * - - y",
            "(a + b) + c",
            "f(a, b,)",
            "m[(1, 2)] + m[(1)] + v[0]",
            "block([[a, 0], [0, b]])",
            "x.powi(-2) / (1.0 + dot(q, q))",
            "1.0.sin()",
            "---x",
            "x - -1",
        ] {
            assert!(ours(text).is_some(), "{text}");
            assert_eq!(ours(text), theirs(text), "{text}");
        }
    }

    #[test]
    fn long_chains_are_flat_and_parse_on_a_small_stack() {
        let sum = vec!["x"; 20_000].join(" + ");
        let neg = format!("{}x", "- ".repeat(20_000));
        let meth = format!("x{}", ".sin()".repeat(20_000));
        std::thread::Builder::new()
            .stack_size(256 << 10)
            .spawn(move || {
                for text in [sum, neg, meth] {
                    let toks: Vec<TokenTree> =
                        TokenStream::from_str(&text).unwrap().into_iter().collect();
                    let e = parse_expr_all(&toks, &|a, b| Loc::Tokens(a, b)).unwrap();
                    assert!(matches!(
                        e.kind,
                        ExprKind::Chain(_, _) | ExprKind::Neg(20_000, _) | ExprKind::Postfix(_, _)
                    ));
                }
            })
            .unwrap()
            .join()
            .unwrap();
    }
}
