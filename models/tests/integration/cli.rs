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

fn temp_dir(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("cayley-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

/// A test's scratch directory: removed when the test passes, kept for inspection when it fails.
struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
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

/// `cayley bench ARGS --json --time 0.01` in `dir`, which must succeed: its JSON object.
fn bench_json(args: &[&str], dir: &Path) -> serde_json::Value {
    let mut all = vec!["bench"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--json", "--time", "0.01"]);
    let out = cayley(&all, dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn bench_json_has_the_documented_keys() {
    let dir = temp_dir("bench");
    let js = bench_json(&["--model", "wheels"], &dir);
    assert_eq!(js["model"], "wheels");
    assert!(js["ns_per_eval"]["generic"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["traditional"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["generated"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["generated_unfused"].as_f64().unwrap() > 0.0);
    assert!(js["ns_per_eval"]["jacobian"].as_f64().unwrap() > 0.0);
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

/// `cayley bench --stm`: one orbit with and without the STM, the same steps, the ratio the
/// ratio of the two times; `--model wheels` and `--campaign` with it are refused in one line
/// (exit 2).
#[test]
fn bench_stm_measures_the_orbit_ratio() {
    let dir = temp_dir("bench-stm");
    let js = bench_json(&["--stm"], &dir);
    let us = |k: &str| js["us_per_orbit"][k].as_f64().unwrap();
    assert!(us("state_only") > 0.0 && us("with_stm") > us("state_only"));
    let ratio = js["ratio"].as_f64().unwrap();
    assert!((ratio - us("with_stm") / us("state_only")).abs() <= 1e-12 * ratio);
    assert!(js["steps"].as_u64().unwrap() > 100);
    assert!(js["machine"].is_string());
    for args in [
        &["bench", "--stm", "--model", "wheels", "--time", "0.01"][..],
        &["bench", "--stm", "--campaign", "c.toml", "--time", "0.01"][..],
    ] {
        let out = cayley(args, &dir);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

/// `cayley bench --campaign`: the shipped campaign (shortened to a fiftieth of an orbit, so
/// that the unoptimized test binary measures it quickly) gives the documented keys, per-sample
/// times and speed-ups that agree with them; a campaign of another model, and `--model wheels`,
/// are one-line input errors.
#[test]
fn bench_campaign_measures_samples_on_lanes() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/spacecraft-dispersed.toml");
    let text = std::fs::read_to_string(shipped).unwrap();
    assert!(text.contains("orbits = 1.0\n"));
    let dir = temp_dir("bench-campaign");
    std::fs::write(
        dir.join("c.toml"),
        text.replace("orbits = 1.0\n", "orbits = 0.02\n"),
    )
    .unwrap();
    let js = bench_json(&["--campaign", "c.toml"], &dir);
    assert_eq!(js["lanes"], 4);
    let us = |k: &str| js["us_per_sample"][k].as_f64().unwrap();
    let speedup = |k: &str| js["speedup"][k].as_f64().unwrap();
    for k in [
        "scalar_ode45",
        "ode45_each",
        "common_step_ode45",
        "scalar_dop853",
        "dop853_each",
    ] {
        assert!(us(k) > 0.0 && us(k).is_finite(), "{k}");
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b;
    assert!(close(
        speedup("ode45_each"),
        us("scalar_ode45") / us("ode45_each")
    ));
    assert!(close(
        speedup("common_step_ode45"),
        us("scalar_ode45") / us("common_step_ode45")
    ));
    assert!(close(
        speedup("dop853_each"),
        us("scalar_dop853") / us("dop853_each")
    ));
    assert!(js["machine"].is_string());
    // Not a spacecraft campaign, and a model without lanes: refused in one line.
    let wheels = "model = \"wheels\"\nduration = 0.1\n[campaign]\nsamples = 4\nseed = 1\n\
                  [dispersions]\nbody_rate = { sigma = 0.3 }\n";
    std::fs::write(dir.join("w.toml"), wheels).unwrap();
    for args in [
        &["bench", "--campaign", "w.toml", "--time", "0.01"][..],
        &["bench", "--model", "wheels", "--campaign", "c.toml"][..],
    ] {
        let out = cayley(args, &dir);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains("--campaign"), "{err}");
    }
}

/// Runs `cayley` with a scenario file `s.toml` in a fresh directory; returns the directory and
/// the output.
fn run_file(name: &str, toml: &str, args: &[&str]) -> (Scratch, Output) {
    let dir = temp_dir(name);
    std::fs::write(dir.join("s.toml"), toml).unwrap();
    let mut all = vec!["simulate", "s.toml"];
    all.extend_from_slice(args);
    let out = cayley(&all, &dir);
    (dir, out)
}

#[test]
fn costly_settings_are_bounded_before_integrating() {
    // Each of these would run long or exhaust memory; each must be refused at once.
    let start = std::time::Instant::now();
    let w = "model = \"wheels\"\nduration = 0.1\n[integrator]\n";
    expect_input_error(
        "refine",
        &format!("{w}refine = 1001\n"),
        &[],
        "integrator.refine",
    );
    expect_input_error(
        "refine-huge",
        &format!("{w}refine = 100000000\n"),
        &[],
        "integrator.refine",
    );
    expect_input_error(
        "max-steps",
        &format!("{w}max_steps = 100000001\n"),
        &[],
        "integrator.max_steps",
    );
    // The worst-case number of output points of ode45 is 1 + refine·max_steps.
    expect_input_error(
        "points",
        &format!("{w}refine = 20\nmax_steps = 1000000\n"),
        &[],
        "more than the limit of 1e7",
    );
    // RK4 with step 1e-4 over one orbit: 7.1e7 steps and as many output points.
    expect_input_error(
        "rk4-steps",
        "model = \"spacecraft\"\n[integrator]\nmethod = \"rk4\"\nstep = 1e-4\n",
        &[],
        "integrator.step: up to 71210817.0 output points",
    );
    expect_input_error(
        "rk4-step-option",
        "model = \"spacecraft\"\n",
        &["--method", "rk4", "--step", "1e-5"],
        "--step: too small",
    );
    assert!(
        start.elapsed().as_secs_f64() < 20.0,
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn physically_impossible_scenarios_are_refused() {
    expect_input_error(
        "inside-earth",
        "model = \"spacecraft\"\n[spacecraft]\norbit_radius = 1000.0\n",
        &[],
        "spacecraft.orbit_radius: 1000.0 km is inside the Earth (spacecraft.earth_radius = 6378.0 km)",
    );
    expect_input_error(
        "triangle",
        "model = \"spacecraft\"\n[spacecraft]\ninertia = [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 100.0]]\n",
        &[],
        "spacecraft.inertia: principal moments 10.0, 10.0, 100.0 kg m² violate the triangle inequality",
    );
    // Rotated principal axes: the eigenvalues, not the diagonal, must obey the inequality.
    // R diag(1, 2, 4) Rᵀ with R a rotation by 45° about z: diagonal (1.5, 1.5, 4) looks fine.
    expect_input_error(
        "triangle-rotated",
        "model = \"wheels\"\n[wheels]\nbody_inertia = [[1.5, -0.5, 0.0], [-0.5, 1.5, 0.0], [0.0, 0.0, 4.0]]\n",
        &[],
        "wheels.body_inertia: principal moments",
    );
    expect_input_error(
        "rk4-longer",
        "model = \"spacecraft\"\n[integrator]\nmethod = \"rk4\"\nstep = 8000.0\n",
        &[],
        "integrator.step: 8000.0 s is longer than the run (duration 7121.081580257805 s)",
    );
    expect_input_error(
        "foreign-section",
        "model = \"wheels\"\nduration = 1.0\n\n[spacecraft]\nmass = 3.0\n",
        &[],
        "s.toml:4:1: spacecraft: a [spacecraft] section in a wheels scenario",
    );
    expect_input_error(
        "huge-crp",
        "model = \"wheels\"\n[wheels]\nattitude_crp = [1e300, 0.0, 0.0]\n",
        &[],
        "wheels.attitude_crp: [1e300, 0.0, 0.0] is too large",
    );
    expect_input_error(
        "times-not-increasing",
        "model = \"wheels\"\n[output]\ntimes = [0.0, 2.0, 2.0]\n",
        &[],
        "output.times: must be strictly increasing (entry 2 = 2.0 after 2.0)",
    );
    expect_input_error(
        "times-decreasing-option",
        "model = \"wheels\"\n",
        &["--times", "0,2,1"],
        "--times: must be strictly increasing",
    );
}

#[test]
fn messages_print_numbers_in_shortest_form_and_take_negative_values() {
    let tr = "model = \"translation\"\n";
    expect_input_error("tiny", tr, &["--rtol", "1e-20"], "got 1e-20");
    expect_input_error(
        "negative",
        tr,
        &["--rtol", "-1e-5"],
        "--rtol: must be positive, got -1e-5",
    );
    expect_input_error(
        "negative-atol",
        tr,
        &["--atol", "-3"],
        "--atol: must be positive",
    );
    expect_input_error(
        "negative-step",
        tr,
        &["--step", "-1"],
        "--step: must be positive",
    );
    let (_, out) = run_file("decimal", tr, &["--rtol", "1e-20"]);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("0.0000"));
}

fn summary_of(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn summary_fields_belong_to_the_method() {
    let tr = "model = \"translation\"\nduration = 1.0\n";
    let (dir, out) = run_file(
        "rk4-fields",
        tr,
        &["--method", "rk4", "--step", "0.25", "--out", "o"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let js = summary_of(&dir.join("o"));
    assert_eq!(js["step"], 0.25);
    for k in ["rtol", "atol", "refine", "max_steps"] {
        assert!(js.get(k).is_none(), "rk4 summary has {k}");
    }
    assert!(String::from_utf8_lossy(&out.stdout).contains("step 0.25 s"));
    let (dir, out) = run_file("ode45-fields", tr, &["--out", "o"]);
    assert!(out.status.success());
    let js = summary_of(&dir.join("o"));
    assert!(js.get("step").is_none(), "ode45 summary has step");
    assert_eq!(
        (js["rtol"].as_f64(), js["refine"].as_u64()),
        (Some(1e-10), Some(4))
    );
    let out = cayley(
        &["compare", "translation", "--method", "rk4", "--step", "0.5"],
        &dir,
    );
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("rk4 at step 0.5 s") && !s.contains("rtol"),
        "{s}"
    );
}

#[test]
fn a_diverged_run_is_a_warning_and_exit_1_unless_allowed() {
    // RK4 with 3 steps of 3000 s over one orbit: the orbit's energy and angular momentum drift by
    // 7 % and 18 %.
    let sc = "model = \"spacecraft\"\n[integrator]\nmethod = \"rk4\"\nstep = 3000.0\n";
    let args = ["--formulation", "traditional", "--out", "o"];
    let (dir, out) = run_file("diverged", sc, &args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("diverged") && err.contains("orbital energy"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("WARNING"));
    let js = summary_of(&dir.join("o"));
    assert_eq!(js["diverged"], true);
    assert!(js["warning"]
        .as_str()
        .unwrap()
        .contains("orbital angular momentum"));
    let drift = js["invariants"][0]["relative_drift"].as_f64().unwrap();
    assert!(drift > 0.05, "{drift}");
    let mut allowed = args.to_vec();
    allowed.push("--allow-divergence");
    let out = cayley(&[&["simulate", "s.toml"][..], &allowed].concat(), &dir);
    assert_eq!(out.status.code(), Some(0));
    // A good run is not flagged: the paper's spacecraft drifts by about 1e-11.
    let (dir, out) = run_file(
        "good",
        "model = \"spacecraft\"\norbits = 0.05\n",
        &["--out", "o"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let js = summary_of(&dir.join("o"));
    assert_eq!(js["diverged"], false);
    for inv in js["invariants"].as_array().unwrap() {
        assert!(inv["relative_drift"].as_f64().unwrap() < 1e-9, "{inv}");
    }
}

#[test]
fn a_bad_out_is_bad_input_before_integrating() {
    let dir = temp_dir("bad-out");
    std::fs::write(dir.join("file"), "x").unwrap();
    // A spacecraft run of 10 orbits would take a while: the error must come first.
    let start = std::time::Instant::now();
    let out = cayley(
        &[
            "simulate",
            "spacecraft",
            "--method",
            "dop853",
            "--out",
            "file",
        ],
        &dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(
        err.trim(),
        "error: --out file: exists and is not a directory"
    );
    let out = cayley(
        &["simulate", "translation", "--out", "/proc/cayley-out"],
        &dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--out /proc/cayley-out: cannot write there"),
        "{err}"
    );
    assert!(start.elapsed().as_secs_f64() < 5.0);
}

/// The files of a directory and their contents, sorted by name.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            let bytes = if e.path().is_file() {
                std::fs::read(e.path()).unwrap()
            } else {
                b"<dir>".to_vec()
            };
            (name, bytes)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn output_of_an_earlier_run_is_replaced_consistently_or_kept_intact() {
    let dir = temp_dir("replace");
    let ok = |out: &Output| {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        )
    };
    ok(&cayley(&["simulate", "translation", "--out", "o"], &dir));
    std::fs::write(dir.join("o/notes.txt"), "mine").unwrap();
    ok(&cayley(
        &["simulate", "wheels", "--times", "0,1", "--out", "o"],
        &dir,
    ));
    let names: Vec<String> = contents(&dir.join("o")).into_iter().map(|c| c.0).collect();
    assert_eq!(
        names,
        [
            "fig3_wheels_motion.svg",
            "fig4_wheels_quasi_velocities.svg",
            "manifest.json",
            "notes.txt",
            "summary.json",
            "trajectory.csv"
        ],
        "the translation figure must be gone, the user's file kept"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("o/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(manifest["files"].as_array().unwrap().len(), 4);
    // A run that fails while integrating (the Cayley form with RK4 steps of 3000 s meets a
    // singular mass matrix) leaves the previous output exactly as it was, and no staging
    // directory behind.
    let before = contents(&dir.join("o"));
    let sc = "model = \"spacecraft\"\n[integrator]\nmethod = \"rk4\"\nstep = 3000.0\n";
    std::fs::write(dir.join("s.toml"), sc).unwrap();
    let out = cayley(&["simulate", "s.toml", "--out", "o"], &dir);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(contents(&dir.join("o")), before);
    let leftovers: Vec<String> = contents(&dir)
        .into_iter()
        .map(|c| c.0)
        .filter(|n| n.contains("staging"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_full_disk_leaves_the_previous_output_intact() {
    use cayley_models::outdir::OutputDir;
    use cayley_models::output::Recorder;
    use cayley_models::run::{simulate_into, CayleyImpl, Control, Formulation, RunError};
    use cayley_models::scenario::{ModelKind, Scenario};

    let scratch = temp_dir("full");
    let dir = scratch.join("o");
    let sc = Scenario::builtin(ModelKind::Translation);
    let run = |limit: Option<u64>| -> Result<(), RunError> {
        let mut out = OutputDir::prepare(&dir).unwrap();
        if let Some(bytes) = limit {
            out = out.with_write_limit(bytes);
        }
        let mut rec = Recorder::new(&sc, Some(&mut out))?;
        simulate_into(
            &sc,
            Formulation::Cayley,
            CayleyImpl::Generated,
            &mut rec,
            Control::default(),
        )?;
        rec.finish(0)?;
        out.write("summary.json", b"{}\n")?;
        out.commit()?;
        Ok(())
    };
    run(None).unwrap();
    let before = contents(&dir);
    assert!(before
        .iter()
        .any(|c| c.0 == "trajectory.csv" && c.1.len() > 50_000));
    // The disk fills up after 20 kB, in the middle of the CSV: the run stops with the error.
    match run(Some(20_000)) {
        Err(RunError::Output(e)) => assert_eq!(e.kind(), std::io::ErrorKind::StorageFull),
        other => panic!("expected a write error, got {other:?}"),
    }
    // And after the CSV, while writing the summary.
    let csv_len = before
        .iter()
        .find(|c| c.0 == "trajectory.csv")
        .unwrap()
        .1
        .len() as u64;
    assert!(run(Some(csv_len + 1)).is_err());
    assert_eq!(
        contents(&dir),
        before,
        "the previous output must be untouched"
    );
    let parent = dir.parent().unwrap();
    assert_eq!(
        contents(parent).len(),
        1,
        "no staging directory left: {:?}",
        contents(parent).iter().map(|c| &c.0).collect::<Vec<_>>()
    );
}

#[cfg(target_os = "linux")]
#[test]
fn an_existing_output_is_replaced_by_one_atomic_exchange() {
    use cayley_models::outdir::{Committed, OutputDir};
    use std::os::unix::fs::MetadataExt;

    let scratch = temp_dir("exchange");
    let dir = scratch.join("o");
    let run = |files: &[(&str, &str)]| -> Committed {
        let mut out = OutputDir::prepare(&dir).unwrap();
        for (name, text) in files {
            out.write(name, text.as_bytes()).unwrap();
        }
        out.commit().unwrap()
    };
    let names = |d: &Path| -> Vec<String> { contents(d).into_iter().map(|c| c.0).collect() };
    assert_eq!(
        run(&[("trajectory.csv", "old\n"), ("translation.svg", "old\n")]),
        Committed::Renamed
    );
    std::fs::write(dir.join("notes.txt"), "the user's\n").unwrap();
    let (dir_before, notes_before) = (
        std::fs::metadata(&dir).unwrap().ino(),
        std::fs::metadata(dir.join("notes.txt")).unwrap().ino(),
    );
    // The second run is swapped in whole: a new directory (inode), the user's file carried over
    // (the same file, hard-linked), the earlier run's figure gone, nothing left beside.
    assert_eq!(run(&[("trajectory.csv", "new\n")]), Committed::Exchanged);
    assert_ne!(std::fs::metadata(&dir).unwrap().ino(), dir_before);
    assert_eq!(
        std::fs::metadata(dir.join("notes.txt")).unwrap().ino(),
        notes_before
    );
    assert_eq!(
        names(&dir),
        ["manifest.json", "notes.txt", "trajectory.csv"]
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("trajectory.csv")).unwrap(),
        "new\n"
    );
    assert_eq!(names(&scratch), ["o"]);
    // A directory of the user's cannot be carried over by a link: the files go in one by one,
    // and the directory stays.
    std::fs::create_dir(dir.join("mine")).unwrap();
    assert_eq!(run(&[("summary.json", "{}\n")]), Committed::FileByFile);
    assert_eq!(
        names(&dir),
        ["manifest.json", "mine", "notes.txt", "summary.json"]
    );
    assert_eq!(names(&scratch), ["o"]);
}

/// Unmounts a tmpfs when dropped.
struct Mounted(PathBuf);

impl Drop for Mounted {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_real_full_disk_leaves_the_previous_output_intact() {
    // A 400 kB tmpfs holds the translation's output (124 kB) but not the spacecraft's (700 kB).
    // Mounting needs root with CAP_SYS_ADMIN; elsewhere the test says so and passes (the
    // injected full disk of `a_full_disk_leaves_the_previous_output_intact` still runs).
    let dir = temp_dir("tmpfs");
    let small = dir.join("small");
    std::fs::create_dir_all(&small).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=400k", "tmpfs"])
        .arg(&small)
        .output();
    if !mounted.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: cannot mount a tmpfs here");
        return;
    }
    let _guard = Mounted(small.clone());
    let out = cayley(&["simulate", "translation", "--out", "small/o"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let before = contents(&small.join("o"));
    let out = cayley(&["simulate", "spacecraft", "--out", "small/o"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert_eq!(contents(&small.join("o")), before);
    assert_eq!(contents(&small).len(), 1, "no staging directory left");
}

#[test]
fn staging_left_by_an_interrupted_run_is_removed_by_the_next() {
    // As if a run with a PID that no longer exists had been killed while writing, once into a new
    // and once into an existing directory.
    let dir = temp_dir("interrupted");
    let dead = "4294967295";
    std::fs::create_dir_all(dir.join(format!(".o.cayley-staging-{dead}"))).unwrap();
    let out = cayley(&["simulate", "translation", "--out", "o"], &dir);
    assert!(out.status.success());
    std::fs::create_dir_all(dir.join(format!("o/.cayley-staging-{dead}"))).unwrap();
    let out = cayley(&["simulate", "translation", "--out", "o"], &dir);
    assert!(out.status.success());
    let names = |d: &Path| -> Vec<String> { contents(d).into_iter().map(|c| c.0).collect() };
    assert_eq!(names(&dir), ["o"]);
    assert_eq!(
        names(&dir.join("o")),
        [
            "manifest.json",
            "summary.json",
            "trajectory.csv",
            "translation.svg"
        ]
    );
}

/// Runs `cayley simulate` on a scenario text and returns the exit code and stderr.
fn simulate_text(name: &str, toml: &str, extra: &[&str]) -> (Option<i32>, String) {
    let dir = temp_dir(name);
    std::fs::write(dir.join("s.toml"), toml).unwrap();
    let mut args = vec!["simulate", "s.toml"];
    args.extend_from_slice(extra);
    let out = cayley(&args, &dir);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_crp_wheels_past_180_degrees_stop_with_a_singularity_error() {
    // The paper's wheel case run for 100 s: the body reaches a 180° rotation at t ≈ 11.39 s.
    let toml = "model = \"wheels\"\nduration = 100.0\n";
    for f in ["cayley", "traditional"] {
        let (code, err) = simulate_text(&format!("crp180-{f}"), toml, &["--formulation", f]);
        assert_eq!(code, Some(1), "{f}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{f}: {err}");
        assert!(
            err.starts_with("error: attitude CRPs (q1, q2, q3) reached |q| = 1.0e3 at t = 11.3"),
            "{f}: {err}"
        );
        assert!(
            err.contains(
                ": CRPs are infinite at a 180° rotation; use the MRP model (`attitude = \"mrp\"`"
            ),
            "{f}: {err}"
        );
    }
    // An integrator failure on the way there (here the step limit, at |q| ≈ 80) is the same
    // singularity; one far from it (the step limit at |q| < 10) stays what it is.
    let (code, err) = simulate_text(
        "crp180-steps",
        "model = \"wheels\"\nduration = 100.0\n[integrator]\nmax_steps = 250\n",
        &["--formulation", "traditional"],
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("reached |q| = ") && err.contains("use the MRP model"),
        "{err}"
    );
    assert!(!err.contains("maximum number of steps"), "{err}");
    let (code, err) = simulate_text(
        "crp180-early",
        "model = \"wheels\"\nduration = 100.0\n[integrator]\nmax_steps = 100\n",
        &["--formulation", "traditional"],
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("maximum number of steps (100) exceeded"),
        "{err}"
    );
}

#[test]
fn the_mrp_wheels_run_past_180_degrees_and_report_their_maps() {
    // 12 s: past the CRP model's singularity.
    let dir = temp_dir("mrp-12");
    std::fs::write(
        dir.join("s.toml"),
        "model = \"wheels\"\nduration = 12.0\n[wheels]\nattitude = \"mrp\"\n",
    )
    .unwrap();
    let out = cayley(&["simulate", "s.toml", "--out", "o"], &dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains(" state maps"), "{stdout}");
    let s = summary_of(&dir.join("o"));
    assert_eq!(s["attitude"], "mrp");
    // Past 180° the MRPs switch to their shadow set, and θ2 passes π.
    assert!(s["state_maps"].as_u64().unwrap() > 0, "{s}");
    assert_eq!(s["diverged"], false, "{s}");
    let svg = std::fs::read_to_string(dir.join("o/fig3_wheels_motion.svg")).unwrap();
    assert!(svg.contains("rotation from inertial (deg)"));
    // `integrator.state_maps = false` integrates the raw coordinates: nothing is mapped.
    std::fs::write(
        dir.join("raw.toml"),
        "model = \"wheels\"\nduration = 12.0\n[integrator]\nstate_maps = false\n\
         [wheels]\nattitude = \"mrp\"\n",
    )
    .unwrap();
    let out = cayley(&["simulate", "raw.toml", "--out", "raw"], &dir);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary_of(&dir.join("raw"))["state_maps"], 0);
}

#[test]
fn the_attitude_keys_must_match_the_chosen_parameters() {
    expect_input_error(
        "crp-key-mrp-model",
        "model = \"wheels\"\n[wheels]\nattitude = \"mrp\"\nattitude_crp = [0.1, 0.0, 0.0]\n",
        &[],
        "wheels.attitude_crp: given for the MRP model (attitude = \"mrp\")",
    );
    expect_input_error(
        "mrp-key-crp-model",
        "model = \"wheels\"\n[wheels]\nattitude_mrp = [0.1, 0.0, 0.0]\n",
        &[],
        "wheels.attitude_mrp: given for the CRP model",
    );
    expect_input_error(
        "mrp-too-large",
        "model = \"wheels\"\n[wheels]\nattitude = \"mrp\"\nattitude_mrp = [2.0, 0.0, 0.0]\n",
        &[],
        "wheels.attitude_mrp: |σ| = 2.0 is more than 1",
    );
    expect_input_error(
        "attitude-name",
        "model = \"wheels\"\n[wheels]\nattitude = \"euler\"\n",
        &[],
        "s.toml:3:12: wheels.attitude: unknown variant `euler`",
    );
}

/// A short dispersed spacecraft campaign (600 s, 11 output times, 6 samples).
const CAMPAIGN: &str = "model = \"spacecraft\"\nduration = 600.0\n\
    [campaign]\nsamples = 6\nseed = 7\noutput_points = 11\n\
    [dispersions]\nattitude_mrp = { rotation_sigma = 2.0 }\nrate_lvlh = { sigma = 1e-4 }\n\
    inertia = { sigma = 0.02, relative = true }\n";

fn campaign_ok(dir: &Path, args: &[&str]) -> Output {
    let mut all = vec!["campaign", "c.toml"];
    all.extend_from_slice(args);
    let out = cayley(&all, dir);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The files whose bytes must not depend on how the campaign was computed.
fn campaign_files(dir: &Path) -> Vec<String> {
    ["samples.csv", "series.csv", "envelope.csv"]
        .iter()
        .map(|f| std::fs::read_to_string(dir.join(f)).unwrap())
        .collect()
}

/// Tumbling spacecraft without the MRPs' shadow switch and with a step limit: samples fail,
/// some of them with the MRPs past 10 (a rotation near 360°), which the scalar driver reports
/// as the singularity rather than as the failure. On lanes the same samples get the same
/// reasons: the lane integrators report the stepper's state at a failure
/// (`EachSink::failed`) and the campaign applies the same rule. (Before, the lanes reported
/// the step limit for those samples.)
#[test]
fn failing_samples_get_the_same_reason_on_lanes() {
    let dir = temp_dir("campaign_near_chart");
    let text = "model = \"spacecraft\"\nduration = 3000.0\n\
        [integrator]\nstate_maps = false\nmax_steps = 200\n\
        [campaign]\nsamples = 100\nseed = 3\noutput_points = 5\n\
        [dispersions]\nrate_lvlh = { sigma = 0.01 }\n";
    std::fs::write(dir.join("c.toml"), text).unwrap();
    let run = |lanes: &str| {
        let d = format!("lanes{lanes}");
        campaign_ok(&dir, &["--lanes", lanes, "--out", &d]);
        std::fs::read_to_string(dir.join(&d).join("samples.csv")).unwrap()
    };
    let one = run("1");
    let singular = one.matches("reached |s| = ").count();
    let step_limit = one.matches("maximum number of steps").count();
    assert!(
        singular >= 2 && step_limit >= 10,
        "{singular} singular, {step_limit} step limits"
    );
    for lanes in ["4", "8"] {
        assert_eq!(run(lanes), one, "{lanes} lanes");
    }
}

#[test]
fn campaigns_are_identical_at_any_threads_shards_lanes_and_interruptions() {
    let dir = temp_dir("campaign");
    std::fs::write(dir.join("c.toml"), CAMPAIGN).unwrap();
    campaign_ok(&dir, &["--threads", "1", "--out", "one"]);
    let reference = campaign_files(&dir.join("one"));
    assert_eq!(reference[0].lines().count(), 7, "{}", reference[0]);
    campaign_ok(&dir, &["--threads", "2", "--out", "two"]);
    assert_eq!(campaign_files(&dir.join("two")), reference, "2 threads");
    // On lanes (default 4) or one sample at a time: each lane runs its sample's own steps, so
    // the bytes are the same.
    for lanes in ["1", "8"] {
        let d = format!("lanes{lanes}");
        campaign_ok(&dir, &["--lanes", lanes, "--out", &d]);
        assert_eq!(campaign_files(&dir.join(&d)), reference, "{lanes} lanes");
        assert_eq!(
            summary_of(&dir.join(&d))["lanes"].as_u64(),
            lanes.parse().ok()
        );
    }
    // RK4 on lanes (the lockstep ensemble::rk4) is the one-at-a-time RK4 campaign too.
    let rk4 = format!("{CAMPAIGN}[integrator]\nmethod = \"rk4\"\nstep = 5.0\n");
    std::fs::write(dir.join("r.toml"), rk4).unwrap();
    let method_run = |file: &str, lanes: &str| {
        let d = format!("{file}_{lanes}");
        let out = cayley(&["campaign", file, "--lanes", lanes, "--out", &d], &dir);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        campaign_files(&dir.join(&d))
    };
    let rk4_one = method_run("r.toml", "1");
    assert_ne!(rk4_one, reference);
    assert_eq!(method_run("r.toml", "4"), rk4_one, "rk4 on 4 lanes");
    // DOP853 on lanes (ensemble::dop853_each, each lane Hairer's own steps) is the
    // one-at-a-time DOP853 campaign (the scalar Dop853 through the driver).
    let dop = format!("{CAMPAIGN}[integrator]\nmethod = \"dop853\"\n");
    std::fs::write(dir.join("d.toml"), dop).unwrap();
    let dop_one = method_run("d.toml", "1");
    assert_ne!(dop_one, reference);
    assert_ne!(dop_one, rk4_one);
    for lanes in ["4", "8"] {
        assert_eq!(
            method_run("d.toml", lanes),
            dop_one,
            "dop853 on {lanes} lanes"
        );
    }
    let out = cayley(
        &["campaign", "c.toml", "--lanes", "3", "--out", "bad"],
        &dir,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lanes: 3 is not 1, 4 or 8"));
    // Three shards, merged.
    for k in 0..3 {
        let shard = format!("{k}/3");
        campaign_ok(&dir, &["--shard", &shard, "--out", &format!("s{k}")]);
    }
    let lines = std::fs::read_to_string(dir.join("s1/samples.csv")).unwrap();
    let idx: Vec<&str> = lines.lines().skip(1).map(|l| &l[..1]).collect();
    assert_eq!(idx, ["1", "4"]);
    let out = cayley(&["merge", "s0", "s1", "s2", "--out", "merged"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        campaign_files(&dir.join("merged")),
        reference,
        "merged shards"
    );
    // A missing shard is an error, not a smaller campaign.
    let out = cayley(&["merge", "s0", "s2", "--out", "partial"], &dir);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 of 6 samples are missing"));
    // Interrupted after 2 samples (streamed: 2 lines on disk), a line cut short by a kill
    // appended, then resumed: only the 4 others are computed.
    let out = cayley(
        &[
            "campaign",
            "c.toml",
            "--threads",
            "1",
            "--stop-after",
            "2",
            "--out",
            "cut",
        ],
        &dir,
    );
    assert_eq!(out.status.code(), Some(1));
    let partial = std::fs::read_to_string(dir.join("cut/samples.csv")).unwrap();
    assert_eq!(partial.lines().count(), 3, "{partial}");
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(dir.join("cut/samples.csv"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"5,ok,1,0.01").unwrap();
    campaign_ok(&dir, &["--resume", "--out", "cut"]);
    assert_eq!(campaign_files(&dir.join("cut")), reference, "resumed");
    let s = summary_of(&dir.join("cut"));
    assert_eq!(
        (
            s["computed_this_run"].as_u64(),
            s["resumed_samples"].as_u64()
        ),
        (Some(4), Some(2))
    );
    assert_eq!((s["ok"].as_u64(), s["lanes"].as_u64()), (Some(6), Some(4)));
    // Resuming with another campaign is refused.
    let out = cayley(
        &[
            "campaign",
            "c.toml",
            "--samples",
            "7",
            "--resume",
            "--out",
            "cut",
        ],
        &dir,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("another campaign (its samples differ)"));
    for f in ["angle_envelope.svg", "max_angle_histogram.svg"] {
        let svg = std::fs::read_to_string(dir.join("one").join(f)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<polygon") | svg.contains("<rect"),
            "{f}"
        );
    }
}

#[test]
fn a_campaign_sample_is_the_run_of_its_recorded_inputs() {
    // Sample 3's inputs from samples.csv, run by `cayley simulate` from a scenario file at the
    // campaign's output times: the same largest angle and energy change.
    let dir = temp_dir("campaign-sample");
    std::fs::write(dir.join("c.toml"), CAMPAIGN).unwrap();
    campaign_ok(&dir, &["--out", "c"]);
    let csv = std::fs::read_to_string(dir.join("c/samples.csv")).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = csv.lines().nth(4).unwrap().split(',').collect();
    assert_eq!(row[0], "3");
    let v = |name: &str| row[head.iter().position(|h| *h == name).unwrap()];
    let i = |a: usize, b: usize| v(&format!("spacecraft.inertia[{}][{}]", a.min(b), a.max(b)));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("c/campaign.json")).unwrap())
            .unwrap();
    let times: Vec<String> = meta["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| format!("{:?}", t.as_f64().unwrap()))
        .collect();
    let toml = format!(
        "model = \"spacecraft\"\nduration = 600.0\n[output]\ntimes = [{}]\n[spacecraft]\n\
         attitude_mrp = [{}, {}, {}]\nrate_lvlh = [{}, {}, {}]\n\
         inertia = [[{}, {}, {}], [{}, {}, {}], [{}, {}, {}]]\n",
        times.join(", "),
        v("spacecraft.attitude_mrp[0]"),
        v("spacecraft.attitude_mrp[1]"),
        v("spacecraft.attitude_mrp[2]"),
        v("spacecraft.rate_lvlh[0]"),
        v("spacecraft.rate_lvlh[1]"),
        v("spacecraft.rate_lvlh[2]"),
        i(0, 0),
        i(0, 1),
        i(0, 2),
        i(1, 0),
        i(1, 1),
        i(1, 2),
        i(2, 0),
        i(2, 1),
        i(2, 2),
    );
    std::fs::write(dir.join("s.toml"), toml).unwrap();
    let out = cayley(&["simulate", "s.toml", "--out", "s"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary_of(&dir.join("s"));
    let f = |x: &str| x.parse::<f64>().unwrap();
    assert_eq!(
        s["max_angle_from_lvlh_deg"].as_f64(),
        Some(f(v("max_angle_deg")))
    );
    assert_eq!(
        s["max_angle_time_s"].as_f64(),
        Some(f(v("max_angle_time_s")))
    );
    let de = s["energy_end"].as_f64().unwrap() - s["energy_start"].as_f64().unwrap();
    assert_eq!(de, f(v("energy_change_J")));
    assert_eq!(s["accepted_steps"].as_f64(), Some(f(v("accepted_steps"))));
    // The attitude was dispersed: not the nominal one.
    assert_ne!(v("spacecraft.attitude_mrp[2]"), "-0.04366094290851206");
}

#[test]
fn failing_campaign_samples_are_recorded_and_bad_campaigns_refused() {
    // The CRP wheel satellite spun up past 180° in 10 s by some of the dispersed rates.
    let dir = temp_dir("campaign-fail");
    std::fs::write(
        dir.join("c.toml"),
        "model = \"wheels\"\nduration = 10.0\n[campaign]\nsamples = 8\noutput_points = 5\n\
         [dispersions]\nbody_rate = { sigma = 0.3 }\n",
    )
    .unwrap();
    campaign_ok(&dir, &["--out", "o"]);
    let s = summary_of(&dir.join("o"));
    let (ok, failed) = (s["ok"].as_u64().unwrap(), s["failed"].as_u64().unwrap());
    assert!(ok > 0 && failed > 0 && ok + failed == 8, "{s}");
    let reason = s["failures"][0]["reason"].as_str().unwrap();
    assert!(
        reason.contains("CRPs are infinite at a 180° rotation"),
        "{reason}"
    );
    let csv = std::fs::read_to_string(dir.join("o/samples.csv")).unwrap();
    assert_eq!(
        csv.lines().filter(|l| l.contains(",failed,")).count() as u64,
        failed
    );
    // Bad input: one line naming the key or option, exit 2.
    let bad = |name: &str, toml: &str, extra: &[&str], needle: &str| {
        std::fs::write(dir.join(format!("{name}.toml")), toml).unwrap();
        let file = format!("{name}.toml");
        let mut args = vec!["campaign", file.as_str(), "--out", "bad"];
        args.extend_from_slice(extra);
        let out = cayley(&args, &dir);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: `{needle}` not in {err}");
    };
    let sc = "model = \"spacecraft\"\n[dispersions]\n";
    bad(
        "key",
        &format!("{sc}mas = {{ sigma = 1.0 }}\n"),
        &[],
        "key.toml:3:7: dispersions.mas: unknown key",
    );
    bad(
        "spec",
        &format!("{sc}mass = {{ sigma = 1.0, half_width = 1.0 }}\n"),
        &[],
        "dispersions.mass: give exactly one",
    );
    bad("shard", sc, &["--shard", "3/3"], "--shard: 3/3");
    bad(
        "samples",
        sc,
        &["--samples", "0"],
        "--samples: must be between 1",
    );
    bad(
        "metric",
        "model = \"spacecraft\"\n[campaign]\nmetrics = [\"angel\"]\n",
        &[],
        "campaign.metrics: unknown quantity `angel`",
    );
    bad(
        "model",
        "model = \"translation\"\n",
        &[],
        "campaigns run the spacecraft and wheels",
    );
}

// ---- issue 12: --stm, [covariance], linearize ----

/// The header and the rows of a CSV file.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn stm_csv_starts_with_the_identity_at_the_trajectory_times() {
    // ode45 with Refine output: the STM run controls the error of the state alone, so it takes
    // the steps of the trajectory's run and its rows are at the same times.
    let (dir, out) = run_file(
        "stm",
        "model = \"wheels\"\nduration = 2.0\n",
        &["--stm", "--out", "o"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = read_csv(&dir.join("o/stm.csv"));
    assert_eq!(header.len(), 1 + 144);
    assert_eq!((header[0].as_str(), header[1].as_str()), ("t", "phi_1_1"));
    assert_eq!(
        (header[2].as_str(), header[13].as_str()),
        ("phi_1_2", "phi_2_1")
    );
    assert_eq!(header[144], "phi_12_12");
    assert_eq!(rows[0][0], 0.0);
    for i in 0..12 {
        for j in 0..12 {
            assert_eq!(
                rows[0][1 + 12 * i + j],
                if i == j { 1.0 } else { 0.0 },
                "Φ(0)[{i}][{j}]"
            );
        }
    }
    let (_, traj) = read_csv(&dir.join("o/trajectory.csv"));
    assert!(traj.len() > 10);
    let t_stm: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let t_traj: Vec<f64> = traj.iter().map(|r| r[0]).collect();
    assert_eq!(t_stm, t_traj);
    // Φ was propagated: the wheel angles move with the wheel rates, ∂θ1(2 s)/∂θ̇… ≠ 0.
    let last = rows.last().unwrap();
    assert!(
        (1..=144).any(|k| (last[k] - rows[0][k]).abs() > 0.1),
        "Φ(2 s) = I"
    );
    let manifest = std::fs::read_to_string(dir.join("o/manifest.json")).unwrap();
    assert!(manifest.contains("stm.csv"), "{manifest}");
}

const SPACECRAFT_600: &str =
    "model = \"spacecraft\"\nduration = 600.0\n[output]\ntimes = [0.0, 300.0, 600.0]\n";

#[test]
fn bad_covariance_input_names_its_key() {
    let twelve = |v: &str| format!("[{}]", [v; 12].join(", "));
    let sigma = |s: &str| format!("{SPACECRAFT_600}[covariance]\nsigma = {s}\n");
    let matrix = |edit: &dyn Fn(&mut Vec<Vec<String>>)| {
        let mut m: Vec<Vec<String>> = (0..12)
            .map(|i| {
                (0..12)
                    .map(|j| if i == j { "1.0" } else { "0.0" }.to_string())
                    .collect()
            })
            .collect();
        edit(&mut m);
        let rows: Vec<String> = m.iter().map(|r| format!("[{}]", r.join(", "))).collect();
        format!(
            "{SPACECRAFT_600}[covariance]\nmatrix = [{}]\n",
            rows.join(", ")
        )
    };
    let mut neg: Vec<&str> = vec!["1e-3"; 12];
    neg[3] = "-1e-3";
    let mut nan: Vec<&str> = vec!["1e-3"; 12];
    nan[7] = "nan";
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "cov-size",
            sigma("[1e-3, 1e-3]"),
            "covariance.sigma: has 2 entries, need 12",
        ),
        (
            "cov-neg",
            sigma(&format!("[{}]", neg.join(", "))),
            "covariance.sigma: entry 3 must be finite and non-negative, got -0.001",
        ),
        (
            "cov-nan",
            sigma(&format!("[{}]", nan.join(", "))),
            "covariance.sigma: entry 7 must be finite",
        ),
        (
            "cov-rows",
            matrix(&|m| {
                m.pop();
            }),
            "covariance.matrix: has 11 rows, need 12",
        ),
        (
            "cov-row",
            matrix(&|m| {
                m[4].pop();
            }),
            "covariance.matrix: row 4 has 11 entries",
        ),
        (
            "cov-sym",
            matrix(&|m| {
                m[0][1] = "0.1".into();
                m[1][0] = "0.1000001".into();
            }),
            "covariance.matrix: is not symmetric: [0][1] = 0.1 but [1][0] = 0.1000001",
        ),
        (
            "cov-psd",
            matrix(&|m| {
                m[0][1] = "2.0".into();
                m[1][0] = "2.0".into();
            }),
            "covariance.matrix: is not positive semi-definite",
        ),
        (
            "cov-diag",
            matrix(&|m| {
                m[5][5] = "-1.0".into();
            }),
            "covariance.matrix: is not positive semi-definite: diagonal entry [5][5]",
        ),
        (
            "cov-zero",
            matrix(&|m| {
                m[2][2] = "0.0".into();
                m[2][3] = "0.5".into();
                m[3][2] = "0.5".into();
            }),
            "covariance.matrix: is not positive semi-definite: [2][2] = 0",
        ),
        (
            "cov-inf",
            matrix(&|m| {
                m[9][9] = "inf".into();
            }),
            "covariance.matrix: entry [9][9] must be finite",
        ),
        (
            "cov-both",
            format!(
                "{SPACECRAFT_600}[covariance]\nsigma = {}\nmatrix = [[1.0]]\n",
                twelve("1.0")
            ),
            "covariance: give either `sigma` or `matrix`",
        ),
        (
            "cov-none",
            format!("{SPACECRAFT_600}[covariance]\n"),
            "covariance: needs `sigma`",
        ),
        (
            "cov-key",
            format!("{SPACECRAFT_600}[covariance]\nsigmas = [1.0]\n"),
            "s.toml:6:1: covariance.sigmas: unknown field `sigmas`",
        ),
        (
            "cov-model",
            "model = \"translation\"\n[covariance]\nsigma = [1.0, 1.0]\n".to_string(),
            "covariance: only the spacecraft and wheels models",
        ),
    ];
    for (name, toml, needle) in &cases {
        expect_input_error(name, toml, &[], needle);
    }
}

#[test]
fn the_stm_needs_the_generated_cayley_form() {
    // The STM needs the generated Cayley form.
    let ok = format!(
        "{SPACECRAFT_600}[covariance]\nsigma = [{}]\n",
        ["1e-3"; 12].join(", ")
    );
    expect_input_error(
        "cov-trad",
        &ok,
        &["--formulation", "traditional", "--out", "o"],
        "covariance: the state transition matrix is propagated in the Cayley form",
    );
    expect_input_error(
        "stm-generic",
        SPACECRAFT_600,
        &["--stm", "--cayley-impl", "generic"],
        "--stm: the state transition matrix",
    );
}

#[test]
fn covariance_csv_starts_at_p0_and_reports_one_sigma() {
    // A full, correlated P0 = D L Lᵀ D over blocks of very different sizes.
    let d = [
        1e-3, 2e-3, 5e-4, 1e-5, 2e-5, 1e-5, 1e-4, 3e-4, 2e-4, 1e-7, 2e-7, 5e-8,
    ];
    let l = |i: usize, j: usize| match i.cmp(&j) {
        std::cmp::Ordering::Equal => 1.0,
        std::cmp::Ordering::Greater => 0.3 * ((7 * i + 3 * j) as f64).sin(),
        std::cmp::Ordering::Less => 0.0,
    };
    let g = |i: usize, j: usize| (0..12).map(|k| l(i, k) * l(j, k)).sum::<f64>();
    let p0: Vec<Vec<f64>> = (0..12)
        .map(|i| (0..12).map(|j| d[i] * g(i, j) * d[j]).collect())
        .collect();
    let rows: Vec<String> = p0
        .iter()
        .map(|r| {
            format!(
                "[{}]",
                r.iter()
                    .map(|v| format!("{v:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    let toml = format!(
        "{SPACECRAFT_600}[covariance]\nmatrix = [{}]\n",
        rows.join(",\n  ")
    );
    let (dir, out) = run_file("cov", &toml, &["--out", "o"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, csv) = read_csv(&dir.join("o/covariance.csv"));
    assert_eq!(header.len(), 1 + 78 + 2);
    assert_eq!(
        (header[1].as_str(), header[2].as_str(), header[13].as_str()),
        ("p_1_1", "p_1_2", "p_2_2")
    );
    assert_eq!(&header[79..], ["sigma_position_km", "sigma_attitude_deg"]);
    assert_eq!(
        csv.iter().map(|r| r[0]).collect::<Vec<_>>(),
        [0.0, 300.0, 600.0]
    );
    // At t0, M0 Φ(0) N0 = M0 M0⁻¹ = I: P(0) = P0 to round-off.
    let mut k = 1;
    for i in 0..12 {
        for j in i..12 {
            let e = (csv[0][k] - p0[i][j]).abs() / (p0[i][i] * p0[j][j]).sqrt();
            assert!(e < 1e-12, "P(0)[{i}][{j}] = {} vs {}", csv[0][k], p0[i][j]);
            k += 1;
        }
    }
    // 1σ position: RSS of x1..x3 in km (ER = 6378 km); attitude: the MRP rotation
    // δθ = B'δs with B' = 4/(1 + |s|²)·(a rotation), s'(0) = [0, 0, tan(−10°/4)].
    let pos = (p0[6][6] + p0[7][7] + p0[8][8]).sqrt() * 6378.0;
    let s3 = (-10f64.to_radians() / 4.0).tan();
    let att = (4.0 / (1.0 + s3 * s3) * (p0[0][0] + p0[1][1] + p0[2][2]).sqrt()).to_degrees();
    assert!(
        (csv[0][79] - pos).abs() < 1e-12 * pos,
        "{} vs {pos}",
        csv[0][79]
    );
    assert!(
        (csv[0][80] - att).abs() < 1e-12 * att,
        "{} vs {att}",
        csv[0][80]
    );
    // P is propagated: the position uncertainty changes along the orbit (through the velocity's).
    assert!(
        (csv[2][79] - pos).abs() > 0.05 * pos,
        "{} vs {pos}",
        csv[2][79]
    );
    let svg = std::fs::read_to_string(dir.join("o/covariance.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("position uncertainty (km)") && svg.contains("3σ")
    );
    assert!(!dir.join("o/stm.csv").exists());
}

#[test]
fn the_shipped_covariance_scenario_runs() {
    let dir = temp_dir("cov-shipped");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/spacecraft_covariance.toml");
    let out = cayley(&["simulate", file.to_str().unwrap(), "--out", "o"], &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, csv) = read_csv(&dir.join("o/covariance.csv"));
    assert_eq!(csv.len(), 13);
    // sigma = 1e-4 ER on each axis: √3 · 1e-4 · 6378 km at t0.
    let pos = 3f64.sqrt() * 1e-4 * 6378.0;
    assert!((csv[0][79] - pos).abs() < 1e-12 * pos);
}

/// ∂f/∂y of a traditional model by Richardson-extrapolated central differences (error
/// O(h⁴) + O(ε/h)), with steps `1e-3 · scale_j`.
fn traditional_differences(
    f: &dyn Fn(&[f64; 12]) -> [f64; 12],
    y: &[f64; 12],
    scale: &[f64; 12],
) -> [[f64; 12]; 12] {
    let mut jac = [[0.0; 12]; 12];
    for j in 0..12 {
        let central = |h: f64| -> [f64; 12] {
            let (mut p, mut m) = (*y, *y);
            p[j] += h;
            m[j] -= h;
            let (fp, fm) = (f(&p), f(&m));
            std::array::from_fn(|i| (fp[i] - fm[i]) / (2.0 * h))
        };
        let h = 1e-3 * scale[j];
        let (d1, d2) = (central(h), central(h / 2.0));
        for i in 0..12 {
            jac[i][j] = (4.0 * d2[i] - d1[i]) / 3.0;
        }
    }
    jac
}

#[test]
fn linearize_in_traditional_coordinates_is_the_traditional_models_jacobian() {
    use cayley_models::linearize::{linearize, Coords};
    use cayley_models::scenario::{ModelKind, Scenario};
    use cayley_models::spacecraft::Spacecraft;
    use cayley_models::wheels::{Attitude, Wheels};
    use cayley_models::wheels_mrp::WheelsMrp;
    use cayley_runtime::OdeSystem;

    // The spacecraft (with its damper) at t0 and after 600 s, the wheel satellite with CRPs and
    // with MRPs after 5 s: ẏ and ∂ẏ/∂y through the generated Cayley-form Jacobian and the map
    // Jacobians against the hand-written traditional right-hand side, and its differences.
    let spacecraft = Scenario::builtin(ModelKind::Spacecraft);
    let mut wheels_mrp = Scenario::builtin(ModelKind::Wheels);
    wheels_mrp.wheels.attitude = Attitude::Mrp;
    let wheels_crp = Scenario::builtin(ModelKind::Wheels);
    type Rhs = Box<dyn Fn(f64, &[f64; 12]) -> [f64; 12]>;
    let rhs_of = |sc: &Scenario| -> Rhs {
        fn boxed<M: OdeSystem<12> + 'static>(m: M) -> Rhs {
            Box::new(move |t, y| {
                let mut dy = [0.0; 12];
                m.rhs(t, y, &mut dy).unwrap();
                dy
            })
        }
        match (sc.model, sc.wheels.attitude) {
            (ModelKind::Spacecraft, _) => boxed(Spacecraft::new(&sc.spacecraft).unwrap()),
            (_, Attitude::Crp) => boxed(Wheels::new(&sc.wheels).unwrap()),
            (_, Attitude::Mrp) => boxed(WheelsMrp::new(&sc.wheels).unwrap()),
        }
    };
    // Typical sizes of the components (attitude parameters, rates, positions or angles, rates).
    let spacecraft_scale = [
        0.1, 0.1, 0.1, 1e-3, 1e-3, 1e-3, 1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3,
    ];
    let wheels_scale = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
    for (sc, at, scale) in [
        (&spacecraft, 0.0, spacecraft_scale),
        (&spacecraft, 600.0, spacecraft_scale),
        (&wheels_crp, 5.0, wheels_scale),
        (&wheels_mrp, 5.0, wheels_scale),
    ] {
        let what = format!("{} at {at} s", sc.model.name());
        let lin = linearize(sc, Some(at), Coords::Traditional).unwrap();
        let cayley = linearize(sc, Some(at), Coords::Cayley).unwrap();
        assert_eq!(lin.coords, Coords::Traditional);
        assert_ne!(lin.names, cayley.names, "{what}: traditional names");
        let y: [f64; 12] = lin.y[..].try_into().unwrap();
        let rhs = rhs_of(sc);
        let ydot = rhs(at, &y);
        let scale_ydot = ydot.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (i, (got, want)) in lin.ydot.iter().zip(&ydot).enumerate() {
            assert!(
                (got - want).abs() <= 1e-12 * scale_ydot,
                "{what}: ydot[{i}] {got} vs traditional {want}"
            );
        }
        let fd = traditional_differences(&|y| rhs(at, y), &y, &scale);
        // Column j scaled by the size of y_j, so that every entry counts as a change of ẏ_i.
        let scaled = |m: &[[f64; 12]; 12]| -> [[f64; 12]; 12] {
            std::array::from_fn(|i| std::array::from_fn(|j| m[i][j] * scale[j]))
        };
        let jac: [[f64; 12]; 12] = std::array::from_fn(|i| lin.jacobian[i][..].try_into().unwrap());
        let err = row_relative(&scaled(&jac), &scaled(&fd));
        assert!(
            err < 1e-9,
            "{what}: traditional Jacobian vs differences: {err:e}"
        );
    }
    // Through the CLI: the JSON names its coordinates; the translation model has none.
    let js = linearize_json(&["--coords", "traditional", "--at", "600"]);
    assert_eq!(js["state"], "traditional");
    assert_eq!(js["ydot"].as_array().unwrap().len(), 12);
    let dir = temp_dir("lin-translation");
    let out = cayley(
        &["linearize", "translation", "--coords", "traditional"],
        &dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--coords"), "{err}");
}

fn linearize_json(args: &[&str]) -> serde_json::Value {
    let dir = temp_dir("lin");
    let mut all = vec!["linearize", "spacecraft", "--json"];
    all.extend_from_slice(args);
    let out = cayley(&all, &dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn matrix_of(v: &serde_json::Value) -> [[f64; 12]; 12] {
    let mut m = [[0.0; 12]; 12];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = v[i][j].as_f64().unwrap();
        }
    }
    m
}

/// max |a − b| relative to the largest |b| of each row.
fn row_relative(a: &[[f64; 12]; 12], b: &[[f64; 12]; 12]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(ra, rb)| {
            let s = rb.iter().fold(0.0f64, |x, v| x.max(v.abs()));
            ra.iter()
                .zip(rb)
                .fold(0.0f64, |x, (p, q)| x.max((p - q).abs()))
                / s
        })
        .fold(0.0, f64::max)
}

#[test]
fn linearize_prints_the_generated_jacobian_at_the_state() {
    use cayley_models::spacecraft::{Spacecraft, SpacecraftParams};
    let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
    let g = sc.generated();
    // At t0: the initial Cayley state, and the generated rhs_jacobian there.
    let js = linearize_json(&[]);
    assert_eq!(js["t"], 0.0);
    assert_eq!(js["state_names"][0], "q1");
    assert_eq!(js["state_names"][11], "w6");
    let z0 = sc.to_cayley(&sc.initial);
    // (serde_json's float parser may be off by an ulp.)
    for (i, v) in js["y"].as_array().unwrap().iter().enumerate() {
        let v = v.as_f64().unwrap();
        assert!(
            (v - z0[i]).abs() <= 1e-15 * z0[i].abs(),
            "y{i}: {v} vs {}",
            z0[i]
        );
    }
    let mut expect = [[0.0; 12]; 12];
    g.rhs_jacobian(0.0, &z0, &mut expect).unwrap();
    assert!(row_relative(&matrix_of(&js["jacobian"]), &expect) < 1e-14);
    // At t = 600 s: the state of the run there (against a separate simulate run), and again the
    // generated Jacobian at it.
    let js = linearize_json(&["--at", "600"]);
    let y: [f64; 12] = std::array::from_fn(|i| js["y"][i].as_f64().unwrap());
    let dir = temp_dir("lin-traj");
    let out = cayley(
        &["simulate", "spacecraft", "--times", "0,600", "--out", "o"],
        &dir,
    );
    assert!(out.status.success());
    let (_, traj) = read_csv(&dir.join("o/trajectory.csv"));
    for i in 0..12 {
        let scale = if i < 6 { 1.0 } else { 1e-3 };
        assert!(
            (traj[1][1 + i] - y[i]).abs() < 1e-8 * scale,
            "y{i}: {} vs {}",
            y[i],
            traj[1][1 + i]
        );
    }
    let mut expect = [[0.0; 12]; 12];
    g.rhs_jacobian(600.0, &y, &mut expect).unwrap();
    let jac = matrix_of(&js["jacobian"]);
    assert!(row_relative(&jac, &expect) < 1e-14);
    assert!(
        row_relative(&jac, &{
            let mut j0 = [[0.0; 12]; 12];
            g.rhs_jacobian(0.0, &z0, &mut j0).unwrap();
            j0
        }) > 1e-3,
        "the Jacobian at 600 s is the one at t0"
    );
    // The text table: the same numbers to its 7 digits, under the state names.
    let out = cayley(&["linearize", "spacecraft", "--at", "600"], &dir);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let names: Vec<&str> = text
        .lines()
        .find(|l| l.trim_start().starts_with("q1 ") && l.contains("w6"))
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(names.len(), 12);
    let table: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| l.split_whitespace().count() == 13)
        .map(|l| {
            l.split_whitespace()
                .skip(1)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect();
    assert_eq!(table.len(), 12);
    for i in 0..12 {
        for j in 0..12 {
            assert!(
                (table[i][j] - jac[i][j]).abs() <= 1e-6 * jac[i][j].abs(),
                "[{i}][{j}]"
            );
        }
    }
}

#[test]
fn linearize_refuses_times_outside_the_run() {
    let dir = temp_dir("lin-bad");
    for at in ["nan", "-1", "1e9", "inf"] {
        let out = cayley(&["linearize", "spacecraft", "--at", at], &dir);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{at}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains("--at: must be a time within the run [0, duration = 7121.081580257805] s"),
            "{err}"
        );
    }
}

#[test]
fn the_stm_is_carried_through_a_shadow_switch() {
    // The MRP wheel satellite passes 180° near t = 11.4 s and its MRPs switch to the shadow set:
    // Φ is mapped with the state (Φ ← (∂map/∂z) Φ), so the STM rows stay at the trajectory's
    // times and the attitude's 1σ — a physical small rotation, the same in either chart — has
    // no jump at the switch (a Φ left in the old chart would make one of order 1).
    let sigma = ["1e-3", "1e-3", "1e-3", "1e-4", "1e-4", "1e-4"]
        .repeat(2)
        .join(", ");
    let toml = format!(
        "model = \"wheels\"\nduration = 12.0\n[integrator]\nrefine = 1\n[wheels]\nattitude = \"mrp\"\n\
         [covariance]\nsigma = [{sigma}]\n"
    );
    let (dir, out) = run_file("stm-map", &toml, &["--stm", "--out", "o"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary_of(&dir.join("o"))["state_maps"], 1);
    let (_, traj) = read_csv(&dir.join("o/trajectory.csv"));
    let (_, stm) = read_csv(&dir.join("o/stm.csv"));
    let (_, cov) = read_csv(&dir.join("o/covariance.csv"));
    let times = |rows: &[Vec<f64>]| rows.iter().map(|r| r[0]).collect::<Vec<_>>();
    assert_eq!(times(&stm), times(&traj));
    assert_eq!(times(&cov), times(&traj));
    // At the switch |s| ≈ 1 and s → −s/|s|²: the MRPs reverse.
    let dot = |a: &Vec<f64>, b: &Vec<f64>| a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    let k = (1..traj.len())
        .find(|&k| dot(&traj[k], &traj[k - 1]) < 0.0)
        .expect("a shadow switch");
    let att: Vec<f64> = cov.iter().map(|r| *r.last().unwrap()).collect();
    let step = |i: usize| (att[i] - att[i - 1]).abs();
    let around = (k - 5..k).chain(k + 1..k + 6).map(step).fold(0.0, f64::max);
    assert!(
        step(k) < 2.0 * around,
        "σ_att jumps by {} at the switch, by at most {around} around it",
        step(k)
    );
}
