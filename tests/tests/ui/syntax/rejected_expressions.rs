use cayley_macros::cayley_model;

cayley_model! {
    pub struct Rejected;
    coords: [x];
    let a = std::f64::consts::PI;
    let b = format!("{}", x);
    let c = { x };
    let d = |y: f64| y;
    let e = x as f64;
    mass_matrix: 1.0;
    forces: 0.0;
}

fn main() {}
