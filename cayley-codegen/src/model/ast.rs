//! The model AST shared by both front ends, and the conversion of `syn` expressions into it.
//!
//! Both the macro body and the strings of a model file are parsed by `syn` as Rust expressions;
//! [`convert_expr`] then keeps only the small formula language (numbers, names, `+ - * /`,
//! unary minus, calls of named functions, method calls, indexing, arrays, parentheses) and
//! reports everything else (macros, paths, blocks, closures, casts, `^`, comparisons, …) as an
//! error at its location. Nothing of the `syn` tree survives: the AST holds only strings and
//! numbers, so no user token can ever reach generated code.

use proc_macro2::{Span, TokenStream};
use quote::ToTokens;
use syn::spanned::Spanned;

use super::error::{Loc, ModelError};
use super::symbolic::{Shape, Visibility};

/// A name with its location.
#[derive(Clone, Debug)]
pub struct Name {
    /// The identifier text.
    pub text: String,
    /// Where it was written.
    pub loc: Loc,
}

/// A binary operator of the language.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*` (scalar scaling or matrix product)
    Mul,
    /// `/` (by a scalar)
    Div,
}

/// An expression of the model language.
#[derive(Clone, Debug)]
pub struct Expr {
    /// What it is.
    pub kind: ExprKind,
    /// Where it was written.
    pub loc: Loc,
}

/// The kinds of [`Expr`].
///
/// Runs of one construct are flat, so that the depth of an expression (and the stack of every
/// pass over it) grows with its nesting of parentheses and calls only, never with its length:
/// `a + b - c` is one [`ExprKind::Chain`], `- - x` one [`ExprKind::Neg`], `x.f().g()[0]` one
/// [`ExprKind::Postfix`].
#[derive(Clone, Debug)]
pub enum ExprKind {
    /// A number; `int` holds the digits when it was written as an integer literal.
    Lit {
        /// Its value.
        value: f64,
        /// The decimal digits of an integer literal (for `powi` exponents and indices).
        int: Option<String>,
    },
    /// A name (coordinate, parameter, input, `let` binding, `t`, `pi`).
    Name(String),
    /// `count ≥ 1` unary minus signs before an operand.
    Neg(usize, Box<Expr>),
    /// A left-associative chain `first op₁ x₁ op₂ x₂ …` of one precedence level (all `+ -` or
    /// all `* /`), never empty.
    Chain(Box<Expr>, Vec<(BinOp, Expr)>),
    /// A call of a named function.
    Call(Name, Vec<Expr>),
    /// A postfix chain `base.f(args)[i]…` (method calls and indexing, left to right), never empty.
    Postfix(Box<Expr>, Vec<Link>),
    /// An array `[a, b, …]` (only meaningful as an argument of `block`).
    Array(Vec<Expr>),
}

/// One step of an [`ExprKind::Postfix`] chain, with the location of its last token (the
/// expression up to it spans from the chain's base to there).
#[derive(Clone, Debug)]
pub enum Link {
    /// A method call `.name(args)`: `x.f(args)` means `f(x, args)`.
    Method(Name, Vec<Expr>, Loc),
    /// Indexing `[i]` (one index) or `[(i, j)]` (two).
    Index(Vec<Expr>, Loc),
}

impl Link {
    /// The location of the link's last token.
    pub fn end(&self) -> Loc {
        match self {
            Link::Method(_, _, l) | Link::Index(_, l) => *l,
        }
    }
}

/// A declared parameter or input.
#[derive(Clone, Debug)]
pub struct DeclSrc {
    /// The name.
    pub name: Name,
    /// The shape (None when the shape was invalid; the error is already reported).
    pub shape: Option<Shape>,
    /// Declared `SymK`: a symmetric matrix of which only the upper triangle is read.
    pub symmetric: bool,
}

/// A whole model as written, before validation (front-end independent).
#[derive(Clone, Debug)]
pub struct ModelSource {
    /// Doc lines.
    pub docs: Vec<String>,
    /// Visibility of the generated type.
    pub vis: Visibility,
    /// The type name (None if missing; reported by validation).
    pub name: Option<Name>,
    /// `n`, with its location.
    pub n: Option<(i128, Loc)>,
    /// The coordinates and the location of the `coords` item.
    pub coords: Option<(Vec<Name>, Loc)>,
    /// `angles`: the coordinates declared 2π-periodic, and the location of the item.
    pub angles: Option<(Vec<Name>, Loc)>,
    /// `mrp` blocks (modified Rodrigues parameters), each with the location of its list.
    pub mrp: Vec<(Vec<Name>, Loc)>,
    /// Parameters.
    pub params: Vec<DeclSrc>,
    /// Inputs.
    pub inputs: Vec<DeclSrc>,
    /// `let` bindings, in order.
    pub lets: Vec<(Name, Expr)>,
    /// T(q, q̇), the kinetic energy (instead of `mass_matrix`, `gyroscopic` and `t0`).
    pub kinetic_energy: Option<Expr>,
    /// J(q).
    pub mass_matrix: Option<Expr>,
    /// K(q).
    pub gyroscopic: Option<Expr>,
    /// T0(q).
    pub t0: Option<Expr>,
    /// f(q, q̇, t, params, inputs).
    pub forces: Option<Expr>,
    /// Where to report items missing from the whole model.
    pub loc: Loc,
    /// `let` names and item keys whose expression failed to parse (already reported): uses of
    /// them are not reported again, and they are not "missing".
    pub failed: Vec<String>,
    /// The macro's `max_instrs_per_fn: k;` (validated): the part size of the generated code.
    pub part_size: Option<usize>,
    /// The macro's `table2: bool;`: whether the Table 2 route is generated.
    pub table2: Option<bool>,
    /// The macro's `jacobians: bool;`: whether the Jacobians are generated.
    pub jacobians: Option<bool>,
    /// The macro's `stm: bool;`: whether the variational (STM) systems are generated.
    pub stm: Option<bool>,
}

impl ModelSource {
    /// An empty model located at `loc`.
    pub fn empty(loc: Loc) -> Self {
        ModelSource {
            docs: Vec::new(),
            vis: Visibility::Public,
            name: None,
            n: None,
            coords: None,
            angles: None,
            mrp: Vec::new(),
            params: Vec::new(),
            inputs: Vec::new(),
            lets: Vec::new(),
            kinetic_energy: None,
            mass_matrix: None,
            gyroscopic: None,
            t0: None,
            forces: None,
            loc,
            failed: Vec::new(),
            part_size: None,
            table2: None,
            jacobians: None,
            stm: None,
        }
    }
}

/// Parse a shape name: `f64`, `VecK`, `MatK`, `MatRxC`, `SymK` (K, R, C from 1 to 64); the flag
/// is `true` for the symmetric `SymK`.
pub fn parse_shape(s: &str) -> Option<(Shape, bool)> {
    if let Some(d) = s.strip_prefix("Sym") {
        return match parse_plain_shape(&format!("Mat{d}")) {
            Some(Shape::Matrix(r, c)) if r == c && !d.contains('x') => {
                Some((Shape::Matrix(r, c), true))
            }
            _ => None,
        };
    }
    parse_plain_shape(s).map(|sh| (sh, false))
}

fn parse_plain_shape(s: &str) -> Option<Shape> {
    fn dim(d: &str) -> Option<usize> {
        if d.is_empty() || !d.bytes().all(|b| b.is_ascii_digit()) || d.starts_with('0') {
            return None;
        }
        d.parse().ok().filter(|&k| (1..=64).contains(&k))
    }
    if s == "f64" {
        Some(Shape::Scalar)
    } else if let Some(d) = s.strip_prefix("Vec") {
        dim(d).map(Shape::Vector)
    } else if let Some(d) = s.strip_prefix("Mat") {
        match d.split_once('x') {
            Some((r, c)) => Some(Shape::Matrix(dim(r)?, dim(c)?)),
            None => dim(d).map(|k| Shape::Matrix(k, k)),
        }
    } else {
        None
    }
}

/// Maps a `syn` token span pair to a [`Loc`] (macro: the spans themselves; file: byte offsets).
pub type SpanMap<'a> = dyn Fn(Span, Span) -> Loc + 'a;

/// Location of a `syn` node: its first through its last token.
pub fn loc_of(node: &dyn ToTokens, map: &SpanMap) -> Loc {
    let tokens: TokenStream = node.to_token_stream();
    let mut iter = tokens.into_iter();
    match iter.next() {
        None => map(Span::call_site(), Span::call_site()),
        Some(first) => {
            let a = first.span();
            let b = iter.last().map_or(a, |t| t.span());
            map(a, b)
        }
    }
}

/// Convert a `syn` expression into the model language, reporting every unsupported construct.
pub fn convert_expr(e: &syn::Expr, map: &SpanMap, errors: &mut Vec<ModelError>) -> Option<Expr> {
    let loc = loc_of(e, map);
    let kind = match e {
        syn::Expr::Lit(l) => return convert_lit(&l.lit, loc, errors),
        syn::Expr::Path(p) => match plain_name(p) {
            Ok(id) => ExprKind::Name(ident_text(id)),
            Err(why) => return reject(errors, loc, why),
        },
        syn::Expr::Paren(p) => {
            return convert_expr(&p.expr, map, errors).map(|x| Expr { loc, ..x })
        }
        syn::Expr::Group(g) => return convert_expr(&g.expr, map, errors),
        syn::Expr::Unary(u) => match u.op {
            syn::UnOp::Neg(_) => match convert_expr(&u.expr, map, errors)? {
                Expr {
                    kind: ExprKind::Neg(k, x),
                    ..
                } if !matches!(&*u.expr, syn::Expr::Paren(_) | syn::Expr::Group(_)) => {
                    ExprKind::Neg(k + 1, x)
                }
                x => ExprKind::Neg(1, Box::new(x)),
            },
            syn::UnOp::Not(_) => return reject(errors, loc, "unsupported operator `!`"),
            _ => return reject(errors, loc, "unsupported operator `*` (dereference)"),
        },
        syn::Expr::Binary(b) => convert_binary(b, map, errors)?,
        syn::Expr::Call(c) => {
            let name = match &*c.func {
                syn::Expr::Path(p) => match plain_name(p) {
                    Ok(id) => Name {
                        text: ident_text(id),
                        loc: map(id.span(), id.span()),
                    },
                    Err(_) => {
                        let why = "paths are not allowed in model expressions; call a function \
                                   by its plain name";
                        return reject(errors, loc_of(&c.func, map), why);
                    }
                },
                _ => return reject(errors, loc, "only named functions can be called"),
            };
            ExprKind::Call(name, convert_args(c.args.iter(), map, errors)?)
        }
        syn::Expr::MethodCall(m) => {
            if m.turbofish.is_some() {
                return reject(
                    errors,
                    loc,
                    "generic arguments are not allowed in model expressions",
                );
            }
            let recv = convert_expr(&m.receiver, map, errors);
            let args = convert_args(m.args.iter(), map, errors);
            let name = Name {
                text: ident_text(&m.method),
                loc: map(m.method.span(), m.method.span()),
            };
            let end = m.paren_token.span.join();
            postfix(recv?, &m.receiver, Link::Method(name, args?, map(end, end)))
        }
        syn::Expr::Index(i) => {
            let base = convert_expr(&i.expr, map, errors);
            let idx = match &*i.index {
                syn::Expr::Tuple(t) => convert_args(t.elems.iter(), map, errors),
                syn::Expr::Paren(p) => convert_expr(&p.expr, map, errors).map(|x| vec![x]),
                other => convert_expr(other, map, errors).map(|x| vec![x]),
            };
            let end = i.bracket_token.span.join();
            postfix(base?, &i.expr, Link::Index(idx?, map(end, end)))
        }
        syn::Expr::Array(a) => ExprKind::Array(convert_args(a.elems.iter(), map, errors)?),
        other => return reject(errors, loc, unsupported(other)),
    };
    Some(Expr { kind, loc })
}

/// Reports `why` at `loc`; no expression.
fn reject(errors: &mut Vec<ModelError>, loc: Loc, why: &str) -> Option<Expr> {
    errors.push(ModelError::new(loc, why));
    None
}

/// The identifier of a path that is a plain name, or why it is not one.
fn plain_name(p: &syn::ExprPath) -> Result<&syn::Ident, &'static str> {
    if p.qself.is_some() || p.path.leading_colon.is_some() || p.path.segments.len() != 1 {
        return Err("paths are not allowed in model expressions; use a plain name");
    }
    let seg = &p.path.segments[0];
    if !seg.arguments.is_none() {
        return Err("generic arguments are not allowed in model expressions");
    }
    Ok(&seg.ident)
}

/// A binary expression: one of `+ - * /` (else an error at the operator), its left operand's
/// chain continued when it has the same precedence level and is not parenthesized.
fn convert_binary(
    b: &syn::ExprBinary,
    map: &SpanMap,
    errors: &mut Vec<ModelError>,
) -> Option<ExprKind> {
    let op = match b.op {
        syn::BinOp::Add(_) => BinOp::Add,
        syn::BinOp::Sub(_) => BinOp::Sub,
        syn::BinOp::Mul(_) => BinOp::Mul,
        syn::BinOp::Div(_) => BinOp::Div,
        syn::BinOp::BitXor(_) => {
            let oloc = loc_of(&b.op, map);
            errors.push(ModelError::new(
                oloc,
                "`^` is not a power (in Rust it is XOR and binds more loosely than `+`); \
                 write `x.powi(k)` or `powi(x, k)`",
            ));
            return None;
        }
        ref other => {
            let oloc = loc_of(other, map);
            let text = other.to_token_stream().to_string();
            errors.push(ModelError::new(
                oloc,
                format!("unsupported operator `{text}`; model expressions use `+ - * /` only"),
            ));
            return None;
        }
    };
    let l = convert_expr(&b.left, map, errors);
    let r = convert_expr(&b.right, map, errors);
    let (l, r) = (l?, r?);
    // A left operand of the same precedence level, not parenthesized, continues its chain.
    let level = |o: BinOp| matches!(o, BinOp::Add | BinOp::Sub);
    Some(match l.kind {
        ExprKind::Chain(first, mut rest)
            if !matches!(&*b.left, syn::Expr::Paren(_) | syn::Expr::Group(_))
                && level(rest[0].0) == level(op) =>
        {
            rest.push((op, r));
            ExprKind::Chain(first, rest)
        }
        kind => ExprKind::Chain(Box::new(Expr { kind, loc: l.loc }), vec![(op, r)]),
    })
}

/// Why an expression outside the language is rejected.
fn unsupported(e: &syn::Expr) -> &'static str {
    match e {
        syn::Expr::Macro(_) => "macros are not allowed in model expressions",
        syn::Expr::Block(_) | syn::Expr::Unsafe(_) | syn::Expr::Const(_) | syn::Expr::Async(_) => {
            "blocks are not allowed in model expressions"
        }
        syn::Expr::Closure(_) => "closures are not allowed in model expressions",
        syn::Expr::Field(_) => {
            "field access is not supported; index vectors as `v[0]` and matrices as `m[(0, 1)]`"
        }
        syn::Expr::Cast(_) => "casts (`as`) are not supported in model expressions",
        syn::Expr::Reference(_) => "references (`&`) are not supported in model expressions",
        syn::Expr::Tuple(_) => {
            "tuples are not supported (a pair `(i, j)` is only allowed as a matrix index `m[(i, j)]`)"
        }
        syn::Expr::If(_) | syn::Expr::Match(_) => {
            "conditionals are not supported: model expressions are smooth formulas"
        }
        syn::Expr::Assign(_) => "assignments are not allowed in model expressions",
        syn::Expr::Range(_) => "ranges are not supported in model expressions",
        syn::Expr::Repeat(_) => "repeat arrays `[x; n]` are not supported",
        syn::Expr::Struct(_) => "struct literals are not allowed in model expressions",
        syn::Expr::Try(_) => "the `?` operator is not allowed in model expressions",
        _ => {
            "unsupported expression: model expressions are formulas of numbers, names, \
             `+ - * /` and the functions of the model language"
        }
    }
}

/// `base` followed by `link`: the base's postfix chain continued, unless it was parenthesized.
fn postfix(base: Expr, syn_base: &syn::Expr, link: Link) -> ExprKind {
    match base.kind {
        ExprKind::Postfix(b, mut links)
            if !matches!(syn_base, syn::Expr::Paren(_) | syn::Expr::Group(_)) =>
        {
            links.push(link);
            ExprKind::Postfix(b, links)
        }
        kind => ExprKind::Postfix(
            Box::new(Expr {
                kind,
                loc: base.loc,
            }),
            vec![link],
        ),
    }
}

fn convert_args<'e>(
    args: impl Iterator<Item = &'e syn::Expr>,
    map: &SpanMap,
    errors: &mut Vec<ModelError>,
) -> Option<Vec<Expr>> {
    let mut out = Vec::new();
    let mut ok = true;
    for a in args {
        match convert_expr(a, map, errors) {
            Some(x) => out.push(x),
            None => ok = false,
        }
    }
    ok.then_some(out)
}

pub(super) fn convert_lit(lit: &syn::Lit, loc: Loc, errors: &mut Vec<ModelError>) -> Option<Expr> {
    let mut bad = |msg: String| {
        errors.push(ModelError::new(loc, msg));
        None
    };
    match lit {
        syn::Lit::Int(i) => {
            if !matches!(i.suffix(), "" | "f64") {
                return bad(format!(
                    "unsupported literal suffix `{}`; write plain numbers",
                    i.suffix()
                ));
            }
            let digits = i.base10_digits().to_string();
            let value: f64 = match digits.parse() {
                Ok(v) => v,
                Err(_) => return bad("invalid number".into()),
            };
            let int = (i.suffix().is_empty()).then_some(digits);
            Some(Expr {
                kind: ExprKind::Lit { value, int },
                loc,
            })
        }
        syn::Lit::Float(f) => {
            if !matches!(f.suffix(), "" | "f64") {
                return bad(format!(
                    "unsupported literal suffix `{}`; write plain numbers",
                    f.suffix()
                ));
            }
            match f.base10_digits().parse::<f64>() {
                Ok(v) if v.is_finite() => Some(Expr {
                    kind: ExprKind::Lit {
                        value: v,
                        int: None,
                    },
                    loc,
                }),
                _ => bad(format!(
                    "the number `{}` is not a finite f64",
                    f.base10_digits()
                )),
            }
        }
        syn::Lit::Str(_) => bad("expected a number, found a string literal".into()),
        syn::Lit::Bool(_) => bad("expected a number, found a boolean".into()),
        syn::Lit::Char(_) => bad("expected a number, found a character literal".into()),
        _ => bad("expected a number".into()),
    }
}

/// The text of an identifier (raw identifiers keep their `r#` so validation can reject them).
pub fn ident_text(id: &syn::Ident) -> String {
    id.to_string()
}

/// Location of a `syn` node in a macro invocation.
pub fn token_loc(node: &dyn ToTokens) -> Loc {
    loc_of(node, &|a, b| Loc::Tokens(a, b))
}

/// Location of a single span in a macro invocation.
pub fn span_loc(node: &impl Spanned) -> Loc {
    let s = node.span();
    Loc::Tokens(s, s)
}
