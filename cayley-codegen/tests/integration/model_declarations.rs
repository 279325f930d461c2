//! The `angles` and `mrp` declarations: parsed by both front ends into the same indices, every
//! malformed declaration reported (same messages from both, exact line:column in files), the
//! generator's periodicity and shadow-set checks rejecting models without the declared symmetry,
//! and the cyclic coordinates detected.

use std::str::FromStr;

use cayley_codegen::compile::generate_model_str;
use cayley_codegen::dynamics::{generate, DynamicsError};
use cayley_codegen::model::{lower_model_str, lower_tokens, LineCol, ModelErrors, SymbolicModel};
use proc_macro2::TokenStream;

/// One model in both syntaxes: coordinates, `angles` (None: no item), `mrp` blocks, `let`s, T, f.
struct Spec<'a> {
    coords: &'a [&'a str],
    angles: Option<&'a [&'a str]>,
    mrp: &'a [&'a [&'a str]],
    lets: &'a [(&'a str, &'a str)],
    energy: &'a str,
    forces: &'a str,
}

fn quoted(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    format!("[{}]", q.join(", "))
}

impl Spec<'_> {
    fn toml(&self) -> String {
        let mut s = format!("name = \"Decl\"\ncoords = {}\n", quoted(self.coords));
        if let Some(a) = self.angles {
            s.push_str(&format!("angles = {}\n", quoted(a)));
        }
        if !self.mrp.is_empty() {
            let blocks: Vec<String> = self.mrp.iter().map(|b| quoted(b)).collect();
            s.push_str(&format!("mrp = [{}]\n", blocks.join(", ")));
        }
        s.push_str("\n[params]\nkp = \"f64\"\n\n[let]\n");
        for (n, e) in self.lets {
            s.push_str(&format!("{n} = \"{e}\"\n"));
        }
        s.push_str(&format!(
            "\n[dynamics]\nkinetic_energy = \"{}\"\nforces = \"{}\"\n",
            self.energy, self.forces
        ));
        s
    }

    fn body(&self) -> String {
        let mut s = format!("pub struct Decl;\ncoords: [{}];\n", self.coords.join(", "));
        if let Some(a) = self.angles {
            s.push_str(&format!("angles: [{}];\n", a.join(", ")));
        }
        for b in self.mrp {
            s.push_str(&format!("mrp: [{}];\n", b.join(", ")));
        }
        s.push_str("params: { kp: f64 }\n");
        for (n, e) in self.lets {
            s.push_str(&format!("let {n} = {e};\n"));
        }
        s.push_str(&format!(
            "kinetic_energy: {};\nforces: {};\n",
            self.energy, self.forces
        ));
        s
    }

    fn lower_both(
        &self,
    ) -> (
        Result<SymbolicModel, ModelErrors>,
        Result<SymbolicModel, ModelErrors>,
    ) {
        let body = TokenStream::from_str(&self.body()).unwrap();
        (
            lower_model_str(&self.toml(), "decl.toml"),
            lower_tokens(body),
        )
    }

    /// Both front ends reject the model with the same messages; the file's errors, in order.
    fn errors(&self) -> ModelErrors {
        let (a, b) = self.lower_both();
        let (a, b) = (
            a.expect_err("file accepted"),
            b.expect_err("macro accepted"),
        );
        let sorted = |e: &ModelErrors| {
            let mut m: Vec<String> = e.errors.iter().map(|e| e.message.clone()).collect();
            m.sort();
            m
        };
        assert_eq!(
            sorted(&a),
            sorted(&b),
            "the same errors from both front ends"
        );
        a
    }
}

/// Line and column of the `nth` occurrence of `needle`.
fn pos(text: &str, needle: &str, nth: usize) -> LineCol {
    let at = text.match_indices(needle).nth(nth).unwrap().0;
    let line = text[..at].matches('\n').count() + 1;
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    LineCol {
        line,
        column: text[start..at].chars().count() + 1,
    }
}

const SIMPLE_T: &str =
    "0.5 * (der(a) * der(a) + der(b) * der(b) + der(c) * der(c) + der(d) * der(d))";

#[test]
fn both_front_ends_resolve_the_declarations_to_the_same_indices() {
    let spec = Spec {
        coords: &["a", "b", "c", "d", "e"],
        angles: Some(&["e", "a"]),
        mrp: &[&["b", "c", "d"]],
        lets: &[],
        energy: "0.5 * (der(a) * der(a) + der(e) * der(e)) + 0.5 * dot(der(vec3(b, c, d)), der(vec3(b, c, d))) * 0.0",
        forces: "vec(-kp * sin(a), 0.0, 0.0, 0.0, cos(e))",
    };
    let (a, b) = spec.lower_both();
    let (a, b) = (
        a.unwrap_or_else(|e| panic!("{e}")),
        b.unwrap_or_else(|e| panic!("{e}")),
    );
    for m in [&a, &b] {
        assert_eq!(m.angles, vec![4, 0]);
        assert_eq!(m.mrp_blocks, vec![[1, 2, 3]]);
    }
}

#[test]
fn malformed_declarations_are_all_reported_at_their_names() {
    let spec = Spec {
        coords: &["a", "b", "c", "d"],
        angles: Some(&["a", "zz", "a"]),
        mrp: &[&["b", "c"], &["a", "c", "d"]],
        lets: &[],
        energy: SIMPLE_T,
        forces: "vec(0.0, 0.0, 0.0, 0.0)",
    };
    let text = spec.toml();
    let e = spec.errors();
    let want: [(&str, &str, usize); 5] = [
        (
            "unknown coordinate `zz` in `angles`; the coordinates are a, b, c, d",
            "zz",
            0,
        ),
        ("duplicate coordinate `a` in `angles`", "\"a\"", 2),
        (
            "an `mrp` block is exactly three coordinates (s1, s2, s3), found 2",
            "[\"b\"",
            0,
        ),
        ("`a` is declared both an angle and an MRP", "\"a\"", 3),
        ("duplicate coordinate `c` in `mrp`", "\"c\"", 2),
    ];
    assert_eq!(e.errors.len(), want.len(), "{e}");
    for (i, (msg, snippet, nth)) in want.iter().enumerate() {
        assert_eq!(e.errors[i].message, *msg, "{e}");
        let mut at = pos(&text, snippet, *nth);
        if snippet.starts_with('"') {
            at.column += 1; // the name, inside its quotes
        }
        assert_eq!(e.line_col(i), Some(at), "error {i}:\n{e}");
    }
}

#[test]
fn the_toml_mrp_key_takes_one_block_or_a_list_of_blocks_not_a_mix() {
    let head = "name = \"M\"\ncoords = [\"a\", \"b\", \"c\", \"d\", \"e\", \"f\"]\n";
    let dynamics =
        "[dynamics]\nkinetic_energy = \"0.5 * der(f) * der(f)\"\nforces = \"zeros(6)\"\n";
    let m = lower_model_str(
        &format!("{head}mrp = [\"a\", \"b\", \"c\"]\n{dynamics}"),
        "m.toml",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.mrp_blocks, vec![[0, 1, 2]]);
    let text = format!("{head}mrp = [[\"a\", \"b\", \"c\"], \"d\"]\n{dynamics}");
    let e = lower_model_str(&text, "m.toml").expect_err("a mixed list");
    assert_eq!(e.errors.len(), 1, "{e}");
    assert!(e.errors[0].message.contains("not both"), "{e}");
    assert_eq!(e.line_col(0), Some(pos(&text, "\"d\"]", 0)));
}

#[test]
fn an_angle_the_kinetic_energy_is_not_periodic_in_is_rejected_at_the_declaration() {
    let spec = Spec {
        coords: &["a", "b"],
        angles: Some(&["b", "a"]),
        mrp: &[],
        lets: &[],
        energy: "0.5 * (1.0 + a * a) * der(a) * der(a) + 0.5 * der(b) * der(b)",
        forces: "vec(-kp * sin(a), -kp * sin(b))",
    };
    let e = spec.errors();
    assert_eq!(e.errors.len(), 1, "{e}");
    let msg = &e.errors[0].message;
    assert!(
        msg.starts_with("`a` is declared an angle but the kinetic energy at a + 2π differs: "),
        "{msg}"
    );
    let text = spec.toml();
    let mut at = pos(&text, "\"a\"]", 0);
    at.column += 1;
    assert_eq!(e.line_col(0), Some(at), "{e}");
}

#[test]
fn an_angle_the_forces_are_not_periodic_in_is_rejected() {
    let spec = Spec {
        coords: &["a", "b"],
        angles: Some(&["a", "b"]),
        mrp: &[],
        lets: &[],
        energy: "0.5 * der(a) * der(a) + 0.5 * der(b) * der(b) + cos(a - b) * der(a) * der(b)",
        // A linear spring on b: not periodic.
        forces: "vec(-kp * sin(a), -kp * b)",
    };
    let e = spec.errors();
    assert_eq!(e.errors.len(), 1, "{e}");
    assert!(
        e.errors[0].message.starts_with(
            "`b` is declared an angle but the generalized force on `b` at b + 2π differs"
        ),
        "{e}"
    );
}

/// ω of a rigid body in Rodrigues-type parameters (s1, s2, s3) and a kinetic energy ½ ωᵀ diag ω.
const LETS_MRP: &[(&str, &str)] = &[
    ("s", "vec3(s1, s2, s3)"),
    ("n", "dot(s, s)"),
    ("k", "4.0 / ((1.0 + n) * (1.0 + n))"),
    (
        "w",
        "k * ((1.0 - n) * der(s) - 2.0 * cross(s, der(s)) + 2.0 * dot(s, der(s)) * s)",
    ),
    ("v", "vec3(1.0, -2.0, 0.5) - kp * w"),
];
const LETS_CRP: &[(&str, &str)] = &[
    ("s", "vec3(s1, s2, s3)"),
    ("n", "dot(s, s)"),
    ("w", "2.0 / (1.0 + n) * (der(s) - cross(s, der(s)))"),
];
const T_BODY: &str = "0.5 * dot(w, diag(1.0, 2.0, 3.5) * w)";

#[test]
fn a_covariant_mrp_model_is_accepted_and_generates_its_maps() {
    let spec = Spec {
        coords: &["s1", "s2", "s3"],
        angles: None,
        mrp: &[&["s1", "s2", "s3"]],
        lets: LETS_MRP,
        energy: T_BODY,
        forces: "k * ((1.0 - n) * v + 2.0 * cross(s, v) + 2.0 * dot(s, v) * s)",
    };
    let g = generate_model_str(&spec.toml(), "m.toml").unwrap_or_else(|e| panic!("{e}"));
    assert!(g
        .code
        .contains("pub const MRP_BLOCKS: [[usize; 3]; 1] = [[0, 1, 2]];"));
    assert!(g
        .code
        .contains("pub fn map_state(&self, _t: f64, y: &mut [f64; 6]) -> bool"));
    assert!(g.code.contains("pub fn lagrange_map_state("));
    assert!(g.code.contains("fn map_state(&self, t: f64, y: &mut [f64; 6]) -> bool {\n        Self::map_state(self, t, y)"));
}

#[test]
fn crp_kinematics_declared_as_mrp_are_rejected() {
    let spec = Spec {
        coords: &["s1", "s2", "s3"],
        angles: None,
        mrp: &[&["s1", "s2", "s3"]],
        lets: LETS_CRP,
        energy: T_BODY,
        forces: "zeros(3)",
    };
    let e = spec.errors();
    assert_eq!(e.errors.len(), 1, "{e}");
    assert!(
        e.errors[0].message.starts_with(
            "`[s1, s2, s3]` is declared an MRP block but the kinetic energy at its shadow set"
        ),
        "{e}"
    );
    let text = spec.toml();
    assert_eq!(e.line_col(0), Some(pos(&text, "[\"s1\"", 1)), "{e}");
}

#[test]
fn mrp_forces_that_are_not_a_covector_are_rejected() {
    // The body torque applied directly to the parameters, not through Bᵀ.
    let spec = Spec {
        coords: &["s1", "s2", "s3"],
        angles: None,
        mrp: &[&["s1", "s2", "s3"]],
        lets: LETS_MRP,
        energy: T_BODY,
        forces: "v",
    };
    let e = spec.errors();
    assert_eq!(e.errors.len(), 1, "{e}");
    assert!(
        e.errors[0]
            .message
            .contains("is declared an MRP block but the generalized force on `s"),
        "{e}"
    );
}

#[test]
fn models_built_on_the_dag_are_checked_by_the_generator_too() {
    let spec = Spec {
        coords: &["a", "b"],
        angles: None,
        mrp: &[],
        lets: &[],
        energy: "0.5 * (1.0 + a * a) * der(a) * der(a) + 0.5 * der(b) * der(b)",
        forces: "vec(0.0, -kp * sin(b))",
    };
    let mut m = lower_model_str(&spec.toml(), "m.toml").unwrap_or_else(|e| panic!("{e}"));
    m.angles = vec![1];
    assert!(generate(&m).is_ok(), "periodic in b");
    m.angles = vec![0];
    match generate(&m) {
        Err(DynamicsError::Declaration { message, .. }) => {
            assert!(message.starts_with("`a` is declared an angle"), "{message}")
        }
        other => panic!("expected a declaration error, got {other:?}"),
    }
    m.angles = vec![2];
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::Declaration { .. })
    ));
    m.angles = vec![1, 1];
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::Declaration { .. })
    ));
}

fn shipped(name: &str) -> SymbolicModel {
    let p = format!(
        "{}/../models/models/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    cayley_codegen::model::lower_model_file(p).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn cyclic_coordinates_are_the_wheel_angles_and_nothing_else() {
    let wheels = shipped("wheels");
    assert_eq!(
        wheels.cyclic(),
        vec![3, 4, 5],
        "th1..th3 cyclic, q1..q3 not"
    );
    let code = generate(&wheels).unwrap().code;
    assert!(code.contains(
        "/// Cyclic coordinates: `th1`, `th2`, `th3` — T and f do not depend on them; they may be \
         re-centred without changing the dynamics."
    ));
    assert!(code.contains("pub const CYCLIC: [usize; 3] = [3, 4, 5];"));
    assert!(code.contains("pub const ANGLES: [usize; 0] = [];"));
    assert!(!code.contains("fn map_state"), "no declarations, no map");
    // The spacecraft's attitude and position both enter T or f.
    assert_eq!(shipped("spacecraft").cyclic(), Vec::<usize>::new());
    // A coordinate that only appears with a zero derivative after simplification is cyclic too;
    // one that enters only f is not.
    let spec = Spec {
        coords: &["a", "b"],
        angles: None,
        mrp: &[],
        lets: &[],
        energy:
            "0.5 * der(a) * der(a) + 0.5 * der(b) * der(b) * (sin(a) * sin(a) + cos(a) * cos(a))",
        forces: "vec(-kp * b, 0.0)",
    };
    let m = lower_model_str(&spec.toml(), "m.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.cyclic(), vec![0]);
}
