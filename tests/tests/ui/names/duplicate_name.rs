use cayley_macros::cayley_model;

cayley_model! {
    pub struct Duplicate;
    coords: [x, y];
    params: { m: f64, x: f64 }
    let m = 2.0;
    mass_matrix: m * eye(2);
    forces: vec(x, y);
}

fn main() {}
