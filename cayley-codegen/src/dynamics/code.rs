//! From derived equations to Rust: one kernel per public function (a [`Program`] emitted by
//! [`crate::emit::rust`]), the parameter / input / model types, the public wrappers with the
//! pivot checks, and the `OdeSystem` implementation.

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::emit::rust::{
    emit_annotated, fma_program, header as file_header, indent, push_allow, RustOptions,
};
use crate::emit::{Access, Annotations, FunctionSpec, OutputBlock, Param, ParamType, View};
use crate::expr::{Id, Symbol, SymbolKind};
use crate::model::{Decl, Shape, SymbolicModel};
use crate::program::{OpCounts, Program};

use super::columns::ColumnBlocks;
use super::equations::{Equations, OMEGA};
use super::jacobian::{DynamicRows, Jacobians, Mode};
use super::labels::Labeler;
use super::DynamicsError;

/// One generated public function: its name, the route it takes, and its operation count.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FunctionReport {
    /// The method name on the generated type (e.g. `"rhs"`).
    pub name: &'static str,
    /// How it is computed (route and paper equations).
    pub route: &'static str,
    /// Operations of its straight-line program (pivot checks are comparisons, not counted).
    pub ops: OpCounts,
    /// The operations after multiply-add fusion, for the right-hand sides, which run with
    /// hardware FMA when the CPU has it (`cayley_runtime::fma`); `None` for the other functions.
    pub fused: Option<OpCounts>,
}

/// How the coordinates and velocities reach a kernel.
#[derive(Clone, Copy)]
enum StateArgs {
    /// `q: &[f64; M]` and a second array named `second` (`w` or `qd`).
    Split,
    /// One array `y: &[f64; 2M]` = [q; second].
    Stacked,
}

/// What a kernel returns.
enum Outputs<'a> {
    /// A scalar.
    Scalar(&'a str, Id),
    /// An array `[f64; len]`, in blocks `(equation tag, values)`.
    Array(Vec<(&'a str, Vec<Id>)>),
    /// A matrix `[[f64; cols]; rows]`, in blocks of whole rows `(equation tag, row-major values)`;
    /// structural zeros are constant outputs (nothing computed; stored, since the C kernels'
    /// output arrays are not pre-zeroed).
    Matrix {
        /// Columns of every row.
        cols: usize,
        /// The blocks of rows.
        blocks: Vec<(&'a str, Vec<Id>)>,
    },
}

struct Kernel<'a> {
    name: &'static str,
    route: &'static str,
    doc: &'a str,
    state: StateArgs,
    /// The symbol kind of the second state array (`Velocity` or `QuasiVelocity`).
    second: SymbolKind,
    outputs: Outputs<'a>,
    /// Mass-matrix pivots (written to `pivots: &mut [f64; M]`) and which factorization they
    /// come from.
    pivots: Option<(&'a [Id], Factor)>,
}

/// The factorization a kernel's pivots come from: it decides what a failing pivot is named by.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Factor {
    /// J, in its elimination order (`rhs`, `lagrange_rhs`, the Jacobians): pivot k is the
    /// coordinate `order[k]`'s.
    J,
    /// AᵀJA in the order 0..M (`rhs_table2`): pivot k is the quasi velocity ω_k's.
    Table2,
}

impl Factor {
    /// The kernel module's constant naming each pivot.
    fn names_const(self) -> proc_macro2::Ident {
        match self {
            Factor::J => format_ident!("J_PIVOTS"),
            Factor::Table2 => format_ident!("TABLE2_PIVOTS"),
        }
    }
}

/// The emitted kernel and what the wrapper needs to call it.
struct EmittedKernel {
    text: String,
    /// The program, its spec and its annotations (views, labels), for the C emitter.
    kernel: (Program, FunctionSpec, Annotations),
    ops: OpCounts,
    fused: Option<OpCounts>,
    /// Whether the kernel takes `t`.
    uses_t: bool,
    /// The call arguments after the state arrays and `t`, e.g. `&self.params.jp`.
    extra_args: Vec<TokenStream>,
}

fn decl_type(shape: Shape) -> ParamType {
    match shape {
        Shape::Scalar => ParamType::Scalar,
        Shape::Vector(n) => ParamType::Array(n),
        Shape::Matrix(r, c) => ParamType::Matrix(r, c),
    }
}

fn decl_access(base: &str, shape: Shape, index: usize) -> Access {
    match shape {
        Shape::Scalar => Access::Scalar(base.to_string()),
        Shape::Vector(_) => Access::Index {
            base: base.to_string(),
            index,
        },
        Shape::Matrix(_, c) => Access::Index2 {
            base: base.to_string(),
            row: index / c,
            col: index % c,
        },
    }
}

fn rust_type(shape: Shape) -> TokenStream {
    match shape {
        Shape::Scalar => quote!(f64),
        Shape::Vector(n) => {
            let n = Literal::usize_unsuffixed(n);
            quote!([f64; #n])
        }
        Shape::Matrix(r, c) => {
            let (r, c) = (Literal::usize_unsuffixed(r), Literal::usize_unsuffixed(c));
            quote!([[f64; #c]; #r])
        }
    }
}

/// The roots, output blocks and return type of a kernel's outputs.
fn output_blocks(outputs: &Outputs<'_>) -> (Vec<Id>, Vec<OutputBlock>, ParamType) {
    let mut roots: Vec<Id> = Vec::new();
    let mut blocks = Vec::new();
    let ret = match outputs {
        Outputs::Scalar(tag, id) => {
            roots.push(*id);
            blocks.push(OutputBlock {
                equation: tag.to_string(),
                targets: vec![Access::Scalar(FunctionSpec::RETURN.to_string())],
            });
            ParamType::Scalar
        }
        Outputs::Array(parts) => {
            let mut idx = 0;
            for (tag, ids) in parts {
                let mut targets = Vec::new();
                for &id in ids {
                    roots.push(id);
                    targets.push(Access::Index {
                        base: FunctionSpec::RETURN.to_string(),
                        index: idx,
                    });
                    idx += 1;
                }
                blocks.push(OutputBlock {
                    equation: tag.to_string(),
                    targets,
                });
            }
            ParamType::Array(idx)
        }
        Outputs::Matrix {
            cols,
            blocks: parts,
        } => {
            let mut row = 0;
            for (tag, ids) in parts {
                let mut targets = Vec::new();
                for (i, &id) in ids.iter().enumerate() {
                    roots.push(id);
                    targets.push(Access::Index2 {
                        base: FunctionSpec::RETURN.to_string(),
                        row: row + i / cols,
                        col: i % cols,
                    });
                }
                row += ids.len() / cols;
                blocks.push(OutputBlock {
                    equation: tag.to_string(),
                    targets,
                });
            }
            ParamType::Matrix(row, *cols)
        }
    };
    (roots, blocks, ret)
}

struct Emitter<'m> {
    model: &'m SymbolicModel,
    eqs: &'m Equations,
    m: usize,
    opts: &'m RustOptions,
    /// The named quantities whose instructions get a comment.
    labeler: &'m Labeler,
}

/// The parameters of a kernel and how its program's inputs are read through them.
#[derive(Default)]
struct KernelParams {
    params: Vec<Param>,
    inputs: Vec<(Symbol, Access)>,
    /// Whether the kernel takes `t`.
    uses_t: bool,
    /// The call arguments after the state arrays and `t`, e.g. `&self.params.jp`.
    extra_args: Vec<TokenStream>,
}

impl Emitter<'_> {
    fn kernel(&self, k: &Kernel<'_>) -> Result<EmittedKernel, DynamicsError> {
        let (mut roots, mut blocks, ret) = output_blocks(&k.outputs);
        if let Some((p, _)) = k.pivots {
            roots.extend_from_slice(p);
            blocks.push(OutputBlock {
                equation: "LDL^T pivots of the mass matrix".to_string(),
                targets: (0..p.len())
                    .map(|i| Access::Index {
                        base: "pivots".to_string(),
                        index: i,
                    })
                    .collect(),
            });
        }
        let program = Program::build(&self.eqs.g, &roots);
        // Parameters of the kernel, in a fixed order: state, t, parameters, inputs, pivots.
        let mut kp = KernelParams::default();
        self.state_params(k, program.inputs(), &mut kp);
        self.time_and_decl_params(program.inputs(), &mut kp);
        if k.pivots.is_some() {
            kp.params
                .push(Param::output("pivots", ParamType::Array(self.m)));
        }
        let spec = FunctionSpec {
            name: k.name.to_string(),
            doc: vec![
                k.doc.to_string(),
                String::new(),
                format!("Route: {}.", k.route),
            ],
            params: kp.params,
            ret: Some(ret),
            blocks,
            inputs: kp.inputs,
        };
        // The right-hand sides are the hot functions: they get multiply-add fusion. One `allow`
        // on the kernel module covers every function.
        let opts = RustOptions {
            fma: matches!(k.state, StateArgs::Stacked),
            public: true,
            allow_lints: false,
            ..self.opts.clone()
        };
        let fused = fma_program(&program, &opts);
        let notes = Annotations {
            views: self.state_views(k, &spec.params),
            labels: self.labeler.labels(&program),
            fused_labels: fused
                .as_ref()
                .map(|f| self.labeler.labels(f))
                .unwrap_or_default(),
        };
        let text = emit_annotated(&program, fused.as_ref(), &spec, &notes, &opts).map_err(|e| {
            DynamicsError::Emit {
                model: self.model.name.clone(),
                function: k.name.to_string(),
                message: e.to_string(),
            }
        })?;
        Ok(EmittedKernel {
            text,
            ops: program.op_counts(),
            kernel: (program, spec, notes),
            fused: fused.map(|f| f.op_counts()),
            uses_t: kp.uses_t,
            extra_args: kp.extra_args,
        })
    }

    /// The named views of the state arrays a kernel reads (`q0, …`, `w0, …` / `qd0, …`), with
    /// comment lines naming the model's coordinates and marking the fictitious slots.
    fn state_views(&self, k: &Kernel<'_>, params: &[Param]) -> Vec<View> {
        let m = self.m;
        let second = if k.second == SymbolKind::Velocity {
            "qd"
        } else {
            OMEGA
        };
        let names =
            |prefix: &str| -> Vec<String> { (0..m).map(|i| format!("{prefix}{i}")).collect() };
        let takes = |name: &str| params.iter().any(|p| p.name == name);
        let mut views = Vec::new();
        match k.state {
            StateArgs::Split => {
                if takes("q") {
                    views.push(View {
                        param: "q".into(),
                        names: names("q"),
                        comment: coordinate_lines(self.model, m),
                    });
                }
                if takes(second) {
                    views.push(View {
                        param: second.into(),
                        names: names(second),
                        comment: vec![second_line(self.model, m, k.second)],
                    });
                }
            }
            StateArgs::Stacked => views.push(stacked_view(self.model, m, k.second)),
        }
        views
    }

    /// The symbol of the second state array's element `i` (q̇_i or ω_i).
    fn second_symbol(&self, k: &Kernel<'_>, i: usize) -> Symbol {
        if k.second == SymbolKind::Velocity {
            self.eqs
                .g
                .as_symbol(self.model.qdot[i])
                .cloned()
                .expect("velocity symbol")
        } else {
            Symbol::new(SymbolKind::QuasiVelocity, OMEGA, i as u32)
        }
    }

    /// The state parameters of a kernel (`q` and `w` / `qd`, or `y`) and their element reads.
    fn state_params(&self, k: &Kernel<'_>, used: &[Symbol], kp: &mut KernelParams) {
        let m = self.m;
        let coord = |i: usize| -> Symbol {
            self.eqs
                .g
                .as_symbol(self.model.q[i])
                .cloned()
                .expect("coordinate symbol")
        };
        let at = |base: &str, index: usize| Access::Index {
            base: base.to_string(),
            index,
        };
        match k.state {
            StateArgs::Split => {
                let second_name = if k.second == SymbolKind::Velocity {
                    "qd"
                } else {
                    OMEGA
                };
                // An array the program never reads is named `_…` (no unused-variable warning).
                let name = |kind: SymbolKind, base: &str| {
                    if used.iter().any(|s| s.kind == kind) {
                        base.to_string()
                    } else {
                        format!("_{base}")
                    }
                };
                let q_name = name(SymbolKind::Coord, "q");
                let s_name = name(k.second, second_name);
                kp.params.push(Param::input(&q_name, ParamType::Array(m)));
                kp.params.push(Param::input(&s_name, ParamType::Array(m)));
                for i in 0..m {
                    kp.inputs.push((coord(i), at(&q_name, i)));
                    kp.inputs.push((self.second_symbol(k, i), at(&s_name, i)));
                }
            }
            StateArgs::Stacked => {
                kp.params.push(Param::input("y", ParamType::Array(2 * m)));
                for i in 0..m {
                    kp.inputs.push((coord(i), at("y", i)));
                    kp.inputs.push((self.second_symbol(k, i), at("y", m + i)));
                }
            }
        }
    }

    /// `t` (when the program reads it), then the parameters and inputs the program reads, as
    /// kernel parameters `par_…` / `inp_…` with the wrapper's call arguments.
    fn time_and_decl_params(&self, used: &[Symbol], kp: &mut KernelParams) {
        let time = self
            .eqs
            .g
            .as_symbol(self.model.t)
            .cloned()
            .expect("time symbol");
        kp.uses_t = used.contains(&time);
        if kp.uses_t {
            kp.params.push(Param::input("t", ParamType::Scalar));
            kp.inputs.push((time, Access::Scalar("t".into())));
        }
        let uses =
            |kind: SymbolKind, name: &str| used.iter().any(|s| s.kind == kind && s.name == name);
        for (kind, decls, prefix, field) in [
            (SymbolKind::Param, &self.model.params, "par_", "params"),
            (SymbolKind::Input, &self.model.inputs, "inp_", "inputs"),
        ] {
            for Decl { name, shape } in decls.iter() {
                if !uses(kind, name) {
                    continue;
                }
                let arg = format!("{prefix}{name}");
                kp.params.push(Param::input(&arg, decl_type(*shape)));
                for e in 0..shape.len() {
                    kp.inputs.push((
                        Symbol::new(kind, name, e as u32),
                        decl_access(&arg, *shape, e),
                    ));
                }
                let f = format_ident!("{}", field);
                let n = format_ident!("{}", name);
                kp.extra_args.push(match shape {
                    Shape::Scalar => quote!(self.#f.#n),
                    _ => quote!(&self.#f.#n),
                });
            }
        }
    }
}

const R_QDOT: &str = "q̇ = A(q) ω = ½ vec((I+Q) Ω (I−Q)), Eq. (8), only the entries above the \
diagonal of the skew product formed";
const R_OMEGA_CLOSED: &str = "ω = A⁻¹ q̇ = (2/d) vec(Q̇ − QQ̇ + Q̇Q − Q*Q̇Q*), d = 1 + q·q + Pf(Q)², \
the closed form of Eq. (7) (Q* the Hodge dual, Pf the Pfaffian; both only for N = 4)";
const R_OMEGA_ELIM: &str =
    "ω = A⁻¹ q̇ = vec(2 R Q̇ Rᵀ), R = (I+Q)⁻¹ by unrolled elimination, Eq. (7)";
const R_T: &str = "T = ½ q̇ᵀ J q̇ + q̇ᵀ K + T0, Eq. (20)";
const R_T1: &str = "T1 = T(q, A ω), Eq. (22)";
const R_P: &str = "p = Aᵀ (J A ω + K), Eq. (24)";
const R_G: &str = "g = Aᵀ (f + ∂T1/∂q at fixed ω), Eqs. (12), (23)";
const R_GYRO: &str = "−vec([P, Ω]), P = skew(p), Ω = skew(ω) (Table 2, Eq. 11)";
const R_TABLE2: &str = "Table 2 assembled faithfully: ṗ by Eqs. (25)–(26), (28), (31), \
g by Eqs. (12), (23), gyroscopic term −vec([P, Ω]); (AᵀJA) ω̇ solved by an unrolled LDLᵀ";
const R_FAST: &str = "fast route: Lagrange equations J q̈ = f + ∂T/∂q − J̇q̇ − K̇ at q̇ = Aω \
(∂T/∂q by reverse mode, J̇q̇ + K̇ by forward mode, unrolled LDLᵀ of J in a minimum-degree \
order with structural zeros pruned), then ω̇ = A⁻¹(q̈ − Ȧω) = A⁻¹q̈ + vec(ΩQΩ), A⁻¹ applied as in `omega_from_qdot`";
const R_LAGRANGE: &str = "ordinary Lagrange equations J q̈ = f + ∂T/∂q − J̇q̇ − K̇ \
(unrolled LDLᵀ of J in a minimum-degree order), state (q, q̇)";

/// The kernels of the Table 2 route, left out when [`RustOptions::table2`] is off.
const TABLE2_KERNELS: [&str; 4] = ["momentum", "generalized_force", "gyroscopic", "rhs_table2"];
/// The view `let [q0, …, w0, …] = *y;` of a stacked state y = [q; ω] (`second` `QuasiVelocity`)
/// or y = [q; q̇] (`Velocity`), with comment lines naming the layout, the model's coordinates and
/// the fictitious slots (the scalar kernels and the lane kernels alike).
pub(super) fn stacked_view(model: &SymbolicModel, m: usize, second: SymbolKind) -> View {
    let prefix = if second == SymbolKind::Velocity {
        "qd"
    } else {
        OMEGA
    };
    let mut names: Vec<String> = (0..m).map(|i| format!("q{i}")).collect();
    names.extend((0..m).map(|i| format!("{prefix}{i}")));
    let mut comment = vec![format!(
        "State y = [q; {prefix}]: y[i] = qi, y[{m} + i] = {prefix}i"
    )];
    comment.extend(coordinate_lines(model, m));
    comment.push(second_line(model, m, second));
    View {
        param: "y".into(),
        names,
        comment,
    }
}

/// The fictitious coordinates' slots `prefix<i>` of a padded model (`None` when unpadded).
fn fictitious(model: &SymbolicModel, m: usize, prefix: &str) -> Option<String> {
    (model.m < m).then(|| {
        (model.m..m)
            .map(|i| format!("{prefix}{i}"))
            .collect::<Vec<_>>()
            .join(", ")
    })
}

/// `Coordinates: q0 = th1, q1 = th2, …` (wrapped), then the fictitious slots.
fn coordinate_lines(model: &SymbolicModel, m: usize) -> Vec<String> {
    let real = model.m;
    let mut lines = Vec::new();
    let mut line = String::from("Coordinates:");
    for (i, name) in model.coords.iter().take(real).enumerate() {
        let sep = if i + 1 < real { "," } else { "" };
        let item = format!(" q{i} = {name}{sep}");
        if line.len() + item.len() > 90 {
            lines.push(std::mem::take(&mut line));
            line.push_str("   ");
        }
        line.push_str(&item);
    }
    lines.push(line);
    if let Some(f) = fictitious(model, m, "q") {
        lines.push(format!("Fictitious (padding, held at zero): {f}"));
    }
    lines
}

/// What the second state array holds.
fn second_line(model: &SymbolicModel, m: usize, second: SymbolKind) -> String {
    if second == SymbolKind::Velocity {
        match fictitious(model, m, "qd") {
            Some(f) => format!("qd = dq/dt ({f} fictitious, zero)"),
            None => "qd = dq/dt".to_string(),
        }
    } else {
        "w = A(q)^-1 dq/dt: the quasi velocities (none fictitious: A^-1 mixes all slots)"
            .to_string()
    }
}

/// The kernels of the kinematics, energies and Table 2 quantities.
fn info_kernels<'a>(model: &SymbolicModel, e: &'a Equations) -> Vec<Kernel<'a>> {
    let qdot: Vec<Id> = e.qdot_of_w.data().to_vec();
    vec![
        Kernel {
            name: "qdot_from_omega",
            route: R_QDOT,
            doc: "Cayley kinematics q̇ = A(q) ω (Eqs. 9–10).",
            state: StateArgs::Split,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Array(vec![("Eqs. (9)-(10): dq/dt = A(q) w", qdot.clone())]),
            pivots: None,
        },
        Kernel {
            name: "omega_from_qdot",
            route: if model.n <= 4 {
                R_OMEGA_CLOSED
            } else {
                R_OMEGA_ELIM
            },
            doc: "Quasi velocities ω = A(q)⁻¹ q̇ (Eq. 7).",
            state: StateArgs::Split,
            second: SymbolKind::Velocity,
            outputs: Outputs::Array(vec![(
                "Eq. (7): w = vec(2 R skew(qd) R^T), R = (I+Q)^-1",
                e.w_of_qdot.data().to_vec(),
            )]),
            pivots: None,
        },
        Kernel {
            name: "kinetic_energy",
            route: R_T,
            doc: "Kinetic energy T(q, q̇) (Eq. 20).",
            state: StateArgs::Split,
            second: SymbolKind::Velocity,
            outputs: Outputs::Scalar("Eq. (20): T = qd^T J qd / 2 + qd^T K + T0", e.energy),
            pivots: None,
        },
        Kernel {
            name: "kinetic_energy_cayley",
            route: R_T1,
            doc: "Kinetic energy in Cayley variables T1(q, ω) = T(q, A ω) (Eq. 22).",
            state: StateArgs::Split,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Scalar("Eq. (22): T1 = T(q, A w)", e.energy_cayley),
            pivots: None,
        },
        Kernel {
            name: "momentum",
            route: R_P,
            doc: "Cayley momentum p = ∂T1/∂ω = Aᵀ (J A ω + K) (Eq. 24).",
            state: StateArgs::Split,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Array(vec![("Eq. (24): p = A^T (J A w + K)", e.momentum.data().to_vec())]),
            pivots: None,
        },
        Kernel {
            name: "generalized_force",
            route: R_G,
            doc: "Generalized force of the Cayley form g = Aᵀ (f + ∂T1/∂q) (Eq. 12, ∂T1/∂q at fixed ω, Eq. 23).",
            state: StateArgs::Split,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Array(vec![("Eqs. (12), (23): g = A^T (f + dT1/dq at fixed w)", e.force.data().to_vec())]),
            pivots: None,
        },
        Kernel {
            name: "gyroscopic",
            route: R_GYRO,
            doc: "Gyroscopic term of Table 2, ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r = −vec([P, Ω]).",
            state: StateArgs::Split,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Array(vec![("Table 2, Eq. (11): gyroscopic term -vec([P, W])", e.gyroscopic.data().to_vec())]),
            pivots: None,
        },
    ]
}

/// The kernels of the right-hand sides.
fn rhs_kernels(e: &Equations) -> Vec<Kernel<'_>> {
    let qdot: Vec<Id> = e.qdot_of_w.data().to_vec();
    let lag_q: Vec<Id> = e.qd.clone();
    vec![
        Kernel {
            name: "rhs_table2",
            route: R_TABLE2,
            doc: "Cayley-form right-hand side d(q, ω)/dt by the faithful Table 2 assembly.",
            state: StateArgs::Stacked,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Array(vec![
                ("Eq. (9): dq/dt = A(q) w", e.qdot_table2.data().to_vec()),
                (
                    "Table 2, Eqs. (12), (23)-(26), (28), (31): dw/dt",
                    e.table2.solution.data().to_vec(),
                ),
            ]),
            pivots: Some((&e.table2.pivots, Factor::Table2)),
        },
        Kernel {
            name: "rhs",
            route: R_FAST,
            doc: "Cayley-form right-hand side d(q, ω)/dt by the fast route (algebraically equal to Table 2).",
            state: StateArgs::Stacked,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Array(vec![
                ("Eq. (9): dq/dt = A(q) w", qdot),
                (
                    "Fast route, Eqs. (7), (26): A^-1 (qdd - Adot w)",
                    e.fast_wdot.data().to_vec(),
                ),
            ]),
            pivots: Some((&e.fast_pivots, Factor::J)),
        },
        Kernel {
            name: "lagrange_rhs",
            route: R_LAGRANGE,
            doc: "Ordinary Lagrange equations d(q, q̇)/dt of the same model (for cross-checks).",
            state: StateArgs::Stacked,
            second: SymbolKind::Velocity,
            outputs: Outputs::Array(vec![
                ("dq/dt = qd", lag_q),
                (
                    "Lagrange: J qdd = f + dT/dq - Jdot qd - Kdot",
                    e.lagrange.solution.data().to_vec(),
                ),
            ]),
            pivots: Some((&e.lagrange.pivots, Factor::J)),
        },
    ]
}

const R_JAC: &str = "∂ẏ/∂y of the fast route `rhs` on the DAG: ∂q̇/∂ω = A(q) (Eq. 10), ∂q̇/∂q \
differentiated from q̇ = ½ vec((I+Q) Ω (I−Q)), ∂ω̇/∂y differentiated from the fast route's ω̇ by \
the cheapest of forward mode, reverse mode and the implicitly differentiated solve (see the \
docs), structural zeros not computed, CSE'd";
const R_LAG_JAC: &str = "∂ẏ/∂y of `lagrange_rhs` on the DAG: ∂q̇/∂q = 0, ∂q̇/∂q̇ = I, ∂q̈/∂y \
differentiated from the Lagrange route's q̈ by the cheapest of forward mode, reverse mode and \
the implicitly differentiated solve (see the docs), structural zeros not computed, CSE'd";

/// The docs of the Jacobian kernels (they name the mode chosen and both modes' flops).
struct JacobianDocs {
    rhs: String,
    lagrange: String,
    /// Of `rhs_param_jacobian`, when generated.
    param: Option<String>,
}

impl JacobianDocs {
    fn new(jac: &Jacobians) -> Self {
        let mode = |d: &DynamicRows, what: &str| {
            let kept = match d.mode {
                Mode::Forward => "forward mode",
                Mode::Reverse => "reverse mode",
                Mode::Implicit => "the implicit solve",
            };
            match d.forward_flops {
                Some(f) => format!(
                    "{what} by {kept}: the cheapest on the DAG (operations before CSE) of forward \
                     mode ({f}), reverse mode ({}) and the implicitly differentiated solve ({})",
                    d.reverse_flops, d.implicit_flops
                ),
                None => format!(
                    "{what} by {kept}: the cheaper on the DAG (operations before CSE) of reverse \
                     mode ({}) and the implicitly differentiated solve ({}); forward mode, which \
                     differentiates the solve on top of what the implicit mode differentiates, \
                     is not built",
                    d.reverse_flops, d.implicit_flops
                ),
            }
        };
        let layout = "Row i is ∂ẏ_i/∂y, column j the state component y_j (`jac[i][j]`).";
        JacobianDocs {
            rhs: format!(
                "Jacobian ∂ẏ/∂y of [`Self::rhs`], state y = [q; ω]: rows 0..M are ∂q̇/∂y = \
                 [∂(A(q)ω)/∂q | A(q)], rows M..2M are ∂ω̇/∂y = [∂ω̇/∂q | ∂ω̇/∂ω]. {layout} {}.",
                mode(&jac.rhs_dynamic, "∂ω̇/∂y")
            ),
            lagrange: format!(
                "Jacobian ∂ẏ/∂y of [`Self::lagrange_rhs`], state y = [q; q̇]: rows 0..M are \
                 [0 | I], rows M..2M are ∂q̈/∂y = [∂q̈/∂q | ∂q̈/∂q̇]. {layout} {}.",
                mode(&jac.lagrange_dynamic, "∂q̈/∂y")
            ),
            param: jac.rhs_param.as_ref().map(|p| {
                format!(
                    "Jacobian ∂ẏ/∂p of [`Self::rhs`] with respect to every scalar component of the \
                     parameters and then of the inputs (declaration order, vectors and matrices \
                     component by component, row-major; column j is named by \
                     [`Self::PARAM_JACOBIAN_COLUMNS`]`[j]`), state y = [q; ω]: rows 0..M are \
                     ∂q̇/∂p = 0 (q̇ = A(q)ω), rows M..2M are ∂ω̇/∂p, `jac[i][j]` = ∂ẏ_i/∂p_j. {}.",
                    mode(&p.dynamic, "∂ω̇/∂p")
                )
            }),
        }
    }
}

/// The kernels of the Jacobians of the right-hand sides (pivots of the same LDLᵀ as the RHS); none
/// when the Jacobians were not derived ([`RustOptions::jacobians`] off).
fn jacobian_kernels<'a>(
    e: &'a Equations,
    jac: Option<(&Jacobians, &'a JacobianDocs)>,
) -> Vec<Kernel<'a>> {
    let Some((jac, docs)) = jac else {
        return Vec::new();
    };
    let cols = 2 * e.qd.len();
    let mut kernels = vec![
        Kernel {
            name: "rhs_jacobian",
            route: R_JAC,
            doc: &docs.rhs,
            state: StateArgs::Stacked,
            second: SymbolKind::QuasiVelocity,
            outputs: Outputs::Matrix {
                cols,
                blocks: vec![
                    (
                        "Eqs. (8), (10): d(dq/dt)/dy = [d(A(q) w)/dq | A(q)]",
                        jac.rhs_kinematic.clone(),
                    ),
                    ("Fast route: d(dw/dt)/dy", jac.rhs_dynamic.entries.clone()),
                ],
            },
            pivots: Some((&e.fast_pivots, Factor::J)),
        },
        Kernel {
            name: "lagrange_jacobian",
            route: R_LAG_JAC,
            doc: &docs.lagrange,
            state: StateArgs::Stacked,
            second: SymbolKind::Velocity,
            outputs: Outputs::Matrix {
                cols,
                blocks: vec![
                    ("d(dq/dt)/dy = [0 | I]", jac.lagrange_kinematic.clone()),
                    ("Lagrange: d(qdd)/dy", jac.lagrange_dynamic.entries.clone()),
                ],
            },
            pivots: Some((&e.lagrange.pivots, Factor::J)),
        },
    ];
    kernels.extend(param_jacobian_kernel(e, jac, docs));
    kernels
}

const R_PARAM_JAC: &str = "∂ẏ/∂p of the fast route `rhs` on the DAG: ∂q̇/∂p = 0, ∂ω̇/∂p \
differentiated from the fast route's ω̇ by the cheaper of reverse mode and the implicitly \
differentiated solve A⁻¹J⁻¹(∂h/∂p − ∂J/∂p q̈) (see the docs), structural zeros not computed, CSE'd";

/// The kernel of `rhs_param_jacobian` (none when the model has no parameters and no inputs).
fn param_jacobian_kernel<'a>(
    e: &'a Equations,
    jac: &Jacobians,
    docs: &'a JacobianDocs,
) -> Option<Kernel<'a>> {
    let (p, doc) = jac.rhs_param.as_ref().zip(docs.param.as_ref())?;
    Some(Kernel {
        name: "rhs_param_jacobian",
        route: R_PARAM_JAC,
        doc,
        state: StateArgs::Stacked,
        second: SymbolKind::QuasiVelocity,
        outputs: Outputs::Matrix {
            cols: p.columns.len(),
            blocks: vec![
                ("d(dq/dt)/dp = 0", p.kinematic.clone()),
                ("Fast route: d(dw/dt)/dp", p.dynamic.entries.clone()),
            ],
        },
        pivots: Some((&e.fast_pivots, Factor::J)),
    })
}

/// `PARAM_JACOBIAN_COLUMNS`: the name of every column of `rhs_param_jacobian`.
fn param_columns_const(jac: Option<&Jacobians>) -> Option<TokenStream> {
    let cols = &jac?.rhs_param.as_ref()?.columns;
    let n = Literal::usize_unsuffixed(cols.len());
    Some(quote! {
        /// The column names of [`Self::rhs_param_jacobian`] in order: every scalar component of
        /// the parameters, then of the inputs, in declaration order (matrices row-major).
        pub const PARAM_JACOBIAN_COLUMNS: [&'static str; #n] = [#(#cols),*];
    })
}

/// The doc attributes of a Jacobian method: its doc, route, arithmetic and the pivot error.
fn jacobian_docs(doc: &str, route: &str, arith: &str) -> TokenStream {
    quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #route]
        #[doc = ""]
        #[doc = #arith]
        #[doc = ""]
        #[doc = " Returns `RhsError::NotPositiveDefinite` (and leaves `jac` untouched) when the mass matrix is not positive definite."]
    }
}

/// The public wrapper of a Jacobian kernel: pivots checked like the right-hand sides', `jac`
/// written only when they pass.
fn jacobian_method(
    k: &Kernel<'_>,
    (ops, fused, uses_t): (OpCounts, Option<OpCounts>, bool),
    extra: &[TokenStream],
    kmod: &proc_macro2::Ident,
    m: usize,
) -> TokenStream {
    let fname = format_ident!("{}", k.name);
    let names = k.pivots.map_or(Factor::J, |(_, f)| f).names_const();
    let (t_arg, t_param) = if uses_t {
        (quote!(t,), quote!(t: f64))
    } else {
        (quote!(), quote!(_t: f64))
    };
    let doc = format!(" {}", k.doc);
    let route_doc = format!(" Route: {}.", k.route);
    let arith_doc = match fused {
        Some(f) => format!(
            " Arithmetic: {} flops; on a CPU with FMA {} instructions with fused multiply-adds \
             (`cayley_runtime::fma`).",
            ops.flops(),
            f.instructions()
        ),
        None => format!(" Arithmetic: {} flops.", ops.flops()),
    };
    let cols = match k.outputs {
        Outputs::Matrix { cols, .. } => cols,
        _ => 2 * m,
    };
    let (ml, dl, cl) = (
        Literal::usize_unsuffixed(m),
        Literal::usize_unsuffixed(2 * m),
        Literal::usize_unsuffixed(cols),
    );
    let docs = jacobian_docs(&doc, &route_doc, &arith_doc);
    quote! {
        #docs
        pub fn #fname(&self, #t_param, y: &[f64; #dl], jac: &mut [[f64; #cl]; #dl]) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {
            let mut pivots = [0.0; #ml];
            let out = #kmod::#fname(y, #t_arg #(#extra,)* &mut pivots);
            #kmod::check_pivots(&pivots, &#kmod::#names)?;
            *jac = out;
            Ok(())
        }
    }
}

const R_JAC_INPUTS: &str = "the scalar part of `rhs_jacobian`: the kinematic rows, the pivots, \
and for the column body (`dynamics/columns.rs`) each column's E, K, U, P rows and the uniform \
values, packed four columns to a row";

/// The scalar kernel `rhs_jacobian_inputs` of the column form of `rhs_jacobian` (`k`): the
/// packed array of [`ColumnBlocks::packed`] as its returned matrix, the same pivots.
fn columns_inputs_kernel<'a>(k: &Kernel<'a>, b: &ColumnBlocks) -> Kernel<'a> {
    Kernel {
        name: "rhs_jacobian_inputs",
        route: R_JAC_INPUTS,
        doc: "The packed inputs of `rhs_jacobian_columns` (per group of four columns one row per \
              lane input, then the uniform values) and the pivots of J.",
        state: k.state,
        second: k.second,
        outputs: Outputs::Matrix {
            cols: super::columns::LANES,
            blocks: vec![("Column inputs (E, K, U, P) and uniform values", b.packed())],
        },
        pivots: k.pivots,
    }
}

/// `rhs_jacobian` in its column form: the inputs kernel, the pivot check, the lane kernel
/// writing `jac` (only when the pivots pass).
fn columns_method(
    k: &Kernel<'_>,
    ek: &EmittedKernel,
    inputs: &EmittedKernel,
    kmod: &proc_macro2::Ident,
    m: usize,
) -> TokenStream {
    let fname = format_ident!("{}", k.name);
    let (t_arg, t_param) = if inputs.uses_t {
        (quote!(t,), quote!(t: f64))
    } else {
        (quote!(), quote!(_t: f64))
    };
    let extra = &inputs.extra_args;
    let doc = format!(" {}", k.doc);
    let route_doc = format!(" Route: {}.", k.route);
    let arith_doc = format!(
        " Arithmetic: the scalar program has {} flops ({} instructions with fused multiply-adds); \
         run as its scalar part `rhs_jacobian_inputs` and the column body on four columns at a \
         time (`Lanes<4>`, `dynamics/columns.rs`).",
        ek.ops.flops(),
        ek.fused.map_or(ek.ops.instructions(), |f| f.instructions())
    );
    let (ml, dl) = (
        Literal::usize_unsuffixed(m),
        Literal::usize_unsuffixed(2 * m),
    );
    let docs = jacobian_docs(&doc, &route_doc, &arith_doc);
    quote! {
        #docs
        pub fn #fname(&self, #t_param, y: &[f64; #dl], jac: &mut [[f64; #dl]; #dl]) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {
            let mut pivots = [0.0; #ml];
            let a = #kmod::rhs_jacobian_inputs(y, #t_arg #(#extra,)* &mut pivots);
            #kmod::check_pivots(&pivots, &#kmod::J_PIVOTS)?;
            #kmod::rhs_jacobian_columns(&a, jac);
            Ok(())
        }
    }
}

/// The Rust names of a model's generated items.
struct Names {
    /// The model type (`Foo`).
    ty: proc_macro2::Ident,
    /// `FooParams`.
    params_ty: proc_macro2::Ident,
    /// `FooInputs`.
    inputs_ty: proc_macro2::Ident,
    /// The kernel module (`foo_kernels`).
    kmod: proc_macro2::Ident,
}

/// `s` as an identifier of model `model`'s generated code.
fn ident(model: &str, s: &str) -> Result<proc_macro2::Ident, DynamicsError> {
    syn::parse_str::<proc_macro2::Ident>(s).map_err(|_| DynamicsError::InvalidName {
        model: model.to_string(),
        name: s.to_string(),
    })
}

impl Names {
    /// The names of `model`'s items; every parameter and input name checked as an identifier.
    fn new(model: &SymbolicModel) -> Result<Self, DynamicsError> {
        let name = &model.name;
        let id = |s: &str| ident(name, s);
        let names = Names {
            ty: id(name)?,
            params_ty: id(&format!("{name}Params"))?,
            inputs_ty: id(&format!("{name}Inputs"))?,
            kmod: id(&format!("{}_kernels", to_snake(name)))?,
        };
        for d in model.params.iter().chain(&model.inputs) {
            id(&d.name)?;
        }
        Ok(names)
    }
}

/// What the kernels contribute to the file.
#[derive(Default)]
struct FileParts {
    /// The kernels' text (inside the kernel module).
    kernel_items: Vec<String>,
    /// The public methods of the model type.
    methods: Vec<TokenStream>,
    /// The associated constants of the model type.
    consts: Vec<TokenStream>,
    /// The kernels for the C emitter.
    c_kernels: Vec<(Program, FunctionSpec, Annotations)>,
    /// One report per generated function.
    reports: Vec<FunctionReport>,
}

/// Builds the whole generated file.
pub(crate) fn emit(
    model: &SymbolicModel,
    eqs: Equations,
    jac: Option<Jacobians>,
    opts: &RustOptions,
    labeler: &Labeler,
) -> Result<super::Generated, DynamicsError> {
    let m = model.q.len();
    let names = Names::new(model)?;
    let jac_docs = jac.as_ref().map(JacobianDocs::new);
    let mut kernels = info_kernels(model, &eqs);
    kernels.extend(rhs_kernels(&eqs));
    kernels.extend(jacobian_kernels(&eqs, jac.as_ref().zip(jac_docs.as_ref())));
    if !opts.table2 {
        kernels.retain(|k| !TABLE2_KERNELS.contains(&k.name));
    }

    let emitter = Emitter {
        model,
        eqs: &eqs,
        m,
        opts,
        labeler,
    };
    let mut parts = FileParts::default();
    parts.consts.push(coordinates_const(model, m));
    parts.consts.extend(param_columns_const(jac.as_ref()));
    let columns = jac
        .as_ref()
        .and_then(|j| j.rhs_columns.as_ref())
        .map(|b| (b, Program::build(&eqs.g, &b.body)))
        .filter(|(_, p)| p.instrs().len() <= super::columns::MAX_BODY);
    for k in &kernels {
        let ek = emitter.kernel(k)?;
        parts.consts.extend(flops_consts(k, &ek));
        parts.reports.push(FunctionReport {
            name: k.name,
            route: k.route,
            ops: ek.ops,
            fused: ek.fused,
        });
        match &columns {
            Some((blocks, body)) if k.name == "rhs_jacobian" => {
                // The scalar program is the C kernel's and the report's; the Rust method runs
                // the inputs kernel and the column body on lanes (`dynamics/columns.rs`).
                let inputs = emitter.kernel(&columns_inputs_kernel(k, blocks))?;
                let text = super::columns::lane_kernel(blocks, &eqs.g, body).map_err(|e| {
                    DynamicsError::Emit {
                        model: model.name.clone(),
                        function: "rhs_jacobian_columns".to_string(),
                        message: e.to_string(),
                    }
                })?;
                parts
                    .methods
                    .push(columns_method(k, &ek, &inputs, &names.kmod, m));
                parts.kernel_items.push(inputs.text);
                parts.kernel_items.push(text);
            }
            _ => {
                parts.methods.push(method(k, &ek, &names.kmod, m));
                parts.kernel_items.push(ek.text);
            }
        }
        parts.c_kernels.push(ek.kernel);
    }
    let stm_items =
        super::stm::model_items(&eqs.g, model, jac.as_ref(), opts, (&names.ty, &names.kmod))?
            .into_parts(
                &mut parts.kernel_items,
                &mut parts.reports,
                &mut parts.c_kernels,
            );
    let items = type_items(model, &names, &parts, stm_items)?;
    parts
        .kernel_items
        .insert(0, check_pivots_text(model, &eqs.order));
    let header = format!("model `{}` (N = {}, M = {m})", model.name, model.n);
    let code = file_text(model, &names, &header, &parts, items)?;
    Ok(super::Generated {
        name: model.name.clone(),
        code,
        functions: parts.reports,
        kernels: parts.c_kernels,
        header,
    })
}

/// The public method of a kernel on the model type.
fn method(k: &Kernel<'_>, ek: &EmittedKernel, kmod: &proc_macro2::Ident, m: usize) -> TokenStream {
    if matches!(k.outputs, Outputs::Matrix { .. }) {
        return jacobian_method(k, (ek.ops, ek.fused, ek.uses_t), &ek.extra_args, kmod, m);
    }
    if k.pivots.is_some() {
        return rhs_method(k, ek, kmod, m);
    }
    let fname = format_ident!("{}", k.name);
    let extra = &ek.extra_args;
    let ml = Literal::usize_unsuffixed(m);
    let (t_arg, t_param) = if ek.uses_t {
        (quote!(t,), quote!(t: f64))
    } else {
        (quote!(), quote!(_t: f64))
    };
    let doc = format!(" {}", k.doc);
    let route_doc = format!(" Route: {}.", k.route);
    let second = if k.second == SymbolKind::Velocity {
        quote!(qdot)
    } else {
        quote!(omega)
    };
    let takes_t = matches!(k.name, "generalized_force");
    match &k.outputs {
        Outputs::Scalar(..) => quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #route_doc]
            pub fn #fname(&self, q: &[f64; #ml], #second: &[f64; #ml]) -> f64 {
                #kmod::#fname(q, #second, #(#extra),*)
            }
        },
        _ if takes_t => quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #route_doc]
            pub fn #fname(&self, #t_param, q: &[f64; #ml], #second: &[f64; #ml]) -> [f64; #ml] {
                #kmod::#fname(q, #second, #t_arg #(#extra),*)
            }
        },
        _ => quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #route_doc]
            pub fn #fname(&self, q: &[f64; #ml], #second: &[f64; #ml]) -> [f64; #ml] {
                #kmod::#fname(q, #second, #(#extra),*)
            }
        },
    }
}

/// The public wrapper of a right-hand side kernel: pivots checked, `dydt` written only when they
/// pass.
fn rhs_method(
    k: &Kernel<'_>,
    ek: &EmittedKernel,
    kmod: &proc_macro2::Ident,
    m: usize,
) -> TokenStream {
    let fname = format_ident!("{}", k.name);
    let names = k.pivots.map_or(Factor::J, |(_, f)| f).names_const();
    let extra = &ek.extra_args;
    let (ml, dl) = (
        Literal::usize_unsuffixed(m),
        Literal::usize_unsuffixed(2 * m),
    );
    let (t_arg, t_param) = if ek.uses_t {
        (quote!(t,), quote!(t: f64))
    } else {
        (quote!(), quote!(_t: f64))
    };
    let doc = format!(" {}", k.doc);
    let route_doc = format!(" Route: {}.", k.route);
    let state_doc = if k.second == SymbolKind::Velocity {
        " State y = [q; q̇]."
    } else {
        " State y = [q; ω]."
    };
    let arith_doc = match ek.fused {
        Some(f) => format!(
            " Arithmetic: {} flops; on a CPU with FMA {} instructions with fused \
             multiply-adds (`cayley_runtime::fma`; `FmaPolicy::Never` runs the unfused \
             operations).",
            ek.ops.flops(),
            f.instructions()
        ),
        None => format!(" Arithmetic: {} flops.", ek.ops.flops()),
    };
    quote! {
        #[doc = #doc]
        #[doc = ""]
        #[doc = #route_doc]
        #[doc = ""]
        #[doc = #arith_doc]
        #[doc = ""]
        #[doc = #state_doc]
        #[doc = " Returns `RhsError::NotPositiveDefinite` (and leaves `dydt` untouched) when the mass matrix is not positive definite."]
        pub fn #fname(&self, #t_param, y: &[f64; #dl], dydt: &mut [f64; #dl]) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {
            let mut pivots = [0.0; #ml];
            let out = #kmod::#fname(y, #t_arg #(#extra,)* &mut pivots);
            #kmod::check_pivots(&pivots, &#kmod::#names)?;
            *dydt = out;
            Ok(())
        }
    }
}

/// `NAME_FLOPS` (and `NAME_FMA_INSTRUCTIONS` for a fused kernel) of a kernel.
fn flops_consts(k: &Kernel<'_>, ek: &EmittedKernel) -> Vec<TokenStream> {
    let flops_name = format_ident!("{}_FLOPS", k.name.to_uppercase());
    let flops = Literal::usize_unsuffixed(ek.ops.flops());
    let flops_doc = format!(
        " Floating-point operations of [`Self::{}`] ({}).",
        k.name, ek.ops
    );
    let mut consts = vec![quote!(#[doc = #flops_doc] pub const #flops_name: usize = #flops;)];
    if let Some(f) = ek.fused {
        let name = format_ident!("{}_FMA_INSTRUCTIONS", k.name.to_uppercase());
        let n = Literal::usize_unsuffixed(f.instructions());
        let doc = format!(
            " Floating-point instructions of [`Self::{}`] with fused multiply-adds ({} fma).",
            k.name, f.fma
        );
        consts.push(quote!(#[doc = #doc] pub const #name: usize = #n;));
    }
    consts
}

/// The model type, its parameter and input structs, its `impl` and the `OdeSystem` impl, then
/// the variational items.
fn type_items(
    model: &SymbolicModel,
    names: &Names,
    parts: &FileParts,
    stm_items: TokenStream,
) -> Result<TokenStream, DynamicsError> {
    let Names {
        ty,
        params_ty,
        inputs_ty,
        ..
    } = names;
    let name = &model.name;
    let m = model.q.len();
    let (ml, dl) = (
        Literal::usize_unsuffixed(m),
        Literal::usize_unsuffixed(2 * m),
    );
    let (consts, methods) = (&parts.consts, &parts.methods);
    let id = |s: &str| ident(name, s);
    let pfields = fields(&model.params, "Parameter", &id)?;
    let ifields = fields(&model.inputs, "Input", &id)?;
    let maps = super::maps::map_items(model, m);
    let (map_docs, map_consts, map_methods, map_forward) =
        (maps.docs, maps.consts, maps.methods, maps.forward);
    let vis = super::stm::visibility(model);
    let docs: Vec<TokenStream> = model
        .docs
        .iter()
        .map(|d| {
            let d = format!(" {}", d.trim_start());
            quote!(#[doc = #d])
        })
        .collect();
    let n_l = Literal::usize_unsuffixed(model.n);
    let dof_l = Literal::usize_unsuffixed(model.m);
    let pdoc = format!(" Parameters of [`{name}`] (values given at run time).");
    let idoc = format!(
        " Inputs of [`{name}`] (controls): read from `self.inputs` by every function, so set them between integration calls."
    );
    let mdoc = format!(
        " The Cayley form of `{name}`: N = {}, M = {} coordinates ({} real), state y = [q; ω] of length {}.",
        model.n,
        m,
        model.m,
        2 * m
    );
    Ok(quote! {
        #(#docs)*
        #[doc = ""]
        #[doc = #mdoc]
        #map_docs
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        #vis struct #ty {
            /// The parameters.
            pub params: #params_ty,
            /// The inputs, held constant during an `OdeSystem::rhs` call.
            pub inputs: #inputs_ty,
        }

        #[doc = #pdoc]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        #vis struct #params_ty { #(#pfields,)* }

        #[doc = #idoc]
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        #vis struct #inputs_ty { #(#ifields,)* }

        impl #ty {
            /// N, the dimension of the equivalent rigid body.
            pub const N: usize = #n_l;
            /// M = N(N−1)/2, the number of (padded) coordinates.
            pub const M: usize = #ml;
            /// The number of real coordinates (the rest are fictitious, held at zero).
            pub const DOF: usize = #dof_l;
            #map_consts
            #(#consts)*

            /// A model with the given parameters and inputs.
            pub fn new(params: #params_ty, inputs: #inputs_ty) -> Self {
                Self { params, inputs }
            }

            #(#methods)*
            #map_methods
        }

        impl ::cayley_runtime::OdeSystem<#dl> for #ty {
            /// The fast Cayley-form right-hand side [`Self::rhs`], state y = [q; ω].
            fn rhs(&self, t: f64, y: &[f64; #dl], dydt: &mut [f64; #dl]) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {
                #ty::rhs(self, t, y, dydt)
            }
            #map_forward
        }

        #stm_items
    })
}

/// The file's text: the header with every function's operation counts, the outer items
/// (formatted by prettyplease) and the kernel module (the emitter's text, indented).
fn file_text(
    model: &SymbolicModel,
    names: &Names,
    header: &str,
    parts: &FileParts,
    items: TokenStream,
) -> Result<String, DynamicsError> {
    let name = &model.name;
    let kmod = &names.kmod;
    let summary: Vec<String> = parts
        .reports
        .iter()
        .map(|r| format!("{}: {}", r.name, r.ops))
        .collect();
    let summary_refs: Vec<&str> = summary.iter().map(String::as_str).collect();
    let file = syn::parse2::<syn::File>(items).map_err(|e| DynamicsError::Emit {
        model: name.clone(),
        function: "items".to_string(),
        message: e.to_string(),
    })?;
    let mut code = file_header(header, &summary_refs);
    code.push_str(&prettyplease::unparse(&file));
    code.push('\n');
    code.push_str(&format!(
        "/// Straight-line kernels of [`{name}`] (generated; use the methods of [`{name}`]).\n\
         #[doc(hidden)]\n"
    ));
    push_allow(&mut code, 0);
    code.push_str(&format!("mod {kmod} {{\n"));
    for (i, k) in parts.kernel_items.iter().enumerate() {
        if i > 0 {
            code.push('\n');
        }
        code.push_str(&indent(k, 4));
    }
    code.push_str("}\n");
    Ok(code)
}

/// The fields of the parameter or input struct.
fn fields(
    decls: &[Decl],
    what: &str,
    ident: &dyn Fn(&str) -> Result<proc_macro2::Ident, DynamicsError>,
) -> Result<Vec<TokenStream>, DynamicsError> {
    decls
        .iter()
        .map(|d| {
            let n = ident(&d.name)?;
            let t = rust_type(d.shape);
            let doc = format!(" {what} `{}` ({}).", d.name, d.shape);
            Ok(quote!(#[doc = #doc] pub #n: #t))
        })
        .collect()
}

/// The name of each of the M coordinates: the model's names, then `q<i> (fictitious)` for the
/// padding.
pub(super) fn coordinate_names(model: &SymbolicModel, m: usize) -> Vec<String> {
    (0..m)
        .map(|i| match model.coords.get(i) {
            Some(c) if i < model.m => c.clone(),
            _ => format!("q{i} (fictitious)"),
        })
        .collect()
}

/// `Foo::COORDINATES`: the name of every coordinate, in state order.
fn coordinates_const(model: &SymbolicModel, m: usize) -> TokenStream {
    let names = coordinate_names(model, m);
    let n = Literal::usize_unsuffixed(m);
    quote! {
        /// The name of every coordinate q_i in state order (y[i] and, for ω, y[M + i]): the
        /// model's coordinates, then the fictitious ones of the padding (`"q<i> (fictitious)"`).
        /// `RhsError::NotPositiveDefinite` names a failing pivot by these names.
        pub const COORDINATES: [&'static str; #n] = [#(#names),*];
    }
}

/// `check_pivots`: the first LDLᵀ pivot that is not a positive finite number, as an error with
/// its index in elimination order and the name of what it belongs to (unrolled); then the
/// names of the pivots of J (`J_PIVOTS`, coordinate names in the elimination order `order`) and
/// of AᵀJA (`TABLE2_PIVOTS`, the quasi velocities `w<i>`).
fn check_pivots_text(model: &SymbolicModel, order: &[usize]) -> String {
    let m = order.len();
    let coords = coordinate_names(model, m);
    let mut s = String::from(
        "/// The first LDLᵀ pivot that is not a positive finite number, as an error naming it by\n\
         /// `names` (`names[i]` is what pivot i belongs to).\n",
    );
    s.push_str(&format!(
        "pub fn check_pivots(\n    p: &[f64; {m}],\n    names: &[&'static str; {m}],\n) -> ::core::result::Result<(), ::cayley_runtime::RhsError> {{\n"
    ));
    for i in 0..m {
        s.push_str(&format!(
            "    if !(p[{i}] > 0.0 && p[{i}] < f64::INFINITY) {{\n        \
             return Err(::cayley_runtime::RhsError::NotPositiveDefinite {{\n            \
             pivot: {i},\n            value: p[{i}],\n            coordinate: Some(names[{i}]),\n        \
             }});\n    }}\n"
        ));
    }
    s.push_str("    Ok(())\n}\n\n");
    let list = |names: Vec<String>| {
        names
            .iter()
            .map(|n| format!("{n:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let j: Vec<String> = order.iter().map(|&i| coords[i].clone()).collect();
    s.push_str(&format!(
        "/// The coordinate of each pivot of J's LDLᵀ, in elimination order.\n\
         pub const J_PIVOTS: [&str; {m}] = [{}];\n\n",
        list(j)
    ));
    let w: Vec<String> = (0..m).map(|i| format!("{OMEGA}{i}")).collect();
    s.push_str(&format!(
        "/// The quasi velocity of each pivot of AᵀJA's LDLᵀ (`rhs_table2`), in elimination order.\n\
         pub const TABLE2_PIVOTS: [&str; {m}] = [{}];\n",
        list(w)
    ));
    s
}

/// `FooBar` → `foo_bar`.
pub(super) fn to_snake(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if c.is_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.extend(c.to_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::to_snake;

    /// Type names become module and function names: `RigidMrp` → `rigid_mrp`, no leading `_`.
    #[test]
    fn snake_case_of_type_names() {
        assert_eq!(to_snake("RigidMrp"), "rigid_mrp");
        assert_eq!(to_snake("X"), "x");
        assert_eq!(to_snake("Pendulum2"), "pendulum2");
        assert_eq!(to_snake("ChainN5Link"), "chain_n5_link");
    }
}
