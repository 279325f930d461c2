//! A small compiletest-style UI harness for `cayley_model!`, used by `tests/ui.rs` instead of
//! trybuild (which builds a separate project and so recompiles the macro and all its dependencies).
//!
//! How it works:
//! - **The compiled macro.** `cayley-tests` depends on `cayley-macros`, so cargo has already built the
//!   proc-macro next to this test binary: `<target>/<profile>/deps/libcayley_macros-<hash>.so`
//!   (`.dylib`/`.dll` elsewhere). [`Toolchain::locate`] finds it from [`std::env::current_exe`];
//!   when several hashes exist (other feature sets or stale builds), the newest file wins, ties
//!   broken by name, and the choice is printed.
//! - **One rustc per case**, in parallel (std threads, at most `available_parallelism`): `$RUSTC`
//!   (or `rustc`) `--edition 2021 --crate-type bin --emit=metadata` (type checking, no codegen,
//!   no linking) `--extern cayley_macros=<.so> -L dependency=<deps>`, human diagnostics without
//!   colour, trybuild's `--diagnostic-width=140 -A dead_code`, run in the crate directory on the
//!   relative path `tests/ui/<family>/<case>.rs`, so locations print as trybuild shows them.
//! - **Every case must fail** with rustc's ordinary error exit (1): a case that compiles, or a
//!   rustc that crashes, fails.
//! - **Normalization** ([`normalize`]) is the subset of trybuild's that our cases meet: rustc's
//!   summary lines ("aborting due to …", "For more information …", "could not compile …") are
//!   dropped, trailing spaces trimmed, repeated blank lines collapsed; locations inside the crate
//!   are shown relative to it, other files of the workspace as `$WORKSPACE/…` and the standard
//!   library as `$RUST/…`, those two without line numbers. The normalized stderr must equal the
//!   case's `.stderr` file exactly.
//! - **Bless**: with `CAYLEY_BLESS=1` (the project's variable) or trybuild's `TRYBUILD=overwrite`,
//!   mismatching or missing `.stderr` files are rewritten instead of failing.
//!
//! One line per case goes straight to the process's stderr (not through libtest's capture), so
//! progress is visible while the suite runs; a mismatch prints a line diff (`-` expected,
//! `+` actual).

use std::ffi::OsString;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::SystemTime;

/// The compiler and the compiled proc-macro every case is checked with.
pub struct Toolchain {
    /// The compiler: `$RUSTC`, or `rustc` from `PATH`.
    rustc: OsString,
    /// The compiled `cayley_macros` proc-macro (the newest in `deps`).
    macros: PathBuf,
    /// The directory of this test binary, where cargo puts every compiled dependency.
    deps: PathBuf,
    /// Where rustc may write its metadata (only a case that compiles has any):
    /// `<target>/<profile>/ui-harness`.
    out: PathBuf,
}

impl Toolchain {
    /// Finds the compiled `cayley_macros` next to the running test binary.
    ///
    /// Errors (one line) when the binary's directory cannot be determined or holds no compiled
    /// `cayley_macros`.
    pub fn locate() -> Result<Self, String> {
        let exe = std::env::current_exe()
            .map_err(|e| format!("cannot locate the test binary (current_exe): {e}"))?;
        let deps = exe
            .parent()
            .ok_or_else(|| format!("the test binary {} has no directory", exe.display()))?
            .to_path_buf();
        let prefix = format!("{}cayley_macros-", std::env::consts::DLL_PREFIX);
        let suffix = std::env::consts::DLL_SUFFIX;
        let entries =
            std::fs::read_dir(&deps).map_err(|e| format!("cannot read {}: {e}", deps.display()))?;
        let mut found: Vec<(SystemTime, PathBuf)> = entries
            .filter_map(Result::ok)
            .filter(|entry| {
                let name = entry.file_name();
                let name = name.to_string_lossy();
                name.starts_with(&prefix) && name.ends_with(suffix)
            })
            .map(|entry| {
                let modified = entry.metadata().and_then(|m| m.modified());
                (modified.unwrap_or(SystemTime::UNIX_EPOCH), entry.path())
            })
            .collect();
        found.sort();
        let (_, macros) = found.pop().ok_or_else(|| {
            format!(
                "no compiled proc-macro {prefix}<hash>{suffix} in {}: run the UI tests through \
                 cargo (`cargo test -p cayley-tests --test ui`), which builds cayley-macros there",
                deps.display()
            )
        })?;
        let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
        let out = deps.parent().unwrap_or(&deps).join("ui-harness");
        Ok(Toolchain {
            rustc,
            macros,
            deps,
            out,
        })
    }

    /// Compiles one case (`rel`, relative to `root`) and returns rustc's exit code (`None` when
    /// killed by a signal) and its stderr.
    fn check(&self, root: &Path, rel: &Path) -> Result<(Option<i32>, String), String> {
        let stem = rel.file_stem().unwrap_or_default().to_string_lossy();
        // One directory per case and root, so that suites over different roots run side by side.
        let mut hasher = std::hash::DefaultHasher::new();
        std::hash::Hash::hash(&root.join(rel), &mut hasher);
        let out_dir = self.out.join(format!(
            "{stem}-{:016x}",
            std::hash::Hasher::finish(&hasher)
        ));
        let mut extern_arg = OsString::from("cayley_macros=");
        extern_arg.push(&self.macros);
        let mut dependency = OsString::from("dependency=");
        dependency.push(&self.deps);
        let output = Command::new(&self.rustc)
            .current_dir(root)
            .args([
                "--edition",
                "2021",
                "--crate-type",
                "bin",
                "--emit=metadata",
            ])
            .args(["--crate-name", &stem.replace('-', "_")])
            .arg("--extern")
            .arg(extern_arg)
            .arg("-L")
            .arg(dependency)
            .args([
                "--error-format=human",
                "--color=never",
                "--diagnostic-width=140",
            ])
            .args(["-A", "dead_code", "--out-dir"])
            .arg(&out_dir)
            .arg(rel)
            .output()
            .map_err(|e| format!("cannot run {}: {e}", self.rustc.to_string_lossy()))?;
        Ok((
            output.status.code(),
            String::from_utf8_lossy(&output.stderr).into_owned(),
        ))
    }
}

/// True when `CAYLEY_BLESS=1` or `TRYBUILD=overwrite` asks to rewrite the `.stderr` files.
pub fn bless_requested() -> bool {
    std::env::var_os("CAYLEY_BLESS").is_some_and(|v| v == "1")
        || std::env::var_os("TRYBUILD").is_some_and(|v| v == "overwrite")
}

/// The cases `<root>/<ui>/<family>/*.rs`, relative to `root`, sorted.
fn collect_cases(root: &Path, ui: &Path) -> Result<Vec<PathBuf>, String> {
    let list = |dir: &Path| -> Result<Vec<PathBuf>, String> {
        let entries =
            std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| Some(e.ok()?.path())).collect();
        paths.sort();
        Ok(paths)
    };
    let mut cases = Vec::new();
    for family in list(&root.join(ui))?.into_iter().filter(|p| p.is_dir()) {
        for case in list(&family)? {
            if case.extension().is_some_and(|e| e == "rs") {
                let rel = case.strip_prefix(root).map_err(|e| e.to_string())?;
                cases.push(rel.to_path_buf());
            }
        }
    }
    if cases.is_empty() {
        return Err(format!("no UI cases {}/*/*.rs", root.join(ui).display()));
    }
    Ok(cases)
}

/// A set of UI cases and how to run them.
pub struct Suite<'a> {
    /// The crate directory: the working directory of rustc, so paths print relative to it.
    pub root: &'a Path,
    /// The directory of the error families, relative to `root` (`tests/ui`).
    pub ui: &'a Path,
    /// Rewrite mismatching or missing `.stderr` files instead of failing.
    pub bless: bool,
    /// Print the progress line of every case (and its diff) to stderr.
    pub print: bool,
}

/// Runs every case under `<root>/<ui>/<family>/*.rs` and returns the failures' one-line
/// descriptions, sorted (empty when every case passed).
///
/// Errors when no case or no compiled macro is found.
pub fn run_suite(suite: &Suite) -> Result<Vec<String>, String> {
    let Suite {
        root,
        ui,
        bless,
        print,
    } = *suite;
    let cases = collect_cases(root, ui)?;
    let toolchain = Toolchain::locate()?;
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZero::get)
        .min(cases.len());
    let report = |text: &str| {
        if print {
            report(text);
        }
    };
    report(&format!(
        "ui: {} cases on {threads} threads with {}{}\n",
        cases.len(),
        toolchain.macros.display(),
        if bless { " (blessing)" } else { "" }
    ));
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                while let Some(rel) = cases.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let (line, failure) = run_case(&toolchain, root, rel, bless);
                    report(&line);
                    if let Some(failure) = failure {
                        failures
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .push(failure);
                    }
                }
            });
        }
    });
    let mut failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    failures.sort();
    Ok(failures)
}

/// Writes `text` to the process's stderr directly, past libtest's output capture.
fn report(text: &str) {
    let mut stderr = std::io::stderr().lock();
    // A closed stderr must not fail the suite; the verdict is the test's result.
    let _ = stderr.write_all(text.as_bytes());
    let _ = stderr.flush();
}

/// Checks one case: returns its report (the `test … ok` line, and a diff or the compiler's
/// output when it fails) and, when it failed, a one-line description.
fn run_case(
    toolchain: &Toolchain,
    root: &Path,
    rel: &Path,
    bless: bool,
) -> (String, Option<String>) {
    let name = rel.to_string_lossy().replace('\\', "/");
    let fail = |why: &str, details: String| {
        let line = format!("test {name} ... FAILED: {why}\n{details}");
        (line, Some(format!("{name}: {why}")))
    };
    let (code, raw) = match toolchain.check(root, rel) {
        Ok(result) => result,
        Err(e) => return fail(&e, String::new()),
    };
    match code {
        Some(0) => return fail("it compiled, but every UI case must fail to compile", raw),
        Some(1) => {}
        other => return fail(&format!("rustc crashed (exit code {other:?})"), raw),
    }
    let actual = normalize(&raw, root);
    let stderr_path = root.join(rel).with_extension("stderr");
    let expected = match std::fs::read_to_string(&stderr_path) {
        Ok(text) => Some(text.replace("\r\n", "\n")),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return fail(&format!("cannot read {}: {e}", stderr_path.display()), raw),
    };
    if expected.as_deref() == Some(actual.as_str()) {
        return (format!("test {name} ... ok\n"), None);
    }
    if bless {
        return match std::fs::write(&stderr_path, &actual) {
            Ok(()) => (format!("test {name} ... blessed\n"), None),
            Err(e) => fail(
                &format!("cannot write {}: {e}", stderr_path.display()),
                actual,
            ),
        };
    }
    match expected {
        None => fail(
            "no .stderr file (run with CAYLEY_BLESS=1 to write it); the actual stderr",
            indent(&actual),
        ),
        Some(expected) => fail(
            "mismatch (-expected +actual; CAYLEY_BLESS=1 rewrites the .stderr)",
            line_diff(&expected, &actual),
        ),
    }
}

/// `text` with every line indented by four spaces.
fn indent(text: &str) -> String {
    text.lines().fold(String::new(), |mut out, line| {
        let _ = writeln!(out, "    {line}");
        out
    })
}

/// True for rustc's summary lines, which trybuild drops too.
fn is_summary_line(line: &str) -> bool {
    const PREFIXES: [&str; 6] = [
        "error: aborting due to ",
        "error: could not compile `",
        "For more information about this error, try `rustc --explain",
        "For more information about an error, try `rustc --explain",
        "Some errors have detailed explanations:",
        "To learn more, run the command again with --verbose.",
    ];
    PREFIXES.iter().any(|p| line.starts_with(p))
}

/// Normalizes rustc's human-readable stderr the way trybuild normalizes the `.stderr` files
/// of these cases; `root` is the directory the case paths are relative to (see the module docs).
pub fn normalize(raw: &str, root: &Path) -> String {
    let slashed = |p: &Path| format!("{}/", p.to_string_lossy().replace('\\', "/"));
    let root_pat = slashed(root);
    let workspace_pat = root.parent().map(slashed);
    let mut out = String::new();
    let mut hiding_numbers = false;
    for line in raw.replace("\r\n", "\n").lines() {
        if is_summary_line(line) {
            continue;
        }
        let mut line = line.trim_end().to_owned();
        if hiding_numbers {
            hiding_numbers = hide_leading_numbers(&mut line);
        }
        let trimmed = line.trim_start();
        if trimmed.starts_with("--> ") || trimmed.starts_with("::: ") {
            let at = line.len() - trimmed.len() + 4;
            line = line.replace('\\', "/");
            hiding_numbers = normalize_location(&mut line, at, &root_pat, workspace_pat.as_deref());
        }
        if line.is_empty() && (out.is_empty() || out.ends_with("\n\n")) {
            continue;
        }
        out.push_str(&line);
        out.push('\n');
    }
    let len = out.trim_end().len();
    out.truncate(len);
    if !out.is_empty() {
        out.push('\n');
    }
    out
}

/// Rewrites the path of a `-->`/`:::` line starting at byte `at`: relative inside the crate
/// (`root`), `$WORKSPACE/…` elsewhere in the workspace, `$RUST/…` in the standard library; the
/// latter two lose their line and column (returns true: hide the snippet's line numbers too).
fn normalize_location(line: &mut String, at: usize, root: &str, workspace: Option<&str>) -> bool {
    let path = line[at..].to_ascii_lowercase();
    if path.starts_with(&root.to_ascii_lowercase()) {
        line.replace_range(at..at + root.len(), "");
        return false;
    }
    let replaced =
        if let Some(ws) = workspace.filter(|ws| path.starts_with(&ws.to_ascii_lowercase())) {
            line.replace_range(at..at + ws.len(), "$WORKSPACE/");
            true
        } else if let Some(pos) = path.find("/rustlib/src/rust/library/") {
            line.replace_range(at..at + pos + "/rustlib/src/rust/library/".len(), "$RUST/");
            true
        } else if path.starts_with("/rustc/")
            && path
                .get(7..47)
                .is_some_and(|h| h.bytes().all(|b| b.is_ascii_hexdigit()))
            && path.get(47..56) == Some("/library/")
        {
            line.replace_range(at..at + 56, "$RUST/");
            true
        } else {
            false
        };
    if replaced {
        // "file.rs:22:29" -> "file.rs"
        for _ in 0..2 {
            let digits = line.bytes().rev().take_while(u8::is_ascii_digit).count();
            if digits == 0 || !line[..line.len() - digits].ends_with(':') {
                break;
            }
            line.truncate(line.len() - digits - 1);
        }
    }
    replaced
}

/// Blanks the line number of a snippet line (`"10 | code"` -> `"   | code"`); returns false when
/// `line` is no longer part of the snippet.
fn hide_leading_numbers(line: &mut String) -> bool {
    let trimmed = line.trim_start_matches([' ', '0', '1', '2', '3', '4', '5', '6', '7', '8', '9']);
    if !(trimmed.starts_with('|') || trimmed.starts_with('.')) {
        return false;
    }
    let n = line.len() - trimmed.len();
    line.replace_range(..n, &" ".repeat(n));
    true
}

/// A line diff of `expected` and `actual` (longest common subsequence): changed lines marked `-`
/// (expected only) and `+` (actual only), with up to two lines of context, gaps shown as `...`.
fn line_diff(expected: &str, actual: &str) -> String {
    let a: Vec<&str> = expected.lines().collect();
    let b: Vec<&str> = actual.lines().collect();
    let mut lcs = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for i in (0..a.len()).rev() {
        for j in (0..b.len()).rev() {
            lcs[i][j] = if a[i] == b[j] {
                lcs[i + 1][j + 1] + 1
            } else {
                lcs[i + 1][j].max(lcs[i][j + 1])
            };
        }
    }
    let mut ops: Vec<(char, &str)> = Vec::new();
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        if i < a.len() && j < b.len() && a[i] == b[j] {
            ops.push((' ', a[i]));
            (i, j) = (i + 1, j + 1);
        } else if i < a.len() && (j == b.len() || lcs[i + 1][j] >= lcs[i][j + 1]) {
            ops.push(('-', a[i]));
            i += 1;
        } else {
            ops.push(('+', b[j]));
            j += 1;
        }
    }
    let changed: Vec<usize> = (0..ops.len()).filter(|&k| ops[k].0 != ' ').collect();
    if changed.is_empty() {
        return "    (the texts differ only in line endings or the final newline)\n".into();
    }
    let near = |k: usize| changed.iter().any(|&c| c.abs_diff(k) <= 2);
    let mut out = String::new();
    let mut gap = false;
    for (k, (mark, text)) in ops.iter().enumerate() {
        if near(k) {
            let _ = writeln!(out, "  {mark} {text}");
            gap = false;
        } else if !gap {
            out.push_str("  ...\n");
            gap = true;
        }
    }
    out
}
