use cayley_macros::cayley_model;

cayley_model! {
    pub struct Dot;
    coords: [x, y, z];
    let s = dot(x, vec3(x, y, z));
    let c = cross(vec(x, y), vec(y, x));
    mass_matrix: eye3();
    forces: vec3(x, y, z) * vec3(x, y, z);
}

fn main() {}
