use cayley_macros::cayley_model;

cayley_model! {
    pub struct Index;
    coords: [x, y];
    let v = vec(x, y);
    let a = v[2] + eye(2)[0] + v[x];
    mass_matrix: block([[eye(2), vec(x, y)], [zeros(1, 3)]]);
    forces: v;
}

fn main() {}
