//! The Rust emitter: a [`Program`] and a [`FunctionSpec`] become Rust functions, as text.
//!
//! Generated functions are `f64` only (see [`emit`](crate::emit)), use fixed-size arrays, allocate
//! nothing, contain no loops, no indexing that can fail at run time (all indices are constants
//! within the array types, checked by rustc) and no panics. Every instruction is one `let tN = …;`
//! statement printed by [`print::Printer`], every output one store, each output block preceded by
//! a `// <equation tag>` comment. The text is laid out by the emitter itself (four-space
//! indentation, statements broken before an operator past [`print::WIDTH`] columns): nothing goes
//! through a formatter, and the proc-macro gets its tokens by lexing the finished text once.
//!
//! [`emit_annotated`] adds what a reader needs and the machine does not ([`Annotations`]): named
//! views of array parameters (`let [q0, q1, _, w0, …] = *y;` at the top of each body that reads
//! them, after their comment lines, so the statements read `q0` instead of `y[0]`; unread
//! elements are `_`) and a `// label` comment above each instruction that computes a named
//! quantity. The instructions, and so the operations, are the same as without them.
//!
//! A function longer than [`RustOptions::max_instrs_per_fn`] statements is emitted as the parts
//! of [`Program::split`]: private `name_partK` functions that exchange values through a stack
//! array `spill`, called in order by `name`.
//!
//! With [`RustOptions::fma`] a function has two bodies: the fused program (multiply-adds
//! `F::fma(a, b, c)`, generic over `F: cayley_runtime::fma::Fma`, `#[inline(always)]` so that it
//! compiles into the FMA-enabled caller) and the program as it is (`name_unfused`).
//! - In one part: `name` packs its arguments into `NameArgs: cayley_runtime::fma::Kernel` and calls
//!   `cayley_runtime::fma::run`, whose `Kernel::run::<F>` picks the body by `F::FUSED`.
//! - In several parts: `name` asks `cayley_runtime::fma::fused()` once; if so it runs the fused
//!   parts through `cayley_runtime::fma::run`, one dispatch `NameFusedGroupK` per group of
//!   consecutive parts of at most [`DISPATCH_STATEMENTS`] statements and [`DISPATCH_PARTS`] times
//!   the part size (an optimized build compiles
//!   a group into one FMA-enabled function; each part stays its own `#[inline(always)]` function
//!   of at most the part size), otherwise `name_unfused`.

use super::print::{self, push_line, Printer, Rust, SPILL};
use super::{
    input_accesses, output_targets, Access, Annotations, EmitError, FunctionSpec, Param, ParamType,
    View,
};
use crate::program::split::{Part, Split};
use crate::program::{Operand, Program};
use std::fmt::Write as _;

/// Options of the Rust emitter.
#[derive(Clone, Debug)]
pub struct RustOptions {
    /// Most statements (instructions plus output stores) in one function body; longer functions
    /// are split into parts. (A single instruction with more stores than this stays in one part.)
    pub max_instrs_per_fn: usize,
    /// Emit `pub fn` (otherwise private `fn`).
    pub public: bool,
    /// Fuse multiply-adds ([`Program::fuse_multiply_adds`]) and emit the function with a fused
    /// and an unfused body dispatched through `cayley_runtime::fma` (see the module docs). The
    /// generated code then depends on `cayley_runtime`. Off by default.
    pub fma: bool,
    /// Put `#[allow(clippy::…)]` on every function (long, many-argument functions with long
    /// literals). Off when the caller puts one `allow` on the module that holds the functions.
    pub allow_lints: bool,
    /// Generate the Jacobians `rhs_jacobian`, `lagrange_jacobian` and `rhs_param_jacobian` of a
    /// model's right-hand sides (read by [`crate::dynamics`]; on by default). They roughly triple a model's
    /// generated code, so a caller that never needs them may turn them off.
    pub jacobians: bool,
    /// Generate the variational systems `FooWithStm` and `FooLagrangeWithStm` (state transition
    /// matrix, read by [`crate::dynamics`]; on by default, and only with
    /// [`RustOptions::jacobians`], whose kernels they call).
    pub stm: bool,
    /// Generate the Table 2 route of a model: `rhs_table2` and the quantities it assembles,
    /// `momentum`, `generalized_force` and `gyroscopic` (read by [`crate::dynamics`]; on by
    /// default). They are most of a large model's code (83 % of a 21-link chain's) and only
    /// cross-check the fast `rhs`, so a caller that does not read them may turn them off.
    pub table2: bool,
    /// Also generate the lane kernels of a model's fast `rhs` and of its Lagrange form (read by
    /// [`crate::dynamics`]: a model `Foo` gets `FooLanes<const L: usize>`, L samples evaluated
    /// at once in structure-of-arrays form, implementing `cayley_runtime::ensemble::LaneSystem`,
    /// and `FooLagrangeLanes<L>`, whose `LaneSystem` is `lagrange_rhs`). It adds two more
    /// bodies of each per lane count used, so it is off by default.
    pub lanes: bool,
    /// Generate only the lane items of a model (for a file included next to the model's type
    /// generated elsewhere, e.g. by the `cayley_model!` macro). Off by default.
    pub lanes_only: bool,
}

impl Default for RustOptions {
    fn default() -> Self {
        RustOptions {
            max_instrs_per_fn: 1500,
            public: true,
            fma: false,
            allow_lints: true,
            jacobians: true,
            stm: true,
            table2: true,
            lanes: false,
            lanes_only: false,
        }
    }
}

/// The lints a generated function may trip (what [`RustOptions::allow_lints`] allows).
pub const ALLOWED_LINTS: [&str; 5] = [
    "clippy::approx_constant",
    "clippy::excessive_precision",
    "clippy::too_many_arguments",
    "clippy::too_many_lines",
    "clippy::unreadable_literal",
];

/// Appends `#[allow(…)]` of [`ALLOWED_LINTS`] at `indent` spaces (one lint a line).
pub fn push_allow(out: &mut String, indent: usize) {
    push_line(out, indent, "#[allow(");
    for l in ALLOWED_LINTS {
        push_line(out, indent + 4, &format!("{l},"));
    }
    push_line(out, indent, ")]");
}

/// Emits `program` as Rust items (a function, or a function and its parts; with
/// [`RustOptions::fma`] also the fused body and its kernel types).
pub fn emit_function(
    program: &Program,
    spec: &FunctionSpec,
    opts: &RustOptions,
) -> Result<String, EmitError> {
    emit_prepared(program, fma_program(program, opts).as_ref(), spec, opts)
}

/// [`emit_function`] with the fused program already made (what [`fma_program`] returns for
/// `program` and `opts`), for callers that also report its operation counts.
pub fn emit_prepared(
    program: &Program,
    fused: Option<&Program>,
    spec: &FunctionSpec,
    opts: &RustOptions,
) -> Result<String, EmitError> {
    emit_annotated(program, fused, spec, &Annotations::default(), opts)
}

/// [`emit_prepared`] with [`Annotations`] for a reader: named views of array parameters and
/// comments naming what statements compute (`notes.labels` for `program`, `notes.fused_labels`
/// for `fused`). The operations are the same as without them.
pub fn emit_annotated(
    program: &Program,
    fused: Option<&Program>,
    spec: &FunctionSpec,
    notes: &Annotations,
    opts: &RustOptions,
) -> Result<String, EmitError> {
    print::check_params(spec)?;
    super::check_views(spec, &notes.views)?;
    let plain = Function::new(program, spec, opts, &notes.views, &notes.labels)?;
    let mut out = String::new();
    match fused {
        None => plain.emit(&mut out, &spec.name, &spec.doc, opts.public)?,
        Some(fp) => {
            let fused = Function::new(fp, spec, opts, &notes.views, &notes.fused_labels)?;
            emit_fma(&mut out, &plain, &fused)?;
        }
    }
    Ok(out)
}

/// The program [`emit_function`] emits in FMA form: with [`RustOptions::fma`], `program` with its
/// multiply-adds fused, when there are any (`None` otherwise: emitted as it is).
pub fn fma_program(program: &Program, opts: &RustOptions) -> Option<Program> {
    opts.fma
        .then(|| program.fuse_multiply_adds())
        .filter(|f| f.op_counts().fma > 0)
}

/// The Rust type of a parameter or return value.
pub fn type_text(t: &ParamType) -> Result<String, EmitError> {
    Ok(match t {
        ParamType::Scalar => "f64".into(),
        ParamType::Array(n) => format!("[f64; {n}]"),
        ParamType::Matrix(r, c) => format!("[[f64; {c}]; {r}]"),
        ParamType::Tensor3(a, b, c) => format!("[[[f64; {c}]; {b}]; {a}]"),
        ParamType::Struct(path) => {
            for seg in path.split("::") {
                print::identifier(seg).map_err(|_| EmitError::InvalidIdent(path.clone()))?;
            }
            path.clone()
        }
    })
}

/// The zero value of a returned type.
fn zero_text(t: &ParamType) -> String {
    match t {
        ParamType::Scalar | ParamType::Struct(_) => "0.0".into(),
        ParamType::Array(n) => format!("[0.0; {n}]"),
        ParamType::Matrix(r, c) => format!("[[0.0; {c}]; {r}]"),
        ParamType::Tensor3(a, b, c) => format!("[[[0.0; {c}]; {b}]; {a}]"),
    }
}

/// `name: type` of a parameter (`&type` for arrays and structs, `&mut type` for outputs), with
/// lifetime `lt` on the references (`"'a "` in kernel structs, `""` in signatures).
fn param_text(p: &Param, lt: &str) -> Result<String, EmitError> {
    let ty = type_text(&p.ty)?;
    Ok(match (&p.ty, p.output) {
        (_, true) => format!("{}: &{lt}mut {ty}", p.name),
        (ParamType::Scalar, false) => format!("{}: {ty}", p.name),
        (_, false) => format!("{}: &{lt}{ty}", p.name),
    })
}

/// Appends `///` doc lines (a line's own leading space is kept, one is added where missing).
fn push_docs(out: &mut String, indent: usize, doc: &[String]) {
    for d in doc {
        let d = print::one_line(d);
        if d.trim().is_empty() {
            push_line(out, indent, "///");
        } else if d.starts_with(' ') {
            push_line(out, indent, &format!("///{d}"));
        } else {
            push_line(out, indent, &format!("/// {d}"));
        }
    }
}

/// `snake_case` → `CamelCase`.
pub(crate) fn camel(s: &str) -> String {
    s.split('_')
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect()
}

/// A program with its spec, prepared for printing: input reads, output targets, the stores that
/// are needed and the split into parts.
struct Function<'a> {
    program: &'a Program,
    spec: &'a FunctionSpec,
    opts: &'a RustOptions,
    accesses: Vec<Access>,
    /// How the printer reads each program input: [`Function::accesses`] with the elements of a
    /// viewed array read through their view names.
    printed: Vec<Access>,
    /// The views of array parameters.
    views: &'a [View],
    /// The comment of each instruction that has one.
    labels: &'a [Option<String>],
    /// `(block, target)` of every program output.
    targets: Vec<(usize, &'a Access)>,
    split: Split,
    /// The Rust type of the return value.
    ret: Option<String>,
}

/// How a body is laid out.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Layout {
    /// The whole function: returns `out` (scalar returns as the tail expression).
    Whole,
    /// A part: writes through `out: &mut T` and `spill`.
    Part,
}

impl<'a> Function<'a> {
    fn new(
        program: &'a Program,
        spec: &'a FunctionSpec,
        opts: &'a RustOptions,
        views: &'a [View],
        labels: &'a [Option<String>],
    ) -> Result<Self, EmitError> {
        let accesses = input_accesses(spec, program.inputs())?;
        let printed = super::viewed_accesses(&accesses, views);
        let targets = output_targets(spec, program.outputs().len())?;
        // A returned array starts zeroed: zero entries need no store.
        let zeroed = matches!(
            spec.ret,
            Some(ParamType::Array(_) | ParamType::Matrix(..) | ParamType::Tensor3(..))
        );
        let stores: Vec<usize> = (0..targets.len())
            .filter(|&o| {
                !(zeroed
                    && targets[o].1.base() == FunctionSpec::RETURN
                    && program.outputs()[o] == Operand::Const(0.0))
            })
            .collect();
        let split = program.split(opts.max_instrs_per_fn, &stores);
        let ret = spec.ret.as_ref().map(type_text).transpose()?;
        Ok(Function {
            program,
            spec,
            opts,
            accesses,
            printed,
            views,
            labels,
            targets,
            split,
            ret,
        })
    }

    fn printer(&self) -> Result<Printer<'static, Rust>, EmitError> {
        Printer::new(&Rust, &self.printed)
    }

    fn scalar_ret(&self) -> bool {
        matches!(self.spec.ret, Some(ParamType::Scalar))
    }

    /// The parameter list of the signature.
    fn params(&self) -> Result<Vec<String>, EmitError> {
        self.spec.params.iter().map(|p| param_text(p, "")).collect()
    }

    /// The parameter list of a part: the function's, then `out` and `spill`.
    fn part_params(&self) -> Result<Vec<String>, EmitError> {
        let mut v = self.params()?;
        if let Some(t) = &self.ret {
            v.push(format!("out: &mut {t}"));
        }
        v.push(format!("{SPILL}: &mut [f64; {}]", self.split.slots.max(1)));
        Ok(v)
    }

    /// The call arguments forwarding the function's parameters (`&mut *x` reborrows outputs).
    fn forward_args(&self, reborrow: bool) -> Vec<String> {
        self.spec
            .params
            .iter()
            .map(|p| {
                if p.output && reborrow {
                    format!("{0}: &mut *{0}", p.name)
                } else {
                    p.name.clone()
                }
            })
            .collect()
    }

    /// Appends the attribute lines every function gets.
    fn push_attrs(&self, out: &mut String, inline_always: bool) {
        if inline_always {
            push_line(out, 0, "#[inline(always)]");
        }
        if self.opts.allow_lints {
            push_allow(out, 0);
        }
    }

    /// Appends `vis fn name<generics>(params) -> ret {`.
    fn push_signature(
        &self,
        out: &mut String,
        vis: &str,
        name: &str,
        generics: &str,
        params: &[String],
        ret: Option<&str>,
    ) {
        let ret = ret.map(|r| format!(" -> {r}")).unwrap_or_default();
        let one = format!("{vis}fn {name}{generics}({}){ret} {{", params.join(", "));
        if one.len() <= print::WIDTH {
            push_line(out, 0, &one);
        } else {
            push_line(out, 0, &format!("{vis}fn {name}{generics}("));
            for p in params {
                push_line(out, 4, &format!("{p},"));
            }
            push_line(out, 0, &format!("){ret} {{"));
        }
    }

    /// Emits the function as `name` (one body, or `name` calling its parts).
    fn emit(
        &self,
        out: &mut String,
        name: &str,
        doc: &[String],
        public: bool,
    ) -> Result<(), EmitError> {
        self.emit_as(out, name, doc, public, false)
    }

    /// [`Function::emit`]; `generic` makes the body (or each part) `<F: Fma>` and
    /// `#[inline(always)]` (only for a single part: several fused parts go through
    /// [`emit_fma`]).
    fn emit_as(
        &self,
        out: &mut String,
        name: &str,
        doc: &[String],
        public: bool,
        generic: bool,
    ) -> Result<(), EmitError> {
        let vis = if public { "pub " } else { "" };
        let generics = if generic {
            "<F: ::cayley_runtime::fma::Fma>"
        } else {
            ""
        };
        let p = self.printer()?;
        push_docs(out, 0, doc);
        self.push_attrs(out, generic);
        self.push_signature(
            out,
            vis,
            name,
            generics,
            &self.params()?,
            self.ret.as_deref(),
        );
        if self.split.is_single() {
            self.push_body(out, &p, &self.split.parts[0], Layout::Whole)?;
            push_line(out, 0, "}");
            return Ok(());
        }
        debug_assert!(!generic, "several generic parts are emitted by emit_fma");
        self.push_part_calls(out, |k, args| format!("{name}_part{k}({args});"))?;
        push_line(out, 0, "}");
        for (k, part) in self.split.parts.iter().enumerate() {
            out.push('\n');
            push_docs(out, 0, &[format!("Part {k} of [`{name}`].")]);
            self.push_attrs(out, false);
            self.push_signature(
                out,
                "",
                &format!("{name}_part{k}"),
                "",
                &self.part_params()?,
                None,
            );
            self.push_body(out, &p, part, Layout::Part)?;
            push_line(out, 0, "}");
        }
        Ok(())
    }

    /// The body of a function that runs its parts: `out` and `spill` made, one `call(k, args)`
    /// line per part, `out` returned.
    fn push_part_calls(
        &self,
        out: &mut String,
        call: impl Fn(usize, &str) -> String,
    ) -> Result<(), EmitError> {
        let mut args: Vec<String> = self.spec.params.iter().map(|p| p.name.clone()).collect();
        if self.spec.ret.is_some() {
            args.push("&mut out".into());
        }
        args.push(format!("&mut {SPILL}"));
        let args = args.join(", ");
        self.push_group_calls(out, self.split.parts.len(), |k| call(k, &args))
    }

    /// The body that runs `n` calls in order: `out` (when the function returns an array) and the
    /// spill array declared, then the line `call(g)` for g in 0..`n`, then `out` returned.
    fn push_group_calls(
        &self,
        out: &mut String,
        n: usize,
        call: impl Fn(usize) -> String,
    ) -> Result<(), EmitError> {
        if let Some(t) = &self.spec.ret {
            push_line(out, 4, &format!("let mut out = {};", zero_text(t)));
        }
        push_line(
            out,
            4,
            &format!("let mut {SPILL} = [0.0; {}];", self.split.slots.max(1)),
        );
        for g in 0..n {
            push_line(out, 4, &call(g));
        }
        if self.spec.ret.is_some() {
            push_line(out, 4, "out");
        }
        Ok(())
    }

    /// How many of the part's outputs store into the returned array.
    fn ret_stores(&self, part: &Part) -> usize {
        part.outputs
            .iter()
            .filter(|&&o| self.targets[o].1.base() == FunctionSpec::RETURN)
            .count()
    }

    /// The program inputs (indices) that one part reads, in its instructions or as outputs.
    fn inputs_read(&self, part: &Part) -> std::collections::BTreeSet<usize> {
        let mut read = std::collections::BTreeSet::new();
        for i in part.instrs.clone() {
            self.program.instrs()[i].for_each_operand(|o| {
                if let Operand::Input(j) = o {
                    read.insert(j as usize);
                }
            });
        }
        for &o in &part.outputs {
            if let Operand::Input(j) = self.program.outputs()[o] {
                read.insert(j as usize);
            }
        }
        read
    }

    /// The bindings `let [q0, _, …] = *y;` of the views whose elements the part reads (`inputs`),
    /// each after its comment lines.
    fn push_views(
        &self,
        out: &mut String,
        p: &Printer<'_, Rust>,
        inputs: &std::collections::BTreeSet<usize>,
    ) {
        for v in self.views {
            let read = super::view_reads(&self.accesses, v, inputs.iter().copied());
            push_view(out, p, v, &read);
        }
    }

    /// The statements of one part (or of the whole function) at indentation 4.
    fn push_body(
        &self,
        out: &mut String,
        p: &Printer<'_, Rust>,
        part: &Part,
        layout: Layout,
    ) -> Result<(), EmitError> {
        let instrs = self.program.instrs();
        let outputs = self.program.outputs();
        let inputs = self.inputs_read(part);
        // Parameters the body does not touch are consumed explicitly (no unused warnings).
        let mut used: std::collections::HashSet<&str> =
            inputs.iter().map(|&j| self.accesses[j].base()).collect();
        for &o in &part.outputs {
            used.insert(self.targets[o].1.base());
        }
        for prm in &self.spec.params {
            if !used.contains(prm.name.as_str()) {
                push_line(out, 4, &format!("let _ = {};", prm.name));
            }
        }
        let ret_written = part
            .outputs
            .iter()
            .any(|&o| self.targets[o].1.base() == FunctionSpec::RETURN);
        let mut literal = match (layout, &self.spec.ret) {
            (Layout::Whole, Some(t)) => Literal::new(t, self.ret_stores(part)),
            _ => None,
        };
        match (layout, &self.spec.ret) {
            (Layout::Whole, Some(ParamType::Scalar)) | (Layout::Whole, None) => {}
            // A returned array that no store writes is the tail expression itself.
            (Layout::Whole, Some(t)) if ret_written && literal.is_none() => {
                push_line(out, 4, &format!("let mut out = {};", zero_text(t)));
            }
            (Layout::Whole, Some(_)) => {}
            (Layout::Part, ret) => {
                if ret.is_some() && !ret_written {
                    push_line(out, 4, "let _ = out;");
                }
                if part.loads.is_empty() && part.stores.is_empty() {
                    push_line(out, 4, &format!("let _ = {SPILL};"));
                }
            }
        }
        self.push_views(out, p, &inputs);
        for &(t, s) in &part.loads {
            push_line(out, 4, &format!("let t{t} = {SPILL}[{s}];"));
        }
        for i in part.instrs.clone() {
            if let Some(Some(label)) = self.labels.get(i) {
                p.comment(out, 4, label);
            }
            p.statement(out, 4, i, &instrs[i]);
        }
        for &(t, s) in &part.stores {
            p.store(out, 4, &format!("{SPILL}[{s}]"), &format!("t{t}"));
        }
        let mut tail = None;
        let mut last_block = None;
        for &o in &part.outputs {
            let (block, target) = self.targets[o];
            let value = p.operand(outputs[o]);
            let is_ret = target.base() == FunctionSpec::RETURN;
            if is_ret && self.scalar_ret() && layout == Layout::Whole {
                // The tail expression, after the stores, with its tag.
                tail = Some((block, value));
                continue;
            }
            if let (true, Some(lit)) = (is_ret, &mut literal) {
                lit.set(target, value, &self.spec.blocks[block].equation);
                continue;
            }
            if last_block != Some(block) {
                p.comment(out, 4, &self.spec.blocks[block].equation);
                last_block = Some(block);
            }
            let scalar_out = matches!(target, Access::Scalar(_))
                && (self
                    .spec
                    .params
                    .iter()
                    .any(|q| q.output && q.name == target.base())
                    || (is_ret && layout == Layout::Part));
            p.store(out, 4, &target_text(target, scalar_out)?, &value);
        }
        if layout == Layout::Whole {
            match &self.spec.ret {
                Some(ParamType::Scalar) => match tail {
                    Some((block, value)) => {
                        p.comment(out, 4, &self.spec.blocks[block].equation);
                        push_line(out, 4, &value);
                    }
                    None => push_line(out, 4, "0.0"),
                },
                Some(t) if !ret_written => push_line(out, 4, &zero_text(t)),
                Some(_) => match &literal {
                    Some(lit) => lit.push(out, p),
                    None => push_line(out, 4, "out"),
                },
                None => {}
            }
        }
        Ok(())
    }
}

/// A returned array some of whose entries no output writes (they are zero), built as one array
/// expression after the other stores: declared zero and written entry by entry, it would be
/// cleared first (a `memset` of the whole array: 2.9 KB for the spacecraft's packed Jacobian
/// inputs, about 6 % of `rhs_jacobian`'s time).
struct Literal {
    /// The array's dimensions, outermost first.
    shape: Vec<usize>,
    /// The entries' values, row-major (`0.0` where no output writes).
    cells: Vec<String>,
    /// The equation tags of the stored blocks, in order of first store.
    tags: Vec<String>,
}

impl Literal {
    /// The literal of an array type with `stores` entries written; `None` for a scalar or a
    /// struct, or when every entry is written (the stores need no clearing then).
    fn new(t: &ParamType, stores: usize) -> Option<Self> {
        let shape = match *t {
            ParamType::Array(n) => vec![n],
            ParamType::Matrix(r, c) => vec![r, c],
            ParamType::Tensor3(a, b, c) => vec![a, b, c],
            ParamType::Scalar | ParamType::Struct(_) => return None,
        };
        let n: usize = shape.iter().product();
        (stores < n).then(|| Literal {
            shape,
            cells: vec!["0.0".into(); n],
            tags: Vec::new(),
        })
    }

    /// Entry `target` (an element of the returned array) is `value`, of the block tagged `tag`.
    fn set(&mut self, target: &Access, value: String, tag: &str) {
        let at = match *target {
            Access::Index { index, .. } => index,
            Access::Index2 { row, col, .. } => row * self.shape[1] + col,
            Access::Index3 { a, b, c, .. } => (a * self.shape[1] + b) * self.shape[2] + c,
            Access::Scalar(_) | Access::Field { .. } => {
                unreachable!("the returned array's targets are indexed")
            }
        };
        self.cells[at] = value;
        if !self.tags.iter().any(|t| t == tag) {
            self.tags.push(tag.to_string());
        }
    }

    /// The tail expression, under the blocks' tags: the innermost rows one to a line (wrapped
    /// past [`print::WIDTH`]).
    fn push(&self, out: &mut String, p: &Printer<'_, Rust>) {
        for tag in &self.tags {
            p.comment(out, 4, tag);
        }
        push_nested(out, 4, &self.shape, &self.cells, "");
    }
}

/// `[…]` of `cells` with dimensions `shape` at `indent`, followed by `suffix`.
fn push_nested(out: &mut String, indent: usize, shape: &[usize], cells: &[String], suffix: &str) {
    if let [_] = shape {
        let one = format!("[{}]{suffix}", cells.join(", "));
        if indent + one.len() <= print::WIDTH {
            push_line(out, indent, &one);
            return;
        }
        push_line(out, indent, "[");
        let mut line = String::new();
        for c in cells {
            if !line.is_empty() && indent + 4 + line.len() + c.len() + 1 > print::WIDTH {
                push_line(out, indent + 4, line.trim_end());
                line.clear();
            }
            line.push_str(c);
            line.push_str(", ");
        }
        push_line(out, indent + 4, line.trim_end());
        push_line(out, indent, &format!("]{suffix}"));
        return;
    }
    push_line(out, indent, "[");
    let inner: usize = shape[1..].iter().product();
    for chunk in cells.chunks(inner) {
        push_nested(out, indent + 4, &shape[1..], chunk, ",");
    }
    push_line(out, indent, &format!("]{suffix}"));
}

/// The binding of `view` under its comment lines, the elements not in `read` bound to `_`;
/// nothing when the body reads none of them.
pub(crate) fn push_view<S: print::Syntax>(
    out: &mut String,
    p: &print::Printer<'_, S>,
    view: &super::View,
    read: &std::collections::BTreeSet<usize>,
) {
    if read.is_empty() {
        return;
    }
    for c in &view.comment {
        p.comment(out, 4, c);
    }
    let names: Vec<&str> = view
        .names
        .iter()
        .enumerate()
        .map(|(i, n)| if read.contains(&i) { n.as_str() } else { "_" })
        .collect();
    push_destructure(out, &names, &view.param);
}

/// `let [a, b, …] = *param;` at indentation 4, the names wrapped at [`print::WIDTH`] when the
/// line would be longer.
fn push_destructure(out: &mut String, names: &[&str], param: &str) {
    let one = format!("let [{}] = *{param};", names.join(", "));
    if one.len() + 4 <= print::WIDTH {
        push_line(out, 4, &one);
        return;
    }
    push_line(out, 4, "let [");
    let mut line = String::new();
    for n in names {
        if !line.is_empty() && 8 + line.len() + n.len() + 2 > print::WIDTH {
            push_line(out, 8, line.trim_end());
            line.clear();
        }
        line.push_str(n);
        line.push_str(", ");
    }
    push_line(out, 8, line.trim_end());
    push_line(out, 4, &format!("] = *{param};"));
}

/// A store target in Rust.
fn target_text(a: &Access, deref: bool) -> Result<String, EmitError> {
    print::Syntax::access(&Rust, a, deref)
}

/// A kernel struct `name` holding `fields` (a lifetime `'a` when any is a reference) with its
/// `cayley_runtime::fma::Kernel` impl running `body` (an expression of the field names and `F`).
fn push_kernel_struct(
    out: &mut String,
    name: &str,
    doc: &str,
    fields: &[String],
    names: &[String],
    ret: &str,
    body: &[String],
) {
    let refs = fields.iter().any(|f| f.contains('&'));
    let (lt, lt_anon) = if refs { ("<'a>", "<'_>") } else { ("", "") };
    push_docs(out, 0, &[doc.to_string()]);
    push_line(out, 0, &format!("struct {name}{lt} {{"));
    for f in fields {
        push_line(out, 4, &format!("{f},"));
    }
    push_line(out, 0, "}");
    out.push('\n');
    push_line(
        out,
        0,
        &format!("impl ::cayley_runtime::fma::Kernel for {name}{lt_anon} {{"),
    );
    push_line(out, 4, &format!("type Output = {ret};"));
    push_line(out, 4, "#[inline(always)]");
    let arrow = if ret == "()" {
        String::new()
    } else {
        format!(" -> {ret}")
    };
    push_line(
        out,
        4,
        &format!("fn run<F: ::cayley_runtime::fma::Fma>(self){arrow} {{"),
    );
    push_line(
        out,
        8,
        &format!("let {name} {{ {} }} = self;", names.join(", ")),
    );
    for l in body {
        push_line(out, 8, l);
    }
    push_line(out, 4, "}");
    push_line(out, 0, "}");
}

/// The FMA form (see the module docs): `name`, its kernel type(s), the fused body or parts and
/// the unfused body.
fn emit_fma(out: &mut String, plain: &Function<'_>, fused: &Function<'_>) -> Result<(), EmitError> {
    let spec = plain.spec;
    let name = spec.name.as_str();
    let vis = if plain.opts.public { "pub " } else { "" };
    let ret = plain.ret.clone().unwrap_or_else(|| "()".into());
    let names: Vec<String> = spec.params.iter().map(|p| p.name.clone()).collect();
    let fields: Vec<String> = spec
        .params
        .iter()
        .map(|p| param_text(p, "'a "))
        .collect::<Result<_, _>>()?;
    let unfused = format!("{name}_unfused");
    let fused_name = format!("{name}_fused");
    push_docs(out, 0, &spec.doc);
    plain.push_attrs(out, false);
    plain.push_signature(out, vis, name, "", &plain.params()?, plain.ret.as_deref());
    let args = format!("{}Args", camel(name));
    if fused.split.is_single() {
        push_line(
            out,
            4,
            &format!(
                "::cayley_runtime::fma::run({args} {{ {} }})",
                names.join(", ")
            ),
        );
        push_line(out, 0, "}");
        out.push('\n');
        push_kernel_struct(
            out,
            &args,
            &format!("The arguments of [`{name}`], as a kernel for `cayley_runtime::fma::run`."),
            &fields,
            &names,
            &ret,
            &[
                "if F::FUSED {".into(),
                format!("    {fused_name}::<F>({})", names.join(", ")),
                "} else {".into(),
                format!("    {unfused}({})", names.join(", ")),
                "}".into(),
            ],
        );
        out.push('\n');
        let mut doc = spec.doc.clone();
        doc.push(String::new());
        doc.push(format!(
            "With multiply-adds `F::fma(a, b, c)`: [`{name}`] runs it with hardware FMA when the \
             CPU has it (`cayley_runtime::fma`)."
        ));
        fused.emit_as(out, &fused_name, &doc, false, true)?;
    } else {
        emit_fma_parts(out, plain, fused, &names, &fields)?;
    }
    out.push('\n');
    let mut doc = spec.doc.clone();
    doc.push(String::new());
    doc.push(format!(
        "Without multiply-adds: what [`{name}`] runs on a CPU without FMA."
    ));
    plain.emit(out, &unfused, &doc, false)
}

/// Most statements of the fused parts that one `cayley_runtime::fma::run` dispatch runs (and at
/// most [`DISPATCH_PARTS`] parts' worth of the part size): the parts of a group are
/// `#[inline(always)]` calls of one kernel, so an optimized build compiles them into one
/// FMA-enabled function, where the values that cross a part boundary need not go through memory
/// (the spacecraft's `rhs_jacobian` in 2 parts: 8.3× the time of `rhs` with one dispatch per
/// part, 6.8× in one dispatch with the spill array local to it, see BENCHMARKS.md "Part size").
/// The bound keeps that function of a bounded size in
/// optimized builds too; each part stays its own function in the source, so the lexical scopes
/// that debug info nests stay within the part size.
pub const DISPATCH_STATEMENTS: usize = 8000;

/// A dispatch group has at most this many times the part size in statements (so that the split
/// variants of the tests, with small parts, have several groups).
pub const DISPATCH_PARTS: usize = 4;

/// The fused parts in dispatch groups: consecutive parts of at most `limit` statements together
/// (a longer part alone).
fn dispatch_groups(split: &Split, limit: usize) -> Vec<std::ops::Range<usize>> {
    let mut groups = Vec::new();
    let (mut start, mut size) = (0, 0);
    for (k, part) in split.parts.iter().enumerate() {
        let n = part.instrs.len() + part.outputs.len() + part.loads.len() + part.stores.len();
        if k > start && size + n > limit {
            groups.push(start..k);
            (start, size) = (k, 0);
        }
        size += n;
    }
    groups.push(start..split.parts.len());
    groups
}

/// The multi-part FMA form: `name` runs the fused parts through `cayley_runtime::fma::run` when
/// `cayley_runtime::fma::fused()`, one dispatch per group of parts ([`dispatch_groups`]),
/// `name_unfused` otherwise; then each group's kernel struct and each part's body.
fn emit_fma_parts(
    out: &mut String,
    plain: &Function<'_>,
    fused: &Function<'_>,
    names: &[String],
    fields: &[String],
) -> Result<(), EmitError> {
    let spec = plain.spec;
    let name = spec.name.as_str();
    let unfused = format!("{name}_unfused");
    let fused_name = format!("{name}_fused");
    let limit = DISPATCH_STATEMENTS.min(DISPATCH_PARTS * fused.opts.max_instrs_per_fn);
    let groups = dispatch_groups(&fused.split, limit);
    push_line(out, 4, "if ::cayley_runtime::fma::fused() {");
    if groups.len() == 1 {
        return emit_fma_one_group(out, plain, fused, names, fields);
    }
    let mut body = String::new();
    fused.push_group_calls(&mut body, groups.len(), |g| {
        let mut a = plain.forward_args(true);
        if spec.ret.is_some() {
            a.push("out: &mut out".into());
        }
        a.push(format!("{SPILL}: &mut {SPILL}"));
        format!(
            "::cayley_runtime::fma::run({}FusedGroup{g} {{ {} }});",
            camel(name),
            a.join(", ")
        )
    })?;
    for l in body.lines() {
        push_line(out, 4, l);
    }
    push_line(out, 4, "} else {");
    push_line(out, 8, &format!("{unfused}({})", names.join(", ")));
    push_line(out, 4, "}");
    push_line(out, 0, "}");
    let mut pnames = names.to_vec();
    let mut pfields = fields.to_vec();
    if let Some(t) = &plain.ret {
        pnames.push("out".into());
        pfields.push(format!("out: &'a mut {t}"));
    }
    pnames.push(SPILL.into());
    pfields.push(format!(
        "{SPILL}: &'a mut [f64; {}]",
        fused.split.slots.max(1)
    ));
    for (g, range) in groups.iter().enumerate() {
        let calls: Vec<String> = range
            .clone()
            .map(|k| format!("{fused_name}_part{k}::<F>({});", pnames.join(", ")))
            .collect();
        let parts = if range.len() == 1 {
            format!("part {}", range.start)
        } else {
            format!("parts {}..={}", range.start, range.end - 1)
        };
        out.push('\n');
        push_kernel_struct(
            out,
            &format!("{}FusedGroup{g}", camel(name)),
            &format!("The fused body of [`{name}`], {parts}, as one kernel."),
            &pfields,
            &pnames,
            "()",
            &calls,
        );
    }
    push_part_bodies(out, fused, name)
}

/// [`emit_fma_parts`] when all the parts form one dispatch group: the kernel `NameFused` holds
/// only the arguments; the spill array and the returned array are locals of its `run`, so that an
/// optimized build, which inlines the parts into it, can keep the values that cross a part
/// boundary in registers.
fn emit_fma_one_group(
    out: &mut String,
    plain: &Function<'_>,
    fused: &Function<'_>,
    names: &[String],
    fields: &[String],
) -> Result<(), EmitError> {
    let name = plain.spec.name.as_str();
    let fused_name = format!("{name}_fused");
    let kernel = format!("{}Fused", camel(name));
    push_line(
        out,
        8,
        &format!(
            "::cayley_runtime::fma::run({kernel} {{ {} }})",
            plain.forward_args(true).join(", ")
        ),
    );
    push_line(out, 4, "} else {");
    push_line(out, 8, &format!("{name}_unfused({})", names.join(", ")));
    push_line(out, 4, "}");
    push_line(out, 0, "}");
    let mut args = names.to_vec();
    let mut body = Vec::new();
    if let Some(t) = &plain.spec.ret {
        body.push(format!("let mut out = {};", zero_text(t)));
        args.push("&mut out".into());
    }
    body.push(format!(
        "let mut {SPILL} = [0.0; {}];",
        fused.split.slots.max(1)
    ));
    args.push(format!("&mut {SPILL}"));
    for k in 0..fused.split.parts.len() {
        body.push(format!("{fused_name}_part{k}::<F>({});", args.join(", ")));
    }
    if plain.spec.ret.is_some() {
        body.push("out".into());
    }
    out.push('\n');
    push_kernel_struct(
        out,
        &kernel,
        &format!(
            "The fused body of [`{name}`] (its {} parts in order), as one kernel.",
            fused.split.parts.len()
        ),
        fields,
        names,
        plain.ret.as_deref().unwrap_or("()"),
        &body,
    );
    push_part_bodies(out, fused, name)
}

/// The fused parts' bodies `name_fused_partK::<F>`, each `#[inline(always)]`.
fn push_part_bodies(out: &mut String, fused: &Function<'_>, name: &str) -> Result<(), EmitError> {
    let fused_name = format!("{name}_fused");
    let p = fused.printer()?;
    for (k, part) in fused.split.parts.iter().enumerate() {
        let pname = format!("{fused_name}_part{k}");
        out.push('\n');
        push_docs(
            out,
            0,
            &[format!(
                "Part {k} of [`{name}`] with multiply-adds `F::fma(a, b, c)`."
            )],
        );
        fused.push_attrs(out, true);
        fused.push_signature(
            out,
            "",
            &pname,
            "<F: ::cayley_runtime::fma::Fma>",
            &fused.part_params()?,
            None,
        );
        fused.push_body(out, &p, part, Layout::Part)?;
        push_line(out, 0, "}");
    }
    Ok(())
}

/// The `@generated` header line naming the generator version and `inputs`, then `preamble` lines
/// as comments, then an empty line.
pub fn header(inputs: &str, preamble: &[&str]) -> String {
    let mut out = format!(
        "// @generated by cayley-codegen {} from {}. Do not edit.\n",
        env!("CARGO_PKG_VERSION"),
        print::one_line(inputs)
    );
    for line in preamble {
        let _ = writeln!(out, "// {}", print::one_line(line));
    }
    out.push('\n');
    out
}

/// A complete generated file: [`header`] followed by the items, separated by empty lines.
pub fn format_file(inputs: &str, preamble: &[&str], items: &[String]) -> String {
    let mut out = header(inputs, preamble);
    for (i, it) in items.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        out.push_str(it);
    }
    out
}

/// Indents every non-empty line of `text` by `n` spaces (to place items inside a module).
pub fn indent(text: &str, n: usize) -> String {
    let pad = " ".repeat(n);
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    for l in text.lines() {
        if !l.is_empty() {
            out.push_str(&pad);
            out.push_str(l);
        }
        out.push('\n');
    }
    out
}

/// Emits each function, in order; each with its fused program from [`fma_program`] when there is
/// one ([`emit_prepared`]).
pub fn render_functions(
    functions: &[(&Program, Option<&Program>, &FunctionSpec)],
    opts: &RustOptions,
) -> Result<Vec<String>, EmitError> {
    functions
        .iter()
        .map(|(p, f, s)| emit_prepared(p, *f, s, opts))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn part(n: usize) -> Part {
        Part {
            instrs: 0..n,
            loads: Vec::new(),
            stores: Vec::new(),
            outputs: Vec::new(),
        }
    }

    #[test]
    fn dispatch_groups_pack_consecutive_parts_up_to_the_limit() {
        let split = |sizes: &[usize]| Split {
            parts: sizes.iter().map(|&n| part(n)).collect(),
            slots: 0,
        };
        let g = dispatch_groups(&split(&[5000, 2000, 2000, 9000, 10]), 8000);
        assert_eq!(g, vec![0..2, 2..3, 3..4, 4..5]);
        assert_eq!(
            dispatch_groups(&split(&[60; 10]), 240),
            vec![0..4, 4..8, 8..10]
        );
        assert_eq!(dispatch_groups(&split(&[7]), 8000), vec![0..1]);
    }
}
