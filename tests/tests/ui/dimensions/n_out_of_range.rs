use cayley_macros::cayley_model;

cayley_model! {
    pub struct Big;
    n: 11;
    coords: [x];
    mass_matrix: 1.0;
    forces: 0.0;
}

cayley_model! {
    pub struct Tiny;
    n: 1;
    coords: [x];
    mass_matrix: 1.0;
    forces: 0.0;
}

fn main() {}
