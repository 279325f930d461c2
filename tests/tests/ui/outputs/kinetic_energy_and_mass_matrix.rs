use cayley_macros::cayley_model;

// T given twice: as `kinetic_energy` and as `mass_matrix`.
cayley_model! {
    pub struct Twice;
    coords: [x];
    params: { m: f64 }
    kinetic_energy: 0.5 * m * der(x).powi(2);
    mass_matrix: m;
    forces: 0.0;
}

fn main() {}
