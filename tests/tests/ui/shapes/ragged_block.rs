use cayley_macros::cayley_model;

cayley_model! {
    pub struct Ragged;
    coords: [x, y, z];
    let a = block([[eye(2), vec(x, y)], [zeros(1, 2), eye(2)]]);
    let b = block([[0, 0], [x, 0]]);
    let c = block(eye3());
    mass_matrix: eye3();
    forces: vec3(x, y, z);
}

fn main() {}
