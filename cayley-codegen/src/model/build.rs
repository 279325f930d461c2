//! Model files from build.rs: compile TOML models into `OUT_DIR`.
//!
//! ```no_run
//! // In `fn main()` of the build.rs of a crate with `cayley-codegen` as a build-dependency:
//! cayley_codegen::model::ModelBuild::new()
//!     .model("models/wheels.toml")
//!     .generate()
//!     .unwrap_or_else(|e| panic!("{e}"));
//! ```
//!
//! and in the crate: `include!(concat!(env!("OUT_DIR"), "/wheels.rs"));` (the file is named after
//! the model file's stem). Files are written only when their content changed; every model file
//! gets a `cargo:rerun-if-changed` line and every note (e.g. padding with fictitious coordinates)
//! a `cargo:warning` line.

use std::path::{Path, PathBuf};

use crate::builder::{write_if_changed, GeneratedFile};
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

/// Compiles TOML model files into Rust files (for build.rs).
#[derive(Clone, Debug, Default)]
pub struct ModelBuild {
    models: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    quiet: bool,
}

impl ModelBuild {
    /// No models yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a model file (relative paths are relative to the build script's working directory,
    /// the package root).
    pub fn model(mut self, path: impl Into<PathBuf>) -> Self {
        self.models.push(path.into());
        self
    }

    /// Writes into `dir` instead of `OUT_DIR`.
    pub fn out_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.out_dir = Some(dir.into());
        self
    }

    /// Do not print `cargo:` lines (outside build scripts).
    pub fn quiet(mut self, quiet: bool) -> Self {
        self.quiet = quiet;
        self
    }

    /// Compiles every model in memory; all errors of all files are returned together.
    pub fn render(&self) -> Result<Vec<CompiledModel>, Vec<ModelErrors>> {
        let mut out = Vec::new();
        let mut errors = Vec::new();
        for path in &self.models {
            match compile_one(path) {
                Ok(c) => out.push(c),
                Err(e) => errors.push(e),
            }
        }
        if errors.is_empty() {
            Ok(out)
        } else {
            Err(errors)
        }
    }

    /// Compiles every model and writes the files whose content changed; returns what was compiled.
    pub fn generate(&self) -> Result<Vec<CompiledModel>, BuildErrors> {
        if !self.quiet {
            for p in &self.models {
                println!("cargo:rerun-if-changed={}", p.display());
            }
        }
        let compiled = self.render().map_err(BuildErrors)?;
        let dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => std::env::var_os("OUT_DIR")
                .map(PathBuf::from)
                .ok_or_else(|| {
                    single(
                        Loc::Unknown,
                        "no output directory: OUT_DIR is not set (call `out_dir` outside build.rs)",
                    )
                })?,
        };
        std::fs::create_dir_all(&dir)
            .map_err(|e| single(Loc::Unknown, format!("creating {}: {e}", dir.display())))?;
        for c in &compiled {
            let path = dir.join(&c.file.name);
            write_if_changed(&path, &c.file.content)
                .map_err(|e| single(Loc::Unknown, format!("writing {}: {e}", path.display())))?;
            if !self.quiet {
                for n in &c.notes {
                    println!("cargo:warning={}: {n}", c.path.display());
                }
            }
        }
        Ok(compiled)
    }
}

/// The errors of every model file that failed (rendered one file after the other).
#[derive(Clone, Debug, thiserror::Error)]
#[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n"))]
pub struct BuildErrors(pub Vec<ModelErrors>);

fn single(loc: Loc, msg: impl Into<String>) -> BuildErrors {
    BuildErrors(vec![ModelErrors::new(vec![ModelError::new(loc, msg)])])
}

fn compile_one(path: &Path) -> Result<CompiledModel, ModelErrors> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        ModelErrors::new(vec![ModelError::new(
            Loc::Unknown,
            format!("cannot read the model file: {e}"),
        )])
        .with_file(path, "")
    })?;
    let model = super::lower_model_str(&text, path)?;
    let notes = model.notes.clone();
    let generated = crate::dynamics::generate(&model).map_err(|e| {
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
