use cayley_macros::cayley_model;

cayley_model! {
    pub struct Missing;
    coords: [x];
}

fn main() {}
