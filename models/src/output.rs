//! What `cayley simulate` writes: `trajectory.csv` (header `t,q1,…,qM,w1,…,wM,qd1,…,qdM`),
//! `summary.json`, the paper's figures as SVG, and a short human summary.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use crate::plot::{Figure, Panel, Series};
use crate::run::Trajectory;
use crate::scenario::{ModelKind, Scenario};
use crate::spacecraft::Spacecraft;

/// The CSV text of a trajectory: header `t,q1..qM,w1..wM,qd1..qdM`, one row per output point,
/// numbers in Rust's shortest round-trip form.
pub fn csv(traj: &Trajectory) -> String {
    let m = traj.q.first().map_or(0, Vec::len);
    let mut s = String::from("t");
    for prefix in ["q", "w", "qd"] {
        for i in 1..=m {
            let _ = write!(s, ",{prefix}{i}");
        }
    }
    s.push('\n');
    for (k, t) in traj.t.iter().enumerate() {
        let _ = write!(s, "{t:?}");
        for v in traj.q[k].iter().chain(&traj.w[k]).chain(&traj.qd[k]) {
            let _ = write!(s, ",{v:?}");
        }
        s.push('\n');
    }
    s
}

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

/// The run summary (`summary.json`).
pub fn summary(traj: &Trajectory, sc: &Scenario) -> Value {
    let mut v = json!({
        "model": sc.model.name(),
        "formulation": traj.formulation.name(),
        "implementation": traj.implementation,
        "method": sc.integrator.method.name(),
        "rtol": sc.integrator.rtol,
        "atol": sc.integrator.atol,
        "refine": sc.integrator.refine,
        "step": sc.integrator.step,
        "duration_s": sc.duration,
        "accepted_steps": traj.stats.accepted_steps,
        "failed_steps": traj.stats.failed_steps,
        "function_evaluations": traj.stats.function_evaluations,
        "output_points": traj.stats.output_points,
        "energy_start": traj.energy.first().copied(),
        "energy_end": traj.energy.last().copied(),
        "energy_unit": "J",
    });
    if sc.model == ModelKind::Spacecraft {
        let (a, t) = max_angle_from_lvlh(traj);
        v["max_angle_from_lvlh_deg"] = json!(a);
        v["max_angle_time_s"] = json!(t);
        if let (Some(first), Some(last)) = (traj.q.first(), traj.q.last()) {
            let d = (0..3)
                .map(|i| (last[3 + i] - first[3 + i]).powi(2))
                .sum::<f64>()
                .sqrt();
            v["position_change_er"] = json!(d);
        }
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
        "  steps: {} accepted, {} failed; {} function evaluations; {} output points",
        g("accepted_steps"),
        g("failed_steps"),
        g("function_evaluations"),
        g("output_points")
    );
    let _ = writeln!(
        s,
        "  energy: {:.9e} J at start, {:.9e} J at end",
        g("energy_start").as_f64().unwrap_or(f64::NAN),
        g("energy_end").as_f64().unwrap_or(f64::NAN)
    );
    if let Some(a) = g("max_angle_from_lvlh_deg").as_f64() {
        let _ = writeln!(
            s,
            "  largest angle from LVLH: {:.2} deg at t = {:.0} s ({:.1} min)",
            a,
            g("max_angle_time_s").as_f64().unwrap_or(f64::NAN),
            g("max_angle_time_s").as_f64().unwrap_or(f64::NAN) / 60.0
        );
    }
    if let Some(dir) = out {
        let _ = writeln!(
            s,
            "  wrote {}/{{trajectory.csv, summary.json, *.svg}}",
            dir.display()
        );
    }
    s
}

fn panel(rows: &[Vec<f64>], idx: &[usize], names: &[&str], y_label: &str) -> Panel {
    Panel {
        y_label: y_label.to_string(),
        series: idx
            .iter()
            .zip(names)
            .map(|(&i, n)| Series {
                label: n.to_string(),
                y: rows.iter().map(|r| r[i]).collect(),
            })
            .collect(),
    }
}

/// The paper's figures of a trajectory: `(file name, figure)`.
pub fn figures(traj: &Trajectory) -> Vec<(String, Figure)> {
    let w_names = ["ω1", "ω2", "ω3", "ω4", "ω5", "ω6"];
    match traj.model {
        ModelKind::Spacecraft => {
            let x: Vec<f64> = traj.t.iter().map(|t| t / 60.0).collect();
            let tr = &traj.traditional;
            vec![
                (
                    "fig1_spacecraft_motion.svg".into(),
                    Figure {
                        title: "Fig. 1  Attitude and orbital motion variables (one orbit)".into(),
                        x_label: "time (min)".into(),
                        x: x.clone(),
                        panels: vec![
                            panel(tr, &[0, 1, 2], &["s'1", "s'2", "s'3"], "MRP s' (–)"),
                            Panel {
                                y_label: "angle from LVLH (deg)".into(),
                                series: vec![Series {
                                    label: "4 atan|s'|".into(),
                                    y: traj.q.iter().map(|q| angle_deg(q)).collect(),
                                }],
                            },
                            panel(tr, &[6, 7, 8], &["x1", "x2", "x3"], "position x (ER)"),
                            panel(
                                tr,
                                &[3, 4, 5],
                                &["ω'1", "ω'2", "ω'3"],
                                "body rate ω' (rad/s)",
                            ),
                            panel(tr, &[9, 10, 11], &["v1", "v2", "v3"], "velocity v (ER/s)"),
                        ],
                    },
                ),
                (
                    "fig2_spacecraft_quasi_velocities.svg".into(),
                    Figure {
                        title: "Fig. 2  Attitude and orbital motion Cayley quasi-velocities".into(),
                        x_label: "time (min)".into(),
                        x,
                        panels: vec![
                            panel(&traj.w, &[0, 1, 2], &w_names[0..3], "ω1–ω3 (rad/s)"),
                            panel(&traj.w, &[3, 4, 5], &w_names[3..6], "ω4–ω6 (rad/s)"),
                        ],
                    },
                ),
            ]
        }
        ModelKind::Wheels => {
            let tr = &traj.traditional;
            vec![
                (
                    "fig3_wheels_motion.svg".into(),
                    Figure {
                        title: "Fig. 3  Satellite-system motion variables".into(),
                        x_label: "time (s)".into(),
                        x: traj.t.clone(),
                        panels: vec![
                            panel(tr, &[0, 1, 2], &["q'1", "q'2", "q'3"], "CRP q' (–)"),
                            panel(tr, &[6, 7, 8], &["θ1", "θ2", "θ3"], "wheel angle θ (rad)"),
                            panel(
                                tr,
                                &[3, 4, 5],
                                &["ωb1", "ωb2", "ωb3"],
                                "body rate ω_b (rad/s)",
                            ),
                            panel(
                                tr,
                                &[9, 10, 11],
                                &["θ̇1", "θ̇2", "θ̇3"],
                                "wheel rate θ̇ (rad/s)",
                            ),
                        ],
                    },
                ),
                (
                    "fig4_wheels_quasi_velocities.svg".into(),
                    Figure {
                        title: "Fig. 4  Satellite-system Cayley quasi-velocities".into(),
                        x_label: "time (s)".into(),
                        x: traj.t.clone(),
                        panels: vec![
                            panel(&traj.w, &[0, 1, 2], &w_names[0..3], "ω1–ω3 (rad/s)"),
                            panel(&traj.w, &[3, 4, 5], &w_names[3..6], "ω4–ω6 (rad/s)"),
                        ],
                    },
                ),
            ]
        }
        ModelKind::Translation => vec![(
            "translation.svg".into(),
            Figure {
                title: "One-DOF translation and its N = 2 Cayley form".into(),
                x_label: "time (s)".into(),
                x: traj.t.clone(),
                panels: vec![
                    panel(&traj.q, &[0], &["x = q"], "position (m)"),
                    panel(&traj.qd, &[0], &["v = q̇"], "velocity (m/s)"),
                    panel(&traj.w, &[0], &["ω"], "quasi-velocity ω (rad/s)"),
                ],
            },
        )],
    }
}

/// Writes `trajectory.csv`, `summary.json` and the figures into `dir` (created if needed).
pub fn write_all(dir: &Path, traj: &Trajectory, summary: &Value) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("trajectory.csv"), csv(traj))?;
    let mut js = serde_json::to_string_pretty(summary).map_err(std::io::Error::other)?;
    js.push('\n');
    std::fs::write(dir.join("summary.json"), js)?;
    for (name, fig) in figures(traj) {
        std::fs::write(dir.join(name), fig.to_svg().map_err(std::io::Error::other)?)?;
    }
    Ok(())
}
