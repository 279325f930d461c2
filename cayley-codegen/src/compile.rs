//! The pipeline driver: the only module that chains the stages, in the style of Cranelift ISLE's
//! `compile.rs`.
//!
//! ```text
//! model text ─► model (parse, validate, lower) ─► dynamics (derive Table 2 / the fast route)
//!            ─► program passes (CSE, fusion, split) and emit (Rust text, C) ─► code
//! ```
//!
//! - [`generate_tokens`] / [`expand_macro`]: the body of `cayley_model!` (the proc-macro calls
//!   [`expand_macro`]);
//! - [`generate_model_str`] / [`compile_model_file`]: a TOML model file's text or path;
//! - [`compile_model`] / [`compile_model_with`]: a model file for [`crate::builder::Builder`]
//!   (with the emitter's options, e.g. the part size).
//!
//! Every front-end error comes back as [`ModelErrors`] with its span or line:column; a model the
//! generator refuses is reported the same way.

use std::path::{Path, PathBuf};

use proc_macro2::TokenStream;

use crate::dynamics::{generate_with, DynamicsError, Generated};
use crate::emit::rust::RustOptions;
use crate::model::{lower_macro, lower_model_str, Loc, ModelError, ModelErrors};

/// One generated file, in memory.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GeneratedFile {
    /// File name relative to the output directory.
    pub name: String,
    /// Content.
    pub content: String,
}

/// One compiled model file.
#[derive(Clone, Debug)]
pub struct CompiledModel {
    /// The model file.
    pub path: PathBuf,
    /// The generated Rust file (`<stem>.rs`).
    pub file: GeneratedFile,
    /// The generated code and its per-function operation counts.
    pub generated: Generated,
    /// Notes for the user (padding, …).
    pub notes: Vec<String>,
}

/// The errors of every model file that failed (rendered one file after the other).
#[derive(Clone, Debug, thiserror::Error)]
#[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n"))]
pub struct BuildErrors(pub Vec<ModelErrors>);

/// The generator's refusal of a lowered model as model errors (at `loc`).
fn generation_errors(e: DynamicsError, loc: Loc) -> ModelErrors {
    ModelErrors::new(vec![ModelError::new(
        loc,
        format!("cannot generate code: {e}"),
    )])
}

/// Reads a model file, as model errors when it cannot be read.
fn read(path: &Path) -> Result<String, ModelErrors> {
    std::fs::read_to_string(path).map_err(|e| {
        ModelErrors::new(vec![ModelError::new(
            Loc::Unknown,
            format!("cannot read the model file: {e}"),
        )])
        .with_file(path, "")
    })
}

/// Parse, validate, lower and generate a TOML model file's text (`path` only for messages).
pub fn generate_model_str(text: &str, path: impl AsRef<Path>) -> Result<Generated, ModelErrors> {
    generate_model_str_with(text, path, &RustOptions::default())
}

/// [`generate_model_str`] with the emitter's options.
pub fn generate_model_str_with(
    text: &str,
    path: impl AsRef<Path>,
    opts: &RustOptions,
) -> Result<Generated, ModelErrors> {
    let model = lower_model_str(text, path.as_ref())?;
    generate_with(&model, opts)
        .map_err(|e| generation_errors(e, Loc::File(0, 0)).with_file(path.as_ref(), text))
}

/// Compile a TOML model file to Rust source (`@generated`).
///
/// Errors carry the file, line, column and snippet of every mistake (their `Display` renders
/// them like rustc does).
pub fn compile_model_file(path: impl AsRef<Path>) -> Result<String, ModelErrors> {
    let path = path.as_ref();
    generate_model_str(&read(path)?, path).map(|g| g.code)
}

/// Parse, validate, lower and generate the body of a `cayley_model!` invocation (with the part
/// size of its `max_instrs_per_fn` item and the `table2`, `jacobians` and `stm` switches, if any).
pub fn generate_tokens(body: TokenStream) -> Result<Generated, ModelErrors> {
    let (model, settings) = lower_macro(body)?;
    let mut opts = RustOptions::default();
    if let Some(k) = settings.max_instrs_per_fn {
        opts.max_instrs_per_fn = k;
    }
    if let Some(on) = settings.table2 {
        opts.table2 = on;
    }
    if let Some(on) = settings.jacobians {
        opts.jacobians = on;
    }
    if let Some(on) = settings.stm {
        opts.stm = on;
    }
    let site = proc_macro2::Span::call_site();
    generate_with(&model, &opts).map_err(|e| generation_errors(e, Loc::Tokens(site, site)))
}

/// The expansion of `cayley_model! { body }`: the generated code, or one `compile_error!` per
/// mistake at its span (no generated tokens at all when there is any mistake).
pub fn expand_macro(body: TokenStream) -> TokenStream {
    match generate_tokens(body) {
        Ok(g) => g.into_tokens(),
        Err(e) => e.to_compile_errors(),
    }
}

/// Reads, lowers and generates one model file (nothing is written).
pub fn compile_model(path: &Path) -> Result<CompiledModel, ModelErrors> {
    compile_model_with(path, &RustOptions::default())
}

/// [`compile_model`] with the emitter's options (the part size of
/// [`crate::dynamics::generate_with`]).
pub fn compile_model_with(path: &Path, opts: &RustOptions) -> Result<CompiledModel, ModelErrors> {
    let text = read(path)?;
    let model = lower_model_str(&text, path)?;
    let notes = model.notes.clone();
    let generated = generate_with(&model, opts)
        .map_err(|e| generation_errors(e, Loc::File(0, 0)).with_file(path, text.as_str()))?;
    let stem = path
        .file_stem()
        .map_or_else(|| "model".to_string(), |s| s.to_string_lossy().into_owned());
    let file = GeneratedFile {
        name: format!("{stem}.rs"),
        content: generated.code.clone(),
    };
    Ok(CompiledModel {
        path: path.to_path_buf(),
        file,
        generated,
        notes,
    })
}
