use cayley_macros::cayley_model;

// A cubic term and a velocity under a function: T must be quadratic in the velocities.
cayley_model! {
    pub struct Cubic;
    coords: [x];
    kinetic_energy: der(x).powi(3);
    forces: 0.0;
}

cayley_model! {
    pub struct Relativistic;
    coords: [x];
    kinetic_energy: 1.0 - sqrt(1.0 - der(x).powi(2));
    forces: 0.0;
}

fn main() {}
