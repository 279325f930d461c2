use cayley_macros::cayley_model;

// Inputs and time belong in `forces`, not in T.
cayley_model! {
    pub struct Driven;
    coords: [x];
    inputs: { u: f64 }
    kinetic_energy: 0.5 * (1.0 + u) * der(x).powi(2) + t * der(x);
    forces: u;
}

fn main() {}
