use cayley_macros::cayley_model;

cayley_model! {
    pub struct Lit;
    coords: [x];
    mass_matrix: "one";
    forces: true + 'c' + 1.0f32;
}

fn main() {}
