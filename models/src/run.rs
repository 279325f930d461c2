//! The simulation driver behind `cayley simulate` and `cayley compare`: integrates a scenario in
//! either formulation and delivers each output point in both descriptions (generalized
//! coordinates q, Cayley quasi-velocities ω, generalized velocities q̇, and the model's
//! traditional state, with its energy and conserved quantities) to a [`PointSink`] as the
//! integrator produces it, so that memory does not grow with the number of points. A
//! [`Trajectory`] is the sink that collects them.
//!
//! Whatever the formulation integrated, the other description is computed from it at each output
//! point through the Cayley kinematics (q̇ = A(q)ω, ω = A(q)⁻¹q̇).
//!
//! # Coordinate singularities
//!
//! Attitude parameters have a singularity: CRPs are infinite at a 180° rotation, MRPs at 360°
//! (MRPs never get there when the model switches them to their shadow set). After every accepted
//! step the driver checks the attitude parameters against the model's [`ChartLimit`]: a run whose
//! parameters pass |p| = [`CHART_LIMIT`] stops with [`RunError::Singularity`], a one-line message
//! naming the parameters, their size, the time and the reason; an integrator failure (step size
//! underflow, too many steps) while they are larger than [`NEAR_CHART_LIMIT`] is reported the same
//! way, since that is its cause.

use std::cell::Cell;
use std::f64::consts::TAU;
use std::io::{IsTerminal, Write as _};
use std::time::{Duration, Instant};

use cayley_runtime::ode::{
    solve_with, Dop853, IntegrationError, Ode45, Options, OutputMode, Rk4, Sink, Stats, Stepper,
    Tolerance,
};
use cayley_runtime::reference::{qdot_from_omega, CayleyRhs, ReferenceError};
use cayley_runtime::{OdeSystem, Unmapped};
use thiserror::Error;

use crate::error::{num, nums, ParamError};
use crate::invariants::Conserved;
use crate::scenario::{Method, ModelKind, Scenario};
use crate::spacecraft::Spacecraft;
use crate::translation::Translation;
use crate::wheels::{Attitude, Wheels};
use crate::wheels_mrp::WheelsMrp;

/// Which equations are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Formulation {
    /// The Cayley form: state [q, ω], N-dimensional rigid-body equations (Table 2).
    Cayley,
    /// The hand-written traditional equations of the model (Euler + two-body, …).
    Traditional,
}

impl Formulation {
    /// The formulation's name.
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Cayley => "cayley",
            Formulation::Traditional => "traditional",
        }
    }
}

/// Why a run failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// An impossible parameter.
    #[error("{0}")]
    Param(#[from] ParamError),
    /// The integrator stopped.
    #[error("integration failed: {0}")]
    Integration(#[from] IntegrationError),
    /// The generic Cayley right-hand side could not be built.
    #[error("Cayley right-hand side: {0}")]
    Reference(#[from] ReferenceError),
    /// The sink could not take an output point (e.g. the disk is full).
    #[error("writing the output: {0}")]
    Output(#[from] std::io::Error),
    /// The coordinates reached a singularity of their chart (see [`ChartLimit`]); the message
    /// names them, their size, the time and the reason.
    #[error("{0}")]
    Singularity(String),
}

/// The size of attitude parameters (|q| of CRPs, |s| of MRPs) past which a run stops with
/// [`RunError::Singularity`]: 1e3, a rotation by 179.89° for CRPs (2 atan 1e3) and by 359.77° for
/// MRPs (4 atan 1e3), where q̇ ∝ |q|² makes every step a thousand times harder than at 90°.
pub const CHART_LIMIT: f64 = 1e3;

/// The size of attitude parameters above which an integrator failure (step size underflow, the
/// step limit) is reported as the singularity it is: 10, a rotation by 168.6° for CRPs.
pub const NEAR_CHART_LIMIT: f64 = 10.0;

/// Where a model's coordinates have a singularity: a block of attitude parameters, the same
/// components of the integrated state in both formulations (the traditional state and the Cayley
/// state [q; ω] both start with them), that is infinite at some rotation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChartLimit {
    /// What they are, e.g. "attitude CRPs (q1, q2, q3)".
    pub coordinates: &'static str,
    /// The symbol of their size, e.g. "q" (the message says |q|).
    pub symbol: &'static str,
    /// The index of the block's first component (three components).
    pub first: usize,
    /// Why they are infinite there and what to do about it.
    pub reason: &'static str,
}

impl ChartLimit {
    /// The CRPs of the paper's wheel satellite.
    pub const CRP: ChartLimit = ChartLimit {
        coordinates: "attitude CRPs (q1, q2, q3)",
        symbol: "q",
        first: 0,
        reason: "CRPs are infinite at a 180° rotation; use the MRP model (`attitude = \"mrp\"` \
                 in [wheels])",
    };

    /// MRPs (the spacecraft's s', the MRP wheel satellite's σ).
    pub const MRP: ChartLimit = ChartLimit {
        coordinates: "attitude MRPs (s1, s2, s3)",
        symbol: "s",
        first: 0,
        reason: "MRPs are infinite at a 360° rotation, and this formulation does not switch \
                 them to their shadow set",
    };

    /// The size |p| of the block in the state `y`.
    pub fn size(&self, y: &[f64]) -> f64 {
        y[self.first..self.first + 3]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
    }

    /// The one-line error of the block reaching size `size` at time `t`.
    pub fn message(&self, size: f64, t: f64) -> String {
        format!(
            "{} reached |{}| = {size:.1e} at t = {t:.2} s: {}",
            self.coordinates, self.symbol, self.reason
        )
    }
}

/// One output point in both descriptions (slices of length M, or the traditional state's length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point<'a> {
    /// Time, s.
    pub t: f64,
    /// Generalized coordinates q.
    pub q: &'a [f64],
    /// Cayley quasi-velocities ω.
    pub w: &'a [f64],
    /// Generalized velocities q̇.
    pub qd: &'a [f64],
    /// The model's traditional state.
    pub traditional: &'a [f64],
    /// The traditional state with the whole travel of the angles a state map wrapped or shifted
    /// by whole turns (followed across the output points by an [`AngleUnwrapper`]; the same as
    /// `traditional` for a model without such angles).
    pub unwrapped: &'a [f64],
    /// The model's energy (J; see each model's `energy`).
    pub energy: f64,
    /// The quantities the model conserves, at this point.
    pub conserved: &'a [Conserved],
}

/// Receives the output points of a run in time order; an error stops the integration.
pub trait PointSink {
    /// Takes one output point.
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()>;
}

/// A computed trajectory in both descriptions, collected in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The model.
    pub model: ModelKind,
    /// The integrated formulation.
    pub formulation: Formulation,
    /// Which implementation of the right-hand side was integrated.
    pub implementation: &'static str,
    /// Output times, s.
    pub t: Vec<f64>,
    /// Generalized coordinates q (M per point).
    pub q: Vec<Vec<f64>>,
    /// Cayley quasi-velocities ω (M per point).
    pub w: Vec<Vec<f64>>,
    /// Generalized velocities q̇ (M per point).
    pub qd: Vec<Vec<f64>>,
    /// The model's traditional state at each point.
    pub traditional: Vec<Vec<f64>>,
    /// Integrator statistics.
    pub stats: Stats,
    /// The model's energy at each point (J; see each model's `energy`).
    pub energy: Vec<f64>,
}

impl PointSink for Trajectory {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        self.t.push(p.t);
        self.q.push(p.q.to_vec());
        self.w.push(p.w.to_vec());
        self.qd.push(p.qd.to_vec());
        self.traditional.push(p.traditional.to_vec());
        self.energy.push(p.energy);
        Ok(())
    }
}

/// How a run reports on itself while it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Control {
    /// Show progress on stderr once the run takes longer than [`PROGRESS_AFTER`] (the CLI sets
    /// it when stderr is a terminal).
    pub progress: bool,
}

impl Control {
    /// Progress when stderr is a terminal, silent otherwise.
    pub fn for_terminal() -> Self {
        Self {
            progress: std::io::stderr().is_terminal(),
        }
    }
}

/// How long a run goes before it starts showing progress.
pub const PROGRESS_AFTER: Duration = Duration::from_secs(2);

/// A [`Stepper`] that runs another one, stops it when the sink failed (`stop`), and shows
/// progress on stderr.
struct Monitored<'a, St> {
    inner: St,
    stop: &'a Cell<bool>,
    guard: Guard<'a>,
    progress: bool,
    start: Instant,
    last_shown: Option<Instant>,
}

impl<'a, St> Monitored<'a, St> {
    fn new(inner: St, stop: &'a Cell<bool>, guard: Guard<'a>, ctl: Control) -> Self {
        Self {
            inner,
            stop,
            guard,
            progress: ctl.progress,
            start: Instant::now(),
            last_shown: None,
        }
    }

    /// One progress line (overwritten in place), at most four times a second.
    fn show(&mut self, t: f64, tf: f64, steps: usize) {
        let now = Instant::now();
        if now.duration_since(self.start) < PROGRESS_AFTER
            || self
                .last_shown
                .is_some_and(|l| now.duration_since(l) < Duration::from_millis(250))
        {
            return;
        }
        self.last_shown = Some(now);
        let mut err = std::io::stderr().lock();
        let _ = write!(
            err,
            "\r  t = {:.1} s of {:.1} s ({:.0} %), {steps} steps, {:.0} s",
            t,
            tf,
            100.0 * t / tf,
            now.duration_since(self.start).as_secs_f64()
        );
        let _ = err.flush();
    }

    /// Clears the progress line, if one was shown.
    fn finish(&self) {
        if self.last_shown.is_some() {
            let _ = write!(std::io::stderr(), "\r\x1b[2K");
        }
    }
}

impl<const D: usize, St: Stepper<D>> Stepper<D> for Monitored<'_, St> {
    fn t(&self) -> f64 {
        self.inner.t()
    }
    fn y(&self) -> &[f64; D] {
        self.inner.y()
    }
    fn t_prev(&self) -> f64 {
        self.inner.t_prev()
    }
    fn y_prev(&self) -> &[f64; D] {
        self.inner.y_prev()
    }
    fn t_final(&self) -> f64 {
        self.inner.t_final()
    }
    fn is_finished(&self) -> bool {
        self.inner.is_finished()
    }
    fn step(&mut self) -> Result<(), IntegrationError> {
        if self.stop.get() {
            // The sink's own error is reported instead of this one.
            return Err(IntegrationError::InvalidInput("output failed".into()));
        }
        let result = self.inner.step();
        if let Some(chart) = self.guard.chart {
            let size = chart.size(self.inner.y());
            let singular = match result {
                Ok(()) => size > CHART_LIMIT,
                Err(_) => size > NEAR_CHART_LIMIT,
            };
            if singular {
                let message = chart.message(size, self.inner.t());
                self.guard.singularity.set(Some(message));
                return Err(result.err().unwrap_or_else(|| {
                    IntegrationError::InvalidInput("coordinate singularity".into())
                }));
            }
        }
        result?;
        let steps = self.inner.stats().accepted_steps;
        if self.progress && steps % 64 == 0 {
            let (t, tf) = (self.inner.t(), self.inner.t_final());
            self.show(t, tf, steps);
        }
        Ok(())
    }
    fn interpolate(&mut self, t: f64, y: &mut [f64; D]) -> Result<(), IntegrationError> {
        self.inner.interpolate(t, y)
    }
    fn stats(&self) -> Stats {
        self.inner.stats()
    }
    fn map_state(&mut self) -> Result<bool, IntegrationError> {
        self.inner.map_state()
    }
}

/// The singularity check of a run: the chart of its coordinates (none: no check) and where a
/// reached singularity's message goes.
#[derive(Clone, Copy)]
pub struct Guard<'a> {
    /// The chart checked after every accepted step.
    pub chart: Option<ChartLimit>,
    /// Set to the message of [`ChartLimit::message`] when the run reached the singularity (the
    /// integration then stops with an error).
    pub singularity: &'a Cell<Option<String>>,
}

/// Runs a stepper to the end through the driver, monitored.
fn drive<const D: usize, St: Stepper<D>, K: Sink<D>>(
    stepper: St,
    mode: OutputMode<'_>,
    sink: &mut K,
    stop: &Cell<bool>,
    guard: Guard<'_>,
    ctl: Control,
) -> Result<Stats, IntegrationError> {
    let mut st = Monitored::new(stepper, stop, guard, ctl);
    let result = solve_with(&mut st, mode, &mut [], sink);
    st.finish();
    Ok(result?.stats)
}

/// Integrates `sys` from `y0` over the scenario's span with its method and settings, sending the
/// output points to `sink`; `stop` (set by the sink) ends the run early.
pub fn integrate<const D: usize, S: OdeSystem<D>, K: Sink<D>>(
    sys: &S,
    y0: [f64; D],
    sc: &Scenario,
    sink: &mut K,
    stop: &Cell<bool>,
    ctl: Control,
) -> Result<Stats, IntegrationError> {
    let none = Cell::new(None);
    let guard = Guard {
        chart: None,
        singularity: &none,
    };
    integrate_guarded(sys, y0, sc, sink, stop, guard, ctl)
}

/// [`integrate`] with a singularity check after every accepted step; the model's state maps are
/// applied unless the scenario turns them off (`integrator.state_maps = false`).
pub fn integrate_guarded<const D: usize, S: OdeSystem<D>, K: Sink<D>>(
    sys: &S,
    y0: [f64; D],
    sc: &Scenario,
    sink: &mut K,
    stop: &Cell<bool>,
    guard: Guard<'_>,
    ctl: Control,
) -> Result<Stats, IntegrationError> {
    if sc.integrator.state_maps {
        integrate_charted(sys, y0, sc, sink, stop, guard, ctl)
    } else {
        integrate_charted(&Unmapped(sys), y0, sc, sink, stop, guard, ctl)
    }
}

/// [`integrate_guarded`] on `sys` as given (with or without its state maps).
fn integrate_charted<const D: usize, S: OdeSystem<D>, K: Sink<D>>(
    sys: &S,
    y0: [f64; D],
    sc: &Scenario,
    sink: &mut K,
    stop: &Cell<bool>,
    guard: Guard<'_>,
    ctl: Control,
) -> Result<Stats, IntegrationError> {
    let it = &sc.integrator;
    let mut opts = Options::<D>::with_tolerances(it.rtol, it.atol);
    opts.atol = Tolerance::Scalar(it.atol);
    opts.refine = it.refine;
    opts.max_steps = it.max_steps;
    opts.output_times = sc.output.times.clone();
    let times = sc.output.times.as_deref();
    let one_per_step = times.map_or(OutputMode::Refine(1), OutputMode::Times);
    match it.method {
        Method::Ode45 => drive(
            Ode45::new(sys, 0.0, sc.duration, y0, &opts)?,
            opts.output_mode(),
            sink,
            stop,
            guard,
            ctl,
        ),
        Method::Dop853 => drive(
            Dop853::new(sys, 0.0, sc.duration, y0, &opts)?,
            one_per_step,
            sink,
            stop,
            guard,
            ctl,
        ),
        Method::Rk4 => drive(
            Rk4::new(sys, 0.0, sc.duration, y0, it.step)?,
            one_per_step,
            sink,
            stop,
            guard,
            ctl,
        ),
    }
}

/// Which implementation of the Cayley form is integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum CayleyImpl {
    /// The code generated by cayley (`cayley_model!` / build.rs), fast route.
    #[default]
    Generated,
    /// The runtime's generic, runtime-N Table 2 path with automatic differentiation.
    Generic,
}

impl CayleyImpl {
    /// A short description.
    pub fn name(self) -> &'static str {
        match self {
            CayleyImpl::Generated => "generated",
            CayleyImpl::Generic => "generic (runtime AD reference)",
        }
    }
}

/// The generic Cayley-form right-hand side of the spacecraft, with the state map of the
/// generated form's declarations (its MRPs switched to their shadow set past |s'| = 1), computed
/// with the runtime's own q̇ ↔ ω maps ([`CayleyRhs::with_charts`]).
pub fn spacecraft_generic(sc: &Spacecraft) -> Result<CayleyRhs<Spacecraft, 12>, RunError> {
    use crate::generated::spacecraft::Spacecraft as G;
    Ok(CayleyRhs::new(sc.clone())?.with_charts(&G::ANGLES, &G::MRP_BLOCKS)?)
}

/// The generic Cayley-form right-hand side of the wheel satellite, with the state map of the
/// generated form's declarations (the wheel angles wrapped; the CRPs are not mapped).
pub fn wheels_generic(wh: &Wheels) -> Result<CayleyRhs<Wheels, 12>, RunError> {
    use crate::generated::wheels::Wheels as G;
    Ok(CayleyRhs::new(wh.clone())?.with_charts(&G::ANGLES, &G::MRP_BLOCKS)?)
}

/// The generic Cayley-form right-hand side of the MRP wheel satellite, with the state map of the
/// generated form's declarations (σ's shadow switch, the wheel angles wrapped).
pub fn wheels_mrp_generic(wh: &WheelsMrp) -> Result<CayleyRhs<WheelsMrp, 12>, RunError> {
    use crate::generated::wheels_mrp::WheelsMrp as G;
    Ok(CayleyRhs::new(wh.clone())?
        .with_charts(&G::ANGLES, &G::MRP_BLOCKS)?
        .with_cyclic(&G::CYCLIC))
}

/// The generic Cayley-form right-hand side of the translation.
pub fn translation_generic(tr: &Translation) -> Result<CayleyRhs<Translation, 2>, RunError> {
    Ok(CayleyRhs::new(*tr)?)
}

/// Runs a scenario in the given formulation, the Cayley form with the generated code.
pub fn simulate(sc: &Scenario, formulation: Formulation) -> Result<Trajectory, RunError> {
    simulate_with(sc, formulation, CayleyImpl::Generated)
}

/// What the driver needs of one of the paper's models: its traditional equations (the
/// [`OdeSystem`] itself, state of length `D`), the conversions to and from the Cayley state
/// [q; ω] (also of length `D` = 2M), its energy and conserved quantities, and its two
/// Cayley-form right-hand sides.
pub trait PaperModel<const D: usize>: OdeSystem<D> {
    /// The generated Cayley-form right-hand side.
    type Generated: OdeSystem<D>;
    /// The traditional initial state.
    fn initial_state(&self) -> [f64; D];
    /// The scenario keys the traditional initial state comes from: `(key, first, end)` for the
    /// components `first..end`.
    fn state_keys(&self) -> &'static [(&'static str, usize, usize)];
    /// Traditional state → Cayley state [q; ω].
    fn cayley_state(&self, y: &[f64; D]) -> [f64; D];
    /// Cayley state [q; ω] → traditional state.
    fn traditional_state(&self, z: &[f64; D]) -> [f64; D];
    /// The energy of a traditional state (J).
    fn energy_of(&self, y: &[f64; D]) -> f64;
    /// The conserved quantities of a traditional state.
    fn conserved_of(&self, y: &[f64; D]) -> Vec<Conserved>;
    /// The generated Cayley-form right-hand side of this model.
    fn generated_rhs(&self) -> Self::Generated;
    /// The runtime's generic (AD) Cayley-form right-hand side of this model.
    fn generic_rhs(&self) -> Result<impl OdeSystem<D>, RunError>;
    /// The singular chart of its coordinates, checked after every step (none: no check).
    fn chart(&self) -> Option<ChartLimit>;
    /// The wrapped angles of the traditional state, as `(angle, its rate)` index pairs: the
    /// driver unwraps them across output points ([`AngleUnwrapper`]) before it evaluates the
    /// conserved quantities (which need the angles' whole travel).
    fn angle_rates(&self) -> &'static [(usize, usize)];
}

macro_rules! paper_model {
    ($ty:ty, $d:literal, $generated:ty, $generic:expr, $keys:expr, $chart:expr, $angles:expr) => {
        impl PaperModel<$d> for $ty {
            fn chart(&self) -> Option<ChartLimit> {
                $chart
            }
            fn angle_rates(&self) -> &'static [(usize, usize)] {
                $angles
            }
            type Generated = $generated;
            fn initial_state(&self) -> [f64; $d] {
                self.initial
            }
            fn state_keys(&self) -> &'static [(&'static str, usize, usize)] {
                $keys
            }
            fn cayley_state(&self, y: &[f64; $d]) -> [f64; $d] {
                self.to_cayley(y)
            }
            fn traditional_state(&self, z: &[f64; $d]) -> [f64; $d] {
                self.from_cayley(z)
            }
            fn energy_of(&self, y: &[f64; $d]) -> f64 {
                self.energy(y)
            }
            fn conserved_of(&self, y: &[f64; $d]) -> Vec<Conserved> {
                self.conserved(y)
            }
            fn generated_rhs(&self) -> Self::Generated {
                self.generated()
            }
            fn generic_rhs(&self) -> Result<impl OdeSystem<$d>, RunError> {
                $generic(self)
            }
        }
    };
}

paper_model!(
    Spacecraft,
    12,
    crate::generated::spacecraft::Spacecraft,
    spacecraft_generic,
    &[
        ("spacecraft.attitude_mrp", 0, 3),
        ("spacecraft.rate_lvlh", 3, 6),
        ("spacecraft.orbit_radius", 6, 12),
    ],
    Some(ChartLimit::MRP),
    &[]
);
paper_model!(
    Wheels,
    12,
    crate::generated::wheels::Wheels,
    wheels_generic,
    &[
        ("wheels.attitude_crp", 0, 3),
        ("wheels.body_rate", 3, 6),
        ("wheels.wheel_angles", 6, 9),
        ("wheels.wheel_rates", 9, 12),
    ],
    Some(ChartLimit::CRP),
    &[(6, 9), (7, 10), (8, 11)]
);
paper_model!(
    WheelsMrp,
    12,
    crate::generated::wheels_mrp::WheelsMrp,
    wheels_mrp_generic,
    &[
        ("wheels.attitude_mrp", 0, 3),
        ("wheels.body_rate", 3, 6),
        ("wheels.wheel_angles", 6, 9),
        ("wheels.wheel_rates", 9, 12),
    ],
    Some(ChartLimit::MRP),
    &[(6, 9), (7, 10), (8, 11)]
);
paper_model!(
    Translation,
    2,
    crate::generated::translation::Translation,
    translation_generic,
    &[
        ("translation.position", 0, 1),
        ("translation.velocity", 1, 2)
    ],
    None,
    &[]
);

/// Runs a scenario in the given formulation and collects the trajectory; `imp` selects the
/// Cayley-form implementation.
pub fn simulate_with(
    sc: &Scenario,
    formulation: Formulation,
    imp: CayleyImpl,
) -> Result<Trajectory, RunError> {
    let mut traj = Trajectory {
        model: sc.model,
        formulation,
        implementation: implementation_name(formulation, imp),
        t: Vec::new(),
        q: Vec::new(),
        w: Vec::new(),
        qd: Vec::new(),
        traditional: Vec::new(),
        stats: Stats::default(),
        energy: Vec::new(),
    };
    traj.stats = simulate_into(sc, formulation, imp, &mut traj, Control::default())?;
    Ok(traj)
}

/// Runs a scenario in the given formulation, streaming every output point to `sink`; returns the
/// integrator's statistics.
pub fn simulate_into(
    sc: &Scenario,
    formulation: Formulation,
    imp: CayleyImpl,
    sink: &mut dyn PointSink,
    ctl: Control,
) -> Result<Stats, RunError> {
    match sc.model {
        ModelKind::Spacecraft => run_model(
            &Spacecraft::new(&sc.spacecraft)?,
            sc,
            formulation,
            imp,
            sink,
            ctl,
        ),
        ModelKind::Wheels => match sc.wheels.attitude {
            Attitude::Crp => run_model(&Wheels::new(&sc.wheels)?, sc, formulation, imp, sink, ctl),
            Attitude::Mrp => run_model(
                &WheelsMrp::new(&sc.wheels)?,
                sc,
                formulation,
                imp,
                sink,
                ctl,
            ),
        },
        ModelKind::Translation => run_model(
            &Translation::new(&sc.translation)?,
            sc,
            formulation,
            imp,
            sink,
            ctl,
        ),
    }
}

/// The traditional and Cayley initial states of a model, both finite; otherwise an error naming
/// the scenario key responsible (the first whose values, set to zero, make both finite).
pub fn initial_states<const D: usize, P: PaperModel<D>>(
    m: &P,
) -> Result<([f64; D], [f64; D]), ParamError> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let y0 = m.initial_state();
    let z0 = m.cayley_state(&y0);
    if finite(&y0) && finite(&z0) {
        return Ok((y0, z0));
    }
    let keys = m.state_keys();
    for &(key, lo, hi) in keys {
        if !finite(&y0[lo..hi]) {
            return Err(ParamError::new(
                key,
                format!("gives a non-finite initial state {}", nums(&y0[lo..hi])),
            ));
        }
    }
    let bad = z0.iter().position(|x| !x.is_finite()).unwrap_or(0);
    let what = if bad < D / 2 {
        format!("q{}", bad + 1)
    } else {
        format!("ω{}", bad - D / 2 + 1)
    };
    for &(key, lo, hi) in keys {
        let mut y = y0;
        y[lo..hi].iter_mut().for_each(|v| *v = 0.0);
        if finite(&m.cayley_state(&y)) {
            return Err(ParamError::new(
                key,
                format!(
                    "{} is too large: the initial Cayley state is not finite ({what} = {})",
                    nums(&y0[lo..hi]),
                    num(z0[bad])
                ),
            ));
        }
    }
    let names: Vec<&str> = keys.iter().map(|k| k.0).collect();
    Err(ParamError::new(
        names.join(", "),
        format!("too large: the initial Cayley state is not finite ({what})"),
    ))
}

/// Turns the integrator's states into [`Point`]s for a [`PointSink`]; the first failure is kept
/// and stops the integration through `stop`.
struct Adapter<'a, P> {
    m: &'a P,
    formulation: Formulation,
    sink: &'a mut dyn PointSink,
    stop: &'a Cell<bool>,
    error: Option<RunError>,
    unwrapper: AngleUnwrapper,
}

impl<P> Adapter<'_, P> {
    fn deliver<const D: usize>(&mut self, t: f64, y: &[f64; D]) -> Result<(), RunError>
    where
        P: PaperModel<D>,
    {
        let (z, trad) = match self.formulation {
            Formulation::Traditional => (self.m.cayley_state(y), *y),
            Formulation::Cayley => (*y, self.m.traditional_state(y)),
        };
        let dof = D / 2;
        let qd = qdot_from_omega(&z[..dof], &z[dof..])?;
        let pairs = self.m.angle_rates();
        let mut whole = trad;
        if !pairs.is_empty() {
            self.unwrapper.unwrap(pairs, t, &mut whole);
        }
        let conserved = self.m.conserved_of(&whole);
        self.sink.point(&Point {
            t,
            q: &z[..dof],
            w: &z[dof..],
            qd: qd.as_slice(),
            traditional: &trad,
            unwrapped: &whole,
            energy: self.m.energy_of(&trad),
            conserved: &conserved,
        })?;
        Ok(())
    }
}

impl<const D: usize, P: PaperModel<D>> Sink<D> for Adapter<'_, P> {
    fn output(&mut self, t: f64, y: &[f64; D]) {
        if self.error.is_none() {
            if let Err(e) = self.deliver(t, y) {
                self.error = Some(e);
                self.stop.set(true);
            }
        }
    }
}

/// Follows wrapped angles across output points and restores their whole travel: between two
/// points at t0 and t1 an angle moves by about ½(θ̇(t0) + θ̇(t1))(t1 − t0) (the trapezoid rule,
/// exact to O(Δt³)), and the whole number of turns a wrap removed is the one that brings the
/// wrapped value nearest to that prediction. Correct while the prediction is off by less than
/// half a turn, i.e. whenever the output points resolve the wheel's angular acceleration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AngleUnwrapper {
    /// The previous point: its time and its state with the angles unwrapped.
    prev: Option<(f64, Vec<f64>)>,
}

impl AngleUnwrapper {
    /// Unwraps the angles `pairs` (`(angle, rate)` indices) of the state `y` at time `t` in
    /// place, continuing from the previous call.
    pub fn unwrap(&mut self, pairs: &[(usize, usize)], t: f64, y: &mut [f64]) {
        if let Some((t0, p)) = &self.prev {
            for &(a, r) in pairs {
                let predicted = p[a] + 0.5 * (p[r] + y[r]) * (t - t0);
                let turns = ((predicted - y[a]) / TAU).round();
                if turns.is_finite() {
                    y[a] += TAU * turns;
                }
            }
        }
        self.prev = Some((t, y.to_vec()));
    }
}

/// Integrates one model in the chosen formulation, streaming its points in both descriptions.
fn run_model<const D: usize, P: PaperModel<D>>(
    m: &P,
    sc: &Scenario,
    formulation: Formulation,
    imp: CayleyImpl,
    sink: &mut dyn PointSink,
    ctl: Control,
) -> Result<Stats, RunError> {
    let (y0, z0) = initial_states(m)?;
    let stop = Cell::new(false);
    let singularity = Cell::new(None);
    let guard = Guard {
        chart: m.chart(),
        singularity: &singularity,
    };
    let mut adapter = Adapter {
        m,
        formulation,
        sink,
        stop: &stop,
        error: None,
        unwrapper: AngleUnwrapper::default(),
    };
    let ad = &mut adapter;
    let result = match formulation {
        Formulation::Traditional => integrate_guarded(m, y0, sc, ad, &stop, guard, ctl),
        Formulation::Cayley => match imp {
            CayleyImpl::Generated => {
                integrate_guarded(&m.generated_rhs(), z0, sc, ad, &stop, guard, ctl)
            }
            CayleyImpl::Generic => {
                integrate_guarded(&m.generic_rhs()?, z0, sc, ad, &stop, guard, ctl)
            }
        },
    };
    if let Some(e) = adapter.error {
        return Err(e);
    }
    if let Some(message) = singularity.take() {
        return Err(RunError::Singularity(message));
    }
    Ok(result?)
}

/// The description of the integrated implementation.
pub fn implementation_name(f: Formulation, imp: CayleyImpl) -> &'static str {
    match f {
        Formulation::Cayley => imp.name(),
        Formulation::Traditional => "hand-written traditional equations",
    }
}

/// The largest absolute and relative differences between two trajectories at common output
/// times, in q and in ω: `(max|Δq|, max|Δq|/max|q|, max|Δω|, max|Δω|/max|ω|)`.
pub fn differences(a: &Trajectory, b: &Trajectory) -> (f64, f64, f64, f64) {
    let d = |x: &[Vec<f64>], y: &[Vec<f64>]| {
        let (mut dmax, mut vmax) = (0.0f64, 0.0f64);
        for (u, v) in x.iter().zip(y) {
            for (p, r) in u.iter().zip(v) {
                dmax = dmax.max((p - r).abs());
                vmax = vmax.max(p.abs()).max(r.abs());
            }
        }
        (dmax, if vmax > 0.0 { dmax / vmax } else { dmax })
    };
    let (dq, rq) = d(&a.q, &b.q);
    let (dw, rw) = d(&a.w, &b.w);
    (dq, rq, dw, rw)
}

/// The q and ω of a run, flat (M values per point): the first half of a streamed comparison,
/// 2M numbers per point instead of a whole [`Trajectory`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QwStore {
    /// Output times.
    pub t: Vec<f64>,
    /// q of every point, concatenated.
    pub q: Vec<f64>,
    /// ω of every point, concatenated.
    pub w: Vec<f64>,
}

impl PointSink for QwStore {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        self.t.push(p.t);
        self.q.extend_from_slice(p.q);
        self.w.extend_from_slice(p.w);
        Ok(())
    }
}

/// The second half of a streamed comparison: compares each point of a run with the stored one
/// at the same index; [`QwCompare::result`] gives what [`differences`] gives for trajectories.
#[derive(Debug, Clone, PartialEq)]
pub struct QwCompare<'a> {
    stored: &'a QwStore,
    next: usize,
    /// (max|Δq|, max|q|, max|Δω|, max|ω|).
    acc: [f64; 4],
}

impl<'a> QwCompare<'a> {
    /// A comparison against `stored`.
    pub fn new(stored: &'a QwStore) -> Self {
        Self {
            stored,
            next: 0,
            acc: [0.0; 4],
        }
    }

    /// `(max|Δq|, max|Δq|/max|q|, max|Δω|, max|Δω|/max|ω|)` over the points compared.
    pub fn result(&self) -> (f64, f64, f64, f64) {
        let rel = |d: f64, v: f64| if v > 0.0 { d / v } else { d };
        let [dq, vq, dw, vw] = self.acc;
        (dq, rel(dq, vq), dw, rel(dw, vw))
    }
}

impl PointSink for QwCompare<'_> {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        let m = p.q.len();
        let k = self.next;
        self.next += 1;
        let (Some(q), Some(w)) = (
            self.stored.q.get(k * m..(k + 1) * m),
            self.stored.w.get(k * m..(k + 1) * m),
        ) else {
            return Err(std::io::Error::other(
                "the runs have different output points",
            ));
        };
        for (slot, (x, y)) in [(0, (q, p.q)), (2, (w, p.w))] {
            for (a, b) in x.iter().zip(y) {
                self.acc[slot] = self.acc[slot].max((a - b).abs());
                self.acc[slot + 1] = self.acc[slot + 1].max(a.abs()).max(b.abs());
            }
        }
        Ok(())
    }
}
