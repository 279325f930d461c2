//! The paper's spacecraft: circular-orbit translation and attitude under the gravity-gradient torque
//! with a nutation damper (six DOF, N = 4), in its traditional formulation written by hand, with
//! the conversions to and from the Cayley state.
//!
//! Units (`CONVENTIONS.md`): time in s, position in Earth radii (ER), velocity in ER/s, μ in
//! ER³/s² (converted from the scenario's km³/s²), inertia in kg m², torques in N m.
//!
//! - Traditional state y = [s', ω', x, v] (12): MRPs of the body relative to LVLH, inertial body
//!   rate in body axes (rad/s), inertial position (ER), velocity (ER/s). Equations:
//!   ṡ' = A'(s')(ω' − n C1 â3), J'ω̇' = M − ω' × J'ω', ẋ = v, v̇ = −μx/|x|³, with
//!   M = 3μ/|x|³ a × J'a − kω' and a = C1 C2 x/|x| (Eq. (32)), which equals C1's first column
//!   because C2 x/|x| = â1 = [1, 0, 0].
//! - Cayley state z = [q, ω] (12): q = [s', x], ω = A(q)⁻¹ q̇ with q̇ = [ṡ', v] (N = 4).

use nalgebra::{Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use cayley_runtime::maps::mrp_shadow;
use cayley_runtime::{OdeSystem, RhsError};

use crate::error::{finite, finite3, inertia3, non_negative, num, positive, ParamError};
use crate::invariants::Conserved;
use crate::kinematics::{
    cayley_omega, cayley_qdot, mrp_a, mrp_angle, mrp_b, mrp_dcm, mrp_dcm_column,
};

/// The scenario's `[spacecraft]` table: physical inputs in the user's units. The defaults are the
/// paper's case (8000 km circular orbit at 30° inclination, body rotated −10° about â3).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpacecraftParams {
    /// J', kg m², body axes (rows).
    pub inertia: [[f64; 3]; 3],
    /// m, kg.
    pub mass: f64,
    /// k, damper coefficient, kg m²/s.
    pub damping: f64,
    /// μ, km³/s².
    pub mu: f64,
    /// Earth radius, km: the length unit ER.
    pub earth_radius: f64,
    /// Radius of the circular orbit, km.
    pub orbit_radius: f64,
    /// Inclination i, deg.
    pub inclination: f64,
    /// Right ascension of the ascending node Ω, deg.
    pub raan: f64,
    /// Argument of latitude u at t = 0, deg.
    pub arg_latitude: f64,
    /// s'(0): MRPs of the body relative to LVLH.
    pub attitude_mrp: [f64; 3],
    /// Body rate relative to LVLH at t = 0, rad/s, body axes.
    pub rate_lvlh: [f64; 3],
}

impl Default for SpacecraftParams {
    fn default() -> Self {
        Self {
            inertia: [[100.0, 0.0, 0.0], [0.0, 200.0, 0.0], [0.0, 0.0, 200.0]],
            mass: 100.0,
            damping: 0.1,
            mu: 398600.4415,
            earth_radius: 6378.0,
            orbit_radius: 8000.0,
            inclination: 30.0,
            raan: 0.0,
            arg_latitude: 0.0,
            attitude_mrp: [0.0, 0.0, (-10f64.to_radians() / 4.0).tan()],
            rate_lvlh: [0.0, 0.0, 0.0],
        }
    }
}

/// The validated spacecraft model in internal units. As an [`OdeSystem<12>`] it is the traditional
/// formulation on the state [s', ω', x, v].
#[derive(Debug, Clone, PartialEq)]
pub struct Spacecraft {
    /// J', kg m².
    pub inertia: Matrix3<f64>,
    /// J'⁻¹.
    pub inertia_inv: Matrix3<f64>,
    /// m, kg.
    pub mass: f64,
    /// k, kg m²/s.
    pub damping: f64,
    /// μ, ER³/s².
    pub mu: f64,
    /// Circular mean motion n = sqrt(μ/R³), rad/s.
    pub mean_motion: f64,
    /// Orbit radius R, ER.
    pub orbit_radius: f64,
    /// The length unit, m per ER.
    pub meters_per_er: f64,
    /// Initial traditional state [s', ω', x, v].
    pub initial: [f64; 12],
}

impl Spacecraft {
    /// Validates the parameters (key names as in the scenario's `[spacecraft]` table) and builds the
    /// model with its initial state.
    pub fn new(p: &SpacecraftParams) -> Result<Self, ParamError> {
        let (inertia, inertia_inv) = inertia3("spacecraft.inertia", p.inertia)?;
        let mass = positive("spacecraft.mass", p.mass)?;
        let damping = non_negative("spacecraft.damping", p.damping)?;
        let mu_km = positive("spacecraft.mu", p.mu)?;
        let er = positive("spacecraft.earth_radius", p.earth_radius)?;
        let radius_km = positive("spacecraft.orbit_radius", p.orbit_radius)?;
        if radius_km < er {
            return Err(ParamError::new(
                "spacecraft.orbit_radius",
                format!(
                    "{} km is inside the Earth (spacecraft.earth_radius = {} km)",
                    num(radius_km),
                    num(er)
                ),
            ));
        }
        let inc = finite("spacecraft.inclination", p.inclination)?.to_radians();
        let raan = finite("spacecraft.raan", p.raan)?.to_radians();
        let u = finite("spacecraft.arg_latitude", p.arg_latitude)?.to_radians();
        let s0 = finite3("spacecraft.attitude_mrp", p.attitude_mrp)?;
        let rate = finite3("spacecraft.rate_lvlh", p.rate_lvlh)?;
        if s0.norm() > 1.0 {
            return Err(ParamError::new(
                "spacecraft.attitude_mrp",
                "must have norm at most 1 (use the shadow set)",
            ));
        }
        let mu = mu_km / (er * er * er);
        let r = radius_km / er;
        let n = (mu / (r * r * r)).sqrt();
        let vc = (mu / r).sqrt();
        let (so, co) = raan.sin_cos();
        let (su, cu) = u.sin_cos();
        let (si, ci) = inc.sin_cos();
        let x0 = Vector3::new(co * cu - so * su * ci, so * cu + co * su * ci, su * si) * r;
        let v0 = Vector3::new(-co * su - so * cu * ci, -so * su + co * cu * ci, cu * si) * vc;
        let w0 = rate + mrp_dcm(&s0).column(2) * n;
        let mut initial = [0.0; 12];
        initial[0..3].copy_from_slice(s0.as_slice());
        initial[3..6].copy_from_slice(w0.as_slice());
        initial[6..9].copy_from_slice(x0.as_slice());
        initial[9..12].copy_from_slice(v0.as_slice());
        Ok(Self {
            inertia,
            inertia_inv,
            mass,
            damping,
            mu,
            mean_motion: n,
            orbit_radius: r,
            meters_per_er: er * 1000.0,
            initial,
        })
    }

    /// The generated Cayley-form model (`cayley_model!`, [`crate::generated::spacecraft`]) with
    /// these parameters.
    pub fn generated(&self) -> crate::generated::spacecraft::Spacecraft {
        use crate::generated::spacecraft as g;
        g::Spacecraft {
            params: g::SpacecraftParams {
                jp: self.inertia.transpose().into(),
                m: self.mass,
                mu: self.mu,
                mean_motion: self.mean_motion,
                damping: self.damping,
            },
            inputs: g::SpacecraftInputs {},
        }
    }

    /// The period of the circular reference orbit 2π/n, s.
    pub fn orbit_period(&self) -> f64 {
        std::f64::consts::TAU / self.mean_motion
    }

    /// The LVLH frame's inertial angular velocity in body axes, ω̄' = n C1 â3.
    pub fn lvlh_rate(&self, s: &Vector3<f64>) -> Vector3<f64> {
        mrp_dcm_column(s, 2) * self.mean_motion
    }

    /// Gravity-gradient torque plus damper, Eq. (32): M = 3μ/|x|³ a × J'a − kω', a = C1 â1.
    pub fn torque(&self, s: &Vector3<f64>, w: &Vector3<f64>, x: &Vector3<f64>) -> Vector3<f64> {
        let r2 = x.dot(x);
        let mu_r3 = self.mu / (r2 * r2.sqrt());
        let a = mrp_dcm_column(s, 0);
        (a.cross(&(self.inertia * a))) * (3.0 * mu_r3) - w * self.damping
    }

    /// Traditional state [s', ω', x, v] → Cayley state [q, ω] (q = [s', x], ω = A⁻¹[ṡ', v]).
    pub fn to_cayley(&self, y: &[f64; 12]) -> [f64; 12] {
        let s = Vector3::from_column_slice(&y[0..3]);
        let w = Vector3::from_column_slice(&y[3..6]);
        let sdot = mrp_a(&s) * (w - self.lvlh_rate(&s));
        let q = Vector6::from_column_slice(&[y[0], y[1], y[2], y[6], y[7], y[8]]);
        let qd = Vector6::new(sdot.x, sdot.y, sdot.z, y[9], y[10], y[11]);
        let om = cayley_omega(&q, &qd);
        let mut z = [0.0; 12];
        z[0..6].copy_from_slice(q.as_slice());
        z[6..12].copy_from_slice(om.as_slice());
        z
    }

    /// Cayley state [q, ω] → traditional state [s', ω', x, v] (ω' = B'ṡ' + n C1 â3, v = ẋ).
    pub fn from_cayley(&self, z: &[f64; 12]) -> [f64; 12] {
        let q = Vector6::from_column_slice(&z[0..6]);
        let om = Vector6::from_column_slice(&z[6..12]);
        let qd = cayley_qdot(&q, &om);
        let s = Vector3::new(q[0], q[1], q[2]);
        let w = mrp_b(&s) * Vector3::new(qd[0], qd[1], qd[2]) + self.lvlh_rate(&s);
        [
            q[0], q[1], q[2], w.x, w.y, w.z, q[3], q[4], q[5], qd[3], qd[4], qd[5],
        ]
    }

    /// The generalized velocity q̇ = [ṡ', v] of a traditional state.
    pub fn qdot(&self, y: &[f64; 12]) -> [f64; 6] {
        let s = Vector3::from_column_slice(&y[0..3]);
        let w = Vector3::from_column_slice(&y[3..6]);
        let sdot = mrp_a(&s) * (w - self.lvlh_rate(&s));
        [sdot.x, sdot.y, sdot.z, y[9], y[10], y[11]]
    }

    /// Total mechanical energy of a traditional state, J: ½ω'ᵀJ'ω' + ½m|v|² − mμ/|x|, with the
    /// translational part converted from kg ER²/s² to kg m²/s².
    pub fn energy(&self, y: &[f64; 12]) -> f64 {
        let w = Vector3::from_column_slice(&y[3..6]);
        let x = Vector3::from_column_slice(&y[6..9]);
        let v = Vector3::from_column_slice(&y[9..12]);
        let rot = 0.5 * w.dot(&(self.inertia * w));
        let trans = 0.5 * self.mass * v.dot(&v) - self.mass * self.mu / x.norm();
        rot + trans * self.meters_per_er * self.meters_per_er
    }

    /// The angle of the body from LVLH (deg, in [0, 180]): the principal angle of the MRPs s',
    /// 4·atan(|s'|) for |s'| ≤ 1 (see [`mrp_angle`]).
    pub fn angle_from_lvlh_deg(s: [f64; 3]) -> f64 {
        mrp_angle(&Vector3::from(s)).to_degrees()
    }

    /// The quantities this model conserves along a traditional state `y`, each with the size of
    /// its terms (for a relative drift): the orbit's specific energy ½|v|² − μ/|x| (ER²/s²) and
    /// specific angular momentum |x × v| (ER²/s) — the orbit is a two-body orbit, unaffected by
    /// the attitude — and, without the damper, the attitude's Jacobi integral in LVLH,
    /// h = ½ω̌ᵀJ'ω̌ − ½n²cᵀJ'c + (3/2)n²aᵀJ'a with ω̌ = ω' − nc, a = C1â1, c = C1â3 (J). (The
    /// damper acts on the inertial rate, so with it h is not monotone and is not checked.)
    pub fn conserved(&self, y: &[f64; 12]) -> Vec<Conserved> {
        let x = Vector3::from_column_slice(&y[6..9]);
        let v = Vector3::from_column_slice(&y[9..12]);
        let (kin, pot) = (0.5 * v.dot(&v), self.mu / x.norm());
        let mut out = vec![
            Conserved::new("orbital energy", kin - pot, kin + pot),
            Conserved::new(
                "orbital angular momentum",
                x.cross(&v).norm(),
                x.norm() * v.norm(),
            ),
        ];
        if self.damping == 0.0 {
            let s = Vector3::new(y[0], y[1], y[2]);
            let w = Vector3::new(y[3], y[4], y[5]);
            let c1 = mrp_dcm(&s);
            let (a, c) = (c1.column(0).into_owned(), c1.column(2).into_owned());
            let n = self.mean_motion;
            let wr = w - c * n;
            let j = &self.inertia;
            let terms = [
                0.5 * wr.dot(&(j * wr)),
                -0.5 * n * n * c.dot(&(j * c)),
                1.5 * n * n * a.dot(&(j * a)),
            ];
            out.push(Conserved::new(
                "Jacobi integral",
                terms.iter().sum(),
                terms.iter().map(|t| t.abs()).sum(),
            ));
        }
        out
    }
}

impl OdeSystem<12> for Spacecraft {
    /// The traditional equations (Euler + two-body) on [s', ω', x, v]; fails with
    /// [`RhsError::Domain`] at zero radius.
    fn rhs(&self, _t: f64, y: &[f64; 12], dydt: &mut [f64; 12]) -> Result<(), RhsError> {
        let s = Vector3::new(y[0], y[1], y[2]);
        let w = Vector3::new(y[3], y[4], y[5]);
        let x = Vector3::new(y[6], y[7], y[8]);
        let r2 = x.dot(&x);
        if !(r2 > 0.0 && r2.is_finite()) {
            return Err(RhsError::Domain("orbit radius is zero or not finite"));
        }
        let mu_r3 = self.mu / (r2 * r2.sqrt());
        let a = mrp_dcm_column(&s, 0);
        let torque = a.cross(&(self.inertia * a)) * (3.0 * mu_r3) - w * self.damping;
        let sdot = mrp_a(&s) * (w - mrp_dcm_column(&s, 2) * self.mean_motion);
        let wdot = self.inertia_inv * (torque - w.cross(&(self.inertia * w)));
        dydt[0..3].copy_from_slice(sdot.as_slice());
        dydt[3..6].copy_from_slice(wdot.as_slice());
        dydt[6..9].copy_from_slice(&y[9..12]);
        for i in 0..3 {
            dydt[9 + i] = -mu_r3 * y[6 + i];
        }
        Ok(())
    }

    /// s' → −s'/|s'|² when |s'| > 1: the shadow set, the same attitude (ω' is the inertial body
    /// rate, a physical quantity, and does not change). A tumbling spacecraft's MRPs so stay in
    /// the unit ball instead of growing without bound towards a 360° rotation.
    fn map_state(&self, _t: f64, y: &mut [f64; 12]) -> bool {
        let mut s = [y[0], y[1], y[2]];
        // The state carries ω', not ṡ': the rate needs no image.
        let mut unused_rate = [0.0; 3];
        let moved = mrp_shadow(&mut s, &mut unused_rate);
        y[0..3].copy_from_slice(&s);
        moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_initial_state_is_the_papers() {
        let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
        let r = 8000.0 / 6378.0;
        assert!((sc.initial[6] - r).abs() < 1e-15);
        assert_eq!(sc.initial[7], 0.0);
        let vc = (398600.4415 / 8000.0f64).sqrt() / 6378.0;
        let i = 30f64.to_radians();
        assert!((sc.initial[10] - vc * i.cos()).abs() < 1e-15);
        assert!((sc.initial[11] - vc * i.sin()).abs() < 1e-15);
        assert!((sc.orbit_period() - 7121.081580257805).abs() < 1e-9);
        // zero rate relative to LVLH: ṡ'(0) = 0
        let q = sc.qdot(&sc.initial);
        assert!(q[0..3].iter().all(|v| v.abs() < 1e-18));
    }

    #[test]
    fn circular_orbit_from_raan_inclination_argument_of_latitude() {
        let p = SpacecraftParams {
            raan: 40.0,
            inclination: 70.0,
            arg_latitude: 125.0,
            ..SpacecraftParams::default()
        };
        let sc = Spacecraft::new(&p).unwrap();
        let x = Vector3::from_column_slice(&sc.initial[6..9]);
        let v = Vector3::from_column_slice(&sc.initial[9..12]);
        let (r, vc) = (8000.0 / 6378.0, (sc.mu / (8000.0 / 6378.0)).sqrt());
        assert!((x.norm() - r).abs() < 1e-15 * r);
        assert!((v.norm() - vc).abs() < 1e-15 * vc);
        assert!(x.dot(&v).abs() < 1e-15 * r * vc);
        // orbit normal: [sin Ω sin i, −cos Ω sin i, cos i]
        let (o, i) = (40f64.to_radians(), 70f64.to_radians());
        let h = x.cross(&v) / (r * vc);
        let expect = Vector3::new(o.sin() * i.sin(), -o.cos() * i.sin(), i.cos());
        assert!((h - expect).norm() < 1e-15);
        // argument of latitude: angle from the ascending node [cos Ω, sin Ω, 0] to x
        let node = Vector3::new(o.cos(), o.sin(), 0.0);
        let u = (node.cross(&x).dot(&h)).atan2(node.dot(&x));
        assert!((u - 125f64.to_radians()).abs() < 1e-14);
    }

    #[test]
    fn cayley_round_trip() {
        let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
        let mut y = sc.initial;
        y[0] = 0.1;
        y[3] = 1e-3;
        y[5] = -2e-3;
        let back = sc.from_cayley(&sc.to_cayley(&y));
        for i in 0..12 {
            assert!((back[i] - y[i]).abs() < 1e-15 * y[i].abs().max(1e-3), "{i}");
        }
    }

    #[test]
    fn the_map_switches_to_the_shadow_set_with_the_same_motion() {
        let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
        let mut y = sc.initial;
        y[0..6].copy_from_slice(&[0.8, -0.9, 0.3, 1e-3, -2e-3, 5e-4]);
        let mut m = y;
        assert!(sc.map_state(0.0, &mut m));
        let s = |y: &[f64; 12]| Vector3::new(y[0], y[1], y[2]);
        assert!(s(&m).norm() < 1.0);
        assert!((mrp_dcm(&s(&m)) - mrp_dcm(&s(&y))).norm() < 1e-15);
        assert_eq!(m[3..12], y[3..12]);
        // The attitude rate at the image is the same (Ċ = −[ω̌×]C relative to LVLH, so the
        // derivative of ω' and the torque agree): compare the full right-hand sides' physical part.
        let (mut d0, mut d1) = ([0.0; 12], [0.0; 12]);
        sc.rhs(0.0, &y, &mut d0).unwrap();
        sc.rhs(0.0, &m, &mut d1).unwrap();
        for i in 3..12 {
            assert!((d0[i] - d1[i]).abs() < 1e-15 * d0[i].abs().max(1e-6), "{i}");
        }
        assert!(!sc.map_state(0.0, &mut m));
        let mut inside = sc.initial;
        assert!(!sc.map_state(0.0, &mut inside));
        assert_eq!(inside, sc.initial);
    }

    #[test]
    fn zero_radius_is_a_domain_error() {
        let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
        let mut d = [0.0; 12];
        assert!(sc.rhs(0.0, &[0.0; 12], &mut d).is_err());
    }
}
