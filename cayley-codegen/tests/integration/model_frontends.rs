//! Both front ends (macro tokens and TOML files) produce the same lowered model and byte-identical
//! generated code for the same model.

use std::str::FromStr;

use cayley_codegen::compile::{
    compile_model_file, generate_model_str, generate_model_str_with, generate_tokens,
};
use cayley_codegen::emit::rust::RustOptions;
use cayley_codegen::model::{lower_macro, lower_model_str, lower_tokens, SymbolicModel};
use proc_macro2::TokenStream;

fn texts(name: &str) -> (String, String) {
    let dir = env!("CARGO_MANIFEST_DIR");
    // The paper's models are the shipped files; the others are fixtures.
    let fixture = format!("{dir}/tests/model_fixtures/{name}.toml");
    let shipped = format!("{dir}/../models/models/{name}.toml");
    let path = if std::path::Path::new(&fixture).exists() {
        fixture
    } else {
        shipped
    };
    let toml = std::fs::read_to_string(path).unwrap();
    let body = std::fs::read_to_string(format!("{dir}/tests/model_fixtures/{name}.body")).unwrap();
    (toml, body)
}

/// Everything of a lowered model, as text: header fields and the s-expressions of J, K, T0, f.
fn fingerprint(m: &SymbolicModel) -> String {
    let mut s = format!(
        "{} {:?} {:?} m={} n={} {:?} {:?} {:?} angles={:?} mrp={:?}\n",
        m.name, m.vis, m.docs, m.m, m.n, m.coords, m.params, m.inputs, m.angles, m.mrp_blocks
    );
    for (what, ids) in [
        ("J", m.j.data()),
        ("K", m.k.data()),
        ("f", m.f.data()),
        ("T0", &[m.t0][..]),
        ("T", &m.energy.into_iter().collect::<Vec<_>>()[..]),
    ] {
        for &id in ids {
            s.push_str(&format!("{what} {}\n", m.graph.display(id)));
        }
    }
    s
}

fn check(name: &str) {
    let (toml, body) = texts(name);
    let a = lower_model_str(&toml, "x.toml").unwrap_or_else(|e| panic!("{e}"));
    let b = lower_tokens(TokenStream::from_str(&body).unwrap()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(fingerprint(&a), fingerprint(&b));
    let ga = generate_model_str(&toml, "x.toml").unwrap_or_else(|e| panic!("{e}"));
    let gb =
        generate_tokens(TokenStream::from_str(&body).unwrap()).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        ga.code.contains(&format!("pub struct {} {{", a.name)),
        "the type is generated"
    );
    assert_eq!(ga.code, gb.code, "byte-identical generated code");
    assert_eq!(ga.tokens().to_string(), gb.tokens().to_string());
    // What the macro expands to is what build.rs writes, comments and doc whitespace aside (both
    // re-printed by prettyplease).
    let from_code: TokenStream = ga.code.parse().unwrap();
    assert_eq!(
        normalized(from_code),
        normalized(gb.tokens()),
        "macro tokens = file code"
    );
}

fn normalized(ts: TokenStream) -> String {
    prettyplease::unparse(&syn::parse2::<syn::File>(strip_docs(ts)).unwrap())
}

/// The tokens without `#[doc = …]` attributes (prettyplease re-spaces doc comments).
fn strip_docs(ts: TokenStream) -> TokenStream {
    use proc_macro2::{Group, TokenTree};
    let toks: Vec<TokenTree> = ts.into_iter().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        if let (TokenTree::Punct(p), Some(TokenTree::Group(g))) = (&toks[i], toks.get(i + 1)) {
            let is_doc = g
                .stream()
                .into_iter()
                .next()
                .is_some_and(|t| t.to_string() == "doc");
            if p.as_char() == '#' && is_doc {
                i += 2;
                continue;
            }
        }
        match &toks[i] {
            TokenTree::Group(g) => out.push(TokenTree::Group(Group::new(
                g.delimiter(),
                strip_docs(g.stream()),
            ))),
            t => out.push(t.clone()),
        }
        i += 1;
    }
    out.into_iter().collect()
}

#[test]
fn wheels_front_ends_agree_byte_for_byte() {
    check("wheels");
}

#[test]
fn spacecraft_front_ends_agree_byte_for_byte() {
    check("spacecraft");
}

#[test]
fn declared_angles_agree_byte_for_byte() {
    check("pendulum_angles");
}

#[test]
fn declared_mrp_block_agrees_byte_for_byte() {
    check("rigid_mrp");
}

#[test]
fn compile_model_file_returns_formatted_generated_code() {
    let p = format!(
        "{}/../models/models/wheels.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let code = compile_model_file(&p).unwrap_or_else(|e| panic!("{e}"));
    assert!(code.contains("@generated"));
    assert!(syn::parse_file(&code).is_ok(), "the output parses as Rust");
    // User text reaches the output only as doc strings and validated identifiers.
    assert!(code.contains("Satellite with three momentum wheels"));
}

/// The macro's `max_instrs_per_fn: k;` is the `Builder`'s part size: the macro with it generates
/// byte for byte what the file generates with `RustOptions::max_instrs_per_fn = k`, split into
/// parts that the default does not have.
#[test]
fn macro_part_size_is_the_builders() {
    let (toml, body) = texts("wheels");
    let split_body = format!("{body}\nmax_instrs_per_fn: 60;\n");
    let tokens = TokenStream::from_str(&split_body).unwrap();
    let (_, settings) = lower_macro(tokens.clone()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(settings.max_instrs_per_fn, Some(60));
    let macro_split = generate_tokens(tokens).unwrap_or_else(|e| panic!("{e}"));
    let opts = RustOptions {
        max_instrs_per_fn: 60,
        ..RustOptions::default()
    };
    let file_split =
        generate_model_str_with(&toml, "x.toml", &opts).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        macro_split.code, file_split.code,
        "macro and Builder split alike"
    );
    let default = generate_model_str(&toml, "x.toml").unwrap_or_else(|e| panic!("{e}"));
    let parts = |code: &str| code.matches("_part1(").count();
    assert!(
        parts(&macro_split.code) > parts(&default.code),
        "the part size took effect"
    );
}

/// The macro's switches `table2: false;`, `jacobians: false;` and `stm: false;` are the
/// Builder's `table2(false)`, `jacobians(false)` and `stm(false)`; a second one is an error.
#[test]
fn macro_switches_are_the_builders() {
    let (toml, body) = texts("wheels");
    type Switch = (&'static str, fn(&mut RustOptions), &'static [&'static str]);
    let switches: [Switch; 3] = [
        ("table2", |o| o.table2 = false, &["fn rhs_table2("]),
        (
            "jacobians",
            |o| o.jacobians = false,
            &["fn rhs_jacobian(", "fn lagrange_jacobian(", "WithStm"],
        ),
        ("stm", |o| o.stm = false, &["WithStm"]),
    ];
    let full = TokenStream::from_str(&body).unwrap();
    let full = generate_tokens(full).unwrap_or_else(|e| panic!("{e}"));
    for (key, off, gone) in switches {
        let tokens = TokenStream::from_str(&format!("{body}\n{key}: false;\n")).unwrap();
        let (_, settings) = lower_macro(tokens.clone()).unwrap_or_else(|e| panic!("{e}"));
        let read = match key {
            "table2" => settings.table2,
            "jacobians" => settings.jacobians,
            _ => settings.stm,
        };
        assert_eq!(read, Some(false), "{key}");
        let lean = generate_tokens(tokens).unwrap_or_else(|e| panic!("{e}"));
        let mut opts = RustOptions::default();
        off(&mut opts);
        let file =
            generate_model_str_with(&toml, "x.toml", &opts).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            lean.code, file.code,
            "{key}: macro and Builder leave out the same"
        );
        for text in gone {
            assert!(
                full.code.contains(text),
                "{key}: `{text}` is there by default"
            );
            assert!(!lean.code.contains(text), "{key}: `{text}` is left out");
        }
        assert!(lean.code.contains("pub fn rhs("), "{key}: `rhs` stays");
        let on = TokenStream::from_str(&format!("{body}\n{key}: true;\n")).unwrap();
        let on = generate_tokens(on).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(on.code, full.code, "{key}: true is the default");
        let twice =
            TokenStream::from_str(&format!("{body}\n{key}: false;\n{key}: true;\n")).unwrap();
        let Err(e) = lower_macro(twice) else {
            panic!("a duplicate `{key}` is an error");
        };
        let e = e.to_string();
        assert!(e.contains(&format!("duplicate item `{key}`")), "{e}");
        let not_bool = TokenStream::from_str(&format!("{body}\n{key}: 1;\n")).unwrap();
        assert!(lower_macro(not_bool).is_err(), "{key}: 1 is an error");
    }
    // `stm: false;` keeps the Jacobians.
    let stm_off = TokenStream::from_str(&format!("{body}\nstm: false;\n")).unwrap();
    let stm_off = generate_tokens(stm_off).unwrap_or_else(|e| panic!("{e}"));
    assert!(stm_off.code.contains("fn rhs_jacobian("));
}

/// A part size of 0, a huge one or a second one is an error at the item (the others still
/// reported).
#[test]
fn macro_part_size_is_validated() {
    let (_, body) = texts("wheels");
    for (item, want) in [
        (
            "max_instrs_per_fn: 0;",
            "`max_instrs_per_fn` must be at least 1",
        ),
        (
            "max_instrs_per_fn: 2001;",
            "`max_instrs_per_fn` is too large (at most 2000)",
        ),
        (
            "max_instrs_per_fn: 99999999999999999999999;",
            "`max_instrs_per_fn` is too large",
        ),
        (
            "max_instrs_per_fn: 10; max_instrs_per_fn: 20;",
            "duplicate item `max_instrs_per_fn`",
        ),
        // From a string, `-3` is one (negative) literal token; in a macro call, `-` and `3`.
        (
            "max_instrs_per_fn: -3;",
            "`max_instrs_per_fn` must be at least 1",
        ),
    ] {
        let text = format!("{body}\n{item}\nlet zz = 1.0 + yy;\n");
        let e = match lower_tokens(TokenStream::from_str(&text).unwrap()) {
            Ok(_) => panic!("`{item}` accepted"),
            Err(e) => e,
        };
        let msgs: Vec<&str> = e.errors.iter().map(|e| e.message.as_str()).collect();
        assert_eq!(msgs.len(), 2, "{item}: {msgs:?}");
        assert!(msgs.iter().any(|m| m.starts_with(want)), "{item}: {msgs:?}");
        assert!(
            msgs.iter().any(|m| m.starts_with("unknown name `yy`")),
            "{item}: {msgs:?}"
        );
    }
}

/// The C of a whole model reads the state through the same named views as the Rust
/// (`const double q0 = y[0];`, only the elements a function reads) and carries the same comments
/// naming quantities; the statements themselves are unchanged (`c_kernels` in the models crate
/// compiles both and compares them).
#[test]
fn c_files_have_the_rusts_views_and_labels() {
    let (toml, _) = texts("wheels");
    let g = generate_model_str(&toml, "wheels.toml").unwrap_or_else(|e| panic!("{e}"));
    let c = g.c_files("wheels").expect("C").source;
    let body = |name: &str| -> String {
        let start = c
            .find(&format!("cayley_wheels_{name}("))
            .unwrap_or_else(|| panic!("{name}"));
        let end = c[start..].find("\n}\n").expect("end of the function") + start;
        c[start..end].to_string()
    };
    let rhs = body("rhs");
    for k in 0..6 {
        assert!(
            rhs.contains(&format!("const double q{k} = y[{k}];")),
            "q{k}:\n{rhs}"
        );
        assert!(
            rhs.contains(&format!("const double w{k} = y[{}];", 6 + k)),
            "w{k}"
        );
    }
    // No statement reads y directly: only the signature, the view's declarations and comments name it.
    for l in rhs.lines().skip(1).filter(|l| l.contains("y[")) {
        let l = l.trim_start();
        assert!(l.starts_with("const double") || l.starts_with("/*"), "{l}");
    }
    // Each comment of the Rust kernel `rhs_unfused` is in the C `rhs`, in the same order.
    let rust = &g.code[g.code.find("fn rhs_unfused(").expect("rust rhs")..];
    let rust = &rust[..rust.find("\n    }\n").expect("end")];
    let comments: Vec<&str> = rust
        .lines()
        .filter_map(|l| l.trim().strip_prefix("// "))
        .collect();
    assert!(comments.len() > 5, "{comments:?}");
    let mut at = 0;
    for text in comments {
        let found = rhs[at..]
            .find(&format!("/* {text} */"))
            .unwrap_or_else(|| panic!("`{text}` not in the C rhs after byte {at}"));
        at += found;
    }
    // A function that reads only q gets only q's view.
    let qd = body("qdot_from_omega");
    assert!(
        qd.contains("const double q0 = q[0];") && !qd.contains("y["),
        "{qd}"
    );
}
