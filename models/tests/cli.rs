//! The `cayley` binary end to end: output files and their format, and bad input — unknown keys,
//! wrong shapes, bad options, impossible values — giving a one-line error that names the key and
//! exit code 2, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn cayley(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cayley"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run cayley")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cayley-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs with a scenario file and expects exit code 2 and one stderr line containing `needle`.
fn expect_input_error(name: &str, toml: &str, extra: &[&str], needle: &str) {
    let dir = temp_dir(name);
    std::fs::write(dir.join("s.toml"), toml).unwrap();
    let mut args = vec!["simulate", "s.toml"];
    args.extend_from_slice(extra);
    let out = cayley(&args, &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{name}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{name}: not one line: {err}"
    );
    assert!(err.contains(needle), "{name}: `{needle}` not in: {err}");
    assert!(!err.contains("panicked"), "{name}: {err}");
}

#[test]
fn unknown_key_is_reported_with_line_and_column() {
    expect_input_error(
        "unknown",
        "model = \"spacecraft\"\n[spacecraft]\nmas = 100.0\n",
        &[],
        "s.toml:3:1: spacecraft.mas: unknown field `mas`",
    );
    expect_input_error(
        "unknown-top",
        "model = \"wheels\"\nduraton = 3.0\n",
        &[],
        "duraton",
    );
}

#[test]
fn wrong_shapes_and_types_are_parse_errors() {
    expect_input_error(
        "shape",
        "model = \"spacecraft\"\n[spacecraft]\ninertia = [[1.0, 0.0], [0.0, 1.0]]\n",
        &[],
        "s.toml:3:12: spacecraft.inertia: invalid length 2",
    );
    expect_input_error(
        "type",
        "model = \"wheels\"\n[wheels]\naxial_inertia = \"ten\"\n",
        &[],
        "s.toml:3:17: wheels.axial_inertia: invalid type",
    );
    expect_input_error("model", "model = \"rocket\"\n", &[], "rocket");
    expect_input_error("syntax", "model = \n", &[], "s.toml:1:");
}

#[test]
fn impossible_values_name_their_key() {
    expect_input_error(
        "mass",
        "model = \"spacecraft\"\n[spacecraft]\nmass = -1.0\n",
        &[],
        "spacecraft.mass",
    );
    expect_input_error(
        "spd",
        "model = \"spacecraft\"\n[spacecraft]\ninertia = [[100.0, 0.0, 0.0], [0.0, -200.0, 0.0], [0.0, 0.0, 200.0]]\n",
        &[],
        "spacecraft.inertia",
    );
    expect_input_error(
        "radius",
        "model = \"spacecraft\"\n[spacecraft]\norbit_radius = 0.0\n",
        &[],
        "spacecraft.orbit_radius",
    );
    expect_input_error(
        "wheel-mass",
        "model = \"translation\"\n[translation]\nmass = 0.0\n",
        &[],
        "translation.mass",
    );
    expect_input_error(
        "duration",
        "model = \"wheels\"\nduration = -5.0\n",
        &[],
        "duration",
    );
    expect_input_error(
        "orbits",
        "model = \"wheels\"\norbits = 1.0\n",
        &[],
        "orbits",
    );
    expect_input_error(
        "times",
        "model = \"wheels\"\n[output]\ntimes = [0.0, 20.0]\n",
        &[],
        "output.times",
    );
}

#[test]
fn bad_options_name_the_option() {
    let tr = "model = \"translation\"\n";
    expect_input_error("rtol", tr, &["--rtol", "-1"], "--rtol");
    expect_input_error("atol", tr, &["--atol", "0"], "--atol");
    expect_input_error("times-parse", tr, &["--times", "0,x"], "--times");
    expect_input_error("times-range", tr, &["--times", "0,50"], "--times");
    expect_input_error("method", tr, &["--method", "euler"], "--method");
    let dir = temp_dir("builtin");
    let out = cayley(&["simulate", "rocket"], &dir);
    assert_eq!(out.status.code(), Some(2));
    let out = cayley(&["simulate", "missing.toml"], &dir);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
}

#[test]
fn simulate_writes_csv_summary_and_figures() {
    let dir = temp_dir("sim");
    std::fs::write(
        dir.join("w.toml"),
        "model = \"wheels\"\nduration = 2.0\n[integrator]\nmethod = \"dop853\"\n",
    )
    .unwrap();
    let out = cayley(
        &[
            "simulate",
            "w.toml",
            "--formulation",
            "traditional",
            "--times",
            "0,0.5,1,2",
            "--out",
            "o",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("o/trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,q1,q2,q3,q4,q5,q6,w1,w2,w3,w4,w5,w6,qd1,qd2,qd3,qd4,qd5,qd6"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[2][0], 1.0);
    // t = 0 row: the initial state (q = 0, q̇ = [½ω_b, 0]) and ω = A(0)⁻¹q̇ = 2q̇.
    assert_eq!(rows[0][13], 0.05);
    assert_eq!(rows[0][7], 0.1);
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/summary.json")).unwrap())
            .unwrap();
    for key in [
        "model",
        "formulation",
        "method",
        "rtol",
        "atol",
        "accepted_steps",
        "failed_steps",
        "function_evaluations",
        "output_points",
        "energy_start",
        "energy_end",
    ] {
        assert!(js.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(js["model"], "wheels");
    assert_eq!(js["method"], "dop853");
    assert_eq!(js["output_points"], 4);
    for f in ["fig3_wheels_motion.svg", "fig4_wheels_quasi_velocities.svg"] {
        let svg = std::fs::read_to_string(dir.join("o").join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("(rad/s)"), "{f}");
    }
}

#[test]
fn no_arguments_simulates_the_spacecraft_into_out() {
    let dir = temp_dir("default");
    let out = cayley(&[], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let js: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(js["model"], "spacecraft");
    assert_eq!(js["output_points"], 989);
    let a = js["max_angle_from_lvlh_deg"].as_f64().unwrap();
    assert!(a < 33.0 && a > 20.0, "{a}");
    assert!(js["max_angle_time_s"].as_f64().is_some());
    for f in [
        "fig1_spacecraft_motion.svg",
        "fig2_spacecraft_quasi_velocities.svg",
    ] {
        assert!(dir.join("out").join(f).exists(), "{f}");
    }
}

#[test]
fn compare_prints_both_differences() {
    let dir = temp_dir("compare");
    let out = cayley(
        &[
            "compare",
            "translation",
            "--method",
            "dop853",
            "--rtol",
            "1e-12",
        ],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("difference in q") && s.contains("difference in ω"),
        "{s}"
    );
}

#[test]
fn bench_json_has_the_documented_keys() {
    let dir = temp_dir("bench");
    let out = cayley(
        &["bench", "--model", "wheels", "--json", "--time", "0.01"],
        &dir,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let js: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(js["model"], "wheels");
    assert!(js["ns_per_eval"]["generic"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["traditional"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["generated"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["generated_unfused"].as_f64().unwrap() > 0.0);
    let flops = js["flops"]["generated"].as_u64().unwrap();
    assert!(flops > 0);
    let fma_instructions = js["fma"]["instructions"].as_u64().unwrap();
    assert!(fma_instructions > 0 && fma_instructions < flops);
    assert_eq!(
        js["fma"]["used"].as_bool().unwrap(),
        cayley_runtime::fma::hardware_fma()
    );
    assert!(js["machine"].is_string());
}
