use cayley_macros::cayley_model;

// The kinetic energy depends on `a` itself, not only on its sine and cosine.
cayley_model! {
    pub struct NotPeriodic;
    coords: [a, b];
    angles: [b, a];
    kinetic_energy: 0.5 * (1.0 + a * a) * der(a) * der(a) + 0.5 * der(b) * der(b);
    forces: vec(-sin(a), -sin(b));
}

// Classical Rodrigues parameters declared as MRPs: the shadow set is not the same attitude.
cayley_model! {
    pub struct CrpAsMrp;
    coords: [s1, s2, s3];
    mrp: [s1, s2, s3];
    let s = vec3(s1, s2, s3);
    let w = 2.0 / (1.0 + dot(s, s)) * (der(s) - cross(s, der(s)));
    kinetic_energy: 0.5 * dot(w, diag(1.0, 2.0, 3.0) * w);
    forces: zeros(3);
}

fn main() {}
