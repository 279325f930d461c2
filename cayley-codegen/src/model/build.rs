//! Model files from build.rs: the model job of [`crate::builder::Builder`].
//!
//! ```no_run
//! // In `fn main()` of the build.rs of a crate with `cayley-codegen` as a build-dependency:
//! cayley_codegen::builder::Builder::new()
//!     .model("models/wheels.toml")
//!     .generate()
//!     .unwrap_or_else(|e| panic!("{e}"));
//! ```
//!
//! and in the crate: `include!(concat!(env!("OUT_DIR"), "/wheels.rs"));` (the file is named after
//! the model file's stem). Every model file gets a `cargo:rerun-if-changed` line and every note
//! (e.g. padding with fictitious coordinates) a `cargo:warning` line; the errors of all failing
//! model files are reported together ([`BuildErrors`]).

use std::path::{Path, PathBuf};

use crate::builder::GeneratedFile;
use crate::dynamics::Generated;

use super::error::{Loc, ModelError, ModelErrors};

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

/// Reads, lowers and generates one model file (nothing is written).
pub fn compile_model(path: &Path) -> Result<CompiledModel, ModelErrors> {
    compile_model_with(path, &crate::emit::rust::RustOptions::default())
}

/// [`compile_model`] with emitter options (the part size of [`crate::dynamics::generate_with`]).
pub fn compile_model_with(
    path: &Path,
    opts: &crate::emit::rust::RustOptions,
) -> Result<CompiledModel, ModelErrors> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        ModelErrors::new(vec![ModelError::new(
            Loc::Unknown,
            format!("cannot read the model file: {e}"),
        )])
        .with_file(path, "")
    })?;
    let model = super::lower_model_str(&text, path)?;
    let notes = model.notes.clone();
    let generated = crate::dynamics::generate_with(&model, opts).map_err(|e| {
        ModelErrors::new(vec![ModelError::new(
            Loc::File(0, 0),
            format!("cannot generate code: {e}"),
        )])
        .with_file(path, text.as_str())
    })?;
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
