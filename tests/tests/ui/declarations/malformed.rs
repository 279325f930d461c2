use cayley_macros::cayley_model;

cayley_model! {
    pub struct Malformed;
    coords: [a, b, c, d];
    angles: [a, zz, a];
    mrp: [b, c];
    mrp: [a, c, d];
    kinetic_energy: 0.5 * (der(a) * der(a) + der(b) * der(b) + der(c) * der(c) + der(d) * der(d));
    forces: vec(0.0, 0.0, 0.0, 0.0);
}

fn main() {}
