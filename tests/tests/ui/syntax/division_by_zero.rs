use cayley_macros::cayley_model;

cayley_model! {
    pub struct Div;
    coords: [x];
    mass_matrix: 1.0 / 0.0;
    forces: x / (2.0 - 2.0) + inv(zeros(2, 2))[(0, 0)];
}

fn main() {}
