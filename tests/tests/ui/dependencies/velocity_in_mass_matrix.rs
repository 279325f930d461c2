use cayley_macros::cayley_model;

cayley_model! {
    pub struct VelJ;
    coords: [x];
    let speed = der(x);
    mass_matrix: 1.0 + speed.powi(2);
    forces: 0.0;
}

fn main() {}
