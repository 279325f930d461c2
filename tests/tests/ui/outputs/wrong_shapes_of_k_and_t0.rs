use cayley_macros::cayley_model;

cayley_model! {
    pub struct KT0;
    coords: [x, y];
    mass_matrix: eye(2);
    gyroscopic: x;
    t0: vec(x, y);
    forces: vec(x, y);
}

fn main() {}
