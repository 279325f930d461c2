use cayley_macros::cayley_model;

cayley_model! {
    pub struct Raw;
    coords: [r#x, y];
    let r#type = 1.0;
    let _ = 2.0;
    mass_matrix: eye(2);
    forces: zeros(2);
}

fn main() {}
