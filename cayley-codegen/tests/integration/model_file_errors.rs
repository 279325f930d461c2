//! Bad model files: every mistake is reported with the right line and column (the expected
//! position is found by searching the offending snippet in the file text), all at once.

use cayley_codegen::compile::compile_model_file;
use cayley_codegen::model::{lower_model_str, LineCol, ModelErrors};

const HEAD: &str = r#"name = "Osc"
coords = ["x", "y"]

[params]
k = "f64"
"#;

/// 1-based line and column of the `nth` occurrence of `needle` in `text`.
fn pos(text: &str, needle: &str, nth: usize) -> LineCol {
    let at = text
        .match_indices(needle)
        .nth(nth)
        .unwrap_or_else(|| panic!("`{needle}` not in the text"))
        .0;
    let line = text[..at].matches('\n').count() + 1;
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    LineCol {
        line,
        column: text[start..at].chars().count() + 1,
    }
}

fn errors(text: &str) -> ModelErrors {
    match lower_model_str(text, "model.toml") {
        Ok(_) => panic!("the model should be rejected:\n{text}"),
        Err(e) => e,
    }
}

/// Exactly the given errors: (message fragment, snippet whose first occurrence starts the span,
/// occurrence index).
fn expect(text: &str, want: &[(&str, &str, usize)]) {
    let e = errors(text);
    let rendered = e.to_string();
    assert_eq!(e.errors.len(), want.len(), "number of errors:\n{rendered}");
    for (i, (msg, snippet, nth)) in want.iter().enumerate() {
        assert!(
            e.errors[i].message.contains(msg),
            "error {i}: `{}` lacks `{msg}`",
            e.errors[i].message
        );
        assert_eq!(
            e.line_col(i),
            Some(pos(text, snippet, *nth)),
            "error {i} ({msg}) position:\n{rendered}"
        );
    }
}

fn with_dynamics(extra: &str, mass: &str, forces: &str) -> String {
    format!("{HEAD}{extra}\n[dynamics]\nmass_matrix = {mass}\nforces = {forces}\n")
}

#[test]
fn a_valid_file_is_accepted() {
    let text = with_dynamics("", "'eye(2)'", "'-k * vec(x, y)'");
    lower_model_str(&text, "model.toml").unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn malformed_toml_points_at_the_syntax_error() {
    let text = format!("{HEAD}[dynamics]\nmass_matrix = \"eye(2)\nforces = 'x'\n");
    let e = errors(&text);
    assert_eq!(e.errors.len(), 1);
    assert!(
        e.errors[0].message.starts_with("invalid model file"),
        "{}",
        e.errors[0].message
    );
    assert_eq!(
        e.line_col(0).unwrap().line,
        pos(&text, "mass_matrix", 0).line
    );
}

#[test]
fn unknown_keys_are_rejected_where_they_are() {
    let text = format!("nmae = \"X\"\n{HEAD}");
    expect(&text, &[("unknown field `nmae`", "nmae", 0)]);
    let text = with_dynamics("", "'eye(2)'", "'vec(x, y)'").replace("forces =", "force =");
    expect(&text, &[("unknown field `force`", "force", 0)]);
}

#[test]
fn wrong_toml_types_are_rejected() {
    let text = format!("n = \"4\"\n{HEAD}");
    let e = errors(&text);
    assert_eq!(e.errors.len(), 1);
    assert!(
        e.errors[0].message.contains("invalid type"),
        "{}",
        e.errors[0].message
    );
    assert_eq!(e.line_col(0), Some(pos(&text, "\"4\"", 0)));
}

#[test]
fn missing_items_are_reported() {
    expect(HEAD, &[("missing table `[dynamics]`", "name", 0)]);
    let text = format!("{HEAD}\n[dynamics]\n");
    let e = errors(&text);
    assert_eq!(e.errors.len(), 2, "{e}");
    assert!(e.errors[0].message.contains("missing `mass_matrix"));
    assert!(e.errors[1].message.contains("missing `forces"));
    let at = pos(&text, "[dynamics]", 0);
    assert_eq!((e.line_col(0), e.line_col(1)), (Some(at), Some(at)), "{e}");
    let text = "coords = []\n[dynamics]\nmass_matrix = '1.0'\nforces = '0.0'\n";
    expect(
        text,
        &[
            ("missing key `name`", "coords", 0),
            ("`coords` is empty", "[]", 0),
        ],
    );
}

#[test]
fn expressions_errors_point_inside_the_string() {
    let text = with_dynamics("", "'eye(2) * q'", "'vec(x, y) + vec3(x, y, 1.0)'");
    expect(
        &text,
        &[
            ("unknown name `q`", "q'", 0),
            ("cannot add Vec3 to Vec2", "vec(x, y) +", 0),
        ],
    );
}

#[test]
fn rejected_constructs_never_reach_the_output() {
    for (expr, msg, snippet) in [
        ("vec![x, y]", "macros are not allowed", "vec!"),
        (
            "std::f64::consts::PI * vec(x, y)",
            "paths are not allowed",
            "std::",
        ),
        ("{ vec(x, y) }", "blocks are not allowed", "{ vec"),
        ("vec(|z: f64| z, y)", "closures are not allowed", "|z"),
        ("vec(x, y).iter()", "unsupported method `.iter()`", "iter"),
        ("unsafe { vec(x, y) }", "blocks are not allowed", "unsafe"),
        ("vec(x as f64, y)", "casts", "x as"),
        ("vec(x.powi(2), y ^ 2)", "`^` is not a power", "^"),
        ("vec(x, \"z\")", "found a string literal", "\"z\""),
    ] {
        let text = with_dynamics("", "'eye(2)'", &format!("'{expr}'"));
        expect(&text, &[(msg, snippet, 0)]);
    }
}

#[test]
fn invalid_names_and_shapes() {
    let text = "name = \"Osc\"\ncoords = [\"x\", \"fn\", \"r#y\"]\n[params]\nk = \"Vec0\"\nt = \"f64\"\n[dynamics]\nmass_matrix = 'eye(3)'\nforces = 'zeros(3)'\n";
    expect(
        text,
        &[
            ("invalid coordinate name `fn`", "fn", 0),
            (
                "raw identifiers are not allowed as coordinate names",
                "r#y",
                0,
            ),
            ("unknown shape `Vec0`", "\"Vec0\"", 0),
            ("`t` is reserved", "t =", 0),
        ],
    );
    let text =
        "name = \"struct\"\ncoords = [\"x\"]\n[dynamics]\nmass_matrix = '1.0'\nforces = '0.0'\n";
    expect(text, &[("invalid type name `struct`", "struct", 0)]);
    let text =
        "name = \"f64\"\ncoords = [\"x\"]\n[dynamics]\nmass_matrix = '1.0'\nforces = '0.0'\n";
    expect(text, &[("`f64` is a primitive type", "f64", 0)]);
}

#[test]
fn let_bindings_are_ordered_and_checked() {
    let text = with_dynamics(
        "[let]\nb = \"a * 2.0\"\na = \"vec(x, y)\"\nc = \"eye3() * a\"\nx = \"1.0\"\n",
        "'eye(2)'",
        "'a + c'",
    );
    expect(
        &text,
        &[
            ("unknown name `a`", "a * 2.0", 0),
            ("cannot multiply Mat3 by Vec2", "eye3() * a", 0),
            ("duplicate name `x`", "x = \"1.0\"", 0),
        ],
    );
}

/// A `let` used before its definition: the message names the line and column of the
/// definition; a `let` that uses itself says so. The same through the macro front end (whose
/// positions are those of its token text).
#[test]
fn a_let_used_before_its_definition_names_where_it_is_defined() {
    let text = with_dynamics(
        "[let]\nb = \"a * 2.0\"\na = \"x + 1.0\"\nc = \"c + 1.0\"\n",
        "'eye(2) * b'",
        "'vec(a, c)'",
    );
    let at = pos(&text, "a = \"x", 0);
    expect(
        &text,
        &[
            (
                &format!(
                    "unknown name `a`: it is a `let` defined later, at {}:{}; a `let` can only \
                     use the names defined before it",
                    at.line, at.column
                ),
                "a * 2.0",
                0,
            ),
            (
                "unknown name `c`: it is the `let` being defined; a `let` can only use the names \
                 defined before it",
                "c + 1.0",
                0,
            ),
        ],
    );
    let body = "pub struct S; coords: [x, y];\nlet b = a * 2.0;\n  let a = x + 1.0;\n\
                mass_matrix: eye(2) * b; forces: vec(a, 0.0);";
    let e = match cayley_codegen::model::lower_tokens(body.parse().unwrap()) {
        Ok(_) => panic!("accepted"),
        Err(e) => e,
    };
    let msgs: Vec<&str> = e.errors.iter().map(|e| e.message.as_str()).collect();
    assert_eq!(
        msgs,
        ["unknown name `a`: it is a `let` defined later, at 3:7; a `let` can only use the names \
          defined before it"]
    );
}

#[test]
fn dependencies_of_the_energy_are_checked() {
    let text = format!(
        "{HEAD}[inputs]\nu = \"f64\"\n[let]\nv = \"der(x)\"\n[dynamics]\nmass_matrix = 'eye(2) * (1.0 + v)'\n\
         gyroscopic = 'vec(u, t)'\nt0 = 'der(k)'\nforces = 'vec(u, t)'\n"
    );
    expect(
        &text,
        &[
            ("uses a velocity", "der(x)", 0),
            ("`gyroscopic` uses an input", "u, t)'", 0),
            ("`gyroscopic` uses the time `t`", "t)'", 0),
            ("`k` is a parameter, not a coordinate", "k)'", 0),
        ],
    );
}

#[test]
fn n_too_small_and_other_errors_at_once() {
    let text = format!(
        "n = 2\n{}",
        with_dynamics("", "'eye(3)'", "'vec(x, y) * y'")
    );
    expect(
        &text,
        &[
            ("N = 2 is too small", "2", 0),
            ("`mass_matrix` must be 2×2", "eye(3)", 0),
        ],
    );
}

#[test]
fn multi_line_literal_strings_map_exactly_and_escaped_strings_point_at_the_string() {
    let text = with_dynamics("", "'''\neye(2)\n  * zz\n'''", "\"vec(x, y) \\u002B qq\"");
    expect(
        &text,
        &[
            ("unknown name `zz`", "zz", 0),
            ("unknown name `qq`", "\"vec(x, y) \\u", 0),
        ],
    );
}

#[test]
fn invalid_expression_syntax_is_reported_in_place() {
    let text = with_dynamics("", "'eye(2) +'", "'vec(x, y))'");
    let e = errors(&text);
    assert_eq!(e.errors.len(), 2, "{e}");
    assert!(
        e.errors
            .iter()
            .all(|x| x.message.starts_with("invalid expression")),
        "{e}"
    );
    assert_eq!(e.line_col(0).unwrap().line, pos(&text, "eye(2) +", 0).line);
    assert_eq!(
        e.line_col(1).unwrap().line,
        pos(&text, "vec(x, y))", 0).line
    );
}

#[test]
fn errors_render_with_path_line_column_and_snippet() {
    let text = with_dynamics("", "'eye(2) * q'", "'vec(x, y)'");
    let e = errors(&text);
    let at = pos(&text, "q'", 0);
    let s = e.to_string();
    assert!(
        s.starts_with(&format!(
            "model.toml:{}:{}: error: unknown name `q`",
            at.line, at.column
        )),
        "{s}"
    );
    assert!(s.contains("mass_matrix = 'eye(2) * q'"), "{s}");
    assert!(
        s.lines()
            .last()
            .unwrap()
            .ends_with(&format!("{}^", " ".repeat(at.column - 1))),
        "{s}"
    );
}

#[test]
fn an_unreadable_file_is_an_error_not_a_panic() {
    let e = compile_model_file("/nonexistent/model.toml").unwrap_err();
    assert!(e.to_string().contains("cannot read the model file"), "{e}");
}

#[test]
fn absurdly_nested_expressions_are_rejected_not_a_stack_overflow() {
    let n = 100_000;
    let forces = format!("'vec({}x{}, y)'", "(".repeat(n), ")".repeat(n));
    let text = with_dynamics("", "'eye(2)'", &forces);
    expect(&text, &[("nested more than 64 levels", "'vec(((", 0)]);
}

#[test]
fn visibility_is_checked_and_kept() {
    let text = format!(
        "visibility = \"public\"\n{}",
        with_dynamics("", "'eye(2)'", "'vec(x, y)'")
    );
    expect(&text, &[("unknown visibility `public`", "\"public\"", 0)]);
    let text = format!(
        "visibility = \"pub(crate)\"\n{}",
        with_dynamics("", "'eye(2)'", "'vec(x, y)'")
    );
    let m = lower_model_str(&text, "model.toml").unwrap();
    assert_eq!(m.vis, cayley_codegen::model::Visibility::Crate);
}

#[test]
fn misspelled_names_get_a_suggestion() {
    let text = format!(
        "{HEAD}[let]\nvelocity = 'der(x)'\n[dynamics]\nmass_matrix = 'eye(2)'\nforces = 'vec(velocty, crosss(x, y))'\n"
    );
    expect(
        &text,
        &[
            (
                "unknown name `velocty`; did you mean `velocity`?",
                "velocty",
                0,
            ),
            (
                "unknown function `crosss`; did you mean `cross`?",
                "crosss",
                0,
            ),
        ],
    );
}

/// Without coordinates the sizes are unknown: a non-square J is then not an extra error (nor a
/// panic).
#[test]
fn missing_coordinates_do_not_cascade() {
    let text = "name = \"X\"\n[dynamics]\nmass_matrix = 'block([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])'\nforces = '0.0'\n";
    let e = errors(text);
    assert_eq!(e.errors.len(), 1, "{e}");
    assert!(e.errors[0].message.contains("missing `coords"), "{e}");
}

#[test]
fn kinetic_energy_errors_point_into_the_string() {
    let file =
        |dynamics: &str| format!("{HEAD}\n[dynamics]\n{dynamics}\nforces = '-k * vec(x, y)'\n");
    // A valid T is accepted: ½ (ẋ² + ẏ²).
    let ok = file("kinetic_energy = '0.5 * dot(der(vec(x, y)), der(vec(x, y)))'");
    lower_model_str(&ok, "model.toml").unwrap_or_else(|e| panic!("{e}"));
    // Cubic in the velocities.
    let text = file("kinetic_energy = '0.5 * der(y).powi(2) + der(x).powi(3)'");
    expect(&text, &[("degree at most 2", "0.5 * der(y)", 0)]);
    // The time in T.
    let text = file("kinetic_energy = '0.5 * der(x).powi(2) + t * der(y)'");
    expect(&text, &[("uses the time `t`", "t * der(y)", 0)]);
    // T and J together.
    let text = file("kinetic_energy = '0.5 * der(x).powi(2)'\nmass_matrix = 'eye(2)'");
    expect(
        &text,
        &[("given together with `kinetic_energy`", "eye(2)", 0)],
    );
}
