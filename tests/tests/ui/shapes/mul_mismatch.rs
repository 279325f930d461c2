use cayley_macros::cayley_model;

cayley_model! {
    pub struct Mul;
    coords: [x, y];
    params: { a: Mat3, v: Vec2 }
    let w = a * v;
    mass_matrix: eye(2);
    forces: vec(x, y);
}

fn main() {}
