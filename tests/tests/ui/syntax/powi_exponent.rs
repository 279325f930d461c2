use cayley_macros::cayley_model;

cayley_model! {
    pub struct Powi;
    coords: [x];
    mass_matrix: 1.0 + x.powi(99999999999);
    forces: powi(x, 2.5) + powi(x, x);
}

fn main() {}
