use cayley_macros::cayley_model;

cayley_model! {
    pub struct Asym;
    coords: [x, y];
    params: { jb: Mat2 }
    mass_matrix: block([[1.0, x], [0.0, 1.0]]);
    forces: jb * vec(x, y);
}

fn main() {}
