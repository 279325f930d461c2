use cayley_macros::cayley_model;

cayley_model! {
    pub struct Small;
    n: 3;
    coords: [a, b, c, d];
    mass_matrix: eye(4);
    forces: zeros(4);
}

fn main() {}
