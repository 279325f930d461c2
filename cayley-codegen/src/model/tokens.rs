//! Front end 1: the body of a `cayley_model! { … }` invocation.
//!
//! The body is split into items at top-level `;` (and after the `{ … }` of `params` /
//! `inputs`), and each item is parsed on its own, so one mistake does not hide the others: every
//! error is collected with its span.

use proc_macro2::{Delimiter, Span, TokenStream, TokenTree};
use syn::parse::{ParseStream, Parser};
use syn::punctuated::Punctuated;
use syn::{Ident, Token};

use super::ast::{convert_expr, parse_shape, span_loc, token_loc, DeclSrc, ModelSource, Name};
use super::error::{Loc, ModelError};
use super::symbolic::Visibility;

/// Item keys of the language (also the TOML keys of `[dynamics]` and the top level).
pub const ITEM_KEYS: &[&str] = &[
    "n",
    "coords",
    "params",
    "inputs",
    "kinetic_energy",
    "mass_matrix",
    "gyroscopic",
    "t0",
    "forces",
];

/// Parse a macro body into a [`ModelSource`], collecting every syntax error.
pub fn parse_tokens(body: TokenStream) -> (ModelSource, Vec<ModelError>) {
    let call_site = Span::call_site();
    let mut model = ModelSource::empty(Loc::Tokens(call_site, call_site));
    let mut errors = Vec::new();
    for item in split_items(body) {
        parse_item(item, &mut model, &mut errors);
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

fn parse_item(item: TokenStream, model: &mut ModelSource, errors: &mut Vec<ModelError>) {
    let Some(first) = item.clone().into_iter().next() else {
        return; // an empty item: a stray `;`
    };
    let is_struct = match &first {
        TokenTree::Punct(p) => p.as_char() == '#',
        TokenTree::Ident(i) => i == "pub" || i == "struct",
        _ => false,
    };
    let result = if is_struct {
        (|input: ParseStream| parse_struct(input, model, errors)).parse2(item)
    } else if first_ident(&item).is_some_and(|i| i == "let") {
        (|input: ParseStream| parse_let(input, model, errors)).parse2(item)
    } else {
        (|input: ParseStream| parse_keyed(input, model, errors)).parse2(item)
    };
    if let Err(e) = result {
        for e in e {
            let s = e.span();
            errors.push(ModelError::new(Loc::Tokens(s, s), e.to_string()));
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
) -> syn::Result<()> {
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
    if let Some(rest) = next {
        parse_item(rest, model, errors);
    }
    Ok(())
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
) -> syn::Result<()> {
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
        "coords" => {
            model.failed.push(k.clone());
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
        }
        "params" | "inputs" => {
            model.failed.push(k.clone());
            let content;
            syn::braced!(content in input);
            let decls =
                Punctuated::<(Ident, Ident), Token![,]>::parse_terminated_with(&content, |s| {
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
            model.failed.retain(|f| f != &k);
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
        }
        "kinetic_energy" | "mass_matrix" | "gyroscopic" | "t0" | "forces" => {
            model.failed.push(k.clone());
            let value: syn::Expr = input.parse()?;
            next = next_item(input, errors)?;
            let map = |a, b| Loc::Tokens(a, b);
            let slot = match k.as_str() {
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
                model.failed.retain(|f| f != &k);
            }
        }
        _ => {
            errors.push(ModelError::new(loc, unknown_item(&k)));
            input.parse::<TokenStream>()?;
        }
    }
    if !input.is_empty() {
        return Err(input.error("expected `;`"));
    }
    if let Some(rest) = next {
        parse_item(rest, model, errors);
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
