//! Generates Cayley-form code from the model files in `models/` into `OUT_DIR`:
//!
//! - `wheels.rs`: the satellite with three momentum wheels, from `models/wheels.toml` (the build.rs
//!   path of the generator; the spacecraft and the translation go through the `cayley_model!`
//!   macro in `src/generated.rs`, so both front ends are exercised for real);
//! - `generated_ops.rs`: the operation counts of the generated fast `rhs` of every model, used by
//!   `cayley bench` to report flops. For the macro models they are counted from the very bodies of
//!   the `cayley_model!` invocations in `src/generated.rs` (parsed here with syn and generated with
//!   the same `cayley_codegen` call the macro makes), so they describe the code that is compiled.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use cayley_codegen::builder::Builder;
use cayley_codegen::dynamics::Generated;
use cayley_codegen::model::generate_tokens;
use cayley_codegen::program::OpCounts;

/// The `cayley_model!` bodies in `src/generated.rs`, generated as the macro does: (module, code).
fn macro_models(manifest: &Path) -> Result<Vec<(String, Generated)>, String> {
    let path = manifest.join("src/generated.rs");
    println!("cargo:rerun-if-changed={}", path.display());
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let file = syn::parse_file(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = Vec::new();
    for item in &file.items {
        let syn::Item::Mod(m) = item else { continue };
        for inner in m.content.iter().flat_map(|(_, items)| items) {
            if let syn::Item::Macro(mac) = inner {
                if mac
                    .mac
                    .path
                    .segments
                    .last()
                    .is_some_and(|s| s.ident == "cayley_model")
                {
                    let g = generate_tokens(mac.mac.tokens.clone()).map_err(|e| e.to_string())?;
                    out.push((m.ident.to_string(), g));
                }
            }
        }
    }
    Ok(out)
}

fn run() -> Result<(), String> {
    println!("cargo:rerun-if-changed=build.rs");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
    let out = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    // The build.rs path of the generator: writes `wheels.rs` into OUT_DIR.
    let report = Builder::new()
        .model(manifest.join("models/wheels.toml"))
        .generate()
        .map_err(|e| e.to_string())?;
    let wheels = report
        .functions
        .iter()
        .find(|f| f.file == "wheels.rs" && f.name == "rhs")
        .map(|f| (f.ops, f.fused))
        .ok_or("models/wheels.toml: no `rhs` generated")?;
    // (flops, floating-point instructions with multiply-adds) of a fast `rhs`.
    let counts = |(ops, fused): (OpCounts, Option<OpCounts>)| {
        (ops.flops(), fused.unwrap_or(ops).instructions())
    };
    let consts = |name: &str, what: &str, (flops, instrs): (usize, usize)| {
        format!(
            "/// Floating-point operations of the generated fast `rhs` of {what}.\n\
             pub const {name}_RHS_FLOPS: usize = {flops};\n\
             /// Floating-point instructions of the same `rhs` with fused multiply-adds.\n\
             pub const {name}_RHS_FMA_INSTRUCTIONS: usize = {instrs};\n"
        )
    };
    let mut ops = consts("WHEELS", "`models/wheels.toml`", counts(wheels));
    for (module, g) in macro_models(&manifest)? {
        let f = g
            .functions
            .iter()
            .find(|f| f.name == "rhs")
            .ok_or_else(|| format!("{}: no `rhs` generated", g.name))?;
        ops.push_str(&consts(
            &module.to_uppercase(),
            &format!("the `cayley_model!` in `generated::{module}`"),
            counts((f.ops, f.fused)),
        ));
    }
    let path = out.join("generated_ops.rs");
    if std::fs::read_to_string(&path).ok().as_deref() != Some(ops.as_str()) {
        std::fs::write(&path, ops).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("cayley-models build.rs: {e}");
            ExitCode::FAILURE
        }
    }
}
