//! The models crate's integration tests, in one test binary (one link of the crate and its
//! generated kernels; rust-analyzer's rule). The counting-allocator test `zero_alloc` stays a
//! binary of its own: its `#[global_allocator]` would count every other test's allocations.
//!
//! Each module checks one claim against an independent computation: the two formulations agree,
//! the paper's step counts, the closed forms and conservation laws, the generated kernels against
//! the generic reference, long runs, the scenario files and the `cayley` CLI. The tests that set
//! the process-wide FMA policy are in `tests/fma_policy/`.

mod cli;
mod formulations_agree;
mod generated_vs_generic;
mod long_runs;
mod op_counts;
mod paper_step_counts;
mod scenario_files;
mod spacecraft_jacobi;
mod spacecraft_orbit;
mod translation_closed_form;
mod wheels_conservation;
