//! Tidy checks of the generator's own rules, in the style of rust-analyzer's tidy tests: they
//! read the source tree as text.
//!
//! - Every module starts with a `//!` doc comment.
//! - **Stage order**: the top-level modules are the pipeline's stages, in order
//!   ([`STAGES`]); a module may use (`crate::…`) its own stage and earlier ones only, so the
//!   pipeline has no cycle and the only module that chains all stages is the driver.
//! - **Function size**: no function is longer than [`MAX_FN_LINES`] lines, except data tables
//!   and the functions named in [`LONG_FUNCTIONS`] (known debt, each with its current length as
//!   a ceiling: the list may only shrink; it is empty).

use std::path::{Path, PathBuf};

/// The stages of the pipeline, in order (see ARCHITECTURE.md).
const STAGES: &[&str] = &[
    "expr",
    "linalg",
    "program",
    "emit",
    "kinematics",
    "model",
    "dynamics",
    "compile",
    "builder",
];

/// Longest function body, in lines (signature to closing brace).
const MAX_FN_LINES: usize = 120;

/// Known functions over [`MAX_FN_LINES`]: `(file, fn name, ceiling)`.
const LONG_FUNCTIONS: &[(&str, &str, usize)] = &[];

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn src() -> (PathBuf, Vec<PathBuf>) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&root, &mut files);
    files.sort();
    (root, files)
}

/// The stage of a source file: its top-level module.
fn stage_of(root: &Path, file: &Path) -> Option<usize> {
    let rel = file.strip_prefix(root).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?;
    let name = first.trim_end_matches(".rs");
    STAGES.iter().position(|s| *s == name)
}

#[test]
fn every_module_starts_with_a_doc_comment() {
    let (_, files) = src();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            text.trim_start().starts_with("//!"),
            "{} does not start with a `//!` module doc",
            f.display()
        );
    }
}

#[test]
fn no_module_uses_a_later_stage() {
    let (root, files) = src();
    let mut bad = Vec::new();
    for f in &files {
        let Some(own) = stage_of(&root, f) else {
            continue;
        };
        let text = std::fs::read_to_string(f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for (i, _) in code.match_indices("crate::") {
                let rest = &code[i + "crate::".len()..];
                let target: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if let Some(t) = STAGES.iter().position(|s| *s == target) {
                    if t > own {
                        bad.push(format!(
                            "{}:{}: stage `{}` uses later stage `{}`",
                            f.strip_prefix(&root).unwrap().display(),
                            n + 1,
                            STAGES[own],
                            STAGES[t]
                        ));
                    }
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "imports against the stage order:\n{}",
        bad.join("\n")
    );
}

/// The text with comments, string and char literals blanked out (line breaks kept), so that
/// braces can be counted.
fn code_only(text: &str) -> String {
    let b: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let keep_newlines = |s: &[char], out: &mut String| {
        out.extend(s.iter().map(|&c| if c == '\n' { '\n' } else { ' ' }))
    };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            let end = (i..b.len()).find(|&j| b[j] == '\n').unwrap_or(b.len());
            keep_newlines(&b[i..end], &mut out);
            i = end;
        } else if c == 'r'
            && (next == Some('"') || next == Some('#'))
            && (i == 0 || !b[i - 1].is_alphanumeric())
        {
            // Raw string r#…"…"#…
            let mut j = i + 1;
            let mut hashes = 0;
            while j < b.len() && b[j] == '#' {
                hashes += 1;
                j += 1;
            }
            if j < b.len() && b[j] == '"' {
                let mut k = j + 1;
                loop {
                    if k >= b.len() {
                        break;
                    }
                    if b[k] == '"'
                        && b[k + 1..]
                            .iter()
                            .take(hashes)
                            .filter(|&&h| h == '#')
                            .count()
                            == hashes
                    {
                        k += 1 + hashes;
                        break;
                    }
                    k += 1;
                }
                keep_newlines(&b[i..k.min(b.len())], &mut out);
                i = k;
            } else {
                out.push(c);
                i += 1;
            }
        } else if c == '"' {
            let mut k = i + 1;
            while k < b.len() && b[k] != '"' {
                if b[k] == '\\' {
                    k += 1;
                }
                k += 1;
            }
            keep_newlines(&b[i..(k + 1).min(b.len())], &mut out);
            i = k + 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}'), not a lifetime.
            let close = if next == Some('\\') {
                (i + 2..b.len().min(i + 12)).find(|&j| b[j] == '\'')
            } else if b.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match close {
                Some(e) => {
                    keep_newlines(&b[i..=e], &mut out);
                    i = e + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// `(name, first line, lines)` of every `fn` item, found by brace matching from its signature.
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let code = code_only(text);
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let sig = ["fn ", "pub fn ", "pub(crate) fn ", "pub(super) fn "]
            .iter()
            .find_map(|p| t.strip_prefix(p));
        let Some(rest) = sig else { continue };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // From the signature to the line where the braces opened after it balance again (a
        // `;` before any brace: a declaration without body).
        let (mut depth, mut opened) = (0i64, false);
        'lines: for (j, body) in lines.iter().enumerate().skip(i) {
            for c in body.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    ';' if !opened => break 'lines,
                    _ => {}
                }
            }
            if opened && depth <= 0 {
                out.push((name.clone(), i + 1, j - i + 1));
                break;
            }
        }
    }
    out
}

#[test]
fn no_function_is_longer_than_the_limit() {
    let (root, files) = src();
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&root).unwrap().display().to_string();
        let text = std::fs::read_to_string(f).unwrap();
        for (name, line, len) in functions(&text) {
            if len <= MAX_FN_LINES {
                continue;
            }
            match LONG_FUNCTIONS
                .iter()
                .find(|(file, n, _)| *file == rel && *n == name)
            {
                Some(&(_, _, ceiling)) if len <= ceiling => {}
                Some(&(_, _, ceiling)) => bad.push(format!(
                    "{rel}:{line}: `{name}` grew to {len} lines (ceiling {ceiling})"
                )),
                None => bad.push(format!("{rel}:{line}: `{name}` has {len} lines")),
            }
        }
    }
    assert!(
        bad.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        bad.join("\n")
    );
}
