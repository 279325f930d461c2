//! What `cayley simulate` writes: `trajectory.csv` (header `t,q1,…,qM,w1,…,wM,qd1,…,qdM`),
//! `summary.json`, the paper's figures as SVG, and a short human summary.
//!
//! A [`Recorder`] is the [`PointSink`] of a run: it writes each CSV row as the integrator
//! produces the point, feeds the figures' [`Decimator`]s and follows the summary's quantities
//! (energy, largest angle from LVLH, conserved quantities), so its memory does not grow with
//! the number of output points.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use crate::invariants::{finite_or_null, Tracker, DIVERGENCE_DRIFT};
use crate::kinematics::{mrp_angle, mrp_dcm};
use crate::outdir::{OutFile, OutputDir};
use crate::plot::{Decimator, Figure, Panel, Series, DECIMATION_COLUMNS};
use crate::run::{Formulation, Point, PointSink, Trajectory};
use crate::scenario::{Method, ModelKind, Scenario};
use crate::spacecraft::Spacecraft;
use crate::wheels::Attitude;
use nalgebra::Vector3;

/// The angle from LVLH (deg) of the spacecraft's coordinates q = [s', x].
fn angle_deg(q: &[f64]) -> f64 {
    Spacecraft::angle_from_lvlh_deg([q[0], q[1], q[2]])
}

/// The largest angle of the body from LVLH over the trajectory (deg) and its time (s).
pub fn max_angle_from_lvlh(traj: &Trajectory) -> (f64, f64) {
    let mut best = (0.0, 0.0);
    for (t, q) in traj.t.iter().zip(&traj.q) {
        let a = angle_deg(q);
        if a > best.0 {
            best = (a, *t);
        }
    }
    best
}

/// Where a plotted series takes its values from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Source {
    /// A component of the traditional state.
    Trad(usize),
    /// A component of the traditional state, angles with their whole travel
    /// ([`Point::unwrapped`]).
    Whole(usize),
    /// A component of ω.
    W(usize),
    /// A component of q.
    Q(usize),
    /// A component of q̇.
    Qd(usize),
    /// The spacecraft's angle from LVLH, deg.
    Angle,
    /// The principal rotation angle of the MRPs in the traditional state's first three
    /// components, deg (the same across a shadow switch).
    MrpAngle,
    /// Diagonal element (i, i) of the DCM of the MRPs in the traditional state's first three
    /// components (the same across a shadow switch).
    MrpDcm(usize),
}

impl Source {
    fn value(self, p: &Point<'_>) -> f64 {
        match self {
            Source::Trad(i) => p.traditional[i],
            Source::Whole(i) => p.unwrapped[i],
            Source::W(i) => p.w[i],
            Source::Q(i) => p.q[i],
            Source::Qd(i) => p.qd[i],
            Source::Angle => angle_deg(p.q),
            Source::MrpAngle => mrp_angle(&attitude(p)).to_degrees(),
            Source::MrpDcm(i) => mrp_dcm(&attitude(p))[(i, i)],
        }
    }
}

/// The attitude parameters of a point: the traditional state's first three components.
fn attitude(p: &Point<'_>) -> Vector3<f64> {
    Vector3::new(p.traditional[0], p.traditional[1], p.traditional[2])
}

/// When a panel is part of its figure: raw coordinates that a state map makes jump (a shadow
/// switch, a wrapped angle) are shown only for runs without maps (the paper's figures), and their
/// continuous replacement only for runs with maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Show {
    /// In every run.
    Always,
    /// Only when the run mapped no state.
    Unmapped,
    /// Only when the run mapped its state at least once.
    Mapped,
}

impl Show {
    fn shown(self, mapped: bool) -> bool {
        match self {
            Show::Always => true,
            Show::Unmapped => !mapped,
            Show::Mapped => mapped,
        }
    }
}

/// One panel being accumulated: decimated series, and the largest and the mean difference
/// between each pair of its series (to tell coincident series apart).
struct PanelAcc {
    y_label: &'static str,
    show: Show,
    labels: Vec<&'static str>,
    sources: Vec<Source>,
    series: Vec<Decimator>,
    /// `max_diff[j][i]` for i < j: max |y_j − y_i|.
    max_diff: Vec<Vec<f64>>,
    /// `sum_diff[j][i]` for i < j: Σ |y_j − y_i| over the points.
    sum_diff: Vec<Vec<f64>>,
    points: usize,
    lo: f64,
    hi: f64,
}

impl PanelAcc {
    fn new(y_label: &'static str, items: &[(&'static str, Source)], x_range: (f64, f64)) -> Self {
        Self {
            y_label,
            show: Show::Always,
            labels: items.iter().map(|i| i.0).collect(),
            sources: items.iter().map(|i| i.1).collect(),
            series: items
                .iter()
                .map(|_| Decimator::new(x_range.0, x_range.1, DECIMATION_COLUMNS))
                .collect(),
            max_diff: (0..items.len()).map(|j| vec![0.0; j]).collect(),
            sum_diff: (0..items.len()).map(|j| vec![0.0; j]).collect(),
            points: 0,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    fn push(&mut self, x: f64, p: &Point<'_>) {
        self.points += 1;
        let ys: Vec<f64> = self.sources.iter().map(|s| s.value(p)).collect();
        for (j, &y) in ys.iter().enumerate() {
            self.series[j].push(x, y);
            if y.is_finite() {
                self.lo = self.lo.min(y);
                self.hi = self.hi.max(y);
            }
            for (i, &yi) in ys[..j].iter().enumerate() {
                let d = (y - yi).abs();
                let d = if d.is_nan() { f64::INFINITY } else { d };
                let m = &mut self.max_diff[j][i];
                *m = m.max(d);
                self.sum_diff[j][i] += d;
            }
        }
    }

    /// The panel. A series that would hide an earlier one is dashed, and its legend names the
    /// series it covers: "(= a)" when they never differ by more than 1e-3 of the panel's range,
    /// "(≈ a)" when they differ by less than 1/150 of it (under a pixel) on average.
    fn finish(self) -> Panel {
        let range = (self.hi - self.lo).max(0.0);
        let n = self.points.max(1) as f64;
        let labels = self.labels.clone();
        let series = self
            .series
            .into_iter()
            .enumerate()
            .map(|(j, d)| {
                let same = (0..j).find(|&i| self.max_diff[j][i] <= 1e-3 * range);
                let near = (0..j).find(|&i| self.sum_diff[j][i] / n <= range / 150.0);
                let label = match (same, near) {
                    (Some(i), _) => format!("{} (= {})", labels[j], labels[i]),
                    (None, Some(i)) => format!("{} (≈ {})", labels[j], labels[i]),
                    (None, None) => labels[j].to_string(),
                };
                Series {
                    label,
                    points: d.finish(),
                    dashed: same.or(near).is_some(),
                }
            })
            .collect();
        Panel {
            y_label: self.y_label.to_string(),
            series,
        }
    }
}

/// One figure being accumulated.
struct FigureAcc {
    file: &'static str,
    title: &'static str,
    x_label: &'static str,
    /// x = t · x_scale (minutes for the spacecraft).
    x_scale: f64,
    x_range: (f64, f64),
    panels: Vec<PanelAcc>,
}

type PanelSpec = (&'static str, &'static [(&'static str, Source)]);

/// A panel with the runs it is shown in.
type ShownSpec = (Show, PanelSpec);

impl FigureAcc {
    fn new(
        file: &'static str,
        title: &'static str,
        x_label: &'static str,
        x_scale: f64,
        duration: f64,
        panels: &[PanelSpec],
    ) -> Self {
        let shown: Vec<ShownSpec> = panels.iter().map(|p| (Show::Always, *p)).collect();
        Self::with_shown(file, title, x_label, x_scale, duration, &shown)
    }

    fn with_shown(
        file: &'static str,
        title: &'static str,
        x_label: &'static str,
        x_scale: f64,
        duration: f64,
        panels: &[ShownSpec],
    ) -> Self {
        let x_range = (0.0, duration * x_scale);
        Self {
            file,
            title,
            x_label,
            x_scale,
            x_range,
            panels: panels
                .iter()
                .map(|(show, (label, items))| PanelAcc {
                    show: *show,
                    ..PanelAcc::new(label, items, x_range)
                })
                .collect(),
        }
    }

    /// The figure, with the panels of a run that did (`mapped`) or did not map its state.
    fn finish(self, mapped: bool) -> (String, Figure) {
        (
            self.file.to_string(),
            Figure {
                title: self.title.to_string(),
                x_label: self.x_label.to_string(),
                x_range: self.x_range,
                panels: self
                    .panels
                    .into_iter()
                    .filter(|p| p.show.shown(mapped))
                    .map(PanelAcc::finish)
                    .collect(),
            },
        )
    }
}

const OMEGA_1_3: PanelSpec = (
    "ω1–ω3 (rad/s)",
    &[
        ("ω1", Source::W(0)),
        ("ω2", Source::W(1)),
        ("ω3", Source::W(2)),
    ],
);
const OMEGA_4_6: PanelSpec = (
    "ω4–ω6 (rad/s)",
    &[
        ("ω4", Source::W(3)),
        ("ω5", Source::W(4)),
        ("ω6", Source::W(5)),
    ],
);

/// The DCM's diagonal of MRPs: the attitude's continuous replacement for the raw parameters in
/// runs with shadow switches.
const MRP_DCM_DIAGONAL: PanelSpec = (
    "DCM diagonal (–)",
    &[
        ("C11", Source::MrpDcm(0)),
        ("C22", Source::MrpDcm(1)),
        ("C33", Source::MrpDcm(2)),
    ],
);

/// The paper's figures of a scenario's model, empty, over [0, duration]. In a run with state maps
/// the raw attitude parameters (and wrapped wheel angles) give way to the DCM's diagonal.
fn figure_accumulators(sc: &Scenario) -> Vec<FigureAcc> {
    use Source::*;
    let duration = sc.duration;
    match sc.model {
        ModelKind::Spacecraft => vec![
            FigureAcc::with_shown(
                "fig1_spacecraft_motion.svg",
                "Fig. 1  Attitude and orbital motion variables",
                "time (min)",
                1.0 / 60.0,
                duration,
                &[
                    (
                        Show::Unmapped,
                        (
                            "MRP s' (–)",
                            &[("s'1", Trad(0)), ("s'2", Trad(1)), ("s'3", Trad(2))],
                        ),
                    ),
                    (Show::Mapped, MRP_DCM_DIAGONAL),
                    (
                        Show::Always,
                        ("angle from LVLH (deg)", &[("principal angle", Angle)]),
                    ),
                    (
                        Show::Always,
                        (
                            "position x (ER)",
                            &[("x1", Trad(6)), ("x2", Trad(7)), ("x3", Trad(8))],
                        ),
                    ),
                    (
                        Show::Always,
                        (
                            "body rate ω' (rad/s)",
                            &[("ω'1", Trad(3)), ("ω'2", Trad(4)), ("ω'3", Trad(5))],
                        ),
                    ),
                    (
                        Show::Always,
                        (
                            "velocity v (ER/s)",
                            &[("v1", Trad(9)), ("v2", Trad(10)), ("v3", Trad(11))],
                        ),
                    ),
                ],
            ),
            FigureAcc::new(
                "fig2_spacecraft_quasi_velocities.svg",
                "Fig. 2  Attitude and orbital motion Cayley quasi-velocities",
                "time (min)",
                1.0 / 60.0,
                duration,
                &[OMEGA_1_3, OMEGA_4_6],
            ),
        ],
        ModelKind::Wheels if sc.wheels.attitude == Attitude::Mrp => vec![
            wheels_mrp_motion(duration),
            FigureAcc::new(
                "fig4_wheels_quasi_velocities.svg",
                "Fig. 4  Satellite-system Cayley quasi-velocities",
                "time (s)",
                1.0,
                duration,
                &[OMEGA_1_3, OMEGA_4_6],
            ),
        ],
        ModelKind::Wheels => vec![
            // The wrapped wheel angles jump by 2π at each wrap: shown only in a run without.
            FigureAcc::with_shown(
                "fig3_wheels_motion.svg",
                "Fig. 3  Satellite-system motion variables",
                "time (s)",
                1.0,
                duration,
                &[
                    (
                        Show::Always,
                        (
                            "CRP q' (–)",
                            &[("q'1", Trad(0)), ("q'2", Trad(1)), ("q'3", Trad(2))],
                        ),
                    ),
                    (
                        Show::Unmapped,
                        (
                            "wheel angle θ (rad)",
                            &[("θ1", Trad(6)), ("θ2", Trad(7)), ("θ3", Trad(8))],
                        ),
                    ),
                    (
                        Show::Always,
                        (
                            "body rate ω_b (rad/s)",
                            &[("ωb1", Trad(3)), ("ωb2", Trad(4)), ("ωb3", Trad(5))],
                        ),
                    ),
                    (
                        Show::Always,
                        (
                            "wheel rate θ̇ (rad/s)",
                            &[("θ̇1", Trad(9)), ("θ̇2", Trad(10)), ("θ̇3", Trad(11))],
                        ),
                    ),
                ],
            ),
            FigureAcc::new(
                "fig4_wheels_quasi_velocities.svg",
                "Fig. 4  Satellite-system Cayley quasi-velocities",
                "time (s)",
                1.0,
                duration,
                &[OMEGA_1_3, OMEGA_4_6],
            ),
        ],
        ModelKind::Translation => vec![FigureAcc::new(
            "translation.svg",
            "One-DOF translation and its N = 2 Cayley form",
            "time (s)",
            1.0,
            duration,
            &[
                ("position (m)", &[("x = q", Q(0))]),
                ("velocity (m/s)", &[("v = q̇", Qd(0))]),
                ("quasi-velocity ω (rad/s)", &[("ω", W(0))]),
            ],
        )],
    }
}

/// Fig. 3 of the MRP wheel satellite: the attitude as its principal angle (and the raw MRPs and
/// wheel angles only in a run without shadow switches or wraps, the DCM's diagonal in one with).
fn wheels_mrp_motion(duration: f64) -> FigureAcc {
    use Source::*;
    FigureAcc::with_shown(
        "fig3_wheels_motion.svg",
        "Fig. 3  Satellite-system motion variables (attitude in MRPs)",
        "time (s)",
        1.0,
        duration,
        &[
            (
                Show::Unmapped,
                (
                    "MRP σ (–)",
                    &[("σ1", Trad(0)), ("σ2", Trad(1)), ("σ3", Trad(2))],
                ),
            ),
            (Show::Mapped, MRP_DCM_DIAGONAL),
            (
                Show::Always,
                (
                    "rotation from inertial (deg)",
                    &[("principal angle", MrpAngle)],
                ),
            ),
            (
                // The wheel angles' whole travel (the map shifts them by whole turns).
                Show::Always,
                (
                    "wheel angle θ (rad)",
                    &[("θ1", Whole(6)), ("θ2", Whole(7)), ("θ3", Whole(8))],
                ),
            ),
            (
                Show::Always,
                (
                    "body rate ω_b (rad/s)",
                    &[("ωb1", Trad(3)), ("ωb2", Trad(4)), ("ωb3", Trad(5))],
                ),
            ),
            (
                Show::Always,
                (
                    "wheel rate θ̇ (rad/s)",
                    &[("θ̇1", Trad(9)), ("θ̇2", Trad(10)), ("θ̇3", Trad(11))],
                ),
            ),
        ],
    )
}

/// The CSV header `t,q1..qM,w1..wM,qd1..qdM`.
fn csv_header(m: usize) -> String {
    let mut s = String::from("t");
    for prefix in ["q", "w", "qd"] {
        for i in 1..=m {
            let _ = write!(s, ",{prefix}{i}");
        }
    }
    s.push('\n');
    s
}

/// The [`PointSink`] of a `cayley simulate` run (see the module docs).
pub struct Recorder {
    csv: Option<OutFile>,
    figures: Vec<FigureAcc>,
    /// Output points seen.
    pub points: usize,
    energy: (Option<f64>, Option<f64>),
    /// Largest angle from LVLH (deg) and its time (s), spacecraft only.
    max_angle: Option<(f64, f64)>,
    positions: (Option<[f64; 3]>, Option<[f64; 3]>),
    invariants: Tracker,
    line: String,
}

impl Recorder {
    /// A recorder for a run of `sc`; with `out`, it streams `trajectory.csv` into it and keeps
    /// the figures' data.
    pub fn new(sc: &Scenario, out: Option<&mut OutputDir>) -> std::io::Result<Self> {
        let (csv, figures) = match out {
            Some(dir) => (Some(dir.create("trajectory.csv")?), figure_accumulators(sc)),
            None => (None, Vec::new()),
        };
        Ok(Self {
            csv,
            figures,
            points: 0,
            energy: (None, None),
            max_angle: (sc.model == ModelKind::Spacecraft).then_some((0.0, 0.0)),
            positions: (None, None),
            invariants: Tracker::default(),
            line: String::new(),
        })
    }

    /// The conserved quantities followed.
    pub fn invariants(&self) -> &Tracker {
        &self.invariants
    }

    /// Finishes the CSV (flushed and synced) and returns the figures of a run that mapped its
    /// state `state_maps` times ([`cayley_runtime::ode::Stats::state_maps`]: with maps, raw
    /// parameters that jump at a map are left out of the figures).
    pub fn finish(&mut self, state_maps: usize) -> std::io::Result<Vec<(String, Figure)>> {
        if let Some(csv) = self.csv.take() {
            csv.finish()?;
        }
        let mapped = state_maps > 0;
        Ok(std::mem::take(&mut self.figures)
            .into_iter()
            .map(|f| f.finish(mapped))
            .collect())
    }
}

impl PointSink for Recorder {
    fn point(&mut self, p: &Point<'_>) -> std::io::Result<()> {
        if let Some(csv) = &mut self.csv {
            if self.points == 0 {
                csv.write_all(csv_header(p.q.len()).as_bytes())?;
            }
            self.line.clear();
            let _ = write!(self.line, "{:?}", p.t);
            for v in p.q.iter().chain(p.w).chain(p.qd) {
                let _ = write!(self.line, ",{v:?}");
            }
            self.line.push('\n');
            csv.write_all(self.line.as_bytes())?;
        }
        for fig in &mut self.figures {
            let x = p.t * fig.x_scale;
            for panel in &mut fig.panels {
                panel.push(x, p);
            }
        }
        self.points += 1;
        self.energy = (self.energy.0.or(Some(p.energy)), Some(p.energy));
        if let Some((best, at)) = &mut self.max_angle {
            let a = angle_deg(p.q);
            if a > *best {
                (*best, *at) = (a, p.t);
            }
            let x = [p.q[3], p.q[4], p.q[5]];
            self.positions = (self.positions.0.or(Some(x)), Some(x));
        }
        self.invariants.observe(p.conserved);
        Ok(())
    }
}

/// What the summary says about the run besides the recorder's observations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunInfo {
    /// The integrated formulation.
    pub formulation: Formulation,
    /// The implementation integrated.
    pub implementation: &'static str,
    /// The integrator's statistics.
    pub stats: cayley_runtime::ode::Stats,
}

/// The run summary (`summary.json`): settings of the method used only (rtol, atol for the
/// adaptive methods, refine for ode45, step for rk4), work statistics, energy, conserved
/// quantities and, if they drifted, a `warning`.
pub fn summary(rec: &Recorder, info: &RunInfo, sc: &Scenario) -> Value {
    let it = &sc.integrator;
    let mut v = json!({
        "model": sc.model.name(),
        "formulation": info.formulation.name(),
        "implementation": info.implementation,
        "method": it.method.name(),
    });
    if sc.model == ModelKind::Wheels {
        v["attitude"] = json!(sc.wheels.attitude.name());
    }
    match it.method {
        Method::Ode45 | Method::Dop853 => {
            v["rtol"] = json!(it.rtol);
            v["atol"] = json!(it.atol);
            if it.method == Method::Ode45 && sc.output.times.is_none() {
                v["refine"] = json!(it.refine);
            }
            v["max_steps"] = json!(it.max_steps);
        }
        Method::Rk4 => v["step"] = json!(it.step),
    }
    let s = &info.stats;
    v["duration_s"] = json!(sc.duration);
    v["accepted_steps"] = json!(s.accepted_steps);
    v["failed_steps"] = json!(s.failed_steps);
    v["function_evaluations"] = json!(s.function_evaluations);
    v["output_points"] = json!(s.output_points);
    v["state_maps"] = json!(s.state_maps);
    v["energy_start"] = rec.energy.0.map_or(Value::Null, finite_or_null);
    v["energy_end"] = rec.energy.1.map_or(Value::Null, finite_or_null);
    v["energy_unit"] = json!("J");
    v["invariants"] = rec.invariants.to_json();
    if let Some((a, t)) = rec.max_angle {
        v["max_angle_from_lvlh_deg"] = json!(a);
        v["max_angle_time_s"] = json!(t);
    }
    if let (Some(first), Some(last)) = rec.positions {
        let d = (0..3)
            .map(|i| (last[i] - first[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        v["position_change_er"] = json!(d);
    }
    let diverged: Vec<String> = rec
        .invariants
        .tracks()
        .iter()
        .filter(|t| t.diverged())
        .map(|t| {
            format!(
                "{} drifted by {:.3e} (relative)",
                t.name,
                t.relative_drift()
            )
        })
        .collect();
    v["diverged"] = json!(!diverged.is_empty());
    if !diverged.is_empty() {
        v["warning"] = json!(format!(
            "the result looks diverged: {} (more than {DIVERGENCE_DRIFT:e}); tighten the \
             tolerances or shorten the step",
            diverged.join(", ")
        ));
    }
    v
}

/// A few human-readable lines about the run.
pub fn human_summary(summary: &Value, out: Option<&Path>) -> String {
    let g = |k: &str| summary.get(k).cloned().unwrap_or(Value::Null);
    let method = g("method");
    let settings = if method == "rk4" {
        format!("step {} s", g("step"))
    } else {
        format!("rtol {} atol {}", g("rtol"), g("atol"))
    };
    let mut s = format!(
        "{} ({} formulation, {}), {} from 0 to {} s, {}\n",
        g("model").as_str().unwrap_or(""),
        g("formulation").as_str().unwrap_or(""),
        g("implementation").as_str().unwrap_or(""),
        method.as_str().unwrap_or(""),
        g("duration_s"),
        settings,
    );
    let _ = writeln!(
        s,
        "  steps: {} accepted, {} failed; {} function evaluations; {} output points; {} state \
         maps",
        g("accepted_steps"),
        g("failed_steps"),
        g("function_evaluations"),
        g("output_points"),
        g("state_maps")
    );
    let _ = writeln!(
        s,
        "  energy: {:.9e} J at start, {:.9e} J at end",
        g("energy_start").as_f64().unwrap_or(f64::NAN),
        g("energy_end").as_f64().unwrap_or(f64::NAN)
    );
    if let Some(list) = g("invariants").as_array() {
        for inv in list {
            let _ = writeln!(
                s,
                "  {}: relative drift {}",
                inv["name"].as_str().unwrap_or(""),
                inv["relative_drift"]
                    .as_f64()
                    .map_or("not finite".to_string(), |d| format!("{d:.1e}"))
            );
        }
    }
    if let Some(a) = g("max_angle_from_lvlh_deg").as_f64() {
        let t = g("max_angle_time_s").as_f64().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "  largest angle from LVLH: {a:.2} deg at t = {t:.0} s ({:.1} min)",
            t / 60.0
        );
    }
    if let Some(w) = g("warning").as_str() {
        let _ = writeln!(s, "  WARNING: {w}");
    }
    if let Some(dir) = out {
        let _ = writeln!(
            s,
            "  wrote {}/{{trajectory.csv, summary.json, *.svg, manifest.json}}",
            dir.display()
        );
    }
    s
}

/// Writes `summary.json` and the figures into the staged output directory.
pub fn write_rest(
    dir: &mut OutputDir,
    summary: &Value,
    figures: &[(String, Figure)],
) -> std::io::Result<()> {
    let mut js = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    js.push('\n');
    dir.write("summary.json", js.as_bytes())?;
    for (name, fig) in figures {
        let svg = fig.to_svg().map_err(std::io::Error::other)?;
        dir.write(name, svg.as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point_with(trad: &[f64]) -> Point<'_> {
        Point {
            t: 0.0,
            q: &[],
            w: &[],
            qd: &[],
            traditional: trad,
            unwrapped: trad,
            energy: 0.0,
            conserved: &[],
        }
    }

    #[test]
    fn a_series_hidden_under_another_is_dashed_and_named() {
        // s'1 and s'2 both stay at zero (as in the paper's planar case); s'3 moves.
        let items = [
            ("a", Source::Trad(0)),
            ("b", Source::Trad(1)),
            ("c", Source::Trad(2)),
        ];
        let mut acc = PanelAcc::new("y", &items, (0.0, 1.0));
        for k in 0..100 {
            let x = k as f64 / 99.0;
            acc.push(x, &point_with(&[0.0, 1e-9 * x, (7.0 * x).sin()]));
        }
        let panel = acc.finish();
        let labels: Vec<&str> = panel.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["a", "b (= a)", "c"]);
        let dashed: Vec<bool> = panel.series.iter().map(|s| s.dashed).collect();
        assert_eq!(dashed, [false, true, false]);
        // Series 1 % of the range apart at one point only: near on average, dashed "≈"; series
        // apart by 10 % throughout stay solid and unnamed.
        let mut acc = PanelAcc::new("y", &items, (0.0, 1.0));
        for k in 0..100 {
            let x = k as f64 / 99.0;
            let bump = if k == 50 { 0.01 } else { 0.0 };
            acc.push(x, &point_with(&[x, x + bump, x + 0.1]));
        }
        let panel = acc.finish();
        let labels: Vec<&str> = panel.series.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["a", "b (≈ a)", "c"]);
        assert!(panel.series[1].dashed && !panel.series[2].dashed);
    }
}
