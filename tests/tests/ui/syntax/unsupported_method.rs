use cayley_macros::cayley_model;

cayley_model! {
    pub struct Methods;
    coords: [x];
    mass_matrix: 1.0 + x.abs() + x.powf(2.0);
    forces: x.sin().cos() + x.clone();
}

fn main() {}
