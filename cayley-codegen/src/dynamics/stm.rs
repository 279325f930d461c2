//! The variational equations of a model (issue 12): the `OdeJacobian` implementation of the
//! model type and the systems `FooWithStm` (Cayley state [q; ω]) and `FooLagrangeWithStm`
//! (Lagrange state [q; q̇]) on z = [y; vec(Φ)], E = D + D², Φ row-major, Φ̇ = F(t, y) Φ.
//!
//! - The ẏ part is the model's own `rhs` / `lagrange_rhs` (the same code, so the state part is
//!   bit-identical to the plain system's), F its `rhs_jacobian` / `lagrange_jacobian`.
//! - The product F·Φ is one straight-line kernel per system (`rhs_stm_product`,
//!   `lagrange_stm_product`): F's structural zeros are skipped and its constant entries folded
//!   (the [0 | I] rows of the Lagrange Jacobian are copies of Φ's velocity rows). The Rust
//!   kernel computes four columns of Φ per `Lanes<4>` with two accumulators per output
//!   ([`lane_product`]; in the STM orbit it took 13.7 % of the time as the scalar program,
//!   9.0 % so); the C kernel is the same product as a program on its own small DAG, fused and
//!   split into parts like every kernel.
//! - The state map (only for models with `angles` / `mrp` declarations) carries Φ along:
//!   Φ ← (∂map/∂y) Φ. The map acts on (q, q̇) — angles wrapped (Jacobian I), MRP blocks
//!   switched to their shadow sets (Jacobian [[P, 0], [R, P]],
//!   `cayley_runtime::variational::mrp_shadow_stm`) — and for the Cayley state ω = A(q)⁻¹q̇ is
//!   recomputed at the mapped q, so there ∂map/∂y = L(y′)⁻¹ · ∂(q′, q̇′)/∂(q, q̇) · L(y) with
//!   L(y) = ∂(q, q̇)/∂(q, ω) = [[I, 0], [∂(Aω)/∂q, A]], the kinematic rows of `rhs_jacobian`
//!   (`cayley_to_lagrange_stm`, `lagrange_to_cayley_stm`; A⁻¹ through `omega_from_qdot`).
//!   Even a bare angle wrap is not the identity on [q; ω]: A(q) is not 2π-periodic.

use proc_macro2::{Ident, Literal, TokenStream};
use quote::quote;

use crate::emit::rust::{emit_prepared, fma_program, RustOptions};
use crate::emit::{Access, Annotations, FunctionSpec, OutputBlock, Param, ParamType};
use crate::expr::{Graph, Id, Symbol, SymbolKind};
use crate::model::SymbolicModel;
use crate::program::{OpCounts, Program};

use super::code::FunctionReport;
use super::jacobian::Jacobians;
use super::DynamicsError;

/// What the STM adds to a model's file.
pub(super) struct StmItems {
    /// The product kernels (text for the kernel module).
    pub(super) kernels: Vec<String>,
    /// The outer items: the two `…WithStm` types and their impls.
    pub(super) items: TokenStream,
    /// The product kernels' reports.
    pub(super) reports: Vec<FunctionReport>,
    /// The product kernels for the C emitter.
    pub(super) c_kernels: Vec<(Program, FunctionSpec, Annotations)>,
}

impl StmItems {
    /// Appends the kernels and reports to the file's and returns the outer items.
    pub(super) fn into_parts(
        self,
        kernels: &mut Vec<String>,
        reports: &mut Vec<FunctionReport>,
        c_kernels: &mut Vec<(Program, FunctionSpec, Annotations)>,
    ) -> TokenStream {
        kernels.extend(self.kernels);
        reports.extend(self.reports);
        c_kernels.extend(self.c_kernels);
        self.items
    }
}

/// The model type's visibility as tokens (`pub`, `pub(crate)` or nothing).
pub(super) fn visibility(model: &SymbolicModel) -> TokenStream {
    match model.vis {
        crate::model::Visibility::Public => quote!(pub),
        crate::model::Visibility::Crate => quote!(pub(crate)),
        crate::model::Visibility::Private => quote!(),
    }
}

const R_PRODUCT: &str = "Φ̇ = F Φ unrolled (F = ∂ẏ/∂y, Φ row-major in z[D..]), F's structural \
zeros skipped and its constant entries folded";

/// Everything the Jacobians and the STM add to a model's file: with the Jacobians, the
/// `OdeJacobian` impl and (with [`RustOptions::stm`]) [`stm_items`]; nothing without them.
pub(super) fn model_items(
    g: &Graph,
    model: &SymbolicModel,
    jac: Option<&Jacobians>,
    opts: &RustOptions,
    (ty, kmod): (&Ident, &Ident),
) -> Result<StmItems, DynamicsError> {
    let Some(jac) = jac else {
        return Ok(StmItems {
            kernels: Vec::new(),
            items: TokenStream::new(),
            reports: Vec::new(),
            c_kernels: Vec::new(),
        });
    };
    let jac_impl = ode_jacobian_impl(ty, model.q.len());
    if !opts.stm {
        return Ok(StmItems {
            kernels: Vec::new(),
            items: jac_impl,
            reports: Vec::new(),
            c_kernels: Vec::new(),
        });
    }
    let mut items = stm_items(g, model, jac, opts, ty, kmod)?;
    let stm = items.items;
    items.items = quote!(#jac_impl #stm);
    Ok(items)
}

/// `impl ::cayley_runtime::OdeJacobian<D> for Ty` through `rhs_jacobian`.
fn ode_jacobian_impl(ty: &Ident, m: usize) -> TokenStream {
    let d = Literal::usize_unsuffixed(2 * m);
    quote! {
        impl ::cayley_runtime::OdeJacobian<#d> for #ty {
            /// ∂ẏ/∂y of the fast right-hand side: [`Self::rhs_jacobian`].
            fn jacobian(&self, t: f64, y: &[f64; #d], jac: &mut [[f64; #d]; #d]) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {
                #ty::rhs_jacobian(self, t, y, jac)
            }
        }
    }
}

/// A product kernel: its Rust text, unfused and fused operation counts, and the program and
/// spec (for the C emitter).
struct ProductKernel {
    text: String,
    ops: OpCounts,
    fused: Option<OpCounts>,
    program: Program,
    spec: FunctionSpec,
}

/// The product kernel `dzdt[D + i*D + j] = Σ_k F_ik z[D + k*D + j]` of the D × D Jacobian
/// `entries` (row-major ids on `g`).
fn product_kernel(
    g: &Graph,
    entries: &[Id],
    d: usize,
    name: &str,
    opts: &RustOptions,
) -> Result<ProductKernel, String> {
    let e = d + d * d;
    let mut pg = Graph::new();
    let phi: Vec<Id> = (0..d * d)
        .map(|i| pg.sym(SymbolKind::Aux, "stm_phi", i as u32))
        .collect();
    // F's entries on the product graph: None for a structural zero, a constant or a symbol.
    let f: Vec<Option<Result<f64, Id>>> = entries
        .iter()
        .enumerate()
        .map(|(i, &id)| match g.as_const(id) {
            Some(0.0) => None,
            Some(c) => Some(Ok(c)),
            None => Some(Err(pg.sym(SymbolKind::Aux, "stm_f", i as u32))),
        })
        .collect();
    let mut roots = Vec::with_capacity(d * d);
    let mut blocks = Vec::with_capacity(d);
    for i in 0..d {
        for j in 0..d {
            let mut terms = Vec::new();
            for k in 0..d {
                match f[i * d + k] {
                    None => {}
                    Some(Ok(c)) => terms.push((phi[k * d + j], c)),
                    Some(Err(s)) => terms.push((pg.mul(s, phi[k * d + j]), 1.0)),
                }
            }
            roots.push(pg.linear_combination(0.0, &terms));
        }
        blocks.push(OutputBlock {
            equation: format!("dPhi/dt row {i} = F[{i}] Phi"),
            targets: (0..d)
                .map(|j| Access::Index {
                    base: "dzdt".into(),
                    index: d + i * d + j,
                })
                .collect(),
        });
    }
    let program = Program::build(&pg, &roots);
    let used = program.inputs();
    let f_used = used.iter().any(|s| s.name == "stm_f");
    let (f_name, z_name) = (
        if f_used { "f" } else { "_f" },
        if used.iter().any(|s| s.name == "stm_phi") {
            "z"
        } else {
            "_z"
        },
    );
    let mut inputs: Vec<(Symbol, Access)> = (0..d * d)
        .map(|i| {
            (
                Symbol::new(SymbolKind::Aux, "stm_phi", i as u32),
                Access::Index {
                    base: z_name.into(),
                    index: d + i,
                },
            )
        })
        .collect();
    inputs.extend((0..d * d).map(|i| {
        (
            Symbol::new(SymbolKind::Aux, "stm_f", i as u32),
            Access::Index2 {
                base: f_name.into(),
                row: i / d,
                col: i % d,
            },
        )
    }));
    let spec = FunctionSpec {
        name: name.to_string(),
        doc: vec![
            "The variational part of the augmented right-hand side: dz/dt[D..] = F Φ.".into(),
            String::new(),
            format!("Route: {R_PRODUCT}."),
        ],
        params: vec![
            Param::input(f_name, ParamType::Matrix(d, d)),
            Param::input(z_name, ParamType::Array(e)),
            Param::output("dzdt", ParamType::Array(e)),
        ],
        ret: None,
        blocks,
        inputs,
    };
    let opts = RustOptions {
        fma: true,
        public: true,
        allow_lints: false,
        ..opts.clone()
    };
    let fused = fma_program(&program, &opts);
    // The Rust kernel is the product on lanes (one function, so only up to a fixed size; a larger
    // one is the scalar program split into parts); the scalar program is the C kernel's.
    let text = match lane_product(&f, d, name, (f_name, z_name)) {
        (text, statements) if statements <= super::columns::MAX_BODY => text,
        _ => emit_prepared(&program, fused.as_ref(), &spec, &opts).map_err(|e| e.to_string())?,
    };
    Ok(ProductKernel {
        text,
        ops: program.op_counts(),
        fused: fused.map(|f| f.op_counts()),
        program,
        spec,
    })
}

/// The Rust product kernel `name` on lanes: for row i of F and each group of four columns of Φ
/// (two for the last group when D is not a multiple of four), the terms F_ik Φ[k][cols] of F's
/// nonzero entries summed in two accumulators — even and odd terms, added at the end — which
/// halves the chain of dependent multiply-adds an output waits for. `F::fma` in every lane (the
/// fused body with FMA, separate operations without). `f` is F's entries on the product graph
/// (`None` a structural zero, `Ok(c)` a constant), `names` the parameters' names. Returns the
/// text and its number of statements (`let` bindings).
fn lane_product(
    f: &[Option<Result<f64, Id>>],
    d: usize,
    name: &str,
    names: (&str, &str),
) -> (String, usize) {
    use crate::emit::print::{push_line, Syntax};
    let (f_name, z_name) = names;
    let e = d + d * d;
    let args = format!("{}Args", crate::emit::rust::camel(name));
    let mut s = String::new();
    let l = |s: &mut String, i: usize, t: &str| push_line(s, i, t);
    l(
        &mut s,
        0,
        "/// The variational part of the augmented right-hand side: dz/dt[D..] = F Φ.",
    );
    l(&mut s, 0, "///");
    l(&mut s, 0, &format!("/// Route: {R_PRODUCT}; four columns of Φ per `Lanes<4>`, two accumulators per output."));
    let params =
        format!("{f_name}: &[[f64; {d}]; {d}], {z_name}: &[f64; {e}], dzdt: &mut [f64; {e}]");
    l(&mut s, 0, &format!("pub fn {name}({params}) {{"));
    l(
        &mut s,
        4,
        &format!("::cayley_runtime::fma::run({args} {{ {f_name}, {z_name}, dzdt }})"),
    );
    l(&mut s, 0, "}");
    s.push('\n');
    l(
        &mut s,
        0,
        &format!("/// The arguments of [`{name}`], as a kernel for `cayley_runtime::fma::run`."),
    );
    l(&mut s, 0, &format!("struct {args}<'a> {{"));
    l(&mut s, 4, &format!("{f_name}: &'a [[f64; {d}]; {d}],"));
    l(&mut s, 4, &format!("{z_name}: &'a [f64; {e}],"));
    l(&mut s, 4, &format!("dzdt: &'a mut [f64; {e}],"));
    l(&mut s, 0, "}");
    s.push('\n');
    l(
        &mut s,
        0,
        &format!("impl ::cayley_runtime::fma::Kernel for {args}<'_> {{"),
    );
    l(&mut s, 4, "type Output = ();");
    l(&mut s, 4, "#[inline(always)]");
    l(&mut s, 4, "fn run<F: ::cayley_runtime::fma::Fma>(self) {");
    let head = s;
    let mut s = String::new();
    l(
        &mut s,
        8,
        &format!("let {args} {{ {f_name}, {z_name}, dzdt }} = self;"),
    );
    let groups: Vec<(usize, usize)> = (0..d).step_by(4).map(|lo| (lo, (d - lo).min(4))).collect();
    for i in 0..d {
        for &(lo, w) in &groups {
            let terms: Vec<(usize, String)> = (0..d)
                .filter_map(|k| {
                    let coef = match f[i * d + k] {
                        None => return None,
                        Some(Ok(c)) => crate::emit::print::Rust.number(c),
                        Some(Err(_)) => format!("{f_name}[{i}][{k}]"),
                    };
                    Some((k, coef))
                })
                .collect();
            let out = d + i * d + lo;
            if terms.is_empty() {
                l(
                    &mut s,
                    8,
                    &format!("Lanes::<{w}>::ZERO.store(dzdt, {out});"),
                );
                continue;
            }
            let mut acc: [Option<String>; 2] = [None, None];
            for (n, (k, coef)) in terms.iter().enumerate() {
                let phi = format!("Lanes::<{w}>::load({z_name}, {})", d + k * d + lo);
                let c = format!("Lanes::<{w}>::splat({coef})");
                let slot = &mut acc[n % 2];
                *slot = Some(match slot.take() {
                    None => format!("{c} * {phi}"),
                    Some(prev) => format!("lane_fma::<F, {w}>({c}, {phi}, {prev})"),
                });
                let var = ["a", "b"][n % 2];
                l(
                    &mut s,
                    8,
                    &format!("let {var} = {};", slot.as_ref().expect("set")),
                );
                *slot = Some(var.to_string());
            }
            let sum = match &acc {
                [Some(_), Some(_)] => "a + b",
                _ => "a",
            };
            l(&mut s, 8, &format!("({sum}).store(dzdt, {out});"));
        }
    }
    l(&mut s, 4, "}");
    l(&mut s, 0, "}");
    let mut text = head;
    let uses = if s.contains("lane_fma::") {
        "use ::cayley_runtime::ensemble::{lane_fma, Lanes};"
    } else {
        "use ::cayley_runtime::ensemble::Lanes;"
    };
    l(&mut text, 8, uses);
    let statements = s.matches("let ").count();
    (text + &s, statements)
}

/// The product kernels, the `…WithStm` types and their impls.
fn stm_items(
    g: &Graph,
    model: &SymbolicModel,
    jac: &Jacobians,
    opts: &RustOptions,
    ty: &Ident,
    kmod: &Ident,
) -> Result<StmItems, DynamicsError> {
    let m = model.q.len();
    let d = 2 * m;
    let mut kernels = Vec::new();
    let mut reports = Vec::new();
    let mut c_kernels = Vec::new();
    let rhs_entries: Vec<Id> = jac
        .rhs_kinematic
        .iter()
        .chain(&jac.rhs_dynamic.entries)
        .copied()
        .collect();
    let lag_entries: Vec<Id> = jac
        .lagrange_kinematic
        .iter()
        .chain(&jac.lagrange_dynamic.entries)
        .copied()
        .collect();
    for (name, entries) in [
        ("rhs_stm_product", &rhs_entries),
        ("lagrange_stm_product", &lag_entries),
    ] {
        let k =
            product_kernel(g, entries, d, name, opts).map_err(|message| DynamicsError::Emit {
                model: model.name.clone(),
                function: name.to_string(),
                message,
            })?;
        kernels.push(k.text);
        reports.push(FunctionReport {
            name,
            route: R_PRODUCT,
            ops: k.ops,
            fused: k.fused,
        });
        c_kernels.push((k.program, k.spec, Annotations::default()));
    }
    let ident = |s: String| {
        syn::parse_str::<Ident>(&s).map_err(|_| DynamicsError::InvalidName {
            model: model.name.clone(),
            name: s,
        })
    };
    let cayley = ident(format!("{}WithStm", model.name))?;
    let lagrange = ident(format!("{}LagrangeWithStm", model.name))?;
    let maps = !(model.angles.is_empty() && model.mrp_blocks.is_empty());
    let (cayley_map, lagrange_map) = if maps {
        (cayley_map(model, m), lagrange_map(model, m))
    } else {
        (TokenStream::new(), TokenStream::new())
    };
    let vis = visibility(model);
    let spec = SystemSpec {
        ty,
        kmod,
        m,
        maps,
        vis,
    };
    let c = spec.system(
        &cayley,
        Route {
            rhs: quote!(rhs),
            jacobian: quote!(rhs_jacobian),
            product: quote!(rhs_stm_product),
            state: "the Cayley state y = [q; ω]",
            map: cayley_map,
            map_doc: "`map_state` maps the state by the model's `map_state` and carries Φ \
                      through the map's Jacobian (see the docs of `map_state`).",
        },
    );
    let l = spec.system(
        &lagrange,
        Route {
            rhs: quote!(lagrange_rhs),
            jacobian: quote!(lagrange_jacobian),
            product: quote!(lagrange_stm_product),
            state: "the Lagrange state y = [q; q̇]",
            map: lagrange_map,
            map_doc: "`map_state` maps the state by the model's `lagrange_map_state` and carries \
                      Φ through the map's Jacobian (see the docs of `map_state`).",
        },
    );
    Ok(StmItems {
        kernels,
        items: quote!(#c #l),
        reports,
        c_kernels,
    })
}

/// The model-wide facts every `…WithStm` type needs.
struct SystemSpec<'a> {
    ty: &'a Ident,
    kmod: &'a Ident,
    m: usize,
    maps: bool,
    /// The model type's visibility (the systems get the same).
    vis: TokenStream,
}

/// What differs between the Cayley and the Lagrange system.
struct Route {
    rhs: TokenStream,
    jacobian: TokenStream,
    product: TokenStream,
    state: &'static str,
    map: TokenStream,
    map_doc: &'static str,
}

impl SystemSpec<'_> {
    /// One `…WithStm` type: struct, `new`/`initial`/`state`/`stm`, `OdeSystem<E>`.
    fn system(&self, name: &Ident, r: Route) -> TokenStream {
        let (ty, kmod, vis) = (self.ty, self.kmod, &self.vis);
        let d = 2 * self.m;
        let (dl, el) = (
            Literal::usize_unsuffixed(d),
            Literal::usize_unsuffixed(d + d * d),
        );
        let Route {
            rhs,
            jacobian,
            product,
            state,
            map,
            map_doc,
        } = r;
        let doc = format!(
            " The variational equations of [`{ty}`] on {state}: the augmented state z = [y; vec(Φ)] \
             of length D + D² = {}, Φ = ∂y(t)/∂y(t0) row-major (`z[D + i*D + j]` = Φ_ij), \
             Φ̇ = F Φ with F = [`{ty}::{jacobian}`]. The ẏ part is [`{ty}::{rhs}`] itself \
             (bit-identical to the plain system); F Φ is unrolled with F's structural zeros \
             skipped. Same layout and associated functions as `cayley_runtime::Variational`.",
            d + d * d
        );
        let map_doc = if self.maps {
            format!(" {map_doc}")
        } else {
            " The model declares no state map, so neither does this system.".to_string()
        };
        let var = quote!(::cayley_runtime::Variational::<#ty, #dl, #el>);
        let vmod = quote!(::cayley_runtime::variational);
        quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #map_doc]
            #[derive(Debug, Clone, Copy, PartialEq, Default)]
            #vis struct #name {
                /// The state-only system.
                pub system: #ty,
            }

            impl #name {
                /// The variational system of `system`.
                pub fn new(system: #ty) -> Self {
                    Self { system }
                }

                /// The augmented initial state [y0; vec(I)]: Φ(t0, t0) = I.
                pub fn initial(y0: &[f64; #dl]) -> [f64; #el] {
                    #var::initial(y0)
                }

                /// The state part y of an augmented state.
                pub fn state(z: &[f64; #el]) -> [f64; #dl] {
                    #var::state(z)
                }

                /// The state transition matrix Φ of an augmented state (row i = ∂y_i(t)/∂y(t0)).
                pub fn stm(z: &[f64; #el]) -> [[f64; #dl]; #dl] {
                    #var::stm(z)
                }
            }

            impl ::cayley_runtime::OdeSystem<#el> for #name {
                /// ẏ by the model's own right-hand side, Φ̇ = F Φ by the unrolled product.
                fn rhs(&self, t: f64, z: &[f64; #el], dzdt: &mut [f64; #el]) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {
                    let y = Self::state(z);
                    let mut dy = [0.0; #dl];
                    self.system.#rhs(t, &y, &mut dy)?;
                    let mut f = [[0.0; #dl]; #dl];
                    self.system.#jacobian(t, &y, &mut f)?;
                    #kmod::#product(&f, z, dzdt);
                    #vmod::write_state(&dy, dzdt);
                    Ok(())
                }
                #map
            }
        }
    }
}

/// `map_state` of `FooWithStm`: the model's map, Φ carried through its Jacobian.
fn cayley_map(model: &SymbolicModel, m: usize) -> TokenStream {
    let ml = Literal::usize_unsuffixed(m);
    let dl = Literal::usize_unsuffixed(2 * m);
    let el = Literal::usize_unsuffixed(2 * m + 4 * m * m);
    let vmod = quote!(::cayley_runtime::variational);
    let q_in = (0..m).map(Literal::usize_unsuffixed);
    let w_in = (m..2 * m).map(Literal::usize_unsuffixed);
    let q1_in = (0..m).map(Literal::usize_unsuffixed);
    // q̇ at the old state, for the MRP blocks' switch Jacobians.
    let qd0 = if model.mrp_blocks.is_empty() {
        quote!()
    } else {
        quote! {
            let q0 = [#(y0[#q_in]),*];
            let w0 = [#(y0[#w_in]),*];
            let qd0 = self.system.qdot_from_omega(&q0, &w0);
        }
    };
    let blocks = model.mrp_blocks.iter().map(|b| {
        let [a, b2, c] = b.map(Literal::usize_unsuffixed);
        quote! {
            #vmod::mrp_shadow_stm::<#ml, #dl>(&[q0[#a], q0[#b2], q0[#c]], &[qd0[#a], qd0[#b2], qd0[#c]], [#a, #b2, #c], &mut phi);
        }
    });
    quote! {
        /// The model's [state map](::cayley_runtime::OdeSystem::map_state) on the state part,
        /// and Φ ← (∂map/∂y) Φ: Φ turned into Φ of [q; q̇] through the kinematic rows of
        /// `rhs_jacobian` at the old state, through the chart change of (q, q̇) (angles: the
        /// identity; each switched MRP block: the shadow set's Jacobian), and back to [q; ω]
        /// at the mapped state (A⁻¹ by `omega_from_qdot`). Maps nothing if a Jacobian cannot be
        /// evaluated (never at a state an integrator accepted).
        fn map_state(&self, t: f64, z: &mut [f64; #el]) -> bool {
            let y0 = Self::state(z);
            let mut y1 = y0;
            if !self.system.map_state(t, &mut y1) {
                return false;
            }
            let mut f0 = [[0.0; #dl]; #dl];
            let mut f1 = [[0.0; #dl]; #dl];
            if self.system.rhs_jacobian(t, &y0, &mut f0).is_err()
                || self.system.rhs_jacobian(t, &y1, &mut f1).is_err()
            {
                return false;
            }
            let q1 = [#(y1[#q1_in]),*];
            #qd0
            let mut phi = Self::stm(z);
            #vmod::cayley_to_lagrange_stm::<#ml, #dl>(&f0, &mut phi);
            #(#blocks)*
            #vmod::lagrange_to_cayley_stm::<#ml, #dl>(&f1, |v| self.system.omega_from_qdot(&q1, v), &mut phi);
            *z = #vmod::pack(&y1, &phi);
            true
        }
    }
}

/// `map_state` of `FooLagrangeWithStm`: `lagrange_map_state`, Φ carried through its Jacobian.
fn lagrange_map(model: &SymbolicModel, m: usize) -> TokenStream {
    let ml = Literal::usize_unsuffixed(m);
    let dl = Literal::usize_unsuffixed(2 * m);
    let el = Literal::usize_unsuffixed(2 * m + 4 * m * m);
    let vmod = quote!(::cayley_runtime::variational);
    let blocks = model.mrp_blocks.iter().map(|b| {
        let [a, b2, c] = b.map(Literal::usize_unsuffixed);
        let [av, bv, cv] = b.map(|i| Literal::usize_unsuffixed(m + i));
        quote! {
            #vmod::mrp_shadow_stm::<#ml, #dl>(&[y0[#a], y0[#b2], y0[#c]], &[y0[#av], y0[#bv], y0[#cv]], [#a, #b2, #c], &mut phi);
        }
    });
    let phi_mut = if model.mrp_blocks.is_empty() {
        quote!()
    } else {
        quote!(mut)
    };
    quote! {
        /// The model's `lagrange_map_state` on the state part, and Φ ← (∂map/∂y) Φ (angles:
        /// the identity; each switched MRP block: the shadow set's Jacobian on its s and ṡ rows).
        fn map_state(&self, t: f64, z: &mut [f64; #el]) -> bool {
            let y0 = Self::state(z);
            let mut y1 = y0;
            if !self.system.lagrange_map_state(t, &mut y1) {
                return false;
            }
            let #phi_mut phi = Self::stm(z);
            #(#blocks)*
            *z = #vmod::pack(&y1, &phi);
            true
        }
    }
}

#[cfg(test)]
mod tests {
    /// The Rust product is on lanes for a product of up to [`MAX_BODY`](super::super::columns)
    /// statements, whatever the part size (the part size never changes what code computes),
    /// and the scalar program split into parts beyond (a dense 30 × 30 F: 30 rows × 8 groups ×
    /// 30 terms).
    #[test]
    fn the_lane_product_is_bounded_and_independent_of_the_part_size() {
        use crate::expr::{Graph, SymbolKind};
        let product = |d: usize, parts: usize| {
            let mut g = Graph::new();
            let entries: Vec<_> = (0..d * d)
                .map(|i| g.sym(SymbolKind::Aux, "f", i as u32))
                .collect();
            let opts = crate::emit::rust::RustOptions {
                max_instrs_per_fn: parts,
                ..Default::default()
            };
            super::product_kernel(&g, &entries, d, "rhs_stm_product", &opts)
                .expect("a product")
                .text
        };
        for parts in [40, 1500] {
            let small = product(6, parts);
            assert!(small.contains("Lanes::<4>::load(z, 6)"), "{small}");
            assert!(small.contains("Lanes::<2>::load(z, 10)"));
            assert!(!small.contains("_part0"));
        }
        let large = product(30, 1500);
        assert!(!large.contains("Lanes::<"));
        assert!(large.contains("fn rhs_stm_product_fused_part0<"));
    }

    use crate::dynamics::jacobian::tests::{kernel, run};
    use crate::dynamics::tests::{fixture, squashed};
    use crate::emit::Access;

    /// `rhs_stm_product` (interpreted) is F·Φ: with F the Jacobian at a state (its constant
    /// entries are folded into the kernel) and a Φ of distinct entries, every dzdt[D + i·D + j]
    /// is written once and equals Σ_k F_ik Φ_kj; dzdt[..D] is not written.
    #[test]
    fn the_product_kernel_is_f_times_phi() {
        let (_, gen) = fixture("rigid_mrp");
        let d = 6;
        let y = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6];
        let f = run(&gen, "rhs_jacobian", &y, d, false);
        let z: Vec<f64> = (0..d + d * d).map(|i| 0.37 - 0.11 * i as f64).collect();
        for name in ["rhs_stm_product", "lagrange_stm_product"] {
            let f = if name == "rhs_stm_product" {
                f.clone()
            } else {
                run(&gen, "lagrange_jacobian", &y, d, false)
            };
            let (p, spec) = kernel(&gen, name);
            let inputs: Vec<f64> = p
                .inputs()
                .iter()
                .map(
                    |s| match &spec.inputs.iter().find(|(x, _)| x == s).expect("input").1 {
                        Access::Index { index, .. } => z[*index],
                        Access::Index2 { row, col, .. } => f[*row][*col],
                        a => panic!("{a:?}"),
                    },
                )
                .collect();
            let out = p.eval_inputs_with(&inputs, false);
            let mut dzdt = vec![None; d + d * d];
            for (v, t) in out.iter().zip(spec.blocks.iter().flat_map(|b| &b.targets)) {
                let Access::Index { base, index } = t else {
                    panic!("{t:?}")
                };
                assert_eq!(base, "dzdt");
                assert!(dzdt[*index].replace(*v).is_none(), "dzdt[{index}] twice");
            }
            assert!(dzdt[..d].iter().all(Option::is_none));
            for i in 0..d {
                for j in 0..d {
                    let want: f64 = (0..d).map(|k| f[i][k] * z[d + k * d + j]).sum();
                    let scale: f64 = (0..d).map(|k| (f[i][k] * z[d + k * d + j]).abs()).sum();
                    let got = dzdt[d + i * d + j].expect("written");
                    assert!(
                        (got - want).abs() <= 1e-14 * scale.max(1e-300),
                        "{name}: dPhi[{i}][{j}] = {got}, F Phi gives {want}"
                    );
                }
            }
        }
    }

    /// The `…WithStm` types' maps: the product kernels are public (the types call them from
    /// outside the kernel module) whatever the caller's `public`, both maps take the D + D² = 42
    /// components, the Jacobians of the map are D × D (D = 2M = 6), and each switched MRP
    /// block's shadow-set Jacobian is applied with M and D.
    #[test]
    fn the_stm_maps_are_sized_by_the_state() {
        let (model, gen) = fixture("rigid_mrp");
        let private = crate::emit::rust::RustOptions {
            public: false,
            ..Default::default()
        };
        let private = crate::dynamics::generate_with(&model, &private).expect("generates");
        for code in [&gen.code, &private.code] {
            let code = squashed(code);
            for f in ["rhs_stm_product", "lagrange_stm_product"] {
                assert!(
                    code.contains(&format!(
                        "pubfn{f}(f:&[[f64;6];6],z:&[f64;42],dzdt:&mut[f64;42])"
                    )),
                    "{f} is not public"
                );
            }
        }
        let code = squashed(&gen.code);
        assert_eq!(
            code.matches("fnmap_state(&self,t:f64,z:&mut[f64;42])->bool")
                .count(),
            2
        );
        // On lanes under the FMA dispatch (D = 6: a group of four columns and one of two), and
        // without lint attributes of their own (the kernel module has one), whatever the
        // caller's `fma` and `allow_lints` (the defaults: false and true).
        for f in ["rhs_stm_product", "lagrange_stm_product"] {
            let args = crate::emit::rust::camel(f);
            assert!(code.contains(&format!(
                "::cayley_runtime::fma::run({args}Args{{f,z,dzdt}})"
            )));
            assert!(code.contains("(a+b).store(dzdt,6);") || code.contains("(a).store(dzdt,6);"));
            assert!(code.contains("Lanes::<2>::load(z,10)"));
            assert!(
                code.contains(&format!("accumulatorsperoutput.pubfn{f}(")),
                "{f}: an attribute between its docs and its signature"
            );
        }
        assert!(code.contains("letmutf0=[[0.0;6];6];letmutf1=[[0.0;6];6];"));
        assert!(code.contains(
            "mrp_shadow_stm::<3,6,>(&[q0[0],q0[1],q0[2]],&[qd0[0],qd0[1],qd0[2]],[0,1,2],&mutphi);"
        ));
        assert!(code.contains(
            "mrp_shadow_stm::<3,6,>(&[y0[0],y0[1],y0[2]],&[y0[3],y0[4],y0[5]],[0,1,2],&mutphi);"
        ));
    }
}
