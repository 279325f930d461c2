//! `cayley linearize <scenario> [--at T] [--json]`: the Jacobian F = ∂ẏ/∂y of the generated
//! Cayley-form right-hand side (`rhs_jacobian`, y = [q; ω]) at the state the scenario reaches at
//! t = T (default t0 = 0), for controller design (ẏ ≈ f(y*) + F (y − y*)).
//!
//! The state at T comes from integrating the scenario's Cayley form with its method, tolerances
//! and state maps up to T (dense output at T). Only the Cayley-coordinates Jacobian is given:
//! the traditional-coordinates one, M F M⁻¹ + Ṁ M⁻¹, needs the time derivative of the map
//! Jacobian M ([`crate::map_jacobians`]) and is not provided.
//!
//! The text form is a table, row i = ∂ẏ_i/∂y, column j = y_j, under the names of
//! `trajectory.csv` (q1..qM, w1..wM); `--json` prints one object
//! `{"model", "t", "state_names", "y", "jacobian"}` with `jacobian[i][j]` = ∂ẏ_i/∂y_j at full
//! precision.

use std::cell::Cell;
use std::fmt::Write as _;

use cayley_runtime::ode::IntegrationError;
use cayley_runtime::OdeJacobian;
use serde_json::{json, Value};

use crate::error::{num, ParamError};
use crate::run::{initial_states, integrate, Control, PaperModel, RunError};
use crate::scenario::{ModelKind, Scenario};
use crate::spacecraft::Spacecraft;
use crate::translation::Translation;
use crate::wheels::{Attitude, Wheels};
use crate::wheels_mrp::WheelsMrp;

/// The Jacobian at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// The model's name.
    pub model: &'static str,
    /// The time, s.
    pub t: f64,
    /// The state's component names (q1..qM, w1..wM).
    pub names: Vec<String>,
    /// The Cayley state y = [q; ω] at t.
    pub y: Vec<f64>,
    /// ∂ẏ/∂y, row i = ∂ẏ_i/∂y.
    pub jacobian: Vec<Vec<f64>>,
}

/// Integrates the scenario to `at` (default 0) and evaluates the generated `rhs_jacobian` there.
/// A time outside [0, duration] or not finite is an error naming `--at`.
pub fn linearize(sc: &Scenario, at: Option<f64>) -> Result<Linearization, RunError> {
    let t = at.unwrap_or(0.0);
    if !(t.is_finite() && (0.0..=sc.duration).contains(&t)) {
        return Err(ParamError::new(
            "--at",
            format!(
                "must be a time within the run [0, duration = {}] s, got {}",
                num(sc.duration),
                num(t)
            ),
        )
        .into());
    }
    match sc.model {
        ModelKind::Spacecraft => at_time(&Spacecraft::new(&sc.spacecraft)?, sc, t),
        ModelKind::Wheels => match sc.wheels.attitude {
            Attitude::Crp => at_time(&Wheels::new(&sc.wheels)?, sc, t),
            Attitude::Mrp => at_time(&WheelsMrp::new(&sc.wheels)?, sc, t),
        },
        ModelKind::Translation => at_time(&Translation::new(&sc.translation)?, sc, t),
    }
}

/// [`linearize`] for one model.
fn at_time<const D: usize, P: PaperModel<D>>(
    m: &P,
    sc: &Scenario,
    t: f64,
) -> Result<Linearization, RunError>
where
    P::Generated: OdeJacobian<D>,
{
    let (_, z0) = initial_states(m)?;
    let g = m.generated_rhs();
    let mut y = z0;
    if t > 0.0 {
        let mut to = sc.clone();
        to.duration = t;
        to.output.times = Some(vec![t]);
        to.integrator.step = to.integrator.step.min(t);
        let mut last = None;
        let stop = Cell::new(false);
        integrate(
            &g,
            z0,
            &to,
            &mut |tt: f64, yy: &[f64; D]| last = Some((tt, *yy)),
            &stop,
            Control::default(),
        )?;
        y = match last {
            Some((_, yy)) => yy,
            None => {
                return Err(RunError::Output(std::io::Error::other(
                    "the integration gave no state at --at",
                )))
            }
        };
    }
    let mut jac = [[0.0; D]; D];
    g.jacobian(t, &y, &mut jac)
        .map_err(|source| RunError::Integration(IntegrationError::Rhs { t, source }))?;
    let dof = D / 2;
    let names = (1..=dof)
        .map(|i| format!("q{i}"))
        .chain((1..=dof).map(|i| format!("w{i}")))
        .collect();
    Ok(Linearization {
        model: sc.model.name(),
        t,
        names,
        y: y.to_vec(),
        jacobian: jac.iter().map(|r| r.to_vec()).collect(),
    })
}

impl Linearization {
    /// The JSON object (see the module docs).
    pub fn to_json(&self) -> Value {
        json!({
            "model": self.model,
            "t": self.t,
            "state": "cayley",
            "state_names": self.names,
            "y": self.y,
            "jacobian": self.jacobian,
            "layout": "jacobian[i][j] = d(dy_i/dt)/dy_j",
        })
    }

    /// The text table (see the module docs).
    pub fn to_table(&self) -> String {
        let mut s = format!(
            "{}: Jacobian of the Cayley-form right-hand side at t = {} s (row i = d(dy_i/dt)/dy, \
             column j = y_j)\n",
            self.model,
            num(self.t)
        );
        s.push_str("state y = [q; w]:\n");
        for (n, v) in self.names.iter().zip(&self.y) {
            let _ = writeln!(s, "  {n:>4} = {v:.9e}");
        }
        let _ = write!(s, "{:>5}", "");
        for n in &self.names {
            let _ = write!(s, " {n:>13}");
        }
        s.push('\n');
        for (n, row) in self.names.iter().zip(&self.jacobian) {
            let _ = write!(s, "{n:>5}");
            for v in row {
                let _ = write!(s, " {v:>13.6e}");
            }
            s.push('\n');
        }
        s
    }
}
