//! The generator's integration tests, in one test binary (one link; rust-analyzer's rule). One
//! module per concern, named after the pipeline stage it checks: `expr_*` the DAG, `program_*`
//! the straight-line programs, `emit_*` the printers, `kinematics_*`/`golden_*` the χ/A(q)
//! expansion, `model_*` the two front ends and the model checks, `dynamics_*` the Cayley-form
//! right-hand sides, `builder_*` the build.rs API, and `tidy` the source rules.

mod builder_files;
mod dynamics_generate;
mod emit_api;
mod emit_compiled;
mod expr_properties;
mod golden_kinematics;
mod kinematics_reference;
mod model_build;
mod model_declarations;
mod model_file_errors;
mod model_frontends;
mod model_fuzz;
mod model_long_expressions;
mod model_lowering;
mod model_semantics;
mod program_properties;
mod tidy;
mod trig_models;
