//! `cayley_codegen::dynamics::generate` on small hand-built models: determinism, the report, and
//! the typed errors for models that break the `SymbolicModel` contract.

use cayley_codegen::dynamics::{generate, generate_with, DynamicsError};
use cayley_codegen::emit::rust::RustOptions;
use cayley_codegen::expr::{Graph, SymbolKind};
use cayley_codegen::linalg::Matrix;
use cayley_codegen::model::{Decl, Shape, SymbolicModel, Visibility};

/// A 3-DOF model (N = 3): J = diag(m, m, m) + c·qqᵀ, K = 0, T0 = 0, f = u.
fn model() -> SymbolicModel {
    let mut g = Graph::new();
    let q: Vec<_> = (0..3).map(|i| g.sym(SymbolKind::Coord, "q", i)).collect();
    let qd: Vec<_> = (0..3)
        .map(|i| g.sym(SymbolKind::Velocity, "qd", i))
        .collect();
    let t = g.sym(SymbolKind::Time, "t", 0);
    let m = g.sym(SymbolKind::Param, "m", 0);
    let c = g.sym(SymbolKind::Param, "c", 0);
    let qv = Matrix::column(q.clone());
    let qqt = qv.outer(&mut g, &qv).scale(&mut g, c);
    let j = Matrix::identity(&mut g, 3)
        .scale(&mut g, m)
        .add(&mut g, &qqt);
    let k = Matrix::zeros(&mut g, 3, 1);
    let f = Matrix::symbols(&mut g, SymbolKind::Input, "u", 3);
    let z = g.zero();
    SymbolicModel {
        name: "Bead".into(),
        vis: Visibility::Public,
        docs: vec!["A test model.".into()],
        m: 3,
        n: 3,
        coords: vec!["a".into(), "b".into(), "c".into()],
        params: vec![
            Decl {
                name: "m".into(),
                shape: Shape::Scalar,
            },
            Decl {
                name: "c".into(),
                shape: Shape::Scalar,
            },
        ],
        inputs: vec![Decl {
            name: "u".into(),
            shape: Shape::Vector(3),
        }],
        graph: g,
        q,
        qdot: qd,
        t,
        j,
        k,
        t0: z,
        energy: None,
        f,
        lets: vec![],
        notes: vec![],
        angles: vec![],
        mrp_blocks: vec![],
    }
}

#[test]
fn generation_is_deterministic_and_reports_every_function() {
    let a = generate(&model()).unwrap();
    let b = generate(&model()).unwrap();
    let code = &a.code;
    assert_eq!(code, &b.code);
    assert_eq!(a.tokens().to_string(), b.tokens().to_string());
    for f in [
        "qdot_from_omega",
        "omega_from_qdot",
        "kinetic_energy",
        "kinetic_energy_cayley",
        "momentum",
        "generalized_force",
        "gyroscopic",
        "rhs_table2",
        "rhs",
        "lagrange_rhs",
    ] {
        let ops = a.ops(f).unwrap_or_else(|| panic!("no report for {f}"));
        assert!(a.report().contains(f));
        assert!(code.contains(&format!("pub fn {f}(")), "{f} not generated");
        if f != "gyroscopic" {
            assert!(ops.flops() > 0, "{f}");
        }
    }
    assert!(code.starts_with("// @generated"));
    // The proc-macro tokens: the text lexed once, a valid file.
    syn::parse2::<syn::File>(a.tokens()).expect("tokens parse as a file");
    assert!(code.contains("pub struct BeadParams"));
    assert!(code.contains("pub struct BeadInputs"));
    assert!(a
        .code
        .contains("impl ::cayley_runtime::OdeSystem<6> for Bead"));
}

#[test]
fn jacobians_are_generated_by_default_and_can_be_left_out() {
    let with = generate(&model()).unwrap();
    let opts = RustOptions {
        jacobians: false,
        ..RustOptions::default()
    };
    let without = generate_with(&model(), &opts).unwrap();
    assert!(with.code.contains("PARAM_JACOBIAN_COLUMNS"));
    assert!(!without.code.contains("PARAM_JACOBIAN_COLUMNS"));
    for f in ["rhs_jacobian", "lagrange_jacobian", "rhs_param_jacobian"] {
        assert!(
            with.code.contains(&format!("pub fn {f}(")),
            "{f} not generated"
        );
        assert!(with.ops(f).is_some(), "{f} not reported");
        assert!(
            !without.code.contains(&format!("fn {f}(")),
            "{f} generated anyway"
        );
        assert!(without.ops(f).is_none(), "{f} reported anyway");
    }
    // Everything else is the same code.
    assert_eq!(with.ops("rhs"), without.ops("rhs"));
    assert!(without.code.contains("pub fn lagrange_rhs("));
}

#[test]
fn the_table2_route_is_generated_by_default_and_can_be_left_out() {
    let with = generate(&model()).unwrap();
    let opts = RustOptions {
        table2: false,
        ..RustOptions::default()
    };
    let without = generate_with(&model(), &opts).unwrap();
    for f in ["rhs_table2", "momentum", "generalized_force", "gyroscopic"] {
        assert!(
            with.code.contains(&format!("pub fn {f}(")),
            "{f} not generated"
        );
        assert!(
            !without.code.contains(&format!("fn {f}(")),
            "{f} generated anyway"
        );
        assert!(without.ops(f).is_none(), "{f} reported anyway");
    }
    // The rest is the same code: every other function has the same op count and the same text.
    for f in [
        "rhs",
        "lagrange_rhs",
        "qdot_from_omega",
        "omega_from_qdot",
        "rhs_jacobian",
    ] {
        assert_eq!(with.ops(f), without.ops(f), "{f}");
        let body = |code: &str| {
            let at = code.find(&format!("    pub fn {f}(")).expect(f);
            code[at..at + code[at..].find("\n    }\n").unwrap()].to_string()
        };
        assert_eq!(body(&with.code), body(&without.code), "{f}");
    }
    assert!(without.code.len() < with.code.len());
}

#[test]
fn stm_systems_are_generated_by_default_and_can_be_left_out() {
    let with = generate(&model()).unwrap();
    for item in [
        "pub struct BeadWithStm",
        "pub struct BeadLagrangeWithStm",
        "impl ::cayley_runtime::OdeSystem<42> for BeadWithStm",
        "impl ::cayley_runtime::OdeJacobian<6> for Bead",
        "fn rhs_stm_product(",
        "fn lagrange_stm_product(",
    ] {
        assert!(with.code.contains(item), "{item} not generated");
    }
    assert!(with.ops("rhs_stm_product").is_some());
    // `stm(false)` leaves out the systems only; `jacobians(false)` leaves out both.
    for opts in [
        RustOptions {
            stm: false,
            ..RustOptions::default()
        },
        RustOptions {
            jacobians: false,
            ..RustOptions::default()
        },
    ] {
        let without = generate_with(&model(), &opts).unwrap();
        assert!(!without.code.contains("WithStm"), "STM generated anyway");
        assert!(!without.code.contains("stm_product"));
        assert!(without.ops("rhs_stm_product").is_none());
        assert_eq!(
            without.code.contains("OdeJacobian"),
            opts.jacobians,
            "OdeJacobian follows the Jacobians"
        );
    }
}

#[test]
fn wrong_shapes_are_typed_errors() {
    let mut m = model();
    m.j = Matrix::zeros(&mut m.graph, 3, 2);
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::Shape { what: "J", .. })
    ));
    let mut m = model();
    m.f = Matrix::zeros(&mut m.graph, 2, 1);
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::Shape { what: "f", .. })
    ));
    let mut m = model();
    m.n = 4;
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::Dimension {
            n: 4,
            expected: 6,
            ..
        })
    ));
    let mut m = model();
    m.q.swap(0, 1);
    assert!(matches!(generate(&m), Err(DynamicsError::Dimension { .. })));
}

#[test]
fn forbidden_and_unknown_symbols_are_typed_errors() {
    // J may not depend on q̇.
    let mut m = model();
    let v = m.qdot[0];
    let e = m.j.get(0, 0);
    let e = m.graph.add(e, v);
    m.j.set(0, 0, e);
    match generate(&m) {
        Err(DynamicsError::ForbiddenDependency {
            what: "J", symbol, ..
        }) => assert_eq!(symbol, "vel:qd:0"),
        other => panic!("{other:?}"),
    }
    // T0 may not depend on time.
    let mut m = model();
    m.t0 = m.t;
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::ForbiddenDependency { what: "T0", .. })
    ));
    // An undeclared parameter, and an element beyond a declared shape.
    for (name, index) in [("nope", 0), ("u", 3)] {
        let mut m = model();
        let kind = if name == "u" {
            SymbolKind::Input
        } else {
            SymbolKind::Param
        };
        let s = m.graph.sym(kind, name, index);
        let e = m.f.get(1, 0);
        let e = m.graph.add(e, s);
        m.f.set(1, 0, e);
        assert!(
            matches!(generate(&m), Err(DynamicsError::UnknownSymbol { .. })),
            "{name}"
        );
    }
    // A type name that is not an identifier.
    let mut m = model();
    m.name = "not an ident".into();
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::InvalidName { .. })
    ));
}

/// T = ½ m q̇·q̇ + ½ c (q·q̇)², the energy of [`model`]'s J = m I + c q qᵀ (K = 0, T0 = 0), or
/// without the `c` term when `complete` is false.
fn bead_energy(m: &mut SymbolicModel, complete: bool) -> cayley_codegen::expr::Id {
    let g = &mut m.graph;
    let mass = g.sym(SymbolKind::Param, "m", 0);
    let c = g.sym(SymbolKind::Param, "c", 0);
    let qv = Matrix::column(m.q.clone());
    let qdv = Matrix::column(m.qdot.clone());
    let v2 = qdv.dot(g, &qdv);
    let p = qv.dot(g, &qdv);
    let p2 = g.powi(p, 2);
    let a = g.product(&[mass, v2]);
    let b = g.product(&[c, p2]);
    let terms = if complete {
        vec![(a, 0.5), (b, 0.5)]
    } else {
        vec![(a, 0.5)]
    };
    g.linear_combination(0.0, &terms)
}

#[test]
fn a_kinetic_energy_must_match_j_k_and_t0() {
    let mut m = model();
    m.energy = Some(bead_energy(&mut m, true));
    assert!(generate(&m).is_ok());
    // Missing the ½ c (q·q̇)² term: J says otherwise.
    let mut m = model();
    m.energy = Some(bead_energy(&mut m, false));
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::InconsistentEnergy { .. })
    ));
    // T may not depend on the inputs.
    let mut m = model();
    let t = bead_energy(&mut m, true);
    let u = m.graph.sym(SymbolKind::Input, "u", 0);
    m.energy = Some(m.graph.add(t, u));
    assert!(matches!(
        generate(&m),
        Err(DynamicsError::ForbiddenDependency { what: "T", .. })
    ));
}

/// `RustOptions::lanes` (off by default) appends the lane items to the unchanged model code;
/// `lanes_only` emits them alone; both parse as Rust, and the lane kernel reads parameters and
/// inputs as lanes. (Without the option `Lanes` appears only in the column form of
/// `rhs_jacobian`, which computes four columns at a time.)
#[test]
fn lane_kernels_are_opt_in_and_appended() {
    let plain = generate(&model()).unwrap();
    assert!(!plain.code.contains("LaneSystem") && !plain.code.contains("BeadLanes"));
    let lanes = RustOptions {
        lanes: true,
        ..RustOptions::default()
    };
    let with = generate_with(&model(), &lanes).unwrap();
    assert!(with.code.starts_with(&plain.code));
    let extra = &with.code[plain.code.len()..];
    for item in [
        "pub struct BeadLanes<const L: usize>",
        "pub struct BeadLaneInputs<const L: usize>",
        "pub u: [::cayley_runtime::ensemble::Lanes<L>; 3],",
        "impl<const L: usize> ::cayley_runtime::ensemble::LaneSystem<6, L> for BeadLanes<L>",
        "fn rhs_fused<F: ::cayley_runtime::fma::Fma, const L: usize>(",
        "fn rhs_unfused<const L: usize>(",
    ] {
        assert!(extra.contains(item), "missing: {item}");
    }
    syn::parse_file(&with.code).unwrap();
    let only = generate_with(
        &model(),
        &RustOptions {
            lanes_only: true,
            ..RustOptions::default()
        },
    )
    .unwrap();
    assert!(!only.code.contains("OdeSystem<6> for Bead"));
    assert!(only.code.contains("LaneSystem<6, L> for BeadLanes<L>"));
    syn::parse_file(&only.code).unwrap();
}

/// With the implicit mode `rhs_jacobian` runs in its column form: the scalar kernel
/// `rhs_jacobian_inputs`, the pivot check, then `rhs_jacobian_columns`, which computes E by a
/// tangent body where a group has coordinate columns with an E and whose column body runs once per
/// group of four columns (three for the wheels' 12 columns, each storing the six dynamic rows and
/// copying the six kinematic rows), fused and unfused, straight-line (no loop). The scalar program
/// stays the C kernel's.
#[test]
fn rhs_jacobian_runs_four_columns_at_a_time() {
    let text = include_str!("../../../models/models/wheels.toml");
    let model = cayley_codegen::model::lower_model_str(text, "wheels.toml").expect("model");
    let gen = generate(&model).expect("generated");
    let code = &gen.code;
    let method = &code[code.find("pub fn rhs_jacobian(").expect("the method")..];
    let method = &method[..method.find("Ok(())").expect("its end")];
    let inputs = method
        .find("rhs_jacobian_inputs(")
        .expect("the inputs kernel");
    let check = method.find("check_pivots(").expect("the pivot check");
    let columns = method
        .find("rhs_jacobian_columns(")
        .expect("the column kernel");
    assert!(inputs < check && check < columns, "{method}");
    // The packed rows per group: K, U and P (six each); E comes from the lane kernel's own
    // tangent body, for the wheels only in group 0 (the CRPs: the wheel angles are cyclic, so
    // their columns have no E); H_v from two tangent bodies (h depends on all six velocities),
    // evaluated once before the groups and kept opaque.
    for (g, off) in [(0, 0), (1, 18), (2, 36)] {
        for body in ["fused::<F, 4", "unfused::<4"] {
            let call = format!("let w = rhs_jacobian_column_{body}, {off}>(a, &e, &hv);");
            assert_eq!(code.matches(&call).count(), 1, "group {g}: {call}");
        }
    }
    for hv in [
        "let hv = ::core::hint::black_box([rhs_jacobian_hv0_fused::<F, 4>(a), rhs_jacobian_hv1_fused::<F, 4>(a)]);",
        "let hv = ::core::hint::black_box([rhs_jacobian_hv0_unfused::<4>(a), rhs_jacobian_hv1_unfused::<4>(a)]);",
    ] {
        assert_eq!(code.matches(hv).count(), 1, "{hv}");
    }
    let first = |s: &str| code.find(s).expect(s);
    assert!(first("let hv = ") < first("let e = rhs_jacobian_e0_fused"));
    for e in [
        "let e = rhs_jacobian_e0_fused::<F, 4>(a);",
        "let e = rhs_jacobian_e0_unfused::<4>(a);",
    ] {
        assert_eq!(code.matches(e).count(), 1, "{e}");
    }
    let zero = "let e = [::cayley_runtime::ensemble::Lanes::<4>::ZERO; 6];";
    assert_eq!(code.matches(zero).count(), 2 * 2);
    let tangent = &code[code
        .find("fn rhs_jacobian_e0_fused")
        .expect("the tangent body")..];
    let tangent = &tangent[..tangent.find("\n    }\n").expect("its end")];
    assert!(tangent.contains("Lanes::<L>::unit(0)"), "{tangent}");
    // Per body and group: six dynamic rows stored, six kinematic rows copied.
    assert_eq!(code.matches(".copy_from_slice(&w[").count(), 2 * 3 * 6);
    assert_eq!(code.matches(".copy_from_slice(&a[").count(), 2 * 3 * 6);
    let body = &code[code.find("fn rhs_jacobian_column_fused").expect("the body")..];
    let body = &body[..body.find("\n    }\n").expect("its end")];
    assert!(
        !body.contains(" in 0..") && !body.contains("loop {") && !body.contains("while "),
        "{body}"
    );
    assert!(body.contains("lane_fma::<F, L>("), "{body}");
    assert!(body.contains("Lanes::<L>::splat(hv[1]["), "{body}");
    let c = gen.c_files("wheels").expect("C");
    assert!(c.source.contains("cayley_wheels_rhs_jacobian("));
    assert!(!c.source.contains("columns"));
}
