//! The state transition matrix and covariance outputs of `cayley simulate` (issue 12, item 4):
//! `--stm` writes `stm.csv`, a scenario `[covariance]` section adds `covariance.csv` and
//! `covariance.svg`.
//!
//! # The propagation
//!
//! Φ(t) = ∂z(t)/∂z(0) of the Cayley state z = [q; ω] comes from the variational equations
//! Φ̇ = F Φ of the generated model (`…WithStm`: its `rhs_jacobian`, the product F·Φ unrolled, Φ
//! carried through the model's state maps as Φ ← (∂map/∂z) Φ), integrated in a second run with
//! the scenario's method, tolerances, output times and state maps and the error control on the
//! state alone ([`ErrorControl::First`]): the state part then takes exactly the steps of the
//! state-only run, so the rows of `stm.csv` and `covariance.csv` are at the output times of
//! `trajectory.csv` (tested). After a state map (an MRP shadow switch) Φ and P refer to the
//! mapped chart, like the trajectory's own coordinates. The STM needs the Cayley formulation
//! with the generated code (the default; other choices are refused before integrating).
//!
//! # `[covariance]`
//!
//! ```toml
//! [covariance]
//! sigma = [1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-5, 1e-5, 1e-5, 1e-8, 1e-8, 1e-8]
//! # or: matrix = [[...], ...]   (12 × 12, symmetric, positive semi-definite)
//! ```
//!
//! gives P0, the covariance of the **traditional** initial state in the model's own units and
//! order ([`crate::map_jacobians`]): spacecraft [s'1..3, ω'1..3 (rad/s), x1..3 (ER), v1..3 (ER/s)],
//! wheel satellite [q'1..3 or σ1..3, ω_b1..3 (rad/s), θ1..3 (rad), θ̇1..3 (rad/s)]; `sigma` the
//! standard deviations (P0 = diag(σ²)). It is propagated as
//!
//! ```text
//! P(t) = M(t) Φ(t) N0 P0 N0ᵀ Φ(t)ᵀ M(t)ᵀ,  M(t) = ∂y/∂z at z(t), N0 = ∂z/∂y at y(0) = M(0)⁻¹
//! ```
//!
//! (exact map Jacobians, [`StateMap`]). `covariance.csv` has the columns `t`, the upper triangle
//! of P in the traditional order, row by row, `p_i_j` for 1 ≤ i ≤ j ≤ 12, then
//! `sigma_position_km` = √(P_x1x1 + P_x2x2 + P_x3x3) · ER (spacecraft only) and
//! `sigma_attitude_deg` = √tr(B' P_pp B'ᵀ) in degrees, where P_pp is the attitude parameters'
//! block and B'(p) the matrix of ω = B'ṗ, so that δθ = B' δp is the linearized small rotation of
//! an attitude error (for MRPs B' = 4/(1 + |s|²)·(a rotation), so at s = 0 this is the
//! 4·atan linearization 4·√tr P_ss; for CRPs 2·√tr P_qq at q = 0). Both are root-sum-square over
//! the three axes. `covariance.svg` plots 1σ and 3σ of both along the run.

use std::fmt::Write as _;
use std::io::Write as _;

use cayley_runtime::ode::{
    solve_with, Dop853, ErrorControl, IntegrationError, Ode45, Options, OutputMode, Rk4, Sink,
    Stats, Tolerance,
};
use cayley_runtime::{OdeSystem, Unmapped};
use nalgebra::{DMatrix, SymmetricEigen};
use serde::Deserialize;

use crate::error::{num, ParamError};
use crate::generated as g;
use crate::map_jacobians::{mat_mul, transpose, StateMap};
use crate::outdir::{OutFile, OutputDir};
use crate::plot::{Decimator, Figure, Panel, Series, DECIMATION_COLUMNS};
use crate::run::{initial_states, PaperModel, RunError};
use crate::scenario::{Method, ModelKind, Scenario};
use crate::spacecraft::Spacecraft;
use crate::wheels::{Attitude, Wheels};
use crate::wheels_mrp::WheelsMrp;

/// The scenario's `[covariance]` table: exactly one of `sigma` and `matrix` (see the module docs).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CovarianceSettings {
    /// Standard deviations of the traditional initial state (12, finite, ≥ 0).
    pub sigma: Option<Vec<f64>>,
    /// The full covariance of the traditional initial state (12 × 12, symmetric to 1e-12
    /// relative, positive semi-definite).
    pub matrix: Option<Vec<Vec<f64>>>,
}

/// The dimension of a covariance-capable model's traditional state.
const DIM: usize = 12;

/// Relative symmetry tolerance of `covariance.matrix`.
pub const SYMMETRY_TOLERANCE: f64 = 1e-12;

/// Smallest eigenvalue allowed of the correlation matrix D^-½ P D^-½ (round-off of a PSD input).
pub const PSD_TOLERANCE: f64 = 1e-10;

/// The validated initial covariance P0 (traditional coordinates) of the scenario's
/// `[covariance]`, or `None` without the section; errors name `covariance.sigma`,
/// `covariance.matrix` or `covariance`.
pub fn initial_covariance(sc: &Scenario) -> Result<Option<[[f64; DIM]; DIM]>, ParamError> {
    let Some(cov) = &sc.covariance else {
        return Ok(None);
    };
    if sc.model == ModelKind::Translation {
        return Err(ParamError::new(
            "covariance",
            "only the spacecraft and wheels models have a covariance output",
        ));
    }
    let order = "its traditional state has 12 components (see the README's covariance section)";
    match (&cov.sigma, &cov.matrix) {
        (Some(_), Some(_)) => Err(ParamError::new(
            "covariance",
            "give either `sigma` or `matrix`, not both",
        )),
        (None, None) => Err(ParamError::new(
            "covariance",
            "needs `sigma` (standard deviations) or `matrix` (the full covariance)",
        )),
        (Some(s), None) => {
            if s.len() != DIM {
                return Err(ParamError::new(
                    "covariance.sigma",
                    format!("has {} entries, need 12: {order}", s.len()),
                ));
            }
            let mut p = [[0.0; DIM]; DIM];
            for (i, &v) in s.iter().enumerate() {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(ParamError::new(
                        "covariance.sigma",
                        format!("entry {i} must be finite and non-negative, got {}", num(v)),
                    ));
                }
                p[i][i] = v * v;
            }
            Ok(Some(p))
        }
        (None, Some(m)) => matrix_covariance(m, order).map(Some),
    }
}

/// `covariance.matrix`: size, finiteness, symmetry and positive semi-definiteness.
#[allow(clippy::needless_range_loop)] // pairs (i, j) of a matrix
fn matrix_covariance(m: &[Vec<f64>], order: &str) -> Result<[[f64; DIM]; DIM], ParamError> {
    let err = |msg: String| Err(ParamError::new("covariance.matrix", msg));
    if m.len() != DIM {
        return err(format!("has {} rows, need 12: {order}", m.len()));
    }
    let mut p = [[0.0; DIM]; DIM];
    for (i, row) in m.iter().enumerate() {
        if row.len() != DIM {
            return err(format!("row {i} has {} entries, need 12", row.len()));
        }
        for (j, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return err(format!("entry [{i}][{j}] must be finite, got {}", num(v)));
            }
            p[i][j] = v;
        }
    }
    for i in 0..DIM {
        for j in i + 1..DIM {
            let (a, b) = (p[i][j], p[j][i]);
            if (a - b).abs() > SYMMETRY_TOLERANCE * a.abs().max(b.abs()) {
                return err(format!(
                    "is not symmetric: [{i}][{j}] = {} but [{j}][{i}] = {}",
                    num(a),
                    num(b)
                ));
            }
        }
    }
    // Positive semi-definite: a non-negative diagonal, zero rows where it is zero, and the
    // correlation matrix D^-½ P D^-½ (unit-free, so every block counts alike) with no eigenvalue
    // below −PSD_TOLERANCE.
    let d: Vec<f64> = (0..DIM).map(|i| p[i][i]).collect();
    if let Some(i) = d.iter().position(|&v| v < 0.0) {
        return err(format!(
            "is not positive semi-definite: diagonal entry [{i}][{i}] = {} is negative",
            num(d[i])
        ));
    }
    for i in 0..DIM {
        if d[i] == 0.0 {
            if let Some(j) = (0..DIM).find(|&j| p[i][j] != 0.0 || p[j][i] != 0.0) {
                return err(format!(
                    "is not positive semi-definite: [{i}][{i}] = 0 but [{i}][{j}] = {}",
                    num(p[i][j])
                ));
            }
        }
    }
    let scale = |i: usize| if d[i] > 0.0 { d[i].sqrt() } else { 1.0 };
    let corr = DMatrix::from_fn(DIM, DIM, |i, j| {
        0.5 * (p[i][j] + p[j][i]) / (scale(i) * scale(j))
    });
    let lmin = SymmetricEigen::new(corr).eigenvalues.min();
    if lmin.is_nan() || lmin < -PSD_TOLERANCE {
        return err(format!(
            "is not positive semi-definite: the correlation matrix has the eigenvalue {lmin:.3e}"
        ));
    }
    Ok(p)
}

/// The checks of `--stm` and `[covariance]` against the run's choices, before integrating:
/// `Err` carries the one-line message (the option or key first).
pub fn check_run(sc: &Scenario, cayley_generated: bool, stm: bool) -> Result<(), String> {
    let what = if stm { "--stm" } else { "covariance" };
    if (stm || sc.covariance.is_some()) && !cayley_generated {
        return Err(format!(
            "{what}: the state transition matrix is propagated in the Cayley form with the \
             generated code; drop --formulation traditional and --cayley-impl generic"
        ));
    }
    Ok(())
}

/// A generated model's variational system (`…WithStm`, generated with Φ carried through the
/// model's state maps), on z = [y; vec(Φ)], E = D + D².
pub trait WithStm<const D: usize, const E: usize> {
    /// The generated `…WithStm` type.
    type Stm: OdeSystem<E>;
    /// The variational system of this model.
    fn with_stm(self) -> Self::Stm;
    /// [y0; vec(I)].
    fn stm_initial(y0: &[f64; D]) -> [f64; E];
}

macro_rules! with_stm {
    ($($ty:ty, $stm:ty, $d:literal, $e:literal);*) => {$(
        impl WithStm<$d, $e> for $ty {
            type Stm = $stm;
            fn with_stm(self) -> $stm {
                <$stm>::new(self)
            }
            fn stm_initial(y0: &[f64; $d]) -> [f64; $e] {
                <$stm>::initial(y0)
            }
        }
    )*};
}

with_stm!(
    g::spacecraft::Spacecraft, g::spacecraft::SpacecraftWithStm, 12, 156;
    g::wheels::Wheels, g::wheels::WheelsWithStm, 12, 156;
    g::wheels_mrp::WheelsMrp, g::wheels_mrp::WheelsMrpWithStm, 12, 156;
    g::translation::Translation, g::translation::TranslationWithStm, 2, 6
);

/// Integrates the variational system `sys` from [y0; vec(I)] = `x0` over the scenario's span,
/// with its method, tolerances, output times and state maps, error control on the state alone
/// (the first `d` components).
pub fn integrate_stm<const E: usize, S: OdeSystem<E>, K: Sink<E>>(
    sys: &S,
    x0: [f64; E],
    d: usize,
    sc: &Scenario,
    sink: &mut K,
) -> Result<Stats, IntegrationError> {
    if sc.integrator.state_maps {
        integrate_charted(sys, x0, d, sc, sink)
    } else {
        integrate_charted(&Unmapped(sys), x0, d, sc, sink)
    }
}

/// [`integrate_stm`] on `sys` as given (with or without its state maps).
fn integrate_charted<const E: usize, S: OdeSystem<E>, K: Sink<E>>(
    sys: &S,
    x0: [f64; E],
    d: usize,
    sc: &Scenario,
    sink: &mut K,
) -> Result<Stats, IntegrationError> {
    let it = &sc.integrator;
    let mut opts = Options::<E>::with_tolerances(it.rtol, it.atol);
    opts.atol = Tolerance::Scalar(it.atol);
    opts.refine = it.refine;
    opts.max_steps = it.max_steps;
    opts.output_times = sc.output.times.clone();
    opts.error_control = ErrorControl::First(d);
    let times = sc.output.times.as_deref();
    let one_per_step = times.map_or(OutputMode::Refine(1), OutputMode::Times);
    let tf = sc.duration;
    let summary = match it.method {
        Method::Ode45 => solve_with(
            &mut Ode45::new(sys, 0.0, tf, x0, &opts)?,
            opts.output_mode(),
            &mut [],
            sink,
        )?,
        Method::Dop853 => solve_with(
            &mut Dop853::new(sys, 0.0, tf, x0, &opts)?,
            one_per_step,
            &mut [],
            sink,
        )?,
        Method::Rk4 => solve_with(
            &mut Rk4::new(sys, 0.0, tf, x0, it.step)?,
            one_per_step,
            &mut [],
            sink,
        )?,
    };
    Ok(summary.stats)
}

/// The covariance part of a run: P0 mapped into Cayley coordinates, the map, the figure data.
struct CovAcc {
    map: StateMap,
    /// N0 P0 N0ᵀ.
    s0: [[f64; DIM]; DIM],
    /// km per ER (spacecraft), or `None`.
    km_per_er: Option<f64>,
    /// `covariance.csv` (taken when finished).
    csv: Option<OutFile>,
    x_scale: f64,
    /// 1σ, 3σ position; 1σ, 3σ attitude.
    series: [Decimator; 4],
}

impl CovAcc {
    /// P(t) in traditional coordinates from the Cayley state z and Φ (see the module docs).
    fn covariance(&self, z: &[f64; DIM], phi: &[[f64; DIM]; DIM]) -> [[f64; DIM]; DIM] {
        let g = mat_mul(&self.map.trad_from_cayley(z), phi);
        mat_mul(&mat_mul(&g, &self.s0), &transpose(&g))
    }

    fn header(&self) -> String {
        let mut s = String::from("t");
        for i in 1..=DIM {
            for j in i..=DIM {
                let _ = write!(s, ",p_{i}_{j}");
            }
        }
        if self.km_per_er.is_some() {
            s.push_str(",sigma_position_km");
        }
        s.push_str(",sigma_attitude_deg\n");
        s
    }

    fn point(&mut self, t: f64, z: &[f64; DIM], phi: &[[f64; DIM]; DIM], line: &mut String) {
        let p = self.covariance(z, phi);
        let y = self.map.from_cayley(z);
        let _ = write!(line, "{t:?}");
        for i in 0..DIM {
            for v in &p[i][i..] {
                let _ = write!(line, ",{v:?}");
            }
        }
        let x = t * self.x_scale;
        if let Some(k) = self.km_per_er {
            let s = (p[6][6] + p[7][7] + p[8][8]).max(0.0).sqrt() * k;
            let _ = write!(line, ",{s:?}");
            self.series[0].push(x, s);
            self.series[1].push(x, 3.0 * s);
        }
        let b = self.map.attitude_b([y[0], y[1], y[2]]);
        // tr(B P Bᵀ) = Σ_i Σ_jk B_ij P_jk B_ik.
        let mut tr = 0.0;
        for row in &b {
            for j in 0..3 {
                for k in 0..3 {
                    tr += row[j] * p[j][k] * row[k];
                }
            }
        }
        let a = tr.max(0.0).sqrt().to_degrees();
        let _ = write!(line, ",{a:?}");
        self.series[2].push(x, a);
        self.series[3].push(x, 3.0 * a);
        line.push('\n');
    }

    fn figure(self, title_model: &str, x_label: &str, x_range: (f64, f64)) -> Figure {
        let [p1, p3, a1, a3] = self.series;
        let pair = |y_label: &str, one: Decimator, three: Decimator| Panel {
            y_label: y_label.to_string(),
            series: vec![
                Series {
                    label: "1σ".into(),
                    points: one.finish(),
                    dashed: false,
                },
                Series {
                    label: "3σ".into(),
                    points: three.finish(),
                    dashed: false,
                },
            ],
        };
        let mut panels = Vec::new();
        if self.km_per_er.is_some() {
            panels.push(pair("position uncertainty (km)", p1, p3));
        }
        panels.push(pair("attitude uncertainty (deg)", a1, a3));
        Figure {
            title: format!("Covariance  {title_model}: 1σ and 3σ uncertainty (RSS of 3 axes)"),
            x_label: x_label.to_string(),
            x_range,
            panels,
        }
    }
}

/// The sink of the STM run: `stm.csv` rows and the covariance, the first write error kept.
struct StmSink<const D: usize> {
    stm: Option<OutFile>,
    cov: Option<CovAcc>,
    points: usize,
    error: Option<std::io::Error>,
    line: String,
}

impl<const D: usize> StmSink<D> {
    fn write(&mut self, t: f64, x: &[f64]) -> std::io::Result<()> {
        let phi = &x[D..D + D * D];
        if let Some(f) = &mut self.stm {
            self.line.clear();
            if self.points == 0 {
                self.line.push('t');
                for i in 1..=D {
                    for j in 1..=D {
                        let _ = write!(self.line, ",phi_{i}_{j}");
                    }
                }
                self.line.push('\n');
            }
            let _ = write!(self.line, "{t:?}");
            for v in phi {
                let _ = write!(self.line, ",{v:?}");
            }
            self.line.push('\n');
            f.write_all(self.line.as_bytes())?;
        }
        if let Some(cov) = &mut self.cov {
            self.line.clear();
            if self.points == 0 {
                self.line.push_str(&cov.header());
            }
            let mut z = [0.0; DIM];
            z.copy_from_slice(&x[..DIM]);
            let phi: [[f64; DIM]; DIM] =
                std::array::from_fn(|i| std::array::from_fn(|j| phi[i * DIM + j]));
            cov.point(t, &z, &phi, &mut self.line);
            if let Some(f) = &mut cov.csv {
                f.write_all(self.line.as_bytes())?;
            }
        }
        self.points += 1;
        Ok(())
    }
}

impl<const D: usize, const E: usize> Sink<E> for StmSink<D> {
    fn output(&mut self, t: f64, x: &[f64; E]) {
        if self.error.is_none() {
            if let Err(e) = self.write(t, x) {
                self.error = Some(e);
            }
        }
    }
}

/// What the STM run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StmReport {
    /// The variational run's statistics.
    pub stats: Stats,
    /// Rows written.
    pub points: usize,
}

/// Runs the variational equations of the scenario's model and writes `stm.csv` (with `stm`) and,
/// with a `[covariance]` section, `covariance.csv` and `covariance.svg` into `dir`.
pub fn write_outputs(sc: &Scenario, dir: &mut OutputDir, stm: bool) -> Result<StmReport, RunError> {
    let p0 = initial_covariance(sc)?;
    match sc.model {
        ModelKind::Spacecraft => {
            let m = Spacecraft::new(&sc.spacecraft)?;
            let map = StateMap::spacecraft(&m);
            let km = Some(m.meters_per_er / 1000.0);
            run_12(&m, map, km, sc, dir, stm, p0)
        }
        ModelKind::Wheels => match sc.wheels.attitude {
            Attitude::Crp => {
                let m = Wheels::new(&sc.wheels)?;
                run_12(&m, StateMap::WheelsCrp, None, sc, dir, stm, p0)
            }
            Attitude::Mrp => {
                let m = WheelsMrp::new(&sc.wheels)?;
                run_12(&m, StateMap::WheelsMrp, None, sc, dir, stm, p0)
            }
        },
        ModelKind::Translation => {
            let m = crate::translation::Translation::new(&sc.translation)?;
            let (_, z0) = initial_states(&m)?;
            let mut sink = StmSink::<2> {
                stm: Some(dir.create("stm.csv")?),
                cov: None,
                points: 0,
                error: None,
                line: String::new(),
            };
            let sys = m.generated_rhs().with_stm();
            let x0 = g::translation::Translation::stm_initial(&z0);
            let stats = integrate_stm(&sys, x0, 2, sc, &mut sink)?;
            finish(sink, stats, dir, sc)
        }
    }
}

/// [`write_outputs`] for a 12-state model with its state map.
fn run_12<P: PaperModel<12>>(
    m: &P,
    map: StateMap,
    km_per_er: Option<f64>,
    sc: &Scenario,
    dir: &mut OutputDir,
    stm: bool,
    p0: Option<[[f64; DIM]; DIM]>,
) -> Result<StmReport, RunError>
where
    P::Generated: WithStm<12, 156>,
{
    let (y0, z0) = initial_states(m)?;
    let x_scale = if km_per_er.is_some() { 1.0 / 60.0 } else { 1.0 };
    let cov = match p0 {
        Some(p0) => {
            let n0 = map.cayley_from_trad(&y0);
            let x1 = sc.duration * x_scale;
            Some(CovAcc {
                map,
                s0: mat_mul(&mat_mul(&n0, &p0), &transpose(&n0)),
                km_per_er,
                csv: Some(dir.create("covariance.csv")?),
                x_scale,
                series: std::array::from_fn(|_| Decimator::new(0.0, x1, DECIMATION_COLUMNS)),
            })
        }
        None => None,
    };
    let mut sink = StmSink::<12> {
        stm: if stm {
            Some(dir.create("stm.csv")?)
        } else {
            None
        },
        cov,
        points: 0,
        error: None,
        line: String::new(),
    };
    let sys = m.generated_rhs().with_stm();
    let stats = integrate_stm(&sys, P::Generated::stm_initial(&z0), 12, sc, &mut sink)?;
    finish(sink, stats, dir, sc)
}

/// Finishes the files of the STM run and draws `covariance.svg`.
fn finish<const D: usize>(
    mut sink: StmSink<D>,
    stats: Stats,
    dir: &mut OutputDir,
    sc: &Scenario,
) -> Result<StmReport, RunError> {
    if let Some(e) = sink.error.take() {
        return Err(RunError::Output(e));
    }
    if let Some(f) = sink.stm.take() {
        f.finish()?;
    }
    if let Some(cov) = sink.cov.take() {
        let spacecraft = cov.km_per_er.is_some();
        let (x_label, x1) = if spacecraft {
            ("time (min)", sc.duration / 60.0)
        } else {
            ("time (s)", sc.duration)
        };
        let mut cov = cov;
        if let Some(file) = cov.csv.take() {
            file.finish()?;
        }
        let fig = cov.figure(sc.model.name(), x_label, (0.0, x1));
        let svg = fig.to_svg().map_err(std::io::Error::other)?;
        dir.write("covariance.svg", svg.as_bytes())?;
    }
    Ok(StmReport {
        stats,
        points: sink.points,
    })
}
