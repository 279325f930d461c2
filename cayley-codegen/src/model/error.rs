//! Errors of the model front ends: every mistake is reported with its location, all of them at
//! once.
//!
//! A [`Loc`] is either a token range of the macro input (rendered by the macro as a
//! `compile_error!` on that range) or a byte range of a model file (rendered as
//! `path:line:column` with the offending snippet underlined).

use std::fmt;
use std::path::PathBuf;

use proc_macro2::{Ident, Span, TokenStream, TokenTree};

/// Where a piece of model text came from.
#[derive(Clone, Copy, Debug)]
pub enum Loc {
    /// A token range of a macro invocation (first and last token).
    Tokens(Span, Span),
    /// A byte range `start..end` of a model file.
    File(usize, usize),
    /// No better location is known (e.g. a required item missing from a whole file).
    Unknown,
}

impl Loc {
    /// The location covering `self` through `other` (same kind), else `self`.
    pub fn to(self, other: Loc) -> Loc {
        match (self, other) {
            (Loc::Tokens(a, _), Loc::Tokens(_, b)) => Loc::Tokens(a, b),
            (Loc::File(a, _), Loc::File(_, b)) => Loc::File(a, b.max(a)),
            (Loc::Unknown, o) => o,
            (s, _) => s,
        }
    }
}

/// One mistake in a model.
#[derive(Clone, Debug)]
pub struct ModelError {
    /// Where the mistake is.
    pub loc: Loc,
    /// What is wrong (one sentence, names in backticks).
    pub message: String,
}

impl ModelError {
    /// A new error at `loc`.
    pub fn new(loc: Loc, message: impl Into<String>) -> Self {
        ModelError {
            loc,
            message: message.into(),
        }
    }
}

/// A position in a model file, 1-based line and column (columns count characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LineCol {
    /// 1-based line.
    pub line: usize,
    /// 1-based column (in characters).
    pub column: usize,
}

/// All mistakes found in a model (never empty when returned as an error).
#[derive(Clone, Debug, thiserror::Error)]
pub struct ModelErrors {
    /// The mistakes, in source order where known.
    pub errors: Vec<ModelError>,
    /// The model file, for file models.
    pub path: Option<PathBuf>,
    /// The model file's text, for file models (used to render line, column and snippet).
    pub source_text: Option<String>,
}

impl ModelErrors {
    /// Errors of a token (macro) model.
    pub fn new(errors: Vec<ModelError>) -> Self {
        ModelErrors {
            errors,
            path: None,
            source_text: None,
        }
    }

    /// Attach the model file these errors refer to.
    /// File errors are sorted by position (errors without a position last).
    pub fn with_file(mut self, path: impl Into<PathBuf>, text: impl Into<String>) -> Self {
        self.errors.sort_by_key(|e| match e.loc {
            Loc::File(start, _) => start,
            _ => usize::MAX,
        });
        self.path = Some(path.into());
        self.source_text = Some(text.into());
        self
    }

    /// Line and column of error `i` in the model file (None for token or unknown locations).
    pub fn line_col(&self, i: usize) -> Option<LineCol> {
        let text = self.source_text.as_deref()?;
        match self.errors.get(i)?.loc {
            Loc::File(start, _) => Some(line_col(text, start)),
            _ => None,
        }
    }

    /// The errors as `compile_error!` invocations on their spans (for the proc-macro).
    pub fn to_compile_errors(&self) -> TokenStream {
        let mut out = TokenStream::new();
        for e in &self.errors {
            let (a, b) = match e.loc {
                Loc::Tokens(a, b) => (a, b),
                _ => (Span::call_site(), Span::call_site()),
            };
            let range: TokenStream = [
                TokenTree::Ident(Ident::new("a", a)),
                TokenTree::Ident(Ident::new("b", b)),
            ]
            .into_iter()
            .collect();
            out.extend(syn::Error::new_spanned(range, &e.message).to_compile_error());
        }
        out
    }
}

/// 1-based line and column (in characters) of byte offset `at` in `text`.
pub fn line_col(text: &str, at: usize) -> LineCol {
    let at = at.min(text.len());
    let before = &text[..floor_char_boundary(text, at)];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    LineCol {
        line,
        column: before[line_start..].chars().count() + 1,
    }
}

/// Longest snippet line shown, in characters: a longer line is cut to a window around the error.
const SNIPPET_CHARS: usize = 120;

/// The part of `line` to show for an error at character `col` spanning `width` characters: the
/// text (with `…` where it was cut), the padding before the caret and the caret's width.
fn snippet(line: &str, col: usize, width: usize) -> (String, usize, usize) {
    let chars: Vec<char> = line.chars().collect();
    if chars.len() <= SNIPPET_CHARS {
        return (line.to_string(), col, width);
    }
    let from = col.saturating_sub(SNIPPET_CHARS / 3).min(chars.len());
    let to = (from + SNIPPET_CHARS).min(chars.len());
    let mut shown = String::new();
    if from > 0 {
        shown.push('…');
    }
    shown.extend(&chars[from..to]);
    if to < chars.len() {
        shown.push('…');
    }
    let pad = col - from + usize::from(from > 0);
    (shown, pad, width.min(to.saturating_sub(col)).max(1))
}

fn floor_char_boundary(text: &str, mut at: usize) -> usize {
    while at > 0 && !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

impl fmt::Display for ModelErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path.as_ref().map(|p| p.display().to_string());
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            match (e.loc, self.source_text.as_deref()) {
                (Loc::File(start, end), Some(text)) => {
                    let lc = line_col(text, start);
                    let p = path.as_deref().unwrap_or("<model>");
                    writeln!(f, "{p}:{}:{}: error: {}", lc.line, lc.column, e.message)?;
                    let line_start = text[..floor_char_boundary(text, start)]
                        .rfind('\n')
                        .map_or(0, |i| i + 1);
                    let line_end = text[line_start..]
                        .find('\n')
                        .map_or(text.len(), |i| line_start + i);
                    let line = text[line_start..line_end].trim_end_matches('\r');
                    let width = text[floor_char_boundary(text, start)
                        ..floor_char_boundary(text, end.min(line_end))]
                        .chars()
                        .count()
                        .max(1);
                    let gutter = lc.line.to_string().len();
                    let (shown, pad, width) = snippet(line, lc.column - 1, width);
                    writeln!(f, "{:gutter$} |", "")?;
                    writeln!(f, "{} | {shown}", lc.line)?;
                    write!(
                        f,
                        "{:gutter$} | {}{}",
                        "",
                        " ".repeat(pad),
                        "^".repeat(width)
                    )?;
                }
                _ => {
                    let p = path
                        .as_deref()
                        .map(|p| format!("{p}: "))
                        .unwrap_or_default();
                    write!(f, "{p}error: {}", e.message)?;
                }
            }
        }
        Ok(())
    }
}
