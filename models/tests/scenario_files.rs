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
        assert_eq!(file, Scenario::builtin(kind), "{}", kind.name());
    }
}
