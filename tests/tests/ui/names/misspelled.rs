use cayley_macros::cayley_model;

cayley_model! {
    pub struct Misspelled;
    coords: [theta, phi];
    params: { inertia: f64 }
    mass_matrix: inertai * eye(2);
    forces: vec(sinn(theta), phi);
}

fn main() {}
