//! The lane kernels of a model's fast `rhs` and of its Lagrange form `lagrange_rhs`
//! ([`RustOptions::lanes`]): the same straight-line programs evaluated on L states at once, in
//! structure-of-arrays form.
//!
//! For a model `Foo` with state length D = 2M it emits
//!
//! - `FooLaneParams<const L: usize>` and `FooLaneInputs<L>`: every parameter and input as
//!   `cayley_runtime::ensemble::Lanes<L>` (arrays of them for vectors and matrices), one sample
//!   per lane, and `FooLanes<L> { params, inputs }` with `set_lane(k, &Foo)`, `from_models`;
//! - `FooLanes::rhs_lanes` and `impl cayley_runtime::ensemble::LaneSystem<D, L>`: the kernel on
//!   `[Lanes<L>; D]` (y = [q; ω] per lane), the LDLᵀ pivots checked lane by lane
//!   (`ensemble::check_pivots`, a failing lane gets its own `RhsError::NotPositiveDefinite`);
//!   the kernel writes into the caller's `dydt` and returns `ensemble::pivots_positive` of its
//!   pivots, computed inside its FMA body, so that the lane-by-lane check runs only when a pivot
//!   failed (returning the derivative by value, and checking the pivots in the non-inlined
//!   caller, cost a `memcpy` and scalar comparisons per evaluation: about a tenth of a
//!   lockstep run's instructions);
//! - `FooLanes::lagrange_rhs_lanes` and `FooLagrangeLanes<L>(FooLanes<L>)`, whose `LaneSystem`
//!   is the ordinary Lagrange form (y = [q; q̇] per lane), with the same pivot check;
//! - a module `foo_lane_kernels` with the kernels: the programs of `rhs` and `lagrange_rhs` (the
//!   same roots, so the same instructions in the same order) printed through [`LaneSyntax`] —
//!   every operand a `Lanes<L>`, constants splatted, elementary functions and multiply-adds
//!   elementwise — each as a fused body generic over `F: Fma` and an unfused body, dispatched by
//!   `cayley_runtime::fma::run_lanes` like the scalar kernel (hardware FMA and AVX2 detected at
//!   run time and enabled in the caller the fused body is inlined into, where LLVM vectorizes the
//!   elementwise loops), with one more body compiled for AVX-512F where the CPU has it. For a
//!   reader the bodies have what the scalar kernels have: the named view of the state
//!   (`let [q0, …, w0, …] = *y;` or `[q0, …, qd0, …]` under comments naming the coordinates)
//!   and a comment above each instruction that computes a named quantity (the scalar labels:
//!   `let` quantities, J entries, pivots, h, q̈).
//!
//! Each lane therefore computes the scalar kernel's operations on its own values, and its result
//! is the scalar result bit for bit under the same FMA policy (tested in `cayley-models`). The
//! faithful Table 2 assembly `rhs_table2` has no lane kernel: it is the cross-check of the fast
//! route (algebraically equal, about three times its operations), not a route to run ensembles
//! on.
//!
//! With [`RustOptions::lanes_only`] the file holds only these items; it is meant to be included
//! into a module where the model's own type `Foo` (from the macro or another file of the same
//! model) is in scope.

use crate::emit::print::{push_line, Printer, Rust, Syntax};
use crate::emit::rust::{header as file_header, indent, push_allow, push_view, RustOptions};
use crate::emit::{view_reads, viewed_accesses, Access, EmitError, View};
use crate::expr::{Func, Symbol, SymbolKind};
use crate::model::{Decl, Shape, SymbolicModel};
use crate::program::Program;

use super::code::stacked_view;
use super::equations::{Equations, OMEGA};
use super::labels::Labeler;
use super::DynamicsError;

/// The Rust syntax of lane kernels: values are `Lanes<L>`.
pub struct LaneSyntax;

impl Syntax for LaneSyntax {
    fn number(&self, v: f64) -> String {
        format!("Lanes::<L>::splat({})", Rust.number(v))
    }

    fn func(&self, f: Func) -> &'static str {
        match f {
            Func::Sqrt => "Lanes::sqrt",
            Func::Sin => "Lanes::sin",
            Func::Cos => "Lanes::cos",
            Func::Tan => "Lanes::tan",
            Func::Asin => "Lanes::asin",
            Func::Acos => "Lanes::acos",
            Func::Atan => "Lanes::atan",
            Func::Sinh => "Lanes::sinh",
            Func::Cosh => "Lanes::cosh",
            Func::Tanh => "Lanes::tanh",
            Func::Exp => "Lanes::exp",
            Func::Ln => "Lanes::ln",
        }
    }

    fn atan2(&self) -> &'static str {
        "Lanes::atan2"
    }

    fn fma(&self) -> &'static str {
        "lane_fma::<F, L>"
    }

    fn binding(&self) -> &'static str {
        "let "
    }

    fn comment(&self, text: &str) -> String {
        Rust.comment(text)
    }

    fn access(&self, a: &Access, deref: bool) -> Result<String, EmitError> {
        Rust.access(a, deref)
    }
}

/// The lane type of a declaration (`lanes`: the path of `Lanes`).
fn lane_type(shape: Shape, lanes: &str) -> String {
    match shape {
        Shape::Scalar => format!("{lanes}<L>"),
        Shape::Vector(n) => format!("[{lanes}<L>; {n}]"),
        Shape::Matrix(r, c) => format!("[[{lanes}<L>; {c}]; {r}]"),
    }
}

/// The access of element `e` of a declaration passed as `arg`.
fn decl_access(arg: &str, shape: Shape, e: usize) -> Access {
    match shape {
        Shape::Scalar => Access::Scalar(arg.to_string()),
        Shape::Vector(_) => Access::Index {
            base: arg.to_string(),
            index: e,
        },
        Shape::Matrix(_, c) => Access::Index2 {
            base: arg.to_string(),
            row: e / c,
            col: e % c,
        },
    }
}

/// The kernel's parameters: `(name, type, call argument in the wrapper)`, in the scalar
/// kernel's order (state, t, parameters, inputs, pivots), and the access of every program input.
struct Signature {
    params: Vec<(String, String, String)>,
    accesses: Vec<Access>,
}

fn signature(
    model: &SymbolicModel,
    eqs: &Equations,
    program: &Program,
    second: SymbolKind,
) -> Signature {
    let g = &eqs.g;
    let m = model.q.len();
    let used = program.inputs();
    let mut params = vec![(
        "y".to_string(),
        format!("&[Lanes<L>; {}]", 2 * m),
        "y".to_string(),
    )];
    let mut map: Vec<(Symbol, Access)> = Vec::new();
    for i in 0..m {
        if let Some(s) = g.as_symbol(model.q[i]) {
            map.push((s.clone(), decl_access("y", Shape::Vector(2 * m), i)));
        }
        let velocity = if second == SymbolKind::Velocity {
            g.as_symbol(model.qdot[i]).cloned()
        } else {
            Some(Symbol::new(SymbolKind::QuasiVelocity, OMEGA, i as u32))
        };
        if let Some(v) = velocity {
            map.push((v, decl_access("y", Shape::Vector(2 * m), m + i)));
        }
    }
    if let Some(time) = g.as_symbol(model.t) {
        if used.contains(time) {
            params.push(("t".into(), "Lanes<L>".into(), "t".into()));
            map.push((time.clone(), Access::Scalar("t".into())));
        }
    }
    for (kind, decls, prefix, field) in [
        (SymbolKind::Param, &model.params, "par_", "params"),
        (SymbolKind::Input, &model.inputs, "inp_", "inputs"),
    ] {
        for Decl { name, shape } in decls.iter() {
            if !used.iter().any(|s| s.kind == kind && s.name == *name) {
                continue;
            }
            let arg = format!("{prefix}{name}");
            let (ty, call) = match shape {
                Shape::Scalar => (lane_type(*shape, "Lanes"), format!("self.{field}.{name}")),
                _ => (
                    format!("&{}", lane_type(*shape, "Lanes")),
                    format!("&self.{field}.{name}"),
                ),
            };
            params.push((arg.clone(), ty, call));
            for e in 0..shape.len() {
                map.push((
                    Symbol::new(kind, name, e as u32),
                    decl_access(&arg, *shape, e),
                ));
            }
        }
    }
    params.push((
        "pivots".into(),
        format!("&mut [Lanes<L>; {m}]"),
        "&mut pivots".into(),
    ));
    // The derivative is written in place: returned by value, the optimized build copied it
    // (`memcpy`, 8·D·L bytes) out of the kernel on every evaluation.
    params.push((
        "out".into(),
        format!("&mut [Lanes<L>; {}]", 2 * m),
        "dydt".into(),
    ));
    let accesses = used
        .iter()
        .map(|s| {
            map.iter()
                .find(|(k, _)| k == s)
                .map_or_else(|| Access::Scalar("unbound".into()), |(_, a)| a.clone())
        })
        .collect();
    Signature { params, accesses }
}

/// The body of a lane kernel of `program` (the view of `y`, the instructions with the comments
/// naming what they compute, then `out` and `pivots` stores).
fn push_body(
    out: &mut String,
    program: &Program,
    accesses: &[Access],
    view: &View,
    labels: &[Option<String>],
    d: usize,
) -> Result<(), EmitError> {
    let views = std::slice::from_ref(view);
    let printed = viewed_accesses(accesses, views);
    let p = Printer::new(&LaneSyntax, &printed)?;
    push_view(
        out,
        &p,
        view,
        &view_reads(accesses, view, 0..accesses.len()),
    );
    for (i, ins) in program.instrs().iter().enumerate() {
        if let Some(Some(label)) = labels.get(i) {
            p.comment(out, 4, label);
        }
        p.statement(out, 4, i, ins);
    }
    for (o, &v) in program.outputs().iter().enumerate() {
        if o < d {
            // Every entry is stored, zeros too: `out` is the caller's buffer.
            p.store(out, 4, &format!("out[{o}]"), &p.operand(v));
        } else {
            p.store(out, 4, &format!("pivots[{}]", o - d), &p.operand(v));
        }
    }
    // The pivots' fast check here, in the kernel's vector instructions (in the non-inlined
    // wrapper the same check ran scalar: 7 % of a lockstep run's instructions).
    push_line(
        out,
        4,
        "::cayley_runtime::ensemble::pivots_positive(pivots)",
    );
    Ok(())
}

/// The arguments of the lane kernel `f` as a `cayley_runtime::fma::Kernel` (struct and impl)
/// whose `run` picks the fused or the unfused body by `F::FUSED`.
fn push_kernel_args(b: &mut String, f: &LaneFn, params: &[String], list: &str) {
    let (name, args) = (f.name, f.args);
    b.push('\n');
    push_line(
        b,
        0,
        &format!("/// The arguments of [`{name}`], as a kernel."),
    );
    push_line(b, 0, &format!("struct {args}<'a, const L: usize> {{"));
    for p in params {
        push_line(b, 4, &format!("{p},"));
    }
    push_line(b, 0, "}");
    b.push('\n');
    push_line(
        b,
        0,
        &format!("impl<const L: usize> ::cayley_runtime::fma::Kernel for {args}<'_, L> {{"),
    );
    push_line(b, 4, "type Output = bool;");
    push_line(b, 4, "#[inline(always)]");
    push_line(
        b,
        4,
        "fn run<F: ::cayley_runtime::fma::Fma>(self) -> bool {",
    );
    push_line(b, 8, &format!("let {args} {{ {list} }} = self;"));
    push_line(b, 8, "if F::FUSED {");
    push_line(b, 12, &format!("{name}_fused::<F, L>({list})"));
    push_line(b, 8, "} else {");
    push_line(b, 12, &format!("{name}_unfused::<L>({list})"));
    push_line(b, 8, "}");
    push_line(b, 4, "}");
    push_line(b, 0, "}");
}

/// One lane kernel: which right-hand side it is.
struct LaneFn {
    /// The kernel's name (`rhs`, `lagrange_rhs`; its bodies add `_fused`, `_unfused`).
    name: &'static str,
    /// The name of its `Kernel` struct.
    args: &'static str,
    /// Its doc line.
    doc: &'static str,
    /// The second half of its state: ω (`QuasiVelocity`) or q̇ (`Velocity`).
    second: SymbolKind,
}

/// The fast-route Cayley-form `rhs`: the lane kernel of [`LaneSystem`] on `FooLanes`.
const RHS: LaneFn = LaneFn {
    name: "rhs",
    args: "RhsLanesArgs",
    doc: "The fast-route `rhs` on L lanes into `out` (FMA picked at run time); whether every \
          pivot is positive.",
    second: SymbolKind::QuasiVelocity,
};

/// The ordinary Lagrange equations `lagrange_rhs` (state [q; q̇]): `FooLagrangeLanes`.
const LAGRANGE: LaneFn = LaneFn {
    name: "lagrange_rhs",
    args: "LagrangeRhsLanesArgs",
    doc: "The ordinary Lagrange `lagrange_rhs` on L lanes into `out` (FMA picked at run \
          time); whether every pivot is positive.",
    second: SymbolKind::Velocity,
};

/// A lane kernel with everything its text is made of.
struct LaneKernel<'a> {
    f: &'a LaneFn,
    sig: Signature,
    program: Program,
    fused: Option<Program>,
    view: View,
    labels: Vec<Option<String>>,
    fused_labels: Vec<Option<String>>,
}

/// The kernel module's text: for each kernel, the dispatching function, its `Kernel` struct,
/// the fused and the unfused bodies.
fn kernel_module(kmod: &str, kernels: &[LaneKernel<'_>], d: usize) -> Result<String, EmitError> {
    let mut s = String::new();
    push_line(
        &mut s,
        0,
        "/// Lane kernels (generated; use the `…Lanes` type).",
    );
    push_line(&mut s, 0, "#[doc(hidden)]");
    push_allow(&mut s, 0);
    push_line(&mut s, 0, &format!("mod {kmod} {{"));
    let mut b = String::new();
    push_line(
        &mut b,
        0,
        "use ::cayley_runtime::ensemble::{lane_fma, Lanes};",
    );
    for k in kernels {
        push_kernel(&mut b, k, d)?;
    }
    s.push_str(&indent(&b, 4));
    push_line(&mut s, 0, "}");
    Ok(s)
}

/// One kernel's items in the kernel module.
fn push_kernel(b: &mut String, k: &LaneKernel<'_>, d: usize) -> Result<(), EmitError> {
    let (sig, name) = (&k.sig, k.f.name);
    let names: Vec<&str> = sig.params.iter().map(|p| p.0.as_str()).collect();
    let list = names.join(", ");
    let params = |lt: &str| -> Vec<String> {
        sig.params
            .iter()
            .map(|(n, t, _)| format!("{n}: {}", t.replacen('&', &format!("&{lt}"), 1)))
            .collect()
    };
    b.push('\n');
    push_line(b, 0, &format!("/// {}", k.f.doc));
    push_line(b, 0, "#[inline]");
    push_line(
        b,
        0,
        &format!(
            "pub fn {name}<const L: usize>({}) -> bool {{",
            params("").join(", ")
        ),
    );
    match k.fused {
        Some(_) => push_line(
            b,
            4,
            &format!(
                "::cayley_runtime::fma::run_lanes({} {{ {list} }})",
                k.f.args
            ),
        ),
        None => push_line(b, 4, &format!("{name}_unfused::<L>({list})")),
    }
    push_line(b, 0, "}");
    if let Some(fp) = &k.fused {
        push_kernel_args(b, k.f, &params("'a "), &list);
        b.push('\n');
        push_line(
            b,
            0,
            &format!("/// [`{name}`] with multiply-adds `F::fma` in every lane."),
        );
        push_line(b, 0, "#[inline(always)]");
        push_line(
            b,
            0,
            &format!(
                "fn {name}_fused<F: ::cayley_runtime::fma::Fma, const L: usize>({}) -> bool {{",
                params("").join(", ")
            ),
        );
        let accesses = sig.accesses_of(fp, &k.program);
        push_body(b, fp, &accesses, &k.view, &k.fused_labels, d)?;
        push_line(b, 0, "}");
    }
    b.push('\n');
    push_line(b, 0, &format!("/// [`{name}`] without multiply-adds."));
    push_line(
        b,
        0,
        &format!(
            "fn {name}_unfused<const L: usize>({}) -> bool {{",
            params("").join(", ")
        ),
    );
    push_body(b, &k.program, &sig.accesses, &k.view, &k.labels, d)?;
    push_line(b, 0, "}");
    Ok(())
}

impl Signature {
    /// The accesses of `fused`'s inputs (the fused program may order or drop inputs differently).
    fn accesses_of(&self, fused: &Program, plain: &Program) -> Vec<Access> {
        fused
            .inputs()
            .iter()
            .map(|s| {
                plain.inputs().iter().position(|x| x == s).map_or_else(
                    || Access::Scalar("unbound".into()),
                    |i| self.accesses[i].clone(),
                )
            })
            .collect()
    }
}

/// `FooLaneParams<L>` and `FooLaneInputs<L>`: every parameter and input as lanes.
fn lane_structs(model: &SymbolicModel, vis: &str, lanes: &str) -> String {
    let name = &model.name;
    let mut s = String::new();
    for (what, decls, ty) in [
        ("Parameters", &model.params, format!("{name}LaneParams")),
        ("Inputs", &model.inputs, format!("{name}LaneInputs")),
    ] {
        push_line(
            &mut s,
            0,
            &format!("/// {what} of [`{name}`] over `L` lanes (lane k: one model's values)."),
        );
        push_line(
            &mut s,
            0,
            "#[derive(Debug, Clone, Copy, PartialEq, Default)]",
        );
        push_line(&mut s, 0, &format!("{vis}struct {ty}<const L: usize> {{"));
        for dcl in decls.iter() {
            push_line(
                &mut s,
                4,
                &format!("/// `{}` ({}) of each lane.", dcl.name, dcl.shape),
            );
            push_line(
                &mut s,
                4,
                &format!("pub {}: {},", dcl.name, lane_type(dcl.shape, lanes)),
            );
        }
        push_line(&mut s, 0, "}");
        s.push('\n');
    }
    s
}

/// `rhs_lanes` and `lagrange_rhs_lanes`: each lane kernel called with the lanes' parameters,
/// its pivots checked lane by lane.
fn lane_methods(
    model: &SymbolicModel,
    kernels: &[LaneKernel<'_>],
    kmod: &str,
    pivot_names: &str,
) -> String {
    let name = &model.name;
    let m = model.q.len();
    let d = 2 * m;
    let lanes = "::cayley_runtime::ensemble::Lanes";
    let args = |k: &LaneKernel<'_>| -> String {
        let a: Vec<&str> = k.sig.params.iter().map(|p| p.2.as_str()).collect();
        a.join(", ")
    };
    [
        (
            "The fast-route Cayley-form right-hand side of every lane into `dydt` (state y = [q; ω]\n    \
             /// per lane, lane k at time `t[k]`); lane k's entry of the result is\n    \
             /// `RhsError::NotPositiveDefinite` when its mass matrix is not positive definite (its\n    \
             /// `dydt` lane is then meaningless).",
            &kernels[0],
        ),
        (
            &format!(
                "The ordinary Lagrange right-hand side [`{name}::lagrange_rhs`] of every lane into\n    \
                 /// `dydt` (state y = [q; q̇] per lane), with the pivot check of [`Self::rhs_lanes`]."
            ),
            &kernels[1],
        ),
    ]
    .map(|(doc, k)| {
        format!(
            r#"    /// {doc}
    #[inline(always)]
    pub fn {f}_lanes(
        &self,
        t: {lanes}<L>,
        y: &[{lanes}<L>; {d}],
        dydt: &mut [{lanes}<L>; {d}],
    ) -> [::core::option::Option<::cayley_runtime::RhsError>; L] {{
        let _ = t;
        let mut pivots = [{lanes}::<L>::ZERO; {m}];
        if {kmod}::{f}({args}) {{
            [const {{ None }}; L]
        }} else {{
            ::cayley_runtime::ensemble::check_pivots_named(&pivots, &[{pivot_names}])
        }}
    }}
"#,
            f = k.f.name,
            args = args(k),
        )
    })
    .join("\n")
}

/// The lane structs, their methods and the `LaneSystem` impl.
fn lane_items(
    model: &SymbolicModel,
    kernels: &[LaneKernel<'_>],
    kmod: &str,
    pivot_names: &str,
) -> String {
    let name = &model.name;
    let m = model.q.len();
    let d = 2 * m;
    let vis = match model.vis {
        crate::model::Visibility::Public => "pub ",
        crate::model::Visibility::Crate => "pub(crate) ",
        crate::model::Visibility::Private => "",
    };
    let lanes = "::cayley_runtime::ensemble::Lanes";
    let mut s = lane_structs(model, vis, lanes);
    let setters: Vec<String> = model
        .params
        .iter()
        .map(|p| format!("self.params.{0}.set_lane(k, &model.params.{0});", p.name))
        .chain(
            model
                .inputs
                .iter()
                .map(|p| format!("self.inputs.{0}.set_lane(k, &model.inputs.{0});", p.name)),
        )
        .collect();
    let text = format!(
        r#"/// [`{name}`] over `L` lanes: L samples of the model (own parameters and inputs) whose fast
/// right-hand side [`{name}::rhs`] is evaluated on L states at once (structure of arrays, a
/// generated lane kernel; lane k's result is the scalar `rhs` of lane k's model and state bit for
/// bit under the same FMA policy).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
{vis}struct {name}Lanes<const L: usize> {{
    /// The parameters, lane by lane.
    pub params: {name}LaneParams<L>,
    /// The inputs, lane by lane.
    pub inputs: {name}LaneInputs<L>,
}}

impl<const L: usize> {name}Lanes<L> {{
    /// Sets lane `k` to the parameters and inputs of `model` (nothing when `k ≥ L`).
    pub fn set_lane(&mut self, k: usize, model: &{name}) {{
        #[allow(unused_imports)]
        use ::cayley_runtime::ensemble::LaneValue as _;
        let _ = (k, model);
{setters}
    }}

    /// Lane k from `models[k]`.
    pub fn from_models(models: &[{name}; L]) -> Self {{
        let mut s = Self::default();
        for (k, m) in models.iter().enumerate() {{
            s.set_lane(k, m);
        }}
        s
    }}

{methods}}}

impl<const L: usize> ::cayley_runtime::ensemble::LaneSystem<{d}, L> for {name}Lanes<L> {{
    #[inline(always)]
    fn rhs(
        &self,
        t: {lanes}<L>,
        y: &[{lanes}<L>; {d}],
        dydt: &mut [{lanes}<L>; {d}],
    ) -> [::core::option::Option<::cayley_runtime::RhsError>; L] {{
        self.rhs_lanes(t, y, dydt)
    }}
}}

/// [`{name}Lanes`] integrated in the ordinary Lagrange form: its [`LaneSystem`] is
/// [`{name}Lanes::lagrange_rhs_lanes`] (state y = [q; q̇] per lane), for cross-checks of the
/// Cayley form on an ensemble.
///
/// [`LaneSystem`]: ::cayley_runtime::ensemble::LaneSystem
#[derive(Debug, Clone, Copy, PartialEq, Default)]
{vis}struct {name}LagrangeLanes<const L: usize>(pub {name}Lanes<L>);

impl<const L: usize> ::cayley_runtime::ensemble::LaneSystem<{d}, L> for {name}LagrangeLanes<L> {{
    #[inline(always)]
    fn rhs(
        &self,
        t: {lanes}<L>,
        y: &[{lanes}<L>; {d}],
        dydt: &mut [{lanes}<L>; {d}],
    ) -> [::core::option::Option<::cayley_runtime::RhsError>; L] {{
        self.0.lagrange_rhs_lanes(t, y, dydt)
    }}
}}
"#,
        setters = indent(&setters.join("\n"), 8).trim_end_matches('\n'),
        methods = lane_methods(model, kernels, kmod, pivot_names),
    );
    s.push_str(&text);
    s
}

/// The lane items of `model` as text (see the module docs).
pub(crate) fn emit(
    model: &SymbolicModel,
    eqs: &Equations,
    labeler: &Labeler,
) -> Result<String, DynamicsError> {
    let err = |e: EmitError| DynamicsError::Emit {
        model: model.name.clone(),
        function: "rhs (lanes)".to_string(),
        message: e.to_string(),
    };
    let m = model.q.len();
    let mut fast: Vec<_> = eqs.qdot_of_w.data().to_vec();
    fast.extend_from_slice(eqs.fast_wdot.data());
    fast.extend_from_slice(&eqs.fast_pivots);
    let mut lagrange: Vec<_> = eqs.qd.clone();
    lagrange.extend_from_slice(eqs.lagrange.solution.data());
    lagrange.extend_from_slice(&eqs.lagrange.pivots);
    let mut kernels = Vec::new();
    for (f, roots) in [(&RHS, fast), (&LAGRANGE, lagrange)] {
        // The same roots as the scalar kernel, so the same instructions in the same order.
        let program = Program::build(&eqs.g, &roots);
        let fused = Some(program.fuse_multiply_adds()).filter(|p| p.op_counts().fma > 0);
        let sig = signature(model, eqs, &program, f.second);
        if sig.accesses.iter().any(|a| a.base() == "unbound") {
            return Err(err(EmitError::InvalidIdent("unbound lane input".into())));
        }
        kernels.push(LaneKernel {
            f,
            view: stacked_view(model, m, f.second),
            labels: labeler.labels(&program),
            fused_labels: fused
                .as_ref()
                .map(|p| labeler.labels(p))
                .unwrap_or_default(),
            sig,
            program,
            fused,
        });
    }
    let kmod = format!("{}_lane_kernels", super::code::to_snake(&model.name));
    // The coordinate of each pivot of J in elimination order, as the scalar check names it (the
    // two kernels factor J in the same order).
    let coords = super::code::coordinate_names(model, m);
    let pivot_names: Vec<String> = eqs
        .order
        .iter()
        .map(|&i| format!("{:?}", coords[i]))
        .collect();
    let mut s = lane_items(model, &kernels, &kmod, &pivot_names.join(", "));
    s.push('\n');
    s.push_str(&kernel_module(&kmod, &kernels, 2 * m).map_err(err)?);
    Ok(s)
}

/// A file of lane items only ([`RustOptions::lanes_only`]).
pub(crate) fn emit_only(
    model: &SymbolicModel,
    eqs: &Equations,
    _opts: &RustOptions,
) -> Result<super::Generated, DynamicsError> {
    let header = format!(
        "lane kernels of model `{}` (N = {}, M = {})",
        model.name,
        model.n,
        model.q.len()
    );
    let mut code = file_header(
        &header,
        &[&format!(
            "Include where `{}` (the model type) is in scope.",
            model.name
        )],
    );
    code.push_str(&emit(model, eqs, &Labeler::new(model, eqs))?);
    Ok(super::Generated {
        name: model.name.clone(),
        code,
        functions: Vec::new(),
        kernels: Vec::new(),
        header,
    })
}

#[cfg(test)]
mod tests {
    use crate::dynamics::tests::{fixture, squashed};

    /// The lane kernels of `rhs` and `lagrange_rhs` are in the file: the argument struct passes a
    /// scalar parameter by value and arrays by reference, and constants are splatted numbers.
    #[test]
    fn the_lane_kernel_takes_scalars_by_value_and_splats_numbers() {
        let (_, gen) = fixture("rigid_mrp");
        let code = squashed(&gen.code);
        assert!(code.contains(
            "structRhsLanesArgs<'a,constL:usize>{y:&'a[Lanes<L>;6],par_jb:&'a[[Lanes<L>;3];3],\
             par_tau:&'a[Lanes<L>;3],par_c:Lanes<L>,pivots:&'amut[Lanes<L>;3],\
             out:&'amut[Lanes<L>;6],}"
        ));
        // The derivative is written into the caller's `dydt` (no array returned and copied),
        // and the kernel returns the pivots' fast check, made inside its FMA body.
        assert_eq!(
            code.matches("::cayley_runtime::ensemble::pivots_positive(pivots)")
                .count(),
            4
        );
        assert!(code.contains("typeOutput=bool;"));
        let lane_module = &code[code.find("modrigid_mrp_lane_kernels").expect("lane module")..];
        assert!(!lane_module.contains("letmutout="));
        // Dispatched with the lane kernels' AVX-512 body.
        assert!(lane_module.contains("::cayley_runtime::fma::run_lanes(RhsLanesArgs{"));
        assert!(!lane_module.contains("::cayley_runtime::fma::run("));
        assert!(code.contains("ifrigid_mrp_lane_kernels::rhs(y,"));
        assert!(code.contains("&mutpivots,dydt){[const{None};L]}else{"));
        assert!(code.contains("Lanes::<L>::splat(1.0)"));
        assert!(!code.contains("splat()"));
        // The wrappers and the `LaneSystem` impls on the D = 6 components of y = [q; ω] and of
        // y = [q; q̇] (the Lagrange form).
        let state = "y:&[::cayley_runtime::ensemble::Lanes<L>;6],\
                     dydt:&mut[::cayley_runtime::ensemble::Lanes<L>;6],";
        assert_eq!(code.matches(state).count(), 4);
        assert!(code.contains(
            "impl<constL:usize>::cayley_runtime::ensemble::LaneSystem<6,L>forRigidMrpLanes<L>{"
        ));
        assert!(code.contains(
            "impl<constL:usize>::cayley_runtime::ensemble::LaneSystem<6,L>\
             forRigidMrpLagrangeLanes<L>{"
        ));
        assert!(code.contains("rigid_mrp_lane_kernels::lagrange_rhs(y,"));
        assert!(code.contains("structLagrangeRhsLanesArgs<'a,constL:usize>{y:&'a[Lanes<L>;6],"));
        assert!(code.contains("let[q0,q1,q2,qd0,qd1,qd2]=*y;"));
        assert!(code.contains("letmutpivots=[::cayley_runtime::ensemble::Lanes::<L>::ZERO;3];"));
        syn::parse_file(&gen.code).expect("the file with its lane items parses");
    }

    /// Both lane bodies read the state through the scalar kernels' named view, under the same
    /// comments, and name what their instructions compute with the scalar labels.
    #[test]
    fn the_lane_bodies_have_the_views_and_labels_of_the_scalar_kernels() {
        let (_, gen) = fixture("rigid_mrp");
        let at = gen
            .code
            .find("mod rigid_mrp_lane_kernels")
            .expect("the lane module");
        let lanes = &gen.code[at..];
        let view = "        // State y = [q; w]: y[i] = qi, y[3 + i] = wi\n        \
                    // Coordinates: q0 = s1, q1 = s2, q2 = s3\n        \
                    // w = A(q)^-1 dq/dt: the quasi velocities (none fictitious: A^-1 mixes all \
                    slots)\n        let [q0, q1, q2, w0, w1, w2] = *y;\n";
        assert_eq!(lanes.matches(view).count(), 2, "{lanes}");
        assert!(
            (0..6).all(|i| !lanes.contains(&format!("y[{i}]"))),
            "a body reads y past its view"
        );
        for label in ["// dq/dt[0] = (A(q) w)[0] (s1)", "// let n", "LDL^T pivot"] {
            assert!(
                lanes.matches(label).count() >= 2,
                "`{label}` not in both bodies"
            );
        }
        // The scalar fused `rhs` has the same labels on the same statements.
        let scalar_fused = &gen.code[gen.code.find("fn rhs_fused<").expect("scalar fused")..at];
        let label_lines = |text: &str| -> Vec<String> {
            text.lines()
                .map(str::trim)
                .filter(|l| l.starts_with("// ") && !l.starts_with("// State"))
                .take(12)
                .map(String::from)
                .collect()
        };
        let lane_fused = &lanes[lanes.find("fn rhs_fused<").expect("lane fused")..];
        assert_eq!(label_lines(lane_fused), label_lines(scalar_fused));
    }
}
