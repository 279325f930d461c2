use cayley_macros::cayley_model;

cayley_model! {
    /// Every mistake is reported, not just the first.
    pub struct Many;
    n: 2;
    coords: [x, y, x];
    params: { m: f64 }
    let a = z + 1.0;
    let b = a * 2.0;
    mass_matrix: m * eye3();
    forces: vec(x, y) + der(m);
}

fn main() {}
