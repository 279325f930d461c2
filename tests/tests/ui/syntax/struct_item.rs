use cayley_macros::cayley_model;

cayley_model! {
    #[derive(Debug)]
    pub(super) struct Attr;
    coords: [x];
    mass_matrix: 1.0;
    forces: 0.0;
}

fn main() {}
