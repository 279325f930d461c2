//! Front end 2: TOML model files.
//!
//! The file is read with serde (`toml` 0.8, every value [`Spanned`]); the expressions are TOML
//! strings in the same syntax as the macro, lexed into tokens and read by the same parser
//! ([`super::parse`]; small rejected strings by `syn` and [`convert_expr`] for the exact
//! diagnostics), so both front ends share one AST. Spans of the parsed
//! string are mapped back to byte offsets of the file, so errors point at the exact column inside
//! the string (for strings without escapes; otherwise at the string).
//!
//! ```toml
//! name = "Wheels"
//! docs = ["Satellite with three momentum wheels."]
//! coords = ["q1", "q2", "q3", "th1", "th2", "th3"]
//! # n = 4                        (optional)
//! # visibility = "pub"           (optional: "pub", "pub(crate)" or "private")
//!
//! [params]                       # name = "shape", in order
//! jb = "Mat3"
//! ja = "f64"
//!
//! [inputs]
//! u = "Vec3"
//!
//! [let]                          # in order; each may use the ones above it
//! q = "vec3(q1, q2, q3)"
//!
//! [dynamics]
//! mass_matrix = "..."            # J(q); or instead of these three lines
//! gyroscopic = "..."             # optional          kinetic_energy = "..."  (T(q, q̇))
//! t0 = "..."                     # optional
//! forces = "..."
//! ```

use std::fmt;

use std::str::FromStr;

use proc_macro2::{Span, TokenStream, TokenTree};
use serde::de::{Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use toml::Spanned;

use super::ast::{convert_expr, parse_shape, DeclSrc, ModelSource, Name};
use super::error::{Loc, ModelError};
use super::parse::{parse_expr_all, token_count, Reject, MAX_NESTING, SYN_FALLBACK_TOKENS};
use super::symbolic::Visibility;
use super::tokens::bad_shape;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileModel {
    name: Option<Spanned<String>>,
    #[serde(default)]
    docs: Vec<String>,
    visibility: Option<Spanned<String>>,
    n: Option<Spanned<i64>>,
    coords: Option<Spanned<Vec<Spanned<String>>>>,
    angles: Option<Spanned<Vec<Spanned<String>>>>,
    mrp: Option<Spanned<Vec<Spanned<MrpItem>>>>,
    #[serde(default)]
    params: Ordered,
    #[serde(default)]
    inputs: Ordered,
    #[serde(default, rename = "let")]
    lets: Ordered,
    dynamics: Option<Spanned<Dynamics>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Dynamics {
    kinetic_energy: Option<Spanned<String>>,
    mass_matrix: Option<Spanned<String>>,
    gyroscopic: Option<Spanned<String>>,
    t0: Option<Spanned<String>>,
    forces: Option<Spanned<String>>,
}

/// An element of `mrp`: a coordinate name (`mrp = ["s1", "s2", "s3"]`, one block) or a block
/// (`mrp = [["s1", "s2", "s3"], ["r1", "r2", "r3"]]`).
enum MrpItem {
    Name(String),
    Block(Vec<Spanned<String>>),
}

impl<'de> Deserialize<'de> for MrpItem {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MrpItem;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a coordinate name or a list of three coordinate names")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<MrpItem, E> {
                Ok(MrpItem::Name(v.to_string()))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<MrpItem, A::Error> {
                let mut out = Vec::new();
                while let Some(s) = seq.next_element::<Spanned<String>>()? {
                    out.push(s);
                }
                Ok(MrpItem::Block(out))
            }
        }
        d.deserialize_any(V)
    }
}

/// A TOML table of strings, kept in document order, keys and values with their spans.
#[derive(Default)]
struct Ordered(Vec<(Spanned<String>, Spanned<String>)>);

impl<'de> Deserialize<'de> for Ordered {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Ordered;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table of strings")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Ordered, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<Spanned<String>, Spanned<String>>()? {
                    out.push((k, v));
                }
                Ok(Ordered(out))
            }
        }
        d.deserialize_map(V)
    }
}

fn file_loc(s: &std::ops::Range<usize>) -> Loc {
    Loc::File(s.start, s.end)
}

/// Where the text of a TOML string value starts in the file, if the raw text between the quotes
/// is exactly the value (no escapes), so that offsets inside the value map 1:1 onto the file.
fn exact_offset(src: &str, span: &std::ops::Range<usize>, value: &str) -> Option<usize> {
    let raw = src.get(span.clone())?;
    let delim = if raw.starts_with("\"\"\"") || raw.starts_with("'''") {
        3
    } else {
        1
    };
    if raw.len() < 2 * delim {
        return None;
    }
    let mut start = span.start + delim;
    let mut inner = &raw[delim..raw.len() - delim];
    if delim == 3 {
        if let Some(rest) = inner.strip_prefix('\n') {
            inner = rest;
            start += 1;
        } else if let Some(rest) = inner.strip_prefix("\r\n") {
            inner = rest;
            start += 2;
        }
    }
    (inner == value).then_some(start)
}

/// Byte offsets of the spans of a lexed string in O(log n) each, from their line and column
/// (`Span::byte_range` costs far more per call at opt-level 0, where build scripts run the
/// generator, which made a 100 000-token expression take seconds).
struct Offsets {
    /// The char index of the start of each line (after each `\n`, as `proc_macro2` counts).
    line_start: Vec<usize>,
    /// The byte offset of each char index (and of the end), for non-ASCII text.
    char_byte: Option<Vec<usize>>,
}

impl Offsets {
    fn new(text: &str) -> Self {
        let mut line_start = vec![0];
        for (i, c) in text.chars().enumerate() {
            if c == '\n' {
                line_start.push(i + 1);
            }
        }
        let char_byte = (!text.is_ascii()).then(|| {
            text.char_indices()
                .map(|(b, _)| b)
                .chain(std::iter::once(text.len()))
                .collect()
        });
        Offsets {
            line_start,
            char_byte,
        }
    }

    fn byte(&self, lc: proc_macro2::LineColumn) -> usize {
        let line = self.line_start.get(lc.line.saturating_sub(1)).copied();
        let c = line.unwrap_or(0) + lc.column;
        match &self.char_byte {
            None => c,
            Some(v) => v.get(c).or(v.last()).copied().unwrap_or(0),
        }
    }
}

/// Parse one expression string of the file.
fn parse_expr(
    src: &str,
    s: &Spanned<String>,
    errors: &mut Vec<ModelError>,
) -> Option<super::ast::Expr> {
    let whole = file_loc(&s.span());
    let offset = exact_offset(src, &s.span(), s.get_ref());
    let offsets = Offsets::new(s.get_ref());
    let map = move |a: Span, b: Span| match offset {
        Some(o) => Loc::File(o + offsets.byte(a.start()), o + offsets.byte(b.end())),
        None => whole,
    };
    // The parsers recurse into groups: bound the nesting so that no file can exhaust the stack.
    let mut depth = 0usize;
    for c in s.get_ref().chars() {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        if depth > MAX_NESTING {
            errors.push(ModelError::new(
                whole,
                format!(
                    "expression nested more than {MAX_NESTING} levels deep; use `let` bindings"
                ),
            ));
            return None;
        }
    }
    let text = s.get_ref();
    let rejected = match TokenStream::from_str(text) {
        Ok(ts) => {
            let toks: Vec<TokenTree> = ts.clone().into_iter().collect();
            match parse_expr_all(&toks, &map) {
                Ok(e) => return Some(e),
                Err(r) if token_count(&ts) > SYN_FALLBACK_TOKENS => r,
                Err(_) => return syn_expr(text, whole, &map, errors),
            }
        }
        Err(e) if text.len() > 8 * SYN_FALLBACK_TOKENS => {
            let sp = e.span();
            Reject {
                loc: map(sp, sp),
                message: format!("invalid expression: {e}"),
            }
        }
        Err(_) => return syn_expr(text, whole, &map, errors),
    };
    errors.push(rejected.into_error());
    None
}

/// A small expression the parser rejected, through `syn` for its construct-level diagnostics.
fn syn_expr(
    text: &str,
    whole: Loc,
    map: &dyn Fn(Span, Span) -> Loc,
    errors: &mut Vec<ModelError>,
) -> Option<super::ast::Expr> {
    match syn::parse_str::<syn::Expr>(text) {
        Ok(e) => convert_expr(&e, map, errors),
        Err(e) => {
            for e in e {
                let sp = e.span();
                let loc = if text.trim().is_empty() {
                    whole
                } else {
                    map(sp, sp)
                };
                errors.push(ModelError::new(loc, format!("invalid expression: {e}")));
            }
            None
        }
    }
}

/// The location of the text of a TOML string (exact when it has no escapes).
fn string_loc(src: &str, s: &Spanned<String>) -> Loc {
    match exact_offset(src, &s.span(), s.get_ref()) {
        Some(o) => Loc::File(o, o + s.get_ref().len()),
        None => file_loc(&s.span()),
    }
}

/// A coordinate named by a declaration (`angles`, `mrp`), resolved by the lowering.
fn decl_name(src: &str, s: &Spanned<String>) -> Name {
    Name {
        text: s.get_ref().clone(),
        loc: string_loc(src, s),
    }
}

/// The `angles` and `mrp` declarations of a model file.
fn parse_declarations(
    src: &str,
    file: &FileModel,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) {
    if let Some(a) = &file.angles {
        let names = a.get_ref().iter().map(|s| decl_name(src, s)).collect();
        model.angles = Some((names, file_loc(&a.span())));
    }
    let Some(m) = &file.mrp else { return };
    let items = m.get_ref();
    let flat: Vec<Name> = items
        .iter()
        .filter_map(|i| match i.get_ref() {
            MrpItem::Name(n) => Some(decl_name(src, &Spanned::new(i.span(), n.clone()))),
            MrpItem::Block(_) => None,
        })
        .collect();
    if flat.len() == items.len() {
        model.mrp.push((flat, file_loc(&m.span())));
        return;
    }
    for i in items {
        match i.get_ref() {
            MrpItem::Block(b) => {
                let names = b.iter().map(|s| decl_name(src, s)).collect();
                model.mrp.push((names, file_loc(&i.span())));
            }
            MrpItem::Name(_) => errors.push(ModelError::new(
                file_loc(&i.span()),
                "`mrp` is either one block of three names or a list of such blocks, not both",
            )),
        }
    }
}

/// Parse and validate a name given as a TOML string (a plain, non-keyword Rust identifier).
fn parse_name(
    src: &str,
    s: &Spanned<String>,
    what: &str,
    errors: &mut Vec<ModelError>,
) -> Option<Name> {
    let loc = string_loc(src, s);
    match syn::parse_str::<syn::Ident>(s.get_ref()) {
        Ok(id) => Some(Name {
            text: id.to_string(),
            loc,
        }),
        Err(_) => {
            errors.push(ModelError::new(
                loc,
                format!(
                    "invalid {what} name `{}`: expected a Rust identifier (not a keyword)",
                    s.get_ref()
                ),
            ));
            None
        }
    }
}

/// The coordinates; an invalid name still counts as a coordinate (so sizes are checked against M).
fn coords(
    src: &str,
    c: &Spanned<Vec<Spanned<String>>>,
    errors: &mut Vec<ModelError>,
) -> (Vec<Name>, Loc) {
    let names = c
        .get_ref()
        .iter()
        .map(|s| {
            parse_name(src, s, "coordinate", errors).unwrap_or_else(|| Name {
                text: s.get_ref().clone(),
                loc: file_loc(&s.span()),
            })
        })
        .collect();
    (names, file_loc(&c.span()))
}

/// Parse a TOML model file's text into a [`ModelSource`], collecting every error; `None` when the
/// file is not a well-formed model file at all (malformed TOML, unknown keys, wrong value types:
/// the one error serde reports), in which case validation is pointless.
pub fn parse_file(src: &str) -> (Option<ModelSource>, Vec<ModelError>) {
    let mut model = ModelSource::empty(Loc::File(0, 0));
    let mut errors = Vec::new();
    let file: FileModel = match toml::from_str(src) {
        Ok(f) => f,
        Err(e) => {
            let loc = e.span().map_or(Loc::File(0, 0), |s| file_loc(&s));
            // One line: the parser's message may span several.
            let msg = e
                .message()
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join("; ");
            errors.push(ModelError::new(loc, format!("invalid model file: {msg}")));
            return (None, errors);
        }
    };
    model.docs = file.docs.clone();
    if let Some(v) = &file.visibility {
        model.vis = visibility(v, &mut errors);
    }
    model.name = file
        .name
        .as_ref()
        .and_then(|s| parse_name(src, s, "type", &mut errors));
    model.n = file
        .n
        .as_ref()
        .map(|n| (i128::from(*n.get_ref()), file_loc(&n.span())));
    model.coords = file.coords.as_ref().map(|c| coords(src, c, &mut errors));
    parse_declarations(src, &file, &mut model, &mut errors);
    parse_tables(src, &file, &mut model, &mut errors);
    parse_dynamics(src, &file, &mut model, &mut errors);
    if file.name.is_none() {
        errors.push(ModelError::new(
            Loc::File(0, 0),
            "missing key `name` (the Rust type name)",
        ));
    }
    (Some(model), errors)
}

/// The `visibility` key: `"pub"`, `"pub(crate)"` or `"private"`.
fn visibility(v: &Spanned<String>, errors: &mut Vec<ModelError>) -> Visibility {
    match v.get_ref().as_str() {
        "pub" => Visibility::Public,
        "pub(crate)" => Visibility::Crate,
        "private" => Visibility::Private,
        other => {
            errors.push(ModelError::new(
                file_loc(&v.span()),
                format!(
                    "unknown visibility `{other}`; expected \"pub\", \"pub(crate)\" or \"private\""
                ),
            ));
            Visibility::Public
        }
    }
}

/// The `[params]`, `[inputs]` and `[let]` tables, in document order.
fn parse_tables(
    src: &str,
    file: &FileModel,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) {
    for (table, target) in [
        (&file.params, &mut model.params),
        (&file.inputs, &mut model.inputs),
    ] {
        for (k, v) in &table.0 {
            let Some(name) = parse_name(src, k, "declaration", errors) else {
                continue;
            };
            let shape = parse_shape(v.get_ref());
            if shape.is_none() {
                errors.push(ModelError::new(file_loc(&v.span()), bad_shape(v.get_ref())));
            }
            target.push(DeclSrc {
                name,
                shape: shape.map(|p| p.0),
                symmetric: shape.is_some_and(|p| p.1),
            });
        }
    }
    for (k, v) in &file.lets.0 {
        let name = parse_name(src, k, "`let`", errors);
        let e = parse_expr(src, v, errors);
        match (name, e) {
            (Some(name), Some(e)) => model.lets.push((name, e)),
            _ => model.failed.push(k.get_ref().clone()),
        }
    }
}

/// The `[dynamics]` table: T, or J, K and T0, and f.
fn parse_dynamics(
    src: &str,
    file: &FileModel,
    model: &mut ModelSource,
    errors: &mut Vec<ModelError>,
) {
    let Some(d) = &file.dynamics else {
        errors.push(ModelError::new(
            Loc::File(0, 0),
            "missing table `[dynamics]` (with `kinetic_energy` or `mass_matrix`, and `forces`)",
        ));
        model
            .failed
            .extend(["mass_matrix".to_string(), "forces".to_string()]);
        return;
    };
    model.loc = file_loc(&d.span());
    let d = d.get_ref();
    for (key, value, slot) in [
        (
            "kinetic_energy",
            &d.kinetic_energy,
            &mut model.kinetic_energy,
        ),
        ("mass_matrix", &d.mass_matrix, &mut model.mass_matrix),
        ("gyroscopic", &d.gyroscopic, &mut model.gyroscopic),
        ("t0", &d.t0, &mut model.t0),
        ("forces", &d.forces, &mut model.forces),
    ] {
        if let Some(s) = value {
            *slot = parse_expr(src, s, errors);
            if slot.is_none() {
                model.failed.push(key.to_string());
            }
        }
    }
}
