use cayley_macros::cayley_model;

cayley_model! {
    pub struct Add;
    coords: [x, y, z];
    mass_matrix: eye3() + 1.0;
    forces: vec3(x, y, z) - vec(x, y) + vec3(x, y, z) / vec3(x, y, z);
}

fn main() {}
