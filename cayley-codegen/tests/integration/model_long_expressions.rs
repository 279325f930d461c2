//! Long flat expressions (issue 14): sums, products, runs of unary minus and chains of method
//! calls of 100 000 operands generate through both front ends without a stack overflow, in linear
//! time (10k vs 100k operands), with the value of the written formula; nesting past the limit and
//! large rejected expressions get a located error.
//!
//! Every check runs on a thread with a 2 MiB stack (less than a build script's 8 MiB main thread
//! or rustc's proc-macro thread), so a recursion that grows with the length of an expression
//! overflows here first. The values are checked against a closed form computed by the test
//! (n·x, xⁿ, (−1)ⁿ·x, sinⁿ(x), Σ sin(k·x)), not against the generator's own output.

use std::str::FromStr;
use std::time::{Duration, Instant};

use cayley_codegen::compile::{generate_model_str, generate_tokens};
use cayley_codegen::expr::SymbolKind;
use cayley_codegen::model::{lower_model_str, lower_tokens, Loc, SymbolicModel};
use proc_macro2::TokenStream;

/// A one-coordinate model file whose force is `forces`.
fn file_model(forces: &str) -> String {
    format!(
        "name = \"Long\"\ncoords = [\"x\"]\n[dynamics]\n\
         kinetic_energy = \"0.5 * der(x) * der(x)\"\nforces = \"{forces}\"\n"
    )
}

/// The same model as a macro body.
fn body_model(forces: &str) -> String {
    format!("pub struct Long;\ncoords: [x];\nkinetic_energy: 0.5 * der(x) * der(x);\nforces: {forces};\n")
}

/// Runs `f` on a thread with a 2 MiB stack.
fn small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap_or_else(|_| panic!("the generator panicked"))
}

/// f(x) of a lowered one-coordinate model.
fn force_at(m: &SymbolicModel, x: f64) -> f64 {
    m.graph.eval(m.f.at(0), &|s| match s.kind {
        SymbolKind::Coord => x,
        _ => 0.0,
    })
}

/// Generates the model with force `forces` through both front ends; returns the time taken and
/// f(x) of the lowered file model.
fn both_front_ends(forces: String, x: f64) -> (Duration, f64) {
    small_stack(move || {
        let start = Instant::now();
        let text = file_model(&forces);
        let g = generate_model_str(&text, "long.toml").unwrap_or_else(|e| panic!("{e}"));
        assert!(g.code.contains("pub struct Long"));
        let body = TokenStream::from_str(&body_model(&forces)).unwrap();
        let g2 = generate_tokens(body).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(g.code, g2.code, "both front ends agree");
        let took = start.elapsed();
        let m = lower_model_str(&text, "long.toml").unwrap_or_else(|e| panic!("{e}"));
        (took, force_at(&m, x))
    })
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

/// The forces of each kind of long chain with `n` operands, and their closed-form value at x.
fn chains(n: usize, x: f64) -> Vec<(&'static str, String, f64)> {
    let n_i = n as i32;
    vec![
        ("sum", vec!["x"; n].join(" + "), n as f64 * x),
        ("product", vec!["x"; n].join(" * "), x.powi(n_i)),
        (
            "minus signs",
            format!("{}x", "- ".repeat(n)),
            if n.is_multiple_of(2) { x } else { -x },
        ),
        ("transposes", format!("x{}", ".t()".repeat(n)), x),
        ("quotients", format!("x{}", " / x * x".repeat(n)), x),
    ]
}

/// f(x) through the file front end only (the build.rs path), and the time it took.
fn file_front_end(forces: String, x: f64) -> (Duration, f64) {
    small_stack(move || {
        let start = Instant::now();
        let text = file_model(&forces);
        generate_model_str(&text, "long.toml").unwrap_or_else(|e| panic!("{e}"));
        let took = start.elapsed();
        let m = lower_model_str(&text, "long.toml").unwrap_or_else(|e| panic!("{e}"));
        (took, force_at(&m, x))
    })
}

/// Checks each kind of chain named in `kinds`: its value at 100k operands, and (with `linear`)
/// that 10× the operands cost at most 30× the time (a quadratic cost would be 100×).
fn check_chains(kinds: &[&str], n: usize, both: bool, linear: bool) {
    let x = 0.999_99;
    let small = chains(n / 10, x);
    for ((what, small, _), (_, large, want)) in small.into_iter().zip(chains(n, x)) {
        if !kinds.contains(&what) {
            continue;
        }
        let run = if both {
            both_front_ends
        } else {
            file_front_end
        };
        let t_small = if linear {
            run(small, x).0
        } else {
            Duration::ZERO
        };
        let (t_large, got) = run(large, x);
        eprintln!(
            "{what}: {} operands {t_small:?}, {n} operands {t_large:?}",
            n / 10
        );
        assert!(close(got, want), "{what}: f = {got}, expected {want}");
        if linear {
            assert!(
                t_large < 30 * t_small + Duration::from_secs(2),
                "{what}: {} operands {t_small:?}, {n} operands {t_large:?}",
                n / 10
            );
        }
    }
}

#[test]
fn sums_and_products_of_100k_operands_generate_in_linear_time() {
    check_chains(&["sum", "product"], 100_000, false, true);
}

#[test]
fn long_chains_generate_through_both_front_ends() {
    check_chains(&["minus signs"], 100_000, true, false);
    check_chains(
        &["sum", "product", "transposes", "quotients"],
        20_000,
        true,
        false,
    );
}

/// The long run (`cargo test --test model_long_expressions -- --ignored`): every kind of chain
/// at 100k operands through both front ends, each timed against 10k (about 2 minutes in a debug
/// build).
#[test]
#[ignore]
fn every_chain_of_100k_operands_in_linear_time_through_both_front_ends() {
    let all = ["sum", "product", "minus signs", "transposes", "quotients"];
    check_chains(&all, 100_000, true, true);
}

#[test]
fn distinct_terms_and_deep_function_chains_do_not_overflow() {
    // These crashed the generator from 2000 terms / 3000 calls on; every term stays a node of
    // its own.
    let x = 0.3;
    let n = 2000;
    let sum: Vec<String> = (1..=n).map(|k| format!("sin({k} * x)")).collect();
    let want: f64 = (1..=n).map(|k| (k as f64 * x).sin()).sum();
    let (_, got) = both_front_ends(sum.join(" + "), x);
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");

    let prod: Vec<String> = (1..=n).map(|k| format!("(1 + x / {k})")).collect();
    let want: f64 = (1..=n).map(|k| 1.0 + x / k as f64).product();
    let (_, got) = both_front_ends(prod.join(" * "), x);
    assert!(close(got, want), "{got} vs {want}");

    let mut want = x;
    for _ in 0..n {
        want = want.sin();
    }
    let (_, got) = both_front_ends(format!("x{}", ".sin()".repeat(n)), x);
    assert!(close(got, want), "{got} vs {want}");
}

#[test]
fn nesting_past_the_limit_is_a_located_error_in_both_front_ends() {
    let deep = format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000));
    let forces = format!("x + {deep}");
    let text = file_model(&forces);
    let e = small_stack(move || lower_model_str(&text, "deep.toml").unwrap_err().to_string());
    assert!(
        e.contains("deep.toml:5:10: error: expression nested more than 64 levels"),
        "{e}"
    );

    let body = body_model(&forces);
    let errors = small_stack(move || {
        let e = lower_tokens(TokenStream::from_str(&body).unwrap()).unwrap_err();
        e.errors
            .iter()
            .map(|e| match e.loc {
                Loc::Tokens(a, _) => (a.start().line, a.start().column, e.message.clone()),
                _ => panic!("unlocated: {}", e.message),
            })
            .collect::<Vec<_>>()
    });
    // The 65th parenthesis: line 4, after `forces: x + ` and 64 `(`.
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!((errors[0].0, errors[0].1), (4, 12 + 64), "{errors:?}");
    assert!(errors[0].2.contains("nested more than 64 levels deep"));
}

#[test]
fn a_large_rejected_expression_is_reported_at_the_offending_token() {
    let n = 50_000;
    let mut terms = vec!["x"; n];
    terms[n / 2] = "x % 2.0";
    let forces = terms.join(" + ");
    let col = 11 + forces.find('%').unwrap();
    let text = file_model(&forces);
    let start = Instant::now();
    let e = small_stack(move || lower_model_str(&text, "big.toml").unwrap_err().to_string());
    assert!(start.elapsed() < Duration::from_secs(20));
    let want = format!("big.toml:5:{col}: error: unsupported operator `%`");
    assert!(e.starts_with(&want), "{}", &e[..e.len().min(300)]);

    let body = body_model(&forces);
    let e = small_stack(move || {
        let e = lower_tokens(TokenStream::from_str(&body).unwrap()).unwrap_err();
        let Loc::Tokens(a, _) = e.errors[0].loc else {
            panic!("unlocated")
        };
        (
            a.start().line,
            a.start().column,
            e.errors[0].message.clone(),
        )
    });
    assert_eq!((e.0, e.1), (4, 8 + forces.find('%').unwrap()), "{e:?}");
    assert!(e.2.contains("unsupported operator `%`"), "{e:?}");
}
