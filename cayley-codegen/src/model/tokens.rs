//! Front end 1: the body of a `cayley_model! { … }` invocation.
//!
//! The body is split into items at top-level `;` (and after the `{ … }` of `params` /
//! `inputs`), and each item is parsed on its own, so one mistake does not hide the others: every
//! error is collected with its span. An item nested deeper than
//! [`MAX_NESTING`](super::parse::MAX_NESTING) is rejected before anything parses it. The
//! expressions of `let` and output items are read by the linear-time parser of
//! [`super::parse`]; the other items (and small items it rejects, for the exact diagnostics)
//! by `syn`.

use proc_macro2::{Delimiter, Spacing, Span, TokenStream, TokenTree};
use syn::parse::{ParseStream, Parser};
use syn::punctuated::Punctuated;
use syn::{Ident, Token};

use super::ast::{convert_expr, parse_shape, span_loc, token_loc, DeclSrc, ModelSource, Name};
use super::error::{Loc, ModelError};
use super::parse::{
    is_keyword, nesting_error, parse_expr_prefix, token_count, unexpected, SYN_FALLBACK_TOKENS,
};
use super::symbolic::Visibility;

/// Item keys of the macro (all but the generator settings `max_instrs_per_fn`, `table2`,
/// `jacobians` and `stm` are also TOML keys, of `[dynamics]` and the top level).
pub const ITEM_KEYS: &[&str] = &[
    "n",
    "coords",
    "angles",
    "mrp",
    "params",
    "inputs",
    "kinetic_energy",
    "mass_matrix",
    "gyroscopic",
    "t0",
    "forces",
    "max_instrs_per_fn",
    "table2",
    "jacobians",
    "stm",
];

/// Parse a macro body into a [`ModelSource`], collecting every syntax error.
pub fn parse_tokens(body: TokenStream) -> (ModelSource, Vec<ModelError>) {
    let call_site = Span::call_site();
    let mut model = ModelSource::empty(Loc::Tokens(call_site, call_site));
    let mut errors = Vec::new();
    for item in split_items(body) {
        // An item missing its `;` hands the tokens after it back (a loop, not recursion).
        let mut next = Some(item);
        while let Some(item) = next {
            next = parse_item(item, &mut model, &mut errors);
        }
    }
    (model, errors)
}

fn split_items(body: TokenStream) -> Vec<TokenStream> {
    let mut items = Vec::new();
    let mut cur: Vec<TokenTree> = Vec::new();
    for tt in body {
        match &tt {
            TokenTree::Punct(p) if p.as_char() == ';' => {
                items.push(cur.drain(..).collect());
                continue;
            }
            _ => {}
        }
        let ends_decl = matches!(&tt, TokenTree::Group(g) if g.delimiter() == Delimiter::Brace)
            && cur.len() == 2
            && matches!(&cur[0], TokenTree::Ident(i) if i == "params" || i == "inputs")
            && matches!(&cur[1], TokenTree::Punct(p) if p.as_char() == ':');
        cur.push(tt);
        if ends_decl {
            items.push(cur.drain(..).collect());
        }
    }
    if !cur.is_empty() {
        items.push(cur.into_iter().collect());
    }
    items
}

fn first_ident(item: &TokenStream) -> Option<Ident> {
    match item.clone().into_iter().next() {
        Some(TokenTree::Ident(i)) => Some(i),
        _ => None,
    }
}

/// Parse one item; returns the tokens of a following item whose `;` separator was missing.
fn parse_item(
    item: TokenStream,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) -> Option<TokenStream> {
    let first = item.clone().into_iter().next()?; // None: an empty item, a stray `;`
    let is_struct = match &first {
        TokenTree::Punct(p) => p.as_char() == '#',
        TokenTree::Ident(i) => i == "pub" || i == "struct",
        _ => false,
    };
    let toks: Vec<TokenTree> = item.clone().into_iter().collect();
    let head = if is_struct { None } else { expr_head(&toks) };
    let map = |a, b| Loc::Tokens(a, b);
    // Nothing below (the parser, `syn`) sees nesting deeper than the limit.
    if let Some(e) = nesting_error(&item, &map) {
        errors.push(e);
        match &head {
            Some((ExprTarget::Let(name), _)) => model.failed.push(name.to_string()),
            Some((ExprTarget::Key(k, _), _)) => model.failed.push(k.to_string()),
            None => model.failed.push(first.to_string()),
        }
        return None;
    }
    if let Some((target, start)) = head {
        let rejected = match parse_expr_prefix(&toks[start..], &map) {
            Ok((e, len)) => {
                let rest = &toks[start + len..];
                if rest.is_empty() || starts_item(rest) {
                    store_expr(target, e, model, errors);
                    if rest.is_empty() {
                        return None;
                    }
                    let s = rest[0].span();
                    errors.push(ModelError::new(
                        Loc::Tokens(s, s),
                        "expected `;` before this item",
                    ));
                    return Some(rest.iter().cloned().collect());
                }
                unexpected(&rest[0], &map)
            }
            Err(r) => r,
        };
        if token_count(&item) > SYN_FALLBACK_TOKENS {
            match target {
                ExprTarget::Let(name) => model.failed.push(name.to_string()),
                ExprTarget::Key(k, _) => model.failed.push(k.to_string()),
            }
            errors.push(rejected.into_error());
            return None;
        }
        // A small rejected item: `syn` gives the construct-level diagnostics.
    }
    let mut next = None;
    let result = if is_struct {
        (|input: ParseStream| parse_struct(input, model, errors)).parse2(item)
    } else if first_ident(&item).is_some_and(|i| i == "let") {
        (|input: ParseStream| {
            next = parse_let(input, model, errors)?;
            Ok(())
        })
        .parse2(item)
    } else {
        (|input: ParseStream| {
            next = parse_keyed(input, model, errors)?;
            Ok(())
        })
        .parse2(item)
    };
    if let Err(e) = result {
        for e in e {
            let s = e.span();
            errors.push(ModelError::new(Loc::Tokens(s, s), e.to_string()));
        }
    }
    next
}

/// Where the expression of an expression item goes.
enum ExprTarget {
    /// `let name = …`
    Let(Ident),
    /// `kinetic_energy: …` and the other outputs (the key and its token).
    Key(&'static str, Ident),
}

/// The target and the index of the expression's first token, for the plain forms
/// `let name = expr` and `key: expr` (anything else goes to `syn`).
fn expr_head(toks: &[TokenTree]) -> Option<(ExprTarget, usize)> {
    match toks {
        [TokenTree::Ident(l), TokenTree::Ident(name), TokenTree::Punct(eq), ..]
            if l == "let"
                && !is_keyword(&name.to_string())
                && eq.as_char() == '='
                && eq.spacing() == Spacing::Alone =>
        {
            Some((ExprTarget::Let(name.clone()), 3))
        }
        [TokenTree::Ident(key), TokenTree::Punct(c), ..]
            if c.as_char() == ':' && c.spacing() == Spacing::Alone =>
        {
            let k = [
                "kinetic_energy",
                "mass_matrix",
                "gyroscopic",
                "t0",
                "forces",
            ]
            .into_iter()
            .find(|&k| key == k)?;
            Some((ExprTarget::Key(k, key.clone()), 2))
        }
        _ => None,
    }
}

/// True when `toks` starts like an item (`key:`, `let`, `pub`, `struct`): the `;` before it was
/// forgotten.
fn starts_item(toks: &[TokenTree]) -> bool {
    match toks {
        [TokenTree::Ident(i), TokenTree::Punct(c), rest @ ..]
            if c.as_char() == ':' && !is_keyword(&i.to_string()) =>
        {
            !(c.spacing() == Spacing::Joint
                && matches!(rest.first(), Some(TokenTree::Punct(d)) if d.as_char() == ':'))
        }
        [TokenTree::Ident(i), ..] => i == "let" || i == "pub" || i == "struct",
        _ => false,
    }
}

/// Stores a parsed expression item in the model (a duplicate output is an error).
fn store_expr(
    target: ExprTarget,
    e: super::ast::Expr,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) {
    match target {
        ExprTarget::Let(name) => model.lets.push((
            Name {
                text: name.to_string(),
                loc: span_loc(&name),
            },
            e,
        )),
        ExprTarget::Key(k, key) => {
            let slot = match k {
                "kinetic_energy" => &mut model.kinetic_energy,
                "mass_matrix" => &mut model.mass_matrix,
                "gyroscopic" => &mut model.gyroscopic,
                "t0" => &mut model.t0,
                _ => &mut model.forces,
            };
            if slot.is_some() {
                errors.push(ModelError::new(
                    span_loc(&key),
                    format!("duplicate item `{k}`"),
                ));
            } else {
                *slot = Some(e);
            }
        }
    }
}

fn parse_struct(
    input: ParseStream,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) -> syn::Result<()> {
    let attrs = input.call(syn::Attribute::parse_outer)?;
    let vis: syn::Visibility = input.parse()?;
    input.parse::<Token![struct]>()?;
    let name: Ident = input.parse()?;
    if !input.is_empty() {
        return Err(input.error("expected `;` after the type name (`pub struct Name;`)"));
    }
    if model.name.is_some() {
        errors.push(ModelError::new(
            span_loc(&name),
            "duplicate `struct` item: a model defines one type",
        ));
        return Ok(());
    }
    for a in &attrs {
        match &a.meta {
            syn::Meta::NameValue(nv) if nv.path.is_ident("doc") => match &nv.value {
                syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Str(s),
                    ..
                }) => {
                    let v = s.value();
                    model
                        .docs
                        .push(v.strip_prefix(' ').unwrap_or(&v).to_string());
                }
                other => errors.push(ModelError::new(
                    token_loc(other),
                    "doc comments must be string literals",
                )),
            },
            _ => errors.push(ModelError::new(
                token_loc(a),
                "unsupported attribute: only doc comments (`///`) are allowed on the model type",
            )),
        }
    }
    model.vis = match &vis {
        syn::Visibility::Public(_) => Visibility::Public,
        syn::Visibility::Inherited => Visibility::Private,
        syn::Visibility::Restricted(r) if r.in_token.is_none() && r.path.is_ident("crate") => {
            Visibility::Crate
        }
        other => {
            errors.push(ModelError::new(
                token_loc(other),
                "unsupported visibility: use `pub`, `pub(crate)` or none",
            ));
            Visibility::Public
        }
    };
    model.name = Some(Name {
        text: name.to_string(),
        loc: span_loc(&name),
    });
    Ok(())
}

fn parse_let(
    input: ParseStream,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) -> syn::Result<Option<TokenStream>> {
    input.parse::<Token![let]>()?;
    let name: Ident = input.parse()?;
    // From here on a failure poisons the name, so its uses are not reported again.
    model.failed.push(name.to_string());
    if input.peek(Token![:]) {
        return Err(input
            .error("type annotations are not supported: shapes of `let` bindings are inferred"));
    }
    input.parse::<Token![=]>()?;
    let value: syn::Expr = input.parse()?;
    let next = next_item(input, errors)?;
    let map = |a, b| Loc::Tokens(a, b);
    if let Some(e) = convert_expr(&value, &map, errors) {
        model.failed.pop();
        model.lets.push((
            Name {
                text: name.to_string(),
                loc: span_loc(&name),
            },
            e,
        ));
    }
    Ok(next)
}

/// After an expression item: nothing (the item ended at `;`), or — when the `;` was forgotten
/// before the next item — an error at the next item and its tokens, to be parsed on their own.
fn next_item(input: ParseStream, errors: &mut Vec<ModelError>) -> syn::Result<Option<TokenStream>> {
    if input.is_empty() {
        return Ok(None);
    }
    let starts_item = (input.peek(Ident) && input.peek2(Token![:]) && !input.peek2(Token![::]))
        || input.peek(Token![let])
        || input.peek(Token![pub])
        || input.peek(Token![struct]);
    if !starts_item {
        return Err(input.error("expected `;`"));
    }
    let s = input.span();
    errors.push(ModelError::new(
        Loc::Tokens(s, s),
        "expected `;` before this item",
    ));
    Ok(Some(input.parse()?))
}

fn parse_keyed(
    input: ParseStream,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) -> syn::Result<Option<TokenStream>> {
    let key: Ident = input.call(syn::ext::IdentExt::parse_any).map_err(|e| {
        syn::Error::new(
            e.span(),
            "expected a model item: `pub struct Name;`, `coords: [...]`, `params: {...}`, `let x = ...;`, \
             `kinetic_energy: ...;` or `mass_matrix: ...;`, `forces: ...;`",
        )
    })?;
    input.parse::<Token![:]>()?;
    let k = key.to_string();
    let mut next = None;
    let loc = span_loc(&key);
    let dup = |errors: &mut Vec<ModelError>| {
        errors.push(ModelError::new(loc, format!("duplicate item `{k}`")));
    };
    match k.as_str() {
        "n" => {
            let lit: syn::LitInt = input.parse()?;
            let v = lit
                .base10_parse::<i128>()
                .map_err(|_| syn::Error::new(lit.span(), "`n` is too large"))?;
            if model.n.is_some() {
                dup(errors)
            } else {
                model.n = Some((v, span_loc(&lit)));
            }
        }
        "max_instrs_per_fn" => parse_part_size(input, model, errors, dup)?,
        "table2" | "jacobians" | "stm" => {
            let lit: syn::LitBool = input.parse()?;
            let slot = match k.as_str() {
                "table2" => &mut model.table2,
                "jacobians" => &mut model.jacobians,
                _ => &mut model.stm,
            };
            if slot.is_some() {
                dup(errors)
            } else {
                *slot = Some(lit.value);
            }
        }
        "coords" => parse_coords(input, model, errors, loc, dup)?,
        "params" | "inputs" => parse_decls(input, &k, model, errors, dup)?,
        "angles" | "mrp" => {
            let content;
            let bracket = syn::bracketed!(content in input);
            let names = Punctuated::<Ident, Token![,]>::parse_terminated(&content)?;
            let names = names.iter().map(|i| Name {
                text: i.to_string(),
                loc: span_loc(i),
            });
            let span = bracket.span.join();
            let item = (names.collect(), Loc::Tokens(span, span));
            match k.as_str() {
                "mrp" => model.mrp.push(item),
                _ if model.angles.is_some() => dup(errors),
                _ => model.angles = Some(item),
            }
        }
        "kinetic_energy" | "mass_matrix" | "gyroscopic" | "t0" | "forces" => {
            next = parse_output(input, &k, model, errors, dup)?;
        }
        _ => {
            errors.push(ModelError::new(loc, unknown_item(&k)));
            input.parse::<TokenStream>()?;
        }
    }
    if !input.is_empty() {
        return Err(input.error("expected `;`"));
    }
    Ok(next)
}

/// The `[…]` list of a `coords` item (at `loc`).
fn parse_coords(
    input: ParseStream,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
    loc: Loc,
    dup: impl Fn(&mut Vec<ModelError>),
) -> syn::Result<()> {
    model.failed.push("coords".to_string());
    let content;
    let bracket = syn::bracketed!(content in input);
    let names = Punctuated::<Ident, Token![,]>::parse_terminated(&content)?;
    let names: Vec<Name> = names
        .iter()
        .map(|i| Name {
            text: i.to_string(),
            loc: span_loc(i),
        })
        .collect();
    let span = bracket.span.join();
    model.failed.retain(|f| f != "coords");
    if model.coords.is_some() {
        dup(errors)
    } else {
        model.coords = Some((names, loc.to(Loc::Tokens(span, span))));
    }
    Ok(())
}

/// The expression of an output item `k` (`kinetic_energy`, `mass_matrix`, …) read by `syn`;
/// returns the tokens of a following item whose `;` was forgotten.
fn parse_output(
    input: ParseStream,
    k: &str,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
    dup: impl Fn(&mut Vec<ModelError>),
) -> syn::Result<Option<TokenStream>> {
    model.failed.push(k.to_string());
    let value: syn::Expr = input.parse()?;
    let next = next_item(input, errors)?;
    let map = |a, b| Loc::Tokens(a, b);
    let slot = match k {
        "kinetic_energy" => &mut model.kinetic_energy,
        "mass_matrix" => &mut model.mass_matrix,
        "gyroscopic" => &mut model.gyroscopic,
        "t0" => &mut model.t0,
        _ => &mut model.forces,
    };
    if slot.is_some() {
        dup(errors);
    } else if let Some(e) = convert_expr(&value, &map, errors) {
        *slot = Some(e);
        model.failed.retain(|f| f != k);
    }
    Ok(next)
}

/// The most statements per generated function a `max_instrs_per_fn` item (and
/// [`crate::builder::Builder::max_instrs_per_fn`]) accepts; the default is 1500. Not more because
/// rustc itself crashes on longer generated functions in a build with debug info (the default
/// `dev` profile, and `line-tables-only`): every `let` opens a lexical scope nested in the
/// previous one, and LLVM's debug-info writer recurses once per scope (SIGSEGV in
/// `DwarfCompileUnit::createAndAddScopeChildren`, measured 2026-12-17 with rustc 1.95: the
/// spacecraft's Jacobian in parts of 3000 statements crashes, 2000 compiles with full debug info).
pub const MAX_PART_SIZE: usize = 2000;

/// The integer literal of a `max_instrs_per_fn` item: the part size, 1 to [`MAX_PART_SIZE`]
/// statements (the macro's [`crate::builder::Builder::max_instrs_per_fn`]).
fn parse_part_size(
    input: ParseStream,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
    dup: impl Fn(&mut Vec<ModelError>),
) -> syn::Result<()> {
    let lit: syn::LitInt = input.parse()?;
    let at = span_loc(&lit);
    let digits = lit.base10_digits();
    let v = match digits.parse::<u64>() {
        Ok(v) if (1..=MAX_PART_SIZE as u64).contains(&v) => Ok(v as usize),
        // (A negative literal is one token where the tokens come from a string.)
        Ok(0) => Err("must be at least 1".to_string()),
        Err(_) if digits.starts_with('-') => Err("must be at least 1".to_string()),
        _ => Err(format!("is too large (at most {MAX_PART_SIZE})")),
    };
    match v {
        _ if model.part_size.is_some() => dup(errors),
        Ok(v) => model.part_size = Some(v),
        Err(why) => errors.push(ModelError::new(
            at,
            format!(
                "`max_instrs_per_fn` {why}: it is the most statements of one generated \
                 function before the function is split into parts (default 1500)"
            ),
        )),
    }
    Ok(())
}

/// The `{ name: Shape, … }` list of a `params` or `inputs` item (`k`).
fn parse_decls(
    input: ParseStream,
    k: &str,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
    dup: impl Fn(&mut Vec<ModelError>),
) -> syn::Result<()> {
    model.failed.push(k.to_string());
    let content;
    syn::braced!(content in input);
    let decls = Punctuated::<(Ident, Ident), Token![,]>::parse_terminated_with(&content, |s| {
        let name: Ident = s.parse()?;
        s.parse::<Token![:]>()?;
        let shape: Ident = s.call(syn::ext::IdentExt::parse_any)?;
        Ok((name, shape))
    })?;
    let list: Vec<DeclSrc> = decls
        .iter()
        .map(|(name, shape)| {
            let parsed = parse_shape(&shape.to_string());
            if parsed.is_none() {
                errors.push(ModelError::new(
                    span_loc(shape),
                    bad_shape(&shape.to_string()),
                ));
            }
            DeclSrc {
                name: Name {
                    text: name.to_string(),
                    loc: span_loc(name),
                },
                shape: parsed.map(|p| p.0),
                symmetric: parsed.is_some_and(|p| p.1),
            }
        })
        .collect();
    model.failed.retain(|f| f != k);
    let target = if k == "params" {
        &mut model.params
    } else {
        &mut model.inputs
    };
    if !target.is_empty() {
        dup(errors)
    } else {
        *target = list;
    }
    Ok(())
}

/// Message for an unknown item key.
pub fn unknown_item(k: &str) -> String {
    format!(
        "unknown item `{k}`; expected one of {}",
        ITEM_KEYS
            .iter()
            .map(|k| format!("`{k}`"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// Message for an unknown shape name.
pub fn bad_shape(s: &str) -> String {
    format!("unknown shape `{s}`; expected `f64`, `VecK`, `MatK`, `MatRxC` or `SymK` (K, R, C from 1 to 64)")
}
