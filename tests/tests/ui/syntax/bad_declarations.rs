use cayley_macros::cayley_model;

cayley_model! {
    pub struct Decls;
    coords: [x];
    params: { m f64 }
    mass_matrix: m;
    forces: -m * x;
}

fn main() {}
