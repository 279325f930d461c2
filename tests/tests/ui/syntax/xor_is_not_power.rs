use cayley_macros::cayley_model;

cayley_model! {
    pub struct Xor;
    coords: [x];
    mass_matrix: 1.0 + x^2;
    forces: x % 2.0;
}

fn main() {}
