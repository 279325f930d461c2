use cayley_macros::cayley_model;

cayley_model! {
    pub struct DerParam;
    coords: [x];
    params: { ja: f64 }
    inputs: { u: f64 }
    mass_matrix: 1.0;
    forces: der(ja) + der(u) + der(der(x)) + der(2.0 * ja);
}

fn main() {}
