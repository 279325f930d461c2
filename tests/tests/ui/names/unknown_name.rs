use cayley_macros::cayley_model;

cayley_model! {
    pub struct Unknown;
    coords: [x];
    params: { m: f64 }
    mass_matrix: m;
    forces: -k * x;
}

fn main() {}
