//! The emitted Rust (compiled by rustc) and C (compiled by gcc) compute exactly what the program
//! interpreter computes, for every kinematics function at N = 2..6, unsplit and split into parts;
//! and the C of the programs with fused multiply-adds (`fma()`) what the interpreter computes with
//! one rounding per multiply-add.

use cayley_codegen::emit::rust::{emit_function, format_file, RustOptions};
use cayley_codegen::emit::{c, ParamType};
use cayley_codegen::kinematics::{self, GeneratedFunction, Item};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::process::Command;

fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("cayley-emit-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn len(t: &ParamType) -> usize {
    match t {
        ParamType::Scalar => 1,
        ParamType::Array(n) => *n,
        ParamType::Matrix(r, c) => r * c,
        ParamType::Tensor3(a, b, c) => a * b * c,
        ParamType::Struct(_) => panic!("no struct parameters in kinematics"),
    }
}

fn rust_literal(t: &ParamType, v: &[f64]) -> String {
    let f = |x: f64| format!("{x:?}");
    match t {
        ParamType::Array(_) => format!(
            "[{}]",
            v.iter().map(|&x| f(x)).collect::<Vec<_>>().join(", ")
        ),
        ParamType::Matrix(_, c) => format!(
            "[{}]",
            v.chunks(*c)
                .map(|r| format!(
                    "[{}]",
                    r.iter().map(|&x| f(x)).collect::<Vec<_>>().join(", ")
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        _ => unreachable!(),
    }
}

/// Random inputs for every parameter of `f` (a rotation matrix for `cayley_inverse`).
fn inputs(f: &GeneratedFunction, n: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    f.spec
        .params
        .iter()
        .map(|p| {
            if f.item == Item::CayleyInverse {
                let m = kinematics::dof(n);
                let q: Vec<f64> = (0..m).map(|_| rng.gen_range(-2.0..2.0)).collect();
                let c = cayley_runtime::reference::cayley(&q).unwrap();
                let mut v = Vec::new();
                for i in 0..n {
                    for j in 0..n {
                        v.push(c[(i, j)]);
                    }
                }
                v
            } else {
                (0..len(&p.ty)).map(|_| rng.gen_range(-3.0..3.0)).collect()
            }
        })
        .collect()
}

/// Interprets the program with the given parameter values.
fn interpret(f: &GeneratedFunction, vals: &[Vec<f64>]) -> Vec<f64> {
    f.program.eval(&|s| {
        let pi = f.spec.params.iter().position(|p| p.name == s.name).unwrap();
        vals[pi][s.index as usize]
    })
}

fn parse_numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| c == '[' || c == ']' || c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().unwrap())
        .collect()
}

struct Case {
    f: GeneratedFunction,
    vals: Vec<Vec<f64>>,
    want: Vec<f64>,
}

fn cases() -> Vec<(usize, Vec<Case>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (2..=6)
        .map(|n| {
            let fs = kinematics::functions(n, &Item::ALL).unwrap();
            let cs = fs
                .into_iter()
                .map(|f| {
                    let vals = inputs(&f, n, &mut rng);
                    let want = interpret(&f, &vals);
                    Case { f, vals, want }
                })
                .collect();
            (n, cs)
        })
        .collect()
}

fn compile_and_run_rust(
    dir: &Path,
    opts: &RustOptions,
    all: &[(usize, Vec<Case>)],
) -> Vec<Vec<f64>> {
    let mut main = String::from("#![allow(dead_code)]\n");
    let mut calls = String::new();
    for (n, cs) in all {
        let items: Vec<String> = cs
            .iter()
            .map(|c| emit_function(&c.f.program, &c.f.spec, opts).unwrap())
            .collect();
        let text = format_file("test", &[], &items);
        std::fs::write(dir.join(format!("k{n}.rs")), &text).unwrap();
        main.push_str(&format!("mod k{n} {{ include!(\"k{n}.rs\"); }}\n"));
        for c in cs {
            let args: Vec<String> =
                c.f.spec
                    .params
                    .iter()
                    .zip(&c.vals)
                    .map(|(p, v)| format!("&{}", rust_literal(&p.ty, v)))
                    .collect();
            calls.push_str(&format!(
                "    println!(\"{{:?}}\", k{n}::{}({}));\n",
                c.f.spec.name,
                args.join(", ")
            ));
        }
    }
    main.push_str("fn main() {\n");
    main.push_str(&calls);
    main.push_str("}\n");
    std::fs::write(dir.join("main.rs"), main).unwrap();
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc)
        .args(["--edition", "2021", "-O", "-o"])
        .arg(dir.join("prog"))
        .arg(dir.join("main.rs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rustc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("warning"),
        "generated Rust has warnings:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(dir.join("prog")).output().unwrap();
    assert!(run.status.success());
    String::from_utf8(run.stdout)
        .unwrap()
        .lines()
        .map(parse_numbers)
        .collect()
}

fn check(all: &[(usize, Vec<Case>)], got: &[Vec<f64>], what: &str) {
    let mut i = 0;
    for (n, cs) in all {
        for c in cs {
            assert_eq!(
                got[i], c.want,
                "{what}: N={n} {} differs from the interpreter",
                c.f.spec.name
            );
            i += 1;
        }
    }
    assert_eq!(i, got.len());
}

#[test]
fn rust_equals_interpreter_bit_for_bit() {
    let all = cases();
    let dir = tmpdir("rust");
    let got = compile_and_run_rust(&dir, &RustOptions::default(), &all);
    check(&all, &got, "rust");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn split_rust_equals_interpreter_bit_for_bit() {
    let all = cases();
    let dir = tmpdir("split");
    let opts = RustOptions {
        max_instrs_per_fn: 7,
        ..RustOptions::default()
    };
    let got = compile_and_run_rust(&dir, &opts, &all);
    check(&all, &got, "split rust");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn c_equals_interpreter() {
    c_matches(cases(), "c");
}

/// The same with multiply-adds fused (`fma()` of C99 against the interpreter's one rounding).
#[test]
fn fused_c_equals_fused_interpreter() {
    let all: Vec<(usize, Vec<Case>)> = cases()
        .into_iter()
        .map(|(n, cs)| {
            let cs = cs
                .into_iter()
                .map(|mut c| {
                    c.f.program = c.f.program.fuse_multiply_adds();
                    let inputs: Vec<f64> =
                        c.f.program
                            .inputs()
                            .iter()
                            .map(|s| {
                                let pi = c.f.spec.params.iter().position(|p| p.name == s.name);
                                c.vals[pi.unwrap()][s.index as usize]
                            })
                            .collect();
                    c.want = c.f.program.eval_inputs_with(&inputs, true);
                    c
                })
                .collect();
            (n, cs)
        })
        .collect();
    let fmas: usize = all
        .iter()
        .flat_map(|(_, cs)| cs)
        .map(|c| c.f.program.op_counts().fma)
        .sum();
    assert!(fmas > 1000, "only {fmas} multiply-adds");
    c_matches(all, "c_fused");
}

fn c_matches(all: Vec<(usize, Vec<Case>)>, name: &str) {
    let dir = tmpdir(name);
    let mut main = String::from("#include <stdio.h>\n");
    let mut body = String::new();
    for (n, cs) in &all {
        let pairs: Vec<_> = cs.iter().map(|c| (&c.f.program, &c.f.spec)).collect();
        let header = format!("k{n}.h");
        let files = c::emit_files(
            &pairs,
            &header,
            "test",
            &[],
            &c::COptions {
                prefix: format!("k{n}_"),
            },
        )
        .unwrap();
        std::fs::write(dir.join(&header), &files.header).unwrap();
        std::fs::write(dir.join(format!("k{n}.c")), &files.source).unwrap();
        main.push_str(&format!("#include \"{header}\"\n"));
        for (ci, c) in cs.iter().enumerate() {
            body.push_str("  {\n");
            let mut args = Vec::new();
            for (pi, (p, v)) in c.f.spec.params.iter().zip(&c.vals).enumerate() {
                let vals: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
                body.push_str(&format!(
                    "    static const double a{pi}[{}] = {{{}}};\n",
                    v.len(),
                    vals.join(", ")
                ));
                args.push(match p.ty {
                    ParamType::Matrix(_, cols) => format!("(const double (*)[{cols}])a{pi}"),
                    _ => format!("a{pi}"),
                });
            }
            let nout = c.want.len();
            body.push_str(&format!("    static double out[{nout}];\n"));
            let out_arg = match c.f.spec.ret.as_ref().unwrap() {
                ParamType::Array(_) => "out".to_string(),
                ParamType::Matrix(_, cols) => format!("(double (*)[{cols}])out"),
                ParamType::Tensor3(_, b, cc) => format!("(double (*)[{b}][{cc}])out"),
                _ => unreachable!(),
            };
            args.push(out_arg);
            body.push_str(&format!(
                "    k{n}_{}({});\n    for (int i = 0; i < {nout}; i++) printf(\"%.17g \", out[i]);\n    printf(\"\\n\");\n  }}\n",
                c.f.spec.name,
                args.join(", ")
            ));
            let _ = ci;
        }
    }
    main.push_str("int main(void) {\n");
    main.push_str(&body);
    main.push_str("  return 0;\n}\n");
    std::fs::write(dir.join("main.c"), main).unwrap();
    let mut cmd = Command::new("gcc");
    cmd.args([
        "-std=c99",
        "-O2",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-ffp-contract=off",
        "-o",
    ])
    .arg(dir.join("prog"))
    .arg(dir.join("main.c"));
    for (n, _) in &all {
        cmd.arg(dir.join(format!("k{n}.c")));
    }
    cmd.arg("-lm");
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "gcc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(dir.join("prog")).output().unwrap();
    assert!(run.status.success());
    let got: Vec<Vec<f64>> = String::from_utf8(run.stdout)
        .unwrap()
        .lines()
        .map(parse_numbers)
        .collect();
    let mut i = 0;
    for (n, cs) in &all {
        for c in cs {
            assert_eq!(got[i].len(), c.want.len());
            for (a, b) in got[i].iter().zip(&c.want) {
                let tol = 1e-15 * b.abs().max(1e-300);
                assert!(
                    (a - b).abs() <= tol,
                    "C N={n} {}: {a} vs {b}",
                    c.f.spec.name
                );
            }
            i += 1;
        }
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn c_hamel_table_compiles_and_matches() {
    let r = cayley_codegen::builder::Builder::new()
        .kinematics(4)
        .c_output(true)
        .render()
        .unwrap();
    let dir = tmpdir("hamel");
    for f in &r.files {
        std::fs::write(dir.join(&f.name), &f.content).unwrap();
    }
    std::fs::write(
        dir.join("main.c"),
        "#include <stdio.h>\n#include \"kinematics_n4.h\"\nint main(void) { for (int a = 0; a < 6; a++) for (int b = 0; b < 6; b++) for (int c = 0; c < 6; c++) printf(\"%.17g \", cayley_n4_hamel[a][b][c]); return 0; }\n",
    )
    .unwrap();
    let out = Command::new("gcc")
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(dir.join("prog"))
        .arg(dir.join("main.c"))
        .arg(dir.join("kinematics_n4.c"))
        .arg("-lm")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(dir.join("prog")).output().unwrap();
    let got = parse_numbers(&String::from_utf8(run.stdout).unwrap());
    let h = cayley_runtime::reference::hamel(4).unwrap();
    let want: Vec<f64> = (0..6)
        .flat_map(|a| (0..6).flat_map(move |b| (0..6).map(move |c| (a, b, c))))
        .map(|(a, b, c)| h.get(a, b, c))
        .collect();
    assert_eq!(got, want);
    std::fs::remove_dir_all(dir).ok();
}
