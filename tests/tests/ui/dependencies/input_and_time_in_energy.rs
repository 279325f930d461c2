use cayley_macros::cayley_model;

cayley_model! {
    pub struct InputJ;
    coords: [x];
    inputs: { u: f64 }
    mass_matrix: 1.0 + u;
    gyroscopic: t;
    forces: u;
}

fn main() {}
