//! Issue 6's op-count target: the generated fast `rhs` of each of the paper's N = 4 models (the
//! spacecraft through `cayley_model!`, the wheel satellite through build.rs) needs at most 1 000
//! floating-point operations, counted from the generated program at build time; with fused
//! multiply-adds (what runs on a CPU with FMA) they are at most two thirds as many instructions.

use cayley_models::generated::ops::{
    SPACECRAFT_RHS_FLOPS, SPACECRAFT_RHS_FMA_INSTRUCTIONS, WHEELS_RHS_FLOPS,
    WHEELS_RHS_FMA_INSTRUCTIONS,
};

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

#[test]
fn fused_multiply_adds_cut_the_instructions_by_a_third() {
    for (model, flops, instrs) in [
        (
            "spacecraft",
            SPACECRAFT_RHS_FLOPS,
            SPACECRAFT_RHS_FMA_INSTRUCTIONS,
        ),
        ("wheels", WHEELS_RHS_FLOPS, WHEELS_RHS_FMA_INSTRUCTIONS),
    ] {
        println!("{model}: rhs {flops} flops as {instrs} instructions with FMA");
        assert!(
            3 * instrs <= 2 * flops,
            "{model}: {instrs} instructions for {flops} flops"
        );
    }
}
