use cayley_macros::cayley_model;

cayley_model! {
    pub struct Funcs;
    coords: [x];
    mass_matrix: 1.0;
    forces: -abs(x) + pow(x, 2.0) + d(x);
}

fn main() {}
