//! The paper's one-DOF example: a mass m on a line under a constant force f (N = 2, M = 1).
//!
//! - Traditional state y = [x, v]: ẋ = v, v̇ = f/m.
//! - Cayley state z = [q, ω] with q = x and, in the project's sign convention (`CONVENTIONS.md`),
//!   q̇ = ω(1 + q²)/2, ω̇ = 2f/[m(1 + q²)] − ω²q.
//! - Closed form: x(t) = x0 + v0 t + ½(f/m)t².

use serde::Deserialize;

use cayley_runtime::{OdeSystem, RhsError};

use crate::error::{finite, positive, ParamError};
use crate::invariants::Conserved;
use crate::kinematics::cayley2_a;

/// The scenario's `[translation]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TranslationParams {
    /// m, kg.
    pub mass: f64,
    /// f, N.
    pub force: f64,
    /// x(0), m.
    pub position: f64,
    /// v(0), m/s.
    pub velocity: f64,
}

impl Default for TranslationParams {
    fn default() -> Self {
        Self {
            mass: 2.0,
            force: 0.5,
            position: 0.3,
            velocity: -0.4,
        }
    }
}

/// The validated model. As an [`OdeSystem<2>`] it is the traditional formulation on [x, v].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Translation {
    /// m, kg.
    pub mass: f64,
    /// f, N.
    pub force: f64,
    /// Initial traditional state [x, v].
    pub initial: [f64; 2],
}

impl Translation {
    /// Validates the parameters (keys as in the scenario's `[translation]` table).
    pub fn new(p: &TranslationParams) -> Result<Self, ParamError> {
        Ok(Self {
            mass: positive("translation.mass", p.mass)?,
            force: finite("translation.force", p.force)?,
            initial: [
                finite("translation.position", p.position)?,
                finite("translation.velocity", p.velocity)?,
            ],
        })
    }

    /// The generated Cayley-form model (`cayley_model!`, [`crate::generated::translation`]).
    pub fn generated(&self) -> crate::generated::translation::Translation {
        use crate::generated::translation as g;
        g::Translation {
            params: g::TranslationParams {
                m: self.mass,
                f: self.force,
            },
            inputs: g::TranslationInputs {},
        }
    }

    /// The closed-form solution [x(t), v(t)] from the initial state.
    pub fn exact(&self, t: f64) -> [f64; 2] {
        let [x0, v0] = self.initial;
        let a = self.force / self.mass;
        [x0 + v0 * t + 0.5 * a * t * t, v0 + a * t]
    }

    /// Traditional [x, v] → Cayley [q, ω] with ω = 2v/(1 + x²).
    pub fn to_cayley(&self, y: &[f64; 2]) -> [f64; 2] {
        [y[0], y[1] / cayley2_a(y[0])]
    }

    /// Cayley [q, ω] → traditional [x, v] with v = ω(1 + q²)/2.
    pub fn from_cayley(&self, z: &[f64; 2]) -> [f64; 2] {
        [z[0], z[1] * cayley2_a(z[0])]
    }

    /// The conserved energy ½mv² − f·(x − x(0)), J, with the size of its terms.
    pub fn conserved(&self, y: &[f64; 2]) -> Vec<Conserved> {
        let (kin, work) = (
            0.5 * self.mass * y[1] * y[1],
            self.force * (y[0] - self.initial[0]),
        );
        vec![Conserved::new("energy", kin - work, kin + work.abs())]
    }

    /// Energy ½mv² − f x (conserved), J.
    pub fn energy(&self, y: &[f64; 2]) -> f64 {
        0.5 * self.mass * y[1] * y[1] - self.force * y[0]
    }
}

impl OdeSystem<2> for Translation {
    fn rhs(&self, _t: f64, y: &[f64; 2], dydt: &mut [f64; 2]) -> Result<(), RhsError> {
        dydt[0] = y[1];
        dydt[1] = self.force / self.mass;
        Ok(())
    }
}
