//! Issue 6's op-count target: the generated fast `rhs` of each of the paper's N = 4 models (the
//! spacecraft through `cayley_model!`, the wheel satellite through build.rs) needs at most 1 000
//! floating-point operations, counted from the generated program at build time.

use cayley_models::generated::ops::{SPACECRAFT_RHS_FLOPS, WHEELS_RHS_FLOPS};

#[test]
fn the_papers_models_need_at_most_1000_flops_per_rhs() {
    for (model, flops) in [
        ("spacecraft", SPACECRAFT_RHS_FLOPS),
        ("wheels", WHEELS_RHS_FLOPS),
    ] {
        println!("{model}: rhs {flops} flops");
        assert!(
            flops > 100,
            "{model}: {flops} flops cannot be the whole RHS"
        );
        assert!(flops <= 1000, "{model}: rhs needs {flops} flops (> 1 000)");
    }
}
