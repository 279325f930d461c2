use cayley_macros::cayley_model;

cayley_model! {
    pub struct Items;
    coords: [x];
    params: { m: Vec0, j: Tensor3 }
    masss_matrix: 1.0;
    mass_matrix: 1.0;
    forces: 0.0;
}

fn main() {}
