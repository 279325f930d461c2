use cayley_macros::cayley_model;

cayley_model! {
    pub struct Empty;
    coords: [];
    mass_matrix: 1.0;
    forces: 0.0;
}

fn main() {}
