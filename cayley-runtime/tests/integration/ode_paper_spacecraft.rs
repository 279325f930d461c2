//! `ode45` reproduces the step count MATLAB produced for the paper's spacecraft: "769
//! integration steps for the traditional Euler and orbit equations" over one orbit, which is
//! MATLAB's output length numel(t) = 4·192 + 1 (Refine = 4, RelTol = AbsTol = 1e-10; see
//! CONVENTIONS.md, "The spacecraft example").
//!
//! The right-hand side is the traditional formulation written here from CONVENTIONS.md
//! (independent of the Cayley-form code): MRP kinematics relative to LVLH, Euler's equations with
//! the gravity-gradient torque and the nutation damper, and the two-body orbit.

use cayley_runtime::ode::{ode45, Options};
use cayley_runtime::{OdeSystem, RhsError};

type V3 = [f64; 3];
type M3 = [[f64; 3]; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn mat_vec(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

fn skew(s: V3) -> M3 {
    [[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]]
}

/// LVLH → body DCM of the MRPs s: I + (8S² − 4(1 − s·s)S)/(1 + s·s)².
fn dcm(s: V3) -> M3 {
    let ss = dot(s, s);
    let k = skew(s);
    let d = (1.0 + ss).powi(2);
    core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            let k2: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            f64::from(u8::from(i == j)) + (8.0 * k2 - 4.0 * (1.0 - ss) * k[i][j]) / d
        })
    })
}

/// MRP kinematics matrix A': ṡ = ¼[(1 − s·s)I + 2S + 2ssᵀ] ω_rel.
fn mrp_rate(s: V3, w_rel: V3) -> V3 {
    let ss = dot(s, s);
    let k = skew(s);
    let a: M3 = core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            0.25 * (f64::from(u8::from(i == j)) * (1.0 - ss) + 2.0 * k[i][j] + 2.0 * s[i] * s[j])
        })
    });
    mat_vec(&a, w_rel)
}

/// State [s'(3), ω'(3), x(3), v(3)]; length unit ER, time unit s.
struct Spacecraft {
    /// μ in ER³/s².
    mu: f64,
    /// Mean motion of the circular reference orbit, 1/s.
    n: f64,
    /// Principal inertia J', kg m².
    j: V3,
    /// Damper coefficient, kg m²/s.
    k: f64,
}

impl OdeSystem<12> for Spacecraft {
    fn rhs(&self, _t: f64, y: &[f64; 12], dydt: &mut [f64; 12]) -> Result<(), RhsError> {
        let s = [y[0], y[1], y[2]];
        let w = [y[3], y[4], y[5]];
        let x = [y[6], y[7], y[8]];
        let v = [y[9], y[10], y[11]];
        let c1 = dcm(s);
        let column = |k: usize| [c1[0][k], c1[1][k], c1[2][k]];
        // ω̄' = n C1 a3; the radial unit vector in body axes is a = C1 C2 x/|x| = C1 e1.
        let w_lvlh = column(2).map(|c| self.n * c);
        let w_rel: V3 = core::array::from_fn(|i| w[i] - w_lvlh[i]);
        let a = column(0);
        let r = dot(x, x).sqrt();
        let r3 = r * r * r;
        let gg = cross(a, core::array::from_fn(|i| self.j[i] * a[i]));
        let gyro = cross(w, core::array::from_fn(|i| self.j[i] * w[i]));
        let w_dot: V3 = core::array::from_fn(|i| {
            (3.0 * self.mu / r3 * gg[i] - self.k * w[i] - gyro[i]) / self.j[i]
        });
        let s_dot = mrp_rate(s, w_rel);
        for i in 0..3 {
            dydt[i] = s_dot[i];
            dydt[3 + i] = w_dot[i];
            dydt[6 + i] = v[i];
            dydt[9 + i] = -self.mu * x[i] / r3;
        }
        Ok(())
    }
}

#[test]
fn traditional_equations_take_192_steps_as_in_the_paper() {
    let er = 6378.0f64;
    let mu = 398600.4415 / er.powi(3);
    let radius = 8000.0 / er;
    let n = (mu / radius.powi(3)).sqrt();
    let period = 2.0 * std::f64::consts::PI / n;
    let sys = Spacecraft {
        mu,
        n,
        j: [100.0, 200.0, 200.0],
        k: 0.1,
    };
    // −10° about a3, at rest relative to LVLH; circular orbit of inclination 30° from the node.
    let s0 = [0.0, 0.0, (-10f64.to_radians() / 4.0).tan()];
    let c1 = dcm(s0);
    let w0 = [n * c1[0][2], n * c1[1][2], n * c1[2][2]];
    let (vc, inc) = ((mu / radius).sqrt(), 30f64.to_radians());
    let y0 = [
        s0[0],
        s0[1],
        s0[2],
        w0[0],
        w0[1],
        w0[2],
        radius,
        0.0,
        0.0,
        0.0,
        vc * inc.cos(),
        vc * inc.sin(),
    ];
    let sol = ode45(
        &sys,
        0.0,
        period,
        y0,
        &Options::with_tolerances(1e-10, 1e-10),
    )
    .unwrap();
    assert_eq!(sol.stats.accepted_steps, 192, "{:?}", sol.stats);
    assert_eq!(sol.t.len(), 769);
    assert_eq!(
        sol.stats.function_evaluations,
        1 + 6 * (192 + sol.stats.failed_steps)
    );
    // The paper: the spacecraft stays within 33° of LVLH (rotation angle 4·atan|s|).
    let max_angle = sol
        .y
        .iter()
        .map(|y| (4.0 * dot([y[0], y[1], y[2]], [y[0], y[1], y[2]]).sqrt().atan()).to_degrees())
        .fold(0.0, f64::max);
    assert!(max_angle > 10.0 && max_angle < 33.0, "{max_angle}");
    // One period later the orbit is closed.
    let y_end = sol.y.last().unwrap();
    assert!((y_end[6] - radius).abs() < 1e-8 && y_end[7].abs() < 1e-8);
}
