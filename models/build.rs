//! Generates Cayley-form code from the model files in `models/` into `OUT_DIR` through the
//! generator's build.rs front end (the spacecraft and the translation go through the
//! `cayley_model!` macro in `src/generated.rs`, so both front ends are exercised for real):
//!
//! - `wheels.rs`: the satellite with three momentum wheels, from `models/wheels.toml`;
//! - `wheels_mrp.rs`: the same satellite with its attitude in modified Rodrigues parameters (the
//!   model for long runs), from `models/wheels_mrp.toml`;
//! - `lanes/spacecraft.rs`: the lane kernel of the spacecraft's fast `rhs` (`SpacecraftLanes<L>`,
//!   from `models/spacecraft.toml`, only the lane items), which campaigns integrate in lockstep,
//!   and `lanes/wheels.rs`, the wheel satellite's (`WheelsLanes<L>`);
//! - `split/wheels.rs`: the same model with every function split into parts of at most
//!   [`SPLIT_PART_SIZE`] statements (fused right-hand sides included), which
//!   `tests/split_kernels.rs` checks against the unsplit code bit for bit; and the same kernels
//!   as C (`split/wheels.{h,c}`), which `tests/c_kernels.rs` compiles with the system C compiler
//!   and checks against the Rust.
//!
//! `wheels.{h,c}` (and `wheels_mrp.{h,c}`) are the models as C (the C emitter does not split), Jacobians included, also
//! checked by `tests/c_kernels.rs`.
//!
//! The operation counts of the generated functions are associated constants of the generated
//! types (`Wheels::RHS_FLOPS`, …), so nothing here re-reads the generated code.

use std::path::PathBuf;
use std::process::ExitCode;

use cayley_codegen::builder::Builder;

/// The part size of the paper's wheel models (and, through its `max_instrs_per_fn` item, of the
/// spacecraft's `cayley_model!`): the largest the generator accepts
/// (`cayley_codegen::model::MAX_PART_SIZE`), so that the Jacobians have as few parts as possible
/// (the spacecraft's 2 instead of 4): each part boundary stores and reloads the values that cross
/// it. Measured with `cayley bench` (interleaved, same run, 2026-12-17): spacecraft
/// `rhs_jacobian` / `rhs` 8.25–8.41× against 8.64–9.02× at the default 1500, wheels 9.1× against
/// 10.2× (unsplit, part size 8000, which crashes rustc in debug builds: 7.0× / 8.3×); with the
/// parts in one dispatch, the spill array local to it, the spacecraft's is 6.8×.
const PAPER_PART_SIZE: usize = 2000;

/// The part size of the split variant: small enough that every kernel of the wheels has several
/// parts (its fused `rhs` has 426 instructions).
const SPLIT_PART_SIZE: usize = 60;

fn run() -> Result<(), String> {
    println!("cargo:rerun-if-changed=build.rs");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
    let out = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    let model = manifest.join("models/wheels.toml");
    Builder::new()
        .model(&model)
        .model(manifest.join("models/wheels_mrp.toml"))
        // Fewer parts for the Jacobians (see PAPER_PART_SIZE).
        .max_instrs_per_fn(PAPER_PART_SIZE)
        // `wheels.{h,c}` with the Jacobians, for `tests/c_kernels.rs`.
        .c_output(true)
        .generate()
        .map_err(|e| e.to_string())?;
    // The lane kernel of the spacecraft's `rhs` for campaigns (`lanes/spacecraft.rs`: only the
    // lane items; the model type itself comes from the `cayley_model!` macro in
    // src/generated.rs, which declares the same model).
    // Likewise the wheel satellite's (`lanes/wheels.rs`; its parameters and inputs per lane),
    // tested against the scalar `Wheels::rhs` bit for bit.
    Builder::new()
        .model(manifest.join("models/spacecraft.toml"))
        .model(&model)
        .lanes_only(true)
        .out_dir(out.join("lanes"))
        .generate()
        .map_err(|e| e.to_string())?;
    Builder::new()
        .model(&model)
        .max_instrs_per_fn(SPLIT_PART_SIZE)
        // The split copy exists to test splitting (its tests compare every function with the
        // unsplit wheels); the Jacobians would triple it without testing anything more.
        .jacobians(false)
        .c_output(true)
        .out_dir(out.join("split"))
        .quiet(true)
        .generate()
        .map_err(|e| e.to_string())?;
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
