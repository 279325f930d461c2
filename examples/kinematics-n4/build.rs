//! Generates the Cayley kinematics this crate includes: everything for N = 4 (the crate's
//! subject), and A(q) and q̇ = A(q)ω for N = 3..8 (used by the benchmark against the generic
//! reference). Files go to OUT_DIR and are rewritten only when their content changes.

use cayley_codegen::builder::Builder;
use cayley_codegen::kinematics::Item;

fn main() {
    let mut b = Builder::new().kinematics(4).c_output(true);
    for n in [3, 5, 6, 7, 8] {
        b = b.kinematics_items(n, &[Item::AMatrix, Item::QdotFromOmega]);
    }
    if let Err(e) = b.generate() {
        // A build script reports errors by failing with a message.
        eprintln!("cayley code generation failed: {e}");
        std::process::exit(1);
    }
}
