//! The C of a whole model (`Builder::c_output(true)` on a model file, see `build.rs`) compiled by
//! the system C compiler (`cc`, C99, `-ffp-contract=off`) computes what the generated Rust
//! computes under `FmaPolicy::Never`, for every function of the model, at 20 random states, to
//! 1e-14 relative: the split copy without Jacobians (`OUT_DIR/split/wheels.{h,c}`, 10 functions)
//! and the model with its Jacobians (`OUT_DIR/wheels.{h,c}`, 15 functions: `rhs_jacobian`,
//! `lagrange_jacobian` and `rhs_param_jacobian` compared entry by entry with the Rust methods,
//! and the STM products `rhs_stm_product` / `lagrange_stm_product`, F Φ from F and a random
//! z = [y; vec(Φ)], with the variational part of `WheelsWithStm` / `WheelsLagrangeWithStm`).
//! The C driver is written from the header's prototypes, so every function the header declares
//! is called.
//!
//! This is its own test binary: it changes the process-wide FMA policy.

use cayley_models::generated::wheels::{
    Wheels, WheelsInputs, WheelsLagrangeWithStm, WheelsParams, WheelsWithStm,
};
use cayley_runtime::fma::{self, FmaPolicy};
use cayley_runtime::OdeSystem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

const OUT: &str = env!("OUT_DIR");

/// One C parameter: name, element count, dimensions (`[12][12]`), whether it is written.
struct CParam {
    name: String,
    len: usize,
    dims: String,
    output: bool,
}

/// `(function, parameters, returns double)` of every prototype in the header.
fn prototypes(header: &str) -> Vec<(String, Vec<CParam>, bool)> {
    let mut out = Vec::new();
    for line in header.lines() {
        let Some(rest) = line
            .strip_prefix("void cayley_wheels_")
            .map(|r| (r, false))
            .or_else(|| {
                line.strip_prefix("double cayley_wheels_")
                    .map(|r| (r, true))
            })
        else {
            continue;
        };
        let (rest, scalar) = rest;
        let (name, args) = rest.split_once('(').expect("a prototype");
        let args = args.trim_end_matches(");");
        let params = args
            .split(", ")
            .map(|a| {
                let output = !a.starts_with("const ") && a.contains('[');
                let decl = a.trim_start_matches("const ").trim_start_matches("double ");
                let (pname, dims) = decl.split_once('[').unwrap_or((decl, ""));
                let len = dims
                    .split(['[', ']'])
                    .filter(|d| !d.is_empty())
                    .map(|d| d.parse::<usize>().unwrap())
                    .product::<usize>();
                CParam {
                    name: pname.to_string(),
                    len: if dims.is_empty() { 1 } else { len },
                    dims: if dims.is_empty() {
                        String::new()
                    } else {
                        format!("[{dims}")
                    },
                    output,
                }
            })
            .collect();
        out.push((name.to_string(), params, scalar));
    }
    out
}

/// The named inputs of one random state.
fn state(rng: &mut ChaCha8Rng) -> HashMap<&'static str, Vec<f64>> {
    let mut v =
        |n: usize, s: f64| -> Vec<f64> { (0..n).map(|_| s * rng.gen_range(-1.0..1.0)).collect() };
    let q = v(6, 0.8);
    let w = v(6, 3.0);
    let jb = vec![86.0, -3.0, 1.5, -3.0, 85.0, 2.0, 1.5, 2.0, 113.0];
    let mut y = q.clone();
    y.extend(&w);
    HashMap::from([
        ("q", q),
        ("w", w.clone()),
        ("qd", w),
        ("y", y),
        ("t", vec![0.3]),
        ("par_jb", jb),
        ("par_ja", vec![0.05]),
        ("par_jt", vec![0.03]),
        ("inp_u", v(3, 0.1)),
        ("inp_m_ext", v(3, 0.01)),
    ])
}

/// The Rust model of state `s`.
fn model(s: &HashMap<&str, Vec<f64>>) -> Wheels {
    let a3 = |k: &str| -> [f64; 3] { s[k][..].try_into().unwrap() };
    let jb = &s["par_jb"];
    Wheels::new(
        WheelsParams {
            jb: [
                [jb[0], jb[1], jb[2]],
                [jb[3], jb[4], jb[5]],
                [jb[6], jb[7], jb[8]],
            ],
            ja: s["par_ja"][0],
            jt: s["par_jt"][0],
        },
        WheelsInputs {
            u: a3("inp_u"),
            m_ext: a3("inp_m_ext"),
        },
    )
}

/// Adds the inputs of the STM product kernels to a state: z = [y; vec(Φ)] with a random Φ, and
/// F of each product, `f_rhs` = the Rust `rhs_jacobian` and `f_lagrange` = `lagrange_jacobian`
/// at y.
fn with_stm_inputs(
    rng: &mut ChaCha8Rng,
    mut s: HashMap<&'static str, Vec<f64>>,
) -> HashMap<&'static str, Vec<f64>> {
    let m = model(&s);
    let y: [f64; 12] = s["y"][..].try_into().unwrap();
    let t = s["t"][0];
    let mut jac = [[0.0; 12]; 12];
    m.rhs_jacobian(t, &y, &mut jac).unwrap();
    s.insert("f_rhs", jac.iter().flatten().copied().collect());
    m.lagrange_jacobian(t, &y, &mut jac).unwrap();
    s.insert("f_lagrange", jac.iter().flatten().copied().collect());
    let mut z = y.to_vec();
    z.extend((0..144).map(|_| rng.gen_range(-1.0..1.0)));
    s.insert("z", z);
    s
}

/// What the Rust computes for function `f` at state `s` (the values of `out`, or the return).
fn rust(f: &str, s: &HashMap<&str, Vec<f64>>) -> Vec<f64> {
    let a6 = |k: &str| -> [f64; 6] { s[k][..].try_into().unwrap() };
    let m = model(s);
    let (q, w, t) = (a6("q"), a6("w"), s["t"][0]);
    let y: [f64; 12] = s["y"][..].try_into().unwrap();
    let mut d = [0.0; 12];
    let mut jac = [[0.0; 12]; 12];
    let mut pjac = [[0.0; 17]; 12];
    let flat = |j: &[[f64; 12]; 12]| j.iter().flatten().copied().collect::<Vec<f64>>();
    match f {
        "rhs_jacobian" => {
            m.rhs_jacobian(t, &y, &mut jac).unwrap();
            flat(&jac)
        }
        "lagrange_jacobian" => {
            m.lagrange_jacobian(t, &y, &mut jac).unwrap();
            flat(&jac)
        }
        "rhs_param_jacobian" => {
            m.rhs_param_jacobian(t, &y, &mut pjac).unwrap();
            pjac.iter().flatten().copied().collect()
        }
        // The product kernels write dz/dt[12..] = F Φ (dz/dt[..12] is the caller's, zero in
        // the driver): the variational part of the Rust `…WithStm` systems' right-hand sides.
        "rhs_stm_product" | "lagrange_stm_product" => {
            let z: [f64; 156] = s["z"][..].try_into().unwrap();
            let mut dz = [0.0; 156];
            if f == "rhs_stm_product" {
                WheelsWithStm::new(m).rhs(t, &z, &mut dz).unwrap();
            } else {
                WheelsLagrangeWithStm::new(m).rhs(t, &z, &mut dz).unwrap();
            }
            dz[..12].fill(0.0);
            dz.to_vec()
        }
        "qdot_from_omega" => m.qdot_from_omega(&q, &w).to_vec(),
        "omega_from_qdot" => m.omega_from_qdot(&q, &w).to_vec(),
        "kinetic_energy" => vec![m.kinetic_energy(&q, &w)],
        "kinetic_energy_cayley" => vec![m.kinetic_energy_cayley(&q, &w)],
        "momentum" => m.momentum(&q, &w).to_vec(),
        "generalized_force" => m.generalized_force(t, &q, &w).to_vec(),
        "gyroscopic" => m.gyroscopic(&q, &w).to_vec(),
        "rhs_table2" | "rhs" | "lagrange_rhs" => {
            match f {
                "rhs" => m.rhs(t, &y, &mut d),
                "rhs_table2" => m.rhs_table2(t, &y, &mut d),
                _ => m.lagrange_rhs(t, &y, &mut d),
            }
            .unwrap();
            d.to_vec()
        }
        other => panic!("the header declares `{other}`, which the Rust model does not have"),
    }
}

fn c_array(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("{{{}}}", items.join(", "))
}

/// One test for both C outputs: each check switches the process-wide FMA policy.
#[test]
fn c_kernels_of_a_model_equal_the_rust() {
    let _policy = crate::lock_policy();
    check_c(&Path::new(OUT).join("split"), 10);
    check_c(Path::new(OUT), 15);
}

/// Compiles `dir/wheels.{h,c}` with a driver calling each of its `count` functions at 20 random
/// states and compares every output with the Rust.
fn check_c(dir_in: &Path, count: usize) {
    let header = std::fs::read_to_string(dir_in.join("wheels.h")).unwrap();
    let protos = prototypes(&header);
    assert_eq!(
        protos.len(),
        count,
        "every function of the model is declared"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let states: Vec<_> = (0..20)
        .map(|_| {
            let s = state(&mut rng);
            with_stm_inputs(&mut rng, s)
        })
        .collect();
    // The driver: every function at every state, outputs printed with 17 digits.
    let mut main = String::from("#include <stdio.h>\n#include \"wheels.h\"\nint main(void) {\n");
    for (k, s) in states.iter().enumerate() {
        for (f, params, scalar) in &protos {
            main.push_str("    {\n");
            let mut args = Vec::new();
            for p in params {
                let key = match (p.name.as_str(), f.as_str()) {
                    ("f", "lagrange_stm_product") => "f_lagrange",
                    ("f", _) => "f_rhs",
                    (name, _) => name.trim_start_matches('_'),
                };
                if p.output {
                    main.push_str(&format!("        double {}{} = {{0}};\n", p.name, p.dims));
                } else if p.len == 1 {
                    main.push_str(&format!("        double {} = {:e};\n", p.name, s[key][0]));
                } else {
                    main.push_str(&format!(
                        "        const double {}[{}] = {};\n",
                        p.name,
                        p.len,
                        c_array(&s[key])
                    ));
                }
                // Matrices are passed as their rows.
                args.push(if p.name == "par_jb" {
                    format!("(const double (*)[3]){}", p.name)
                } else if p.name == "f" {
                    format!("(const double (*)[12]){}", p.name)
                } else {
                    p.name.clone()
                });
            }
            let call = format!("cayley_wheels_{f}({})", args.join(", "));
            main.push_str(&format!("        printf(\"{k} {f}\");\n"));
            if *scalar {
                main.push_str(&format!("        printf(\" %.17g\", {call});\n"));
            } else {
                main.push_str(&format!("        {call};\n"));
                // The returned array is the last parameter (`pivots` is written too).
                let out = params.iter().rev().find(|p| p.output).unwrap();
                main.push_str(&format!(
                    "        for (int i = 0; i < {}; i++) printf(\" %.17g\", ((double *){})[i]);\n",
                    out.len, out.name
                ));
            }
            main.push_str("        printf(\"\\n\");\n    }\n");
        }
    }
    main.push_str("    return 0;\n}\n");
    let dir = std::env::temp_dir().join(format!("cayley-c-kernels-{}-{count}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("main.c"), &main).unwrap();
    let exe = dir.join("prog");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(cc)
        .args([
            "-std=c99",
            "-O1",
            "-Wall",
            "-Werror",
            "-ffp-contract=off",
            "-I",
        ])
        .arg(dir_in)
        .arg("-o")
        .arg(&exe)
        .arg(dir.join("main.c"))
        .arg(dir_in.join("wheels.c"))
        .arg("-lm")
        .output()
        .expect("the system C compiler `cc`");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&exe).output().unwrap();
    assert!(run.status.success());
    let text = String::from_utf8(run.stdout).unwrap();
    fma::set_policy(FmaPolicy::Never);
    let mut checked = 0;
    for line in text.lines() {
        let mut it = line.split_whitespace();
        let k: usize = it.next().unwrap().parse().unwrap();
        let f = it.next().unwrap();
        let c: Vec<f64> = it.map(|x| x.parse().unwrap()).collect();
        let r = rust(f, &states[k]);
        assert_eq!(c.len(), r.len(), "{f}");
        let scale = r.iter().fold(f64::MIN_POSITIVE, |m, x| m.max(x.abs()));
        for (a, b) in c.iter().zip(&r) {
            assert!(
                (a - b).abs() <= 1e-14 * scale,
                "{f} at state {k}: C {a} vs Rust {b}"
            );
        }
        checked += 1;
    }
    fma::set_policy(FmaPolicy::Auto);
    assert_eq!(checked, 20 * protos.len());
    std::fs::remove_dir_all(&dir).ok();
}
