//! The paper's satellite with three identical momentum wheels on the body axes (six DOF, N = 4), in
//! its traditional formulation written by hand, with the conversions to and from the Cayley state.
//!
//! - Traditional state y = [q', ω_b, θ, θ̇] (12): classical Rodrigues parameters of the body
//!   relative to inertial, body rate (rad/s, body axes), wheel angles and rates relative to the body.
//! - With T = ½ω_bᵀJ'ω_b + J_a ω_bᵀθ̇ + ½J_a θ̇ᵀθ̇ (Eq. (39)), J' = J_b + (J_a + 2J_t)I, the
//!   Boltzmann–Hamel equation of ω_b and the Lagrange equations of θ read
//!   J'ω̇_b + J_a θ̈ = M − ω_b × (J'ω_b + J_a θ̇) and J_a(ω̇_b + θ̈) = u, hence
//!   (J_b + 2J_t I) ω̇_b = M − u − ω_b × (J'ω_b + J_a θ̇), θ̈ = u/J_a − ω̇_b;
//!   q̇' = ½(I + [q'×] + q'q'ᵀ) ω_b.
//! - Cayley state z = [q, ω] (12): q = [q', θ], ω = A(q)⁻¹ q̇ with q̇ = [q̇', θ̇] (N = 4).
//!
//! CRPs are infinite at a 180° rotation: a run that gets there stops with an error (see
//! [`crate::run::ChartLimit`]). The same satellite with its attitude in MRPs, for long runs, is
//! [`crate::wheels_mrp::WheelsMrp`]; the scenario's `attitude` key chooses ([`Attitude`]).

use nalgebra::{Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use cayley_runtime::{OdeSystem, RhsError};

use crate::error::{finite3, inertia3, positive, ParamError};
use crate::invariants::Conserved;
use crate::kinematics::{cayley_omega, cayley_qdot, crp_a, crp_b};

/// Which attitude parameters the wheel satellite is written in (the scenario's `wheels.attitude`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Attitude {
    /// Classical Rodrigues parameters q' (the paper's model, [`Wheels`]): infinite at 180°.
    #[default]
    Crp,
    /// Modified Rodrigues parameters σ ([`crate::wheels_mrp::WheelsMrp`]): switched to their
    /// shadow set past |σ| = 1, so any attitude is reachable.
    Mrp,
}

impl Attitude {
    /// The name used in scenarios.
    pub fn name(self) -> &'static str {
        match self {
            Attitude::Crp => "crp",
            Attitude::Mrp => "mrp",
        }
    }
}

/// The scenario's `[wheels]` table. The defaults are the paper's case plus the project's choice of
/// the initial spin (0.1 rad/s about b̂1, `CONVENTIONS.md`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelsParams {
    /// J_b, kg m², body principal axes (rows).
    pub body_inertia: [[f64; 3]; 3],
    /// J_a, axial inertia of each wheel, kg m².
    pub axial_inertia: f64,
    /// J_t, transverse inertia of each wheel, kg m².
    pub transverse_inertia: f64,
    /// u, internal wheel torques, N m, constant.
    pub wheel_torque: [f64; 3],
    /// M, external torque, N m, body axes, constant.
    pub external_torque: [f64; 3],
    /// The attitude parameters of the model (`"crp"`, the paper's, or `"mrp"`).
    pub attitude: Attitude,
    /// q'(0), classical Rodrigues parameters of the body relative to inertial (CRP model only;
    /// default zero).
    pub attitude_crp: Option<[f64; 3]>,
    /// σ(0), modified Rodrigues parameters of the body relative to inertial (MRP model only;
    /// default zero; |σ(0)| ≤ 1).
    pub attitude_mrp: Option<[f64; 3]>,
    /// ω_b(0), rad/s, body axes.
    pub body_rate: [f64; 3],
    /// θ(0), rad.
    pub wheel_angles: [f64; 3],
    /// θ̇(0), rad/s, relative to the body.
    pub wheel_rates: [f64; 3],
}

impl Default for WheelsParams {
    fn default() -> Self {
        Self {
            body_inertia: [[100.0, 0.0, 0.0], [0.0, 100.0, 0.0], [0.0, 0.0, 100.0]],
            axial_inertia: 10.0,
            transverse_inertia: 1.0,
            wheel_torque: [0.0, 5.0, 0.0],
            external_torque: [0.0, 0.0, 0.0],
            attitude: Attitude::Crp,
            attitude_crp: None,
            attitude_mrp: None,
            body_rate: [0.1, 0.0, 0.0],
            wheel_angles: [0.0, 0.0, 0.0],
            wheel_rates: [0.0, 0.0, 0.0],
        }
    }
}

/// The validated wheel-satellite model. As an [`OdeSystem<12>`] it is the traditional formulation
/// on the state [q', ω_b, θ, θ̇].
#[derive(Debug, Clone, PartialEq)]
pub struct Wheels {
    /// J_b, kg m².
    pub body_inertia: Matrix3<f64>,
    /// J' = J_b + (J_a + 2J_t)I, kg m².
    pub total_inertia: Matrix3<f64>,
    /// (J_b + 2J_t I)⁻¹.
    pub reduced_inv: Matrix3<f64>,
    /// J_a, kg m².
    pub axial: f64,
    /// J_t, kg m².
    pub transverse: f64,
    /// u, N m.
    pub wheel_torque: Vector3<f64>,
    /// M, N m.
    pub external_torque: Vector3<f64>,
    /// Initial traditional state [q', ω_b, θ, θ̇].
    pub initial: [f64; 12],
}

impl Wheels {
    /// Validates the parameters of the CRP model (keys as in the scenario's `[wheels]` table):
    /// `attitude` must be `"crp"` and `attitude_mrp` absent.
    pub fn new(p: &WheelsParams) -> Result<Self, ParamError> {
        if p.attitude != Attitude::Crp {
            return Err(ParamError::new(
                "wheels.attitude",
                "is \"mrp\": the MRP model is WheelsMrp, not Wheels (the CRP model)",
            ));
        }
        if p.attitude_mrp.is_some() {
            return Err(ParamError::new(
                "wheels.attitude_mrp",
                "given for the CRP model (attitude = \"crp\", the default): set \
                 `attitude = \"mrp\"` or give the attitude as `attitude_crp`",
            ));
        }
        let q0 = finite3("wheels.attitude_crp", p.attitude_crp.unwrap_or([0.0; 3]))?;
        Self::with_attitude(p, q0)
    }

    /// Validates everything but the attitude and builds the model with the initial attitude
    /// parameters `att0` (CRPs here, MRPs for [`crate::wheels_mrp::WheelsMrp`]).
    pub(crate) fn with_attitude(p: &WheelsParams, att0: Vector3<f64>) -> Result<Self, ParamError> {
        let (jb, _) = inertia3("wheels.body_inertia", p.body_inertia)?;
        let ja = positive("wheels.axial_inertia", p.axial_inertia)?;
        let jt = positive("wheels.transverse_inertia", p.transverse_inertia)?;
        let u = finite3("wheels.wheel_torque", p.wheel_torque)?;
        let m = finite3("wheels.external_torque", p.external_torque)?;
        let w0 = finite3("wheels.body_rate", p.body_rate)?;
        let th0 = finite3("wheels.wheel_angles", p.wheel_angles)?;
        let thd0 = finite3("wheels.wheel_rates", p.wheel_rates)?;
        let reduced = jb + Matrix3::identity() * (2.0 * jt);
        let reduced_inv = reduced
            .try_inverse()
            .ok_or_else(|| ParamError::new("wheels.body_inertia", "J_b + 2 J_t I is singular"))?;
        let mut initial = [0.0; 12];
        initial[0..3].copy_from_slice(att0.as_slice());
        initial[3..6].copy_from_slice(w0.as_slice());
        initial[6..9].copy_from_slice(th0.as_slice());
        initial[9..12].copy_from_slice(thd0.as_slice());
        Ok(Self {
            body_inertia: jb,
            total_inertia: jb + Matrix3::identity() * (ja + 2.0 * jt),
            reduced_inv,
            axial: ja,
            transverse: jt,
            wheel_torque: u,
            external_torque: m,
            initial,
        })
    }

    /// The generated Cayley-form model (`build.rs` from `models/wheels.toml`,
    /// [`crate::generated::wheels`]) with these parameters and inputs.
    pub fn generated(&self) -> crate::generated::wheels::Wheels {
        use crate::generated::wheels as g;
        g::Wheels {
            params: g::WheelsParams {
                jb: self.body_inertia.transpose().into(),
                ja: self.axial,
                jt: self.transverse,
            },
            inputs: g::WheelsInputs {
                u: self.wheel_torque.into(),
                m_ext: self.external_torque.into(),
            },
        }
    }

    /// Traditional state → Cayley state [q, ω] (q = [q', θ], ω = A⁻¹[q̇', θ̇]).
    pub fn to_cayley(&self, y: &[f64; 12]) -> [f64; 12] {
        cayley_state(y, &self.qdot(y))
    }

    /// Cayley state → traditional state (ω_b = B'q̇', θ̇ from q̇).
    pub fn from_cayley(&self, z: &[f64; 12]) -> [f64; 12] {
        let q = Vector6::from_column_slice(&z[0..6]);
        let qd = cayley_qdot(&q, &Vector6::from_column_slice(&z[6..12]));
        let qa = Vector3::new(q[0], q[1], q[2]);
        let w = crp_b(&qa) * Vector3::new(qd[0], qd[1], qd[2]);
        [
            q[0], q[1], q[2], w.x, w.y, w.z, q[3], q[4], q[5], qd[3], qd[4], qd[5],
        ]
    }

    /// The generalized velocity q̇ = [q̇', θ̇] of a traditional state.
    pub fn qdot(&self, y: &[f64; 12]) -> [f64; 6] {
        let qa = Vector3::new(y[0], y[1], y[2]);
        let qd = crp_a(&qa) * Vector3::new(y[3], y[4], y[5]);
        [qd.x, qd.y, qd.z, y[9], y[10], y[11]]
    }

    /// The quantities this model conserves along a traditional state `y`, each with the size of
    /// its terms. Without external torque: the magnitude of the total angular momentum
    /// |J'ω_b + J_a θ̇| (N m s; in body axes ḣ = −ω_b × h), and T − u·(θ − θ(0)) (J; the constant
    /// wheel torque does the work u·Δθ). With an external torque nothing is conserved.
    pub fn conserved(&self, y: &[f64; 12]) -> Vec<Conserved> {
        if self.external_torque != Vector3::zeros() {
            return Vec::new();
        }
        let w = Vector3::new(y[3], y[4], y[5]);
        let thd = Vector3::new(y[9], y[10], y[11]);
        let (body, wheels) = (self.total_inertia * w, thd * self.axial);
        let dth = Vector3::new(
            y[6] - self.initial[6],
            y[7] - self.initial[7],
            y[8] - self.initial[8],
        );
        let (t, work) = (self.energy(y), self.wheel_torque.dot(&dth));
        vec![
            Conserved::new(
                "angular momentum",
                (body + wheels).norm(),
                body.norm() + wheels.norm(),
            ),
            Conserved::new("energy minus wheel work", t - work, t.abs() + work.abs()),
        ]
    }

    /// Kinetic energy T of Eq. (39), J.
    pub fn energy(&self, y: &[f64; 12]) -> f64 {
        let w = Vector3::new(y[3], y[4], y[5]);
        let thd = Vector3::new(y[9], y[10], y[11]);
        0.5 * w.dot(&(self.total_inertia * w))
            + self.axial * w.dot(&thd)
            + 0.5 * self.axial * thd.dot(&thd)
    }

    /// The attitude-independent part of the traditional equations: writes ω̇_b, θ̇ and θ̈
    /// (`dydt[3..12]`) of a state [·, ω_b, θ, θ̇], whatever its attitude parameters.
    pub(crate) fn rates(&self, y: &[f64; 12], dydt: &mut [f64; 12]) {
        let w = Vector3::new(y[3], y[4], y[5]);
        let thd = Vector3::new(y[9], y[10], y[11]);
        let h = self.total_inertia * w + thd * self.axial;
        let wdot = self.reduced_inv * (self.external_torque - self.wheel_torque - w.cross(&h));
        let thdd = self.wheel_torque / self.axial - wdot;
        dydt[3..6].copy_from_slice(wdot.as_slice());
        dydt[6..9].copy_from_slice(&y[9..12]);
        dydt[9..12].copy_from_slice(thdd.as_slice());
    }
}

impl OdeSystem<12> for Wheels {
    /// The traditional equations on [q', ω_b, θ, θ̇] (see the module docs).
    fn rhs(&self, _t: f64, y: &[f64; 12], dydt: &mut [f64; 12]) -> Result<(), RhsError> {
        let qa = Vector3::new(y[0], y[1], y[2]);
        let w = Vector3::new(y[3], y[4], y[5]);
        let qd = crp_a(&qa) * w;
        dydt[0..3].copy_from_slice(qd.as_slice());
        self.rates(y, dydt);
        Ok(())
    }
}

/// The Cayley state [q, ω] of a wheel-satellite state y = [attitude, ω_b, θ, θ̇] whose generalized
/// velocity is `qd`: q = [attitude, θ], ω = A(q)⁻¹q̇ (for the CRP and the MRP model alike).
pub(crate) fn cayley_state(y: &[f64; 12], qd: &[f64; 6]) -> [f64; 12] {
    let q = Vector6::new(y[0], y[1], y[2], y[6], y[7], y[8]);
    let om = cayley_omega(&q, &Vector6::from_column_slice(qd));
    let mut z = [0.0; 12];
    z[0..6].copy_from_slice(q.as_slice());
    z[6..12].copy_from_slice(om.as_slice());
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_angular_momentum_rate() {
        let wh = Wheels::new(&WheelsParams::default()).unwrap();
        let y = [
            0.2, -0.1, 0.4, 0.1, 0.03, -0.05, 0.5, 1.0, -0.3, 0.2, 0.7, -0.1,
        ];
        let back = wh.from_cayley(&wh.to_cayley(&y));
        for i in 0..12 {
            assert!((back[i] - y[i]).abs() < 1e-14, "{i}");
        }
        // Without external torque, the inertial angular momentum is constant: in body axes
        // ḣ = −ω × h with h = J'ω + J_a θ̇.
        let mut d = [0.0; 12];
        wh.rhs(0.0, &y, &mut d).unwrap();
        let w = Vector3::new(y[3], y[4], y[5]);
        let h = wh.total_inertia * w + Vector3::new(y[9], y[10], y[11]) * wh.axial;
        let hdot = wh.total_inertia * Vector3::new(d[3], d[4], d[5])
            + Vector3::new(d[9], d[10], d[11]) * wh.axial;
        assert!((hdot + w.cross(&h)).norm() < 1e-14);
    }
}
