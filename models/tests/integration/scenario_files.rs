//! The example scenario files in `models/scenarios/` list every key with its default: each must
//! load and equal the built-in scenario of its model.

use std::path::Path;

use cayley_models::scenario::{ModelKind, Scenario};

#[test]
fn example_files_equal_the_builtin_scenarios() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for kind in [
        ModelKind::Spacecraft,
        ModelKind::Wheels,
        ModelKind::Translation,
    ] {
        let file = Scenario::load(&dir.join(format!("{}.toml", kind.name()))).unwrap();
        let mut builtin = Scenario::builtin(kind);
        // The wheels file shows the (absent by default) CRP key with its default, zero.
        if kind == ModelKind::Wheels {
            builtin.wheels.attitude_crp = Some([0.0; 3]);
        }
        assert_eq!(file, builtin, "{}", kind.name());
    }
}

#[test]
fn the_long_run_scenarios_load_as_described() {
    use cayley_models::wheels::Attitude;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let w = Scenario::load(&dir.join("wheels_long.toml")).unwrap();
    assert_eq!(
        (w.model, w.wheels.attitude),
        (ModelKind::Wheels, Attitude::Mrp)
    );
    assert_eq!(w.duration, 600.0);
    let s = Scenario::load(&dir.join("spacecraft_tumbling.toml")).unwrap();
    let one = Scenario::builtin(ModelKind::Spacecraft).duration;
    assert_eq!(s.model, ModelKind::Spacecraft);
    assert!((s.duration - 10.0 * one).abs() < 1e-9 * one);
    assert_eq!(s.spacecraft.rate_lvlh, [0.0, 0.01, 0.0]);
}

#[test]
fn the_dispersed_spacecraft_is_the_paper_case_with_the_stated_dispersions() {
    use cayley_models::campaign::dispersions::{parse, Chart, Distribution};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/spacecraft-dispersed.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let sc = Scenario::load(&path).unwrap();
    let builtin = Scenario::builtin(ModelKind::Spacecraft);
    assert_eq!(
        (&sc.spacecraft, sc.duration),
        (&builtin.spacecraft, builtin.duration)
    );
    assert_eq!(sc.integrator, builtin.integrator);
    let spec = parse(&text, "f", &sc).unwrap();
    assert_eq!((spec.samples, spec.output_points), (100, Some(361)));
    let by = |k: &str| &spec.dispersions.iter().find(|d| d.key == k).unwrap().dist;
    assert_eq!(
        by("attitude_mrp"),
        &Distribution::Rotation {
            sigma: 2f64.to_radians(),
            chart: Chart::Mrp
        }
    );
    assert_eq!(
        by("rate_lvlh"),
        &Distribution::Normal {
            sigma: vec![1e-4; 3],
            relative: false
        }
    );
    // The inertia: its upper triangle, 2 % of each component.
    assert_eq!(
        by("inertia"),
        &Distribution::Normal {
            sigma: vec![0.02; 6],
            relative: true
        }
    );
}
