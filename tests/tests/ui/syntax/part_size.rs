use cayley_macros::cayley_model;

cayley_model! {
    pub struct Zero;
    coords: [x];
    mass_matrix: 1.0;
    forces: -x;
    max_instrs_per_fn: 0;
}

cayley_model! {
    pub struct Huge;
    coords: [x];
    mass_matrix: 1.0;
    forces: -x;
    max_instrs_per_fn: 5000000;
}

cayley_model! {
    pub struct Negative;
    coords: [x];
    mass_matrix: 1.0;
    forces: -x;
    max_instrs_per_fn: -1;
}

fn main() {}
