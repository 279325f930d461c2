use cayley_macros::cayley_model;

cayley_model! {
    pub struct Size;
    coords: [x, y, z];
    mass_matrix: eye(2);
    forces: vec(x, y);
}

fn main() {}
