//! `cayley linearize <scenario> [--at T] [--coords cayley|traditional] [--json]`: the Jacobian
//! F = ∂ẏ/∂y of the model's right-hand side at the state the scenario reaches at t = T (default
//! t0 = 0), with ẏ there, for controller design (ẏ ≈ f(y*) + F (y − y*)).
//!
//! - `--coords cayley` (default): y = [q; ω], F from the generated `rhs_jacobian`.
//! - `--coords traditional` (spacecraft, wheels): y the traditional state of
//!   [`crate::map_jacobians`] (e.g. MRPs, body rate, position, velocity), F = (M F_z + Ṁ) M⁻¹
//!   from the generated Cayley-form Jacobian F_z and the exact map Jacobian M = ∂y/∂z and its
//!   rate ([`StateMap::traditional_jacobian`]); ẏ = M ż.
//!
//! The state at T comes from integrating the scenario's Cayley form with its method, tolerances
//! and state maps up to T (dense output at T).
//!
//! The text form is a table, row i = ∂ẏ_i/∂y, column j = y_j, under the names of
//! `trajectory.csv` (q1..qM, w1..wM) or of the traditional state; `--json` prints one object
//! `{"model", "t", "state", "state_names", "y", "ydot", "jacobian"}` with `jacobian[i][j]` =
//! ∂ẏ_i/∂y_j at full precision.

use std::cell::Cell;
use std::fmt::Write as _;

use cayley_runtime::ode::IntegrationError;
use cayley_runtime::{OdeJacobian, OdeSystem};
use serde_json::{json, Value};

use crate::error::{num, ParamError};
use crate::map_jacobians::StateMap;
use crate::run::{initial_states, integrate, Control, PaperModel, RunError};
use crate::scenario::{ModelKind, Scenario};
use crate::spacecraft::Spacecraft;
use crate::translation::Translation;
use crate::wheels::{Attitude, Wheels};
use crate::wheels_mrp::WheelsMrp;

/// The coordinates of a linearization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Coords {
    /// The Cayley state [q; ω].
    #[default]
    Cayley,
    /// The model's traditional state (spacecraft and wheels).
    Traditional,
}

/// The Jacobian at one state.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// The model's name.
    pub model: &'static str,
    /// The time, s.
    pub t: f64,
    /// The coordinates of `y`.
    pub coords: Coords,
    /// The state's component names (q1..qM, w1..wM, or the traditional names).
    pub names: Vec<String>,
    /// The state y at t.
    pub y: Vec<f64>,
    /// ẏ at t.
    pub ydot: Vec<f64>,
    /// ∂ẏ/∂y, row i = ∂ẏ_i/∂y.
    pub jacobian: Vec<Vec<f64>>,
}

/// Integrates the scenario to `at` (default 0) and evaluates the Jacobian there in `coords`.
/// A time outside [0, duration] or not finite is an error naming `--at`; traditional
/// coordinates of the translation model are an error naming `--coords`.
pub fn linearize(
    sc: &Scenario,
    at: Option<f64>,
    coords: Coords,
) -> Result<Linearization, RunError> {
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
    let (lin, map) = match sc.model {
        ModelKind::Spacecraft => {
            let m = Spacecraft::new(&sc.spacecraft)?;
            (at_time(&m, sc, t)?, Some(StateMap::spacecraft(&m)))
        }
        ModelKind::Wheels => match sc.wheels.attitude {
            Attitude::Crp => (
                at_time(&Wheels::new(&sc.wheels)?, sc, t)?,
                Some(StateMap::WheelsCrp),
            ),
            Attitude::Mrp => (
                at_time(&WheelsMrp::new(&sc.wheels)?, sc, t)?,
                Some(StateMap::WheelsMrp),
            ),
        },
        ModelKind::Translation => (at_time(&Translation::new(&sc.translation)?, sc, t)?, None),
    };
    match (coords, map) {
        (Coords::Cayley, _) => Ok(lin),
        (Coords::Traditional, Some(map)) => Ok(lin.traditional(map)),
        (Coords::Traditional, None) => Err(ParamError::new(
            "--coords",
            "the translation model has no traditional state map (use --coords cayley)",
        )
        .into()),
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
    let failed = |source| RunError::Integration(IntegrationError::Rhs { t, source });
    let mut jac = [[0.0; D]; D];
    g.jacobian(t, &y, &mut jac).map_err(failed)?;
    let mut ydot = [0.0; D];
    g.rhs(t, &y, &mut ydot).map_err(failed)?;
    let dof = D / 2;
    let names = (1..=dof)
        .map(|i| format!("q{i}"))
        .chain((1..=dof).map(|i| format!("w{i}")))
        .collect();
    Ok(Linearization {
        model: sc.model.name(),
        t,
        coords: Coords::Cayley,
        names,
        y: y.to_vec(),
        ydot: ydot.to_vec(),
        jacobian: jac.iter().map(|r| r.to_vec()).collect(),
    })
}

impl Linearization {
    /// The same linearization in the traditional coordinates of `map` (see the module docs).
    fn traditional(self, map: StateMap) -> Self {
        let arr = |v: &[f64]| -> [f64; 12] { v.try_into().expect("a 12-state model") };
        let (z, zdot) = (arr(&self.y), arr(&self.ydot));
        let f_z: [[f64; 12]; 12] = std::array::from_fn(|i| arr(&self.jacobian[i]));
        let (m, _) = map.trad_from_cayley_and_rate(&z, &zdot);
        let ydot: Vec<f64> = m
            .iter()
            .map(|r| r.iter().zip(&zdot).map(|(a, b)| a * b).sum())
            .collect();
        Linearization {
            coords: Coords::Traditional,
            names: map.names().iter().map(|n| n.to_string()).collect(),
            y: map.from_cayley(&z).to_vec(),
            ydot,
            jacobian: map
                .traditional_jacobian(&z, &zdot, &f_z)
                .iter()
                .map(|r| r.to_vec())
                .collect(),
            ..self
        }
    }

    /// What the coordinates are called in the outputs.
    fn coords_name(&self) -> &'static str {
        match self.coords {
            Coords::Cayley => "cayley",
            Coords::Traditional => "traditional",
        }
    }

    /// The JSON object (see the module docs).
    pub fn to_json(&self) -> Value {
        json!({
            "model": self.model,
            "t": self.t,
            "state": self.coords_name(),
            "state_names": self.names,
            "y": self.y,
            "ydot": self.ydot,
            "jacobian": self.jacobian,
            "layout": "jacobian[i][j] = d(dy_i/dt)/dy_j",
        })
    }

    /// The text table (see the module docs).
    pub fn to_table(&self) -> String {
        let (what, state) = match self.coords {
            Coords::Cayley => ("Cayley-form", "state y = [q; w], dy/dt:"),
            Coords::Traditional => ("traditional", "traditional state y, dy/dt:"),
        };
        let mut s = format!(
            "{}: Jacobian of the {what} right-hand side at t = {} s (row i = d(dy_i/dt)/dy, \
             column j = y_j)\n{state}\n",
            self.model,
            num(self.t)
        );
        for ((n, v), d) in self.names.iter().zip(&self.y).zip(&self.ydot) {
            let _ = writeln!(s, "  {n:>4} = {v:>16.9e}   {d:>16.9e}");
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
