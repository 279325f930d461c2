use cayley_macros::cayley_model;

cayley_model! {
    pub struct Later;
    coords: [x];
    let b = 2.0 * a;
    let a = x.powi(2);
    let c = c + 1.0;
    mass_matrix: 1.0 + b;
    forces: -x;
}

fn main() {}
