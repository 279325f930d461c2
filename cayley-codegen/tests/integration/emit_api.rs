//! Emitter behaviour on hand-written programs: exact text of small functions, struct/scalar
//! parameters and returns (compiled with rustc and gcc), typed errors.

use cayley_codegen::emit::rust::{emit_function, format_file, RustOptions};
use cayley_codegen::emit::{c, Access, EmitError, FunctionSpec, OutputBlock, Param, ParamType};
use cayley_codegen::expr::{Graph, Symbol, SymbolKind};
use cayley_codegen::program::Program;
use std::process::Command;

/// y = m·x² / (1 + t), z = sin(x) − m, as a function of a struct `p` (field `m`), an array `x`
/// and a scalar `t`, returning y and writing z through an output parameter.
fn sample() -> (Program, FunctionSpec) {
    let mut g = Graph::new();
    let m = g.sym(SymbolKind::Param, "m", 0);
    let x = g.sym(SymbolKind::Coord, "x", 1);
    let t = g.sym(SymbolKind::Time, "t", 0);
    let x2 = g.powi(x, 2);
    let num = g.mul(m, x2);
    let one = g.one();
    let den = g.add(one, t);
    let y = g.div(num, den);
    let s = g.sin(x);
    let z = g.sub(s, m);
    let p = Program::build(&g, &[y, z]);
    let spec = FunctionSpec {
        name: "sample".into(),
        doc: vec!["A sample.".into()],
        params: vec![
            Param::input("p", ParamType::Struct("Params".into())),
            Param::input("x", ParamType::Array(2)),
            Param::input("t", ParamType::Scalar),
            Param::output("z", ParamType::Scalar),
        ],
        ret: Some(ParamType::Scalar),
        blocks: vec![
            OutputBlock {
                equation: "Eq. (1): y".into(),
                targets: vec![Access::Scalar(FunctionSpec::RETURN.into())],
            },
            OutputBlock {
                equation: "Eq. (2): z".into(),
                targets: vec![Access::Scalar("z".into())],
            },
        ],
        inputs: vec![
            (
                Symbol::new(SymbolKind::Param, "m", 0),
                Access::Field {
                    base: "p".into(),
                    field: "m".into(),
                },
            ),
            (
                Symbol::new(SymbolKind::Coord, "x", 1),
                Access::Index {
                    base: "x".into(),
                    index: 1,
                },
            ),
            (
                Symbol::new(SymbolKind::Time, "t", 0),
                Access::Scalar("t".into()),
            ),
        ],
    };
    (p, spec)
}

#[test]
fn rust_text_of_a_small_function() {
    let (p, spec) = sample();
    let text = format_file(
        "test",
        &[],
        &[emit_function(&p, &spec, &RustOptions::default()).unwrap()],
    );
    let body = text.split_once("pub fn").unwrap().1;
    let expected = r#" sample(p: &Params, x: &[f64; 2], t: f64, z: &mut f64) -> f64 {
    let t0 = x[1] * x[1];
    let t1 = 1.0 + t;
    let t2 = p.m * t0 / t1;
    let t3 = f64::sin(x[1]);
    let t4 = -p.m + t3;
    // Eq. (2): z
    *z = t4;
    // Eq. (1): y
    t2
}
"#;
    assert_eq!(body, expected, "{text}");
}

/// A function of `x: &[f64; 2]` returning a 2 × 2 matrix: entry (r, c) ← `vals[2r + c]` (0
/// for x[0], 1 for x[0]·x[1], 2 for the constant 0).
fn matrix_return(vals: [usize; 4]) -> String {
    let mut g = Graph::new();
    let x0 = g.sym(SymbolKind::Coord, "x", 0);
    let x1 = g.sym(SymbolKind::Coord, "x", 1);
    let prod = g.mul(x0, x1);
    let zero = g.zero();
    let outs: Vec<_> = vals.iter().map(|&v| [x0, prod, zero][v]).collect();
    let p = Program::build(&g, &outs);
    let targets = (0..4)
        .map(|i| Access::Index2 {
            base: FunctionSpec::RETURN.into(),
            row: i / 2,
            col: i % 2,
        })
        .collect();
    let spec = FunctionSpec {
        name: "m".into(),
        doc: vec![],
        params: vec![Param::input("x", ParamType::Array(2))],
        ret: Some(ParamType::Matrix(2, 2)),
        blocks: vec![OutputBlock {
            equation: "Eq. (3): M".into(),
            targets,
        }],
        inputs: (0..2)
            .map(|i| {
                (
                    Symbol::new(SymbolKind::Coord, "x", i),
                    Access::Index {
                        base: "x".into(),
                        index: i as usize,
                    },
                )
            })
            .collect(),
    };
    let text = emit_function(&p, &spec, &RustOptions::default()).unwrap();
    text.split_once("pub fn").unwrap().1.to_string()
}

/// A returned array with an entry no output writes is one array expression at the end (zeroed
/// and stored into, LLVM clears it with a `memset` first); a fully written one keeps its stores.
#[test]
fn a_returned_array_with_zero_entries_is_one_array_expression() {
    let expected = r#" m(x: &[f64; 2]) -> [[f64; 2]; 2] {
    let t0 = x[0] * x[1];
    // Eq. (3): M
    [
        [x[0], 0.0],
        [t0, 0.0],
    ]
}
"#;
    assert_eq!(matrix_return([0, 2, 1, 2]), expected);
    let expected = r#" m(x: &[f64; 2]) -> [[f64; 2]; 2] {
    let mut out = [[0.0; 2]; 2];
    let t0 = x[0] * x[1];
    // Eq. (3): M
    out[0][0] = x[0];
    out[0][1] = t0;
    out[1][0] = t0;
    out[1][1] = x[0];
    out
}
"#;
    assert_eq!(matrix_return([0, 1, 1, 0]), expected);
}

fn rust_driver(opts: &RustOptions) -> String {
    let (p, spec) = sample();
    let f = format_file("test", &[], &[emit_function(&p, &spec, opts).unwrap()]);
    format!(
        "pub struct Params {{ pub m: f64 }}\n{f}\nfn main() {{\n    let mut z = 0.0;\n    let y = sample(&Params {{ m: 1.5 }}, &[9.0, 0.25], 2.0, &mut z);\n    println!(\"{{y:?}} {{z:?}}\");\n}}\n"
    )
}

fn run_rust(src: &str, tag: &str) -> String {
    let dir = std::env::temp_dir().join(format!("cayley-emit-api-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("main.rs"), src).unwrap();
    let out = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()))
        .args(["--edition", "2021", "-o"])
        .arg(dir.join("prog"))
        .arg(dir.join("main.rs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}\n{src}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(dir.join("prog")).output().unwrap();
    std::fs::remove_dir_all(&dir).ok();
    String::from_utf8(run.stdout).unwrap().trim().to_string()
}

fn expected() -> String {
    let (m, x, t) = (1.5f64, 0.25f64, 2.0f64);
    let y = m * (x * x) / (1.0 + t);
    let z = -m + x.sin();
    format!("{y:?} {z:?}")
}

#[test]
fn rust_struct_scalar_params_compile_and_compute() {
    let got = run_rust(&rust_driver(&RustOptions::default()), "unsplit");
    assert_eq!(got, expected());
}

#[test]
fn split_rust_struct_scalar_params_compile_and_compute() {
    let opts = RustOptions {
        max_instrs_per_fn: 2,
        ..RustOptions::default()
    };
    let got = run_rust(&rust_driver(&opts), "split");
    assert_eq!(got, expected());
}

#[test]
fn c_struct_scalar_params_compile_and_compute() {
    let (p, spec) = sample();
    let files = c::emit_files(
        &[(&p, &spec)],
        "sample.h",
        "test",
        &[],
        &c::COptions::default(),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("cayley-emit-api-c-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let header = format!("typedef struct {{ double m; }} Params;\n{}", files.header);
    std::fs::write(dir.join("sample.h"), header).unwrap();
    std::fs::write(dir.join("sample.c"), &files.source).unwrap();
    std::fs::write(
        dir.join("main.c"),
        "#include <stdio.h>\n#include \"sample.h\"\nint main(void) { Params p = {1.5}; double x[2] = {9.0, 0.25}; double z; double y = sample(&p, x, 2.0, &z); printf(\"%.17g %.17g\\n\", y, z); return 0; }\n",
    )
    .unwrap();
    let out = Command::new("gcc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-ffp-contract=off",
            "-o",
        ])
        .arg(dir.join("prog"))
        .arg(dir.join("main.c"))
        .arg(dir.join("sample.c"))
        .arg("-lm")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stderr),
        files.source
    );
    let run = Command::new(dir.join("prog")).output().unwrap();
    let text = String::from_utf8(run.stdout).unwrap();
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    let (m, x, t) = (1.5f64, 0.25f64, 2.0f64);
    assert_eq!(v, vec![m * (x * x) / (1.0 + t), -m + x.sin()]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unbound_symbol_is_a_typed_error() {
    let (p, mut spec) = sample();
    spec.inputs.pop();
    let e = emit_function(&p, &spec, &RustOptions::default()).unwrap_err();
    assert!(matches!(e, EmitError::UnboundSymbol { .. }), "{e}");
    let e = c::emit_files(&[(&p, &spec)], "x.h", "t", &[], &c::COptions::default()).unwrap_err();
    assert!(matches!(e, EmitError::UnboundSymbol { .. }), "{e}");
}

#[test]
fn output_count_mismatch_is_a_typed_error() {
    let (p, mut spec) = sample();
    spec.blocks.pop();
    let e = emit_function(&p, &spec, &RustOptions::default()).unwrap_err();
    assert!(matches!(e, EmitError::OutputCount { .. }), "{e}");
}

#[test]
fn invalid_identifier_is_a_typed_error() {
    let (p, mut spec) = sample();
    spec.name = "not an ident".into();
    let e = emit_function(&p, &spec, &RustOptions::default()).unwrap_err();
    assert!(matches!(e, EmitError::InvalidIdent(_)), "{e}");
}

/// Parameter names of the generated code's own namespace (temporaries, `spill`, `out`) and
/// repeated names are rejected, so no generated local can shadow a parameter.
#[test]
fn reserved_parameter_names_are_a_typed_error() {
    for bad in ["t0", "t17", "spill", "out", "x"] {
        let (p, mut spec) = sample();
        spec.params[2].name = bad.into();
        let e = emit_function(&p, &spec, &RustOptions::default()).unwrap_err();
        assert!(matches!(e, EmitError::ReservedName { .. }), "{bad}: {e}");
        let e =
            c::emit_files(&[(&p, &spec)], "x.h", "t", &[], &c::COptions::default()).unwrap_err();
        assert!(matches!(e, EmitError::ReservedName { .. }), "{bad}: {e}");
    }
}

/// The emitted text lexes as Rust tokens (what the proc-macro hands to the compiler) and parses
/// as items, split or not.
#[test]
fn emitted_text_is_valid_rust_items() {
    let (p, spec) = sample();
    for k in [1, 2, 3, 1500] {
        let opts = RustOptions {
            max_instrs_per_fn: k,
            ..RustOptions::default()
        };
        let text = emit_function(&p, &spec, &opts).unwrap();
        let tokens: proc_macro2::TokenStream = text.parse().unwrap();
        syn::parse2::<syn::File>(tokens).unwrap();
        assert_eq!(text.contains("sample_part0"), k < 1500, "{text}");
    }
}

/// Annotations for a reader: a named view of an array parameter (unread elements `_`, the
/// statements reading the view's names) and a comment above a labelled instruction; the
/// statements are otherwise those of `rust_text_of_a_small_function`. View names that are
/// generated names or parameters are refused.
#[test]
fn views_and_labels_annotate_without_changing_statements() {
    use cayley_codegen::emit::rust::emit_annotated;
    use cayley_codegen::emit::{Annotations, View};
    let (p, spec) = sample();
    let view = |names: [&str; 2]| View {
        param: "x".into(),
        names: names.iter().map(|s| s.to_string()).collect(),
        comment: vec!["x = [x0, x1]".into()],
    };
    let mut labels = vec![None; p.instrs().len()];
    labels[2] = Some("y, before it is returned".to_string());
    let notes = Annotations {
        views: vec![view(["x0", "x1"])],
        labels,
        fused_labels: Vec::new(),
    };
    let text = emit_annotated(&p, None, &spec, &notes, &RustOptions::default()).unwrap();
    let body = text.split_once("pub fn").unwrap().1;
    let expected = r#" sample(p: &Params, x: &[f64; 2], t: f64, z: &mut f64) -> f64 {
    // x = [x0, x1]
    let [_, x1] = *x;
    let t0 = x1 * x1;
    let t1 = 1.0 + t;
    // y, before it is returned
    let t2 = p.m * t0 / t1;
    let t3 = f64::sin(x1);
    let t4 = -p.m + t3;
    // Eq. (2): z
    *z = t4;
    // Eq. (1): y
    t2
}
"#;
    assert_eq!(body, expected, "{text}");
    for bad in [["x0", "t0"], ["x0", "z"], ["x0", "x0"], ["x0", "out"]] {
        let notes = Annotations {
            views: vec![view(bad)],
            ..Annotations::default()
        };
        let e = emit_annotated(&p, None, &spec, &notes, &RustOptions::default()).unwrap_err();
        assert!(matches!(e, EmitError::ReservedName { .. }), "{bad:?}: {e}");
    }
}
