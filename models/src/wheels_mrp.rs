//! The paper's wheel satellite with its attitude in modified Rodrigues parameters instead of the
//! paper's classical ones: the model for runs of any length (issue 15). Same physics as
//! [`crate::wheels`], hand-written in its traditional formulation, with the conversions to and
//! from the Cayley state and a [state map](OdeSystem::map_state).
//!
//! - Traditional state y = [σ, ω_b, θ, θ̇] (12): MRPs of the body relative to inertial, body
//!   rate (rad/s, body axes), wheel angles and rates relative to the body. The equations of ω_b
//!   and θ are those of [`crate::wheels`]; the kinematics are σ̇ = A'(σ) ω_b with
//!   A'(σ) = ¼((1 − σ·σ)I + 2[σ×] + 2σσᵀ) (Eq. (18)).
//! - Cayley state z = [q, ω] (12): q = [σ, θ], ω = A(q)⁻¹ q̇ with q̇ = [σ̇, θ̇] (N = 4); the
//!   generated form comes from `models/wheels_mrp.toml` ([`crate::generated::wheels_mrp`]).
//! - State map: when |σ| > 1, σ is switched to its shadow set −σ/|σ|² (the same attitude; the
//!   body rate is a physical quantity and does not change), so σ stays in the unit ball however
//!   long the run. The wheel angles are cyclic (the dynamics do not depend on them): past
//!   |θ| = 64π ([`TURNS_LIMIT`]) each is moved back by whole turns to about 32π, in both
//!   formulations, so they stay bounded however fast the wheels spin. They are not wrapped into
//!   (−π, π]: that would cost the Cayley form, whose ω = A(q)⁻¹q̇ turns with a wheel angle near
//!   zero and hardly at all with a large one, about 17× the steps on the 600 s run
//!   (BENCHMARKS.md, "Long runs").
//!
//! The conserved quantity "energy minus wheel work" needs the wheel angles' whole travel: the
//! driver unwraps the shifted angles across output points ([`crate::run::PaperModel::angle_rates`]).

use nalgebra::{Matrix3, Vector3, Vector6};

use cayley_runtime::maps::{mrp_shadow, shift_turns, TURNS_LIMIT};
use cayley_runtime::{OdeSystem, RhsError};

use crate::error::{finite3, num, ParamError};
use crate::invariants::Conserved;
use crate::kinematics::{cayley_qdot, mrp_a, mrp_b, mrp_dcm};
use crate::wheels::{Attitude, Wheels, WheelsParams};

/// The validated MRP wheel-satellite model. As an [`OdeSystem<12>`] it is the traditional
/// formulation on the state [σ, ω_b, θ, θ̇], with the shadow switch as its state map.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelsMrp {
    /// Inertias and torques; its `initial` state holds σ(0) in place of q'(0) (its own
    /// attitude methods are those of CRPs: use this type's).
    mechanics: Wheels,
    /// Initial traditional state [σ, ω_b, θ, θ̇].
    pub initial: [f64; 12],
}

impl WheelsMrp {
    /// Validates the parameters of the MRP model (keys as in the scenario's `[wheels]` table):
    /// `attitude` must be `"mrp"`, `attitude_crp` absent, and |σ(0)| ≤ 1.
    pub fn new(p: &WheelsParams) -> Result<Self, ParamError> {
        if p.attitude != Attitude::Mrp {
            return Err(ParamError::new(
                "wheels.attitude",
                "is \"crp\": the CRP model is Wheels, not WheelsMrp (the MRP model)",
            ));
        }
        if p.attitude_crp.is_some() {
            return Err(ParamError::new(
                "wheels.attitude_crp",
                "given for the MRP model (attitude = \"mrp\"): give the attitude as \
                 `attitude_mrp`, or drop `attitude = \"mrp\"`",
            ));
        }
        let s0 = finite3("wheels.attitude_mrp", p.attitude_mrp.unwrap_or([0.0; 3]))?;
        if s0.norm() > 1.0 {
            return Err(ParamError::new(
                "wheels.attitude_mrp",
                format!(
                    "|σ| = {} is more than 1: give the shadow set −σ/|σ|² (the same attitude)",
                    num(s0.norm())
                ),
            ));
        }
        let mechanics = Wheels::with_attitude(p, s0)?;
        Ok(Self {
            initial: mechanics.initial,
            mechanics,
        })
    }

    /// The inertias and torques (J_b, J', J_a, J_t, u, M) of the satellite.
    pub fn mechanics(&self) -> &Wheels {
        &self.mechanics
    }

    /// The generated Cayley-form model (`build.rs` from `models/wheels_mrp.toml`,
    /// [`crate::generated::wheels_mrp`]) with these parameters and inputs.
    pub fn generated(&self) -> crate::generated::wheels_mrp::WheelsMrp {
        use crate::generated::wheels_mrp as g;
        let m = &self.mechanics;
        g::WheelsMrp {
            params: g::WheelsMrpParams {
                jb: m.body_inertia.transpose().into(),
                ja: m.axial,
                jt: m.transverse,
            },
            inputs: g::WheelsMrpInputs {
                u: m.wheel_torque.into(),
                m_ext: m.external_torque.into(),
            },
        }
    }

    /// Traditional state → Cayley state [q, ω] (q = [σ, θ], ω = A⁻¹[σ̇, θ̇]).
    pub fn to_cayley(&self, y: &[f64; 12]) -> [f64; 12] {
        crate::wheels::cayley_state(y, &self.qdot(y))
    }

    /// Cayley state → traditional state (ω_b = B(σ)σ̇, θ̇ from q̇).
    pub fn from_cayley(&self, z: &[f64; 12]) -> [f64; 12] {
        let q = Vector6::from_column_slice(&z[0..6]);
        let qd = cayley_qdot(&q, &Vector6::from_column_slice(&z[6..12]));
        let s = Vector3::new(q[0], q[1], q[2]);
        let w = mrp_b(&s) * Vector3::new(qd[0], qd[1], qd[2]);
        [
            q[0], q[1], q[2], w.x, w.y, w.z, q[3], q[4], q[5], qd[3], qd[4], qd[5],
        ]
    }

    /// The generalized velocity q̇ = [σ̇, θ̇] of a traditional state.
    pub fn qdot(&self, y: &[f64; 12]) -> [f64; 6] {
        let s = Vector3::new(y[0], y[1], y[2]);
        let sd = mrp_a(&s) * Vector3::new(y[3], y[4], y[5]);
        [sd.x, sd.y, sd.z, y[9], y[10], y[11]]
    }

    /// The attitude of a traditional state as a direction-cosine matrix (inertial → body).
    pub fn dcm(y: &[f64; 12]) -> Matrix3<f64> {
        mrp_dcm(&Vector3::new(y[0], y[1], y[2]))
    }

    /// Kinetic energy T of Eq. (39), J (as [`Wheels::energy`]: it does not involve the attitude).
    pub fn energy(&self, y: &[f64; 12]) -> f64 {
        self.mechanics.energy(y)
    }

    /// The conserved quantities of [`Wheels::conserved`] (they involve the body and wheel rates
    /// and the wheel angles' travel θ − θ(0), not the attitude parameters).
    pub fn conserved(&self, y: &[f64; 12]) -> Vec<Conserved> {
        self.mechanics.conserved(y)
    }
}

impl OdeSystem<12> for WheelsMrp {
    /// The traditional equations on [σ, ω_b, θ, θ̇] (see the module docs).
    fn rhs(&self, _t: f64, y: &[f64; 12], dydt: &mut [f64; 12]) -> Result<(), RhsError> {
        let s = Vector3::new(y[0], y[1], y[2]);
        let sd = mrp_a(&s) * Vector3::new(y[3], y[4], y[5]);
        dydt[0..3].copy_from_slice(sd.as_slice());
        self.mechanics.rates(y, dydt);
        Ok(())
    }

    /// σ → −σ/|σ|² when |σ| > 1 (ω_b unchanged), and each wheel angle past ±64π moved back by
    /// whole turns (θ̇ unchanged): the charts of the generated form's `map_state`.
    fn map_state(&self, _t: f64, y: &mut [f64; 12]) -> bool {
        let mut s = [y[0], y[1], y[2]];
        // The traditional state carries ω_b, not σ̇: the rate needs no image.
        let mut unused_rate = [0.0; 3];
        let mut moved = mrp_shadow(&mut s, &mut unused_rate);
        y[0..3].copy_from_slice(&s);
        for th in &mut y[6..9] {
            moved |= shift_turns(th, TURNS_LIMIT);
        }
        moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> WheelsMrp {
        WheelsMrp::new(&WheelsParams {
            attitude: Attitude::Mrp,
            ..WheelsParams::default()
        })
        .unwrap()
    }

    #[test]
    fn round_trip_and_kinematics_by_finite_differences() {
        let wh = model();
        let y = [
            0.2, -0.1, 0.4, 0.1, 0.03, -0.05, 0.5, 1.0, -0.3, 0.2, 0.7, -0.1,
        ];
        let back = wh.from_cayley(&wh.to_cayley(&y));
        for i in 0..12 {
            assert!((back[i] - y[i]).abs() < 1e-14, "{i}");
        }
        // σ̇ = A'(σ)ω_b is the body rate: Ċ = −[ω×]C for the DCM C (inertial → body).
        let mut d = [0.0; 12];
        wh.rhs(0.0, &y, &mut d).unwrap();
        let h = 1e-6;
        let at = |k: f64| {
            let mut z = y;
            (0..3).for_each(|i| z[i] += k * h * d[i]);
            WheelsMrp::dcm(&z)
        };
        let cdot = (at(1.0) - at(-1.0)) / (2.0 * h);
        let w = Vector3::new(y[3], y[4], y[5]);
        let expect = -crate::kinematics::cross_matrix(&w) * WheelsMrp::dcm(&y);
        assert!((cdot - expect).norm() < 1e-9, "{}", (cdot - expect).norm());
    }

    #[test]
    fn the_map_shadows_and_keeps_the_motion() {
        let wh = model();
        let y = [
            0.9, -0.7, 0.4, 0.1, 0.03, -0.05, 7.0, -4.0, 0.5, 0.2, 0.7, -0.1,
        ];
        let mut m = y;
        assert!(wh.map_state(0.0, &mut m));
        let n: f64 = m[0..3].iter().map(|v| v * v).sum();
        assert!(n < 1.0);
        assert!((WheelsMrp::dcm(&m) - WheelsMrp::dcm(&y)).norm() < 1e-15);
        assert_eq!(m[3..6], y[3..6]);
        assert_eq!(m[6..12], y[6..12]);
        // The same rates at the image (ω_b, θ̈ do not depend on σ or θ).
        let (mut d0, mut d1) = ([0.0; 12], [0.0; 12]);
        wh.rhs(0.0, &y, &mut d0).unwrap();
        wh.rhs(0.0, &m, &mut d1).unwrap();
        assert_eq!(d0[3..12], d1[3..12]);
        // Mapping again does nothing.
        let mut again = m;
        assert!(!wh.map_state(0.0, &mut again));
        assert_eq!(again, m);
        // A wheel angle past ±64π goes back by whole turns, the others and the rates stay.
        let mut spun = m;
        spun[7] = -1.0e4;
        assert!(wh.map_state(0.0, &mut spun));
        let turns = (spun[7] + 1.0e4) / std::f64::consts::TAU;
        assert!(
            (turns - turns.round()).abs() < 1e-9 && turns > 1000.0,
            "{turns}"
        );
        assert!(spun[7] < 0.0 && spun[7].abs() <= TURNS_LIMIT);
        assert_eq!((&spun[..7], &spun[8..]), (&m[..7], &m[8..]));
    }

    #[test]
    fn keys_of_the_other_model_are_refused() {
        let p = WheelsParams {
            attitude: Attitude::Mrp,
            attitude_crp: Some([0.1, 0.0, 0.0]),
            ..WheelsParams::default()
        };
        assert_eq!(WheelsMrp::new(&p).unwrap_err().key, "wheels.attitude_crp");
        let p = WheelsParams {
            attitude_mrp: Some([0.1, 0.0, 0.0]),
            ..WheelsParams::default()
        };
        assert_eq!(Wheels::new(&p).unwrap_err().key, "wheels.attitude_mrp");
        let p = WheelsParams {
            attitude: Attitude::Mrp,
            attitude_mrp: Some([1.0, 1.0, 0.0]),
            ..WheelsParams::default()
        };
        let e = WheelsMrp::new(&p).unwrap_err();
        assert_eq!(e.key, "wheels.attitude_mrp");
        assert!(e.message.contains("shadow set"), "{}", e.message);
    }
}
