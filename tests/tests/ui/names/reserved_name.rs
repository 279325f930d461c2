use cayley_macros::cayley_model;

cayley_model! {
    pub struct Reserved;
    coords: [t];
    params: { pi: f64 }
    mass_matrix: 1.0;
    forces: 0.0;
}

fn main() {}
