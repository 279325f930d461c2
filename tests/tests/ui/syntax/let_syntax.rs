use cayley_macros::cayley_model;

cayley_model! {
    pub struct LetSyntax;
    coords: [x];
    let a: f64 = x;
    let b = x
    mass_matrix: 1.0;
    forces: a + b;
}

fn main() {}
