//! The Rust emitter: a [`Program`] and a [`FunctionSpec`] become a Rust function.
//!
//! Tokens are built with `quote` and formatted with prettyplease, so the output is deterministic.
//! Generated functions are `f64` only (see [`emit`](crate::emit)), use fixed-size arrays, allocate
//! nothing, contain no loops, no indexing that can fail at run time (all indices are constants within
//! the array types, checked by rustc) and no panics.
//!
//! Every instruction becomes one `let tN = …;` statement, every output one store. Functions with
//! more than [`RustOptions::max_instrs_per_fn`] statements (instructions plus stores) are split into
//! private `…_partK` functions of bounded size that exchange the values they share through a stack
//! array `w` (slots are reused once a value is dead), which keeps rustc's compile time linear in the
//! program size.
//!
//! Each output block is preceded by a `// <equation tag>` comment. Comments cannot travel through
//! syn, so the emitter writes marker statements `cayley_codegen_lines!("…")` holding preformatted
//! lines (the comment, and the block's `out[..] = tN;` stores), which [`format_items`] expands
//! after prettyplease has formatted the rest.
//!
//! The `let` statements travel the same way, as the lines of one `cayley_codegen_stmts!(r"…")`
//! marker per function body: parsing thousands of statements with syn and printing them with
//! prettyplease dominated the generation time. The emitter writes each statement on one line
//! exactly as prettyplease prints it; [`format_items`] keeps a line as it is when prettyplease
//! surely prints it on one line at its indentation, and has prettyplease format the (few) longer
//! statements on their own, so the text is the same as formatting everything with prettyplease
//! (checked by a test on random programs at several indentations). Without markers
//! ([`RustOptions::markers`] off) statements are plain tokens.

use super::{input_accesses, output_targets, Access, EmitError, FunctionSpec, ParamType};
use crate::program::{Instr, Operand, Program};
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

/// Options of the Rust emitter.
#[derive(Clone, Debug)]
pub struct RustOptions {
    /// Most statements (instructions plus output stores) in one function body; longer functions
    /// are split into parts. (A single instruction with more stores than this stays in one part.)
    pub max_instrs_per_fn: usize,
    /// Emit `pub fn` (otherwise private `fn`).
    pub public: bool,
    /// Write the equation comments and the output stores as `cayley_codegen_lines!("…")` marker
    /// statements, and the `let` statements as `cayley_codegen_stmts!(r"…")` markers, that
    /// [`format_items`] expands (default). Turn off for token consumers that do not format
    /// (proc-macros): statements and stores become plain tokens and the comments are dropped.
    pub markers: bool,
    /// Fuse multiply-adds ([`Program::fuse_multiply_adds`]): emit the function as `name`, which
    /// runs `name_fused::<F: cayley_runtime::fma::Fma>` (the fused program) with hardware FMA
    /// when the CPU has it and `name_unfused` (the program as it is) otherwise, through
    /// `cayley_runtime::fma::run`. The generated code then depends on `cayley_runtime`.
    /// Functions whose fused program is too long for one part are emitted without fusion.
    /// Off by default.
    pub fma: bool,
}

impl Default for RustOptions {
    fn default() -> Self {
        RustOptions {
            max_instrs_per_fn: 1500,
            public: true,
            markers: true,
            fma: false,
        }
    }
}

const COMMENT_MARKER: &str = "cayley_codegen_lines";

/// The type parameter of an FMA kernel (`F: ::cayley_runtime::fma::Fma`); its multiply-adds are
/// `F::fma(a, b, c)`.
const FMA_PARAM_NAME: &str = "F";
/// [`FMA_PARAM_NAME`] as tokens.
struct FmaParam;
const FMA_PARAM: FmaParam = FmaParam;
impl quote::ToTokens for FmaParam {
    fn to_tokens(&self, tokens: &mut TokenStream) {
        tokens.extend(std::iter::once(proc_macro2::TokenTree::Ident(Ident::new(
            FMA_PARAM_NAME,
            Span::call_site(),
        ))));
    }
}

/// The marker of preformatted `let` statements (one per line): [`format_items`] writes a line as
/// it is when it surely fits prettyplease's line width and has prettyplease format it otherwise.
const STATEMENTS_MARKER: &str = "cayley_codegen_stmts";

fn ident(s: &str) -> Result<Ident, EmitError> {
    syn::parse_str::<Ident>(s).map_err(|_| EmitError::InvalidIdent(s.to_string()))
}

/// A float literal (negative values as `-lit`, non-finite values as `f64` constants).
pub fn float_tokens(v: f64) -> TokenStream {
    if v.is_nan() {
        return quote!(f64::NAN);
    }
    if v.is_infinite() {
        return if v > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        };
    }
    let lit = syn::LitFloat::new(&super::float_repr(v.abs()), Span::call_site());
    if v.is_sign_negative() && v != 0.0 {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

fn access_tokens(a: &Access, deref_scalar: bool) -> Result<TokenStream, EmitError> {
    Ok(match a {
        Access::Scalar(n) => {
            let n = ident(n)?;
            if deref_scalar {
                quote!(*#n)
            } else {
                quote!(#n)
            }
        }
        Access::Index { base, index } => {
            let b = ident(base)?;
            let i = proc_macro2::Literal::usize_unsuffixed(*index);
            quote!(#b[#i])
        }
        Access::Index2 { base, row, col } => {
            let b = ident(base)?;
            let r = proc_macro2::Literal::usize_unsuffixed(*row);
            let c = proc_macro2::Literal::usize_unsuffixed(*col);
            quote!(#b[#r][#c])
        }
        Access::Index3 { base, a, b, c } => {
            let base = ident(base)?;
            let a = proc_macro2::Literal::usize_unsuffixed(*a);
            let b = proc_macro2::Literal::usize_unsuffixed(*b);
            let c = proc_macro2::Literal::usize_unsuffixed(*c);
            quote!(#base[#a][#b][#c])
        }
        Access::Field { base, field } => {
            let b = ident(base)?;
            let f = ident(field)?;
            quote!(#b.#f)
        }
    })
}

fn type_tokens(t: &ParamType) -> Result<TokenStream, EmitError> {
    Ok(match t {
        ParamType::Scalar => quote!(f64),
        ParamType::Array(n) => {
            let n = proc_macro2::Literal::usize_unsuffixed(*n);
            quote!([f64; #n])
        }
        ParamType::Matrix(r, c) => {
            let r = proc_macro2::Literal::usize_unsuffixed(*r);
            let c = proc_macro2::Literal::usize_unsuffixed(*c);
            quote!([[f64; #c]; #r])
        }
        ParamType::Tensor3(a, b, c) => {
            let a = proc_macro2::Literal::usize_unsuffixed(*a);
            let b = proc_macro2::Literal::usize_unsuffixed(*b);
            let c = proc_macro2::Literal::usize_unsuffixed(*c);
            quote!([[[f64; #c]; #b]; #a])
        }
        ParamType::Struct(path) => {
            let p: syn::Type =
                syn::parse_str(path).map_err(|_| EmitError::InvalidIdent(path.clone()))?;
            quote!(#p)
        }
    })
}

fn zero_value(t: &ParamType) -> TokenStream {
    match t {
        ParamType::Scalar | ParamType::Struct(_) => quote!(0.0),
        ParamType::Array(n) => {
            let n = proc_macro2::Literal::usize_unsuffixed(*n);
            quote!([0.0; #n])
        }
        ParamType::Matrix(r, c) => {
            let r = proc_macro2::Literal::usize_unsuffixed(*r);
            let c = proc_macro2::Literal::usize_unsuffixed(*c);
            quote!([[0.0; #c]; #r])
        }
        ParamType::Tensor3(a, b, c) => {
            let a = proc_macro2::Literal::usize_unsuffixed(*a);
            let b = proc_macro2::Literal::usize_unsuffixed(*b);
            let c = proc_macro2::Literal::usize_unsuffixed(*c);
            quote!([[[0.0; #c]; #b]; #a])
        }
    }
}

/// The text of [`float_tokens`] as prettyplease prints it.
fn float_text(v: f64) -> String {
    if v.is_nan() {
        "f64::NAN".into()
    } else if v == f64::INFINITY {
        "f64::INFINITY".into()
    } else if v == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else if v < 0.0 {
        format!("-{}", super::float_repr(-v))
    } else {
        super::float_repr(v)
    }
}

/// A statement that [`format_items`] turns into the comment `// text`.
pub fn comment(text: &str) -> TokenStream {
    verbatim_lines(&format!("// {}", text.replace(['\n', '\r'], " ")))
}

/// A statement that [`format_items`] replaces by the given lines (at the statement's indentation).
/// The lines must already be formatted Rust (or comments).
fn verbatim_lines(text: &str) -> TokenStream {
    let m = format_ident!("{}", COMMENT_MARKER);
    quote!(#m!(#text);)
}

/// The Rust text of an access, as prettyplease prints it.
fn access_text(a: &Access, deref_scalar: bool) -> Result<String, EmitError> {
    let id = |s: &str| ident(s).map(|i| i.to_string());
    Ok(match a {
        Access::Scalar(n) if deref_scalar => format!("*{}", id(n)?),
        Access::Scalar(n) => id(n)?,
        Access::Index { base, index } => format!("{}[{index}]", id(base)?),
        Access::Index2 { base, row, col } => format!("{}[{row}][{col}]", id(base)?),
        Access::Index3 { base, a, b, c } => format!("{}[{a}][{b}][{c}]", id(base)?),
        Access::Field { base, field } => format!("{}.{}", id(base)?, id(field)?),
    })
}

struct Ctx {
    /// How each program input is read.
    inputs: Vec<TokenStream>,
    /// The same reads as text (as prettyplease prints them), for the statement markers.
    input_text: Vec<String>,
}

impl Ctx {
    fn operand(&self, o: Operand) -> TokenStream {
        match o {
            Operand::Temp(t) => {
                let t = format_ident!("t{}", t);
                quote!(#t)
            }
            Operand::Input(i) => self.inputs[i as usize].clone(),
            // Constants only occur as whole values (outputs, function arguments), never as factors.
            Operand::Const(c) => float_tokens(c),
        }
    }

    fn instr(&self, ins: &Instr) -> TokenStream {
        match ins {
            Instr::Sum { constant, terms } => {
                let mut out = TokenStream::new();
                let mut it = terms.iter();
                if *constant != 0.0 {
                    out.extend(float_tokens(*constant));
                } else {
                    let &(o, k) = it.next().expect("sum without terms");
                    let x = self.operand(o);
                    out.extend(if k == 1.0 {
                        x
                    } else if k == -1.0 {
                        quote!(-#x)
                    } else {
                        let k = float_tokens(k);
                        quote!(#k * #x)
                    });
                }
                for &(o, k) in it {
                    let x = self.operand(o);
                    let mag = k.abs();
                    let term = if mag == 1.0 {
                        x
                    } else {
                        let m = float_tokens(mag);
                        quote!(#m * #x)
                    };
                    out.extend(if k > 0.0 {
                        quote!(+ #term)
                    } else {
                        quote!(- #term)
                    });
                }
                out
            }
            Instr::Product { num, den } => self.product(num, den),
            Instr::Call(f, a) => {
                let a = self.operand(*a);
                let name = format_ident!("{}", f.name());
                quote!(f64::#name(#a))
            }
            Instr::Atan2(y, x) => {
                let (y, x) = (self.operand(*y), self.operand(*x));
                quote!(f64::atan2(#y, #x))
            }
            Instr::MulAdd { a, b, c, negate } => {
                let a = match (*a, *negate) {
                    (Operand::Const(k), true) => float_tokens(-k),
                    (a, true) => {
                        let a = self.operand(a);
                        quote!(-#a)
                    }
                    (a, false) => self.operand(a),
                };
                let (b, c) = (self.operand(*b), self.operand(*c));
                quote!(#FMA_PARAM::fma(#a, #b, #c))
            }
        }
    }
}

/// `a op b op c …`.
fn join(items: &[TokenStream], op: TokenStream) -> TokenStream {
    let mut out = TokenStream::new();
    for (i, t) in items.iter().enumerate() {
        if i > 0 {
            out.extend(op.clone());
        }
        out.extend(t.clone());
    }
    out
}

impl Ctx {
    fn product(&self, num: &[Operand], den: &[Operand]) -> TokenStream {
        let n: Vec<TokenStream> = num.iter().map(|&o| self.operand(o)).collect();
        let d: Vec<TokenStream> = den.iter().map(|&o| self.operand(o)).collect();
        let num_t = if n.is_empty() {
            quote!(1.0)
        } else {
            join(&n, quote!(*))
        };
        match d.len() {
            0 => num_t,
            1 => {
                let d0 = &d[0];
                quote!(#num_t / #d0)
            }
            _ => {
                let dj = join(&d, quote!(*));
                quote!(#num_t / (#dj))
            }
        }
    }

    fn statement(&self, i: usize, ins: &Instr) -> TokenStream {
        let t = format_ident!("t{}", i);
        let e = self.instr(ins);
        quote!(let #t = #e;)
    }

    /// Appends the text of an operand, as prettyplease prints [`Ctx::operand`].
    fn operand_text(&self, out: &mut String, o: Operand) {
        match o {
            Operand::Temp(t) => {
                out.push('t');
                push_usize(out, t as usize);
            }
            Operand::Input(i) => out.push_str(&self.input_text[i as usize]),
            Operand::Const(c) => out.push_str(&float_text(c)),
        }
    }

    /// Appends `let tI = …;` on one line: the text prettyplease prints for [`Ctx::statement`]
    /// when the statement fits on one line (see [`format_items`] for the longer ones).
    fn statement_text(&self, out: &mut String, i: usize, ins: &Instr) {
        out.push_str("let t");
        push_usize(out, i);
        out.push_str(" = ");
        match ins {
            Instr::Sum { constant, terms } => {
                let mut it = terms.iter();
                if *constant != 0.0 {
                    out.push_str(&float_text(*constant));
                } else {
                    let &(o, k) = it.next().expect("sum without terms");
                    if k == -1.0 {
                        out.push('-');
                    } else if k != 1.0 {
                        out.push_str(&float_text(k));
                        out.push_str(" * ");
                    }
                    self.operand_text(out, o);
                }
                for &(o, k) in it {
                    out.push_str(if k > 0.0 { " + " } else { " - " });
                    let mag = k.abs();
                    if mag != 1.0 {
                        out.push_str(&float_text(mag));
                        out.push_str(" * ");
                    }
                    self.operand_text(out, o);
                }
            }
            Instr::Product { num, den } => {
                if num.is_empty() {
                    out.push_str("1.0");
                }
                for (j, &o) in num.iter().enumerate() {
                    if j > 0 {
                        out.push_str(" * ");
                    }
                    self.operand_text(out, o);
                }
                if !den.is_empty() {
                    out.push_str(if den.len() == 1 { " / " } else { " / (" });
                    for (j, &o) in den.iter().enumerate() {
                        if j > 0 {
                            out.push_str(" * ");
                        }
                        self.operand_text(out, o);
                    }
                    if den.len() > 1 {
                        out.push(')');
                    }
                }
            }
            Instr::Call(f, a) => {
                out.push_str("f64::");
                out.push_str(f.name());
                out.push('(');
                self.operand_text(out, *a);
                out.push(')');
            }
            Instr::Atan2(y, x) => {
                out.push_str("f64::atan2(");
                self.operand_text(out, *y);
                out.push_str(", ");
                self.operand_text(out, *x);
                out.push(')');
            }
            Instr::MulAdd { a, b, c, negate } => {
                out.push_str(FMA_PARAM_NAME);
                out.push_str("::fma(");
                match (*a, *negate) {
                    (Operand::Const(k), true) => out.push_str(&float_text(-k)),
                    (a, true) => {
                        out.push('-');
                        self.operand_text(out, a);
                    }
                    (a, false) => self.operand_text(out, a),
                }
                out.push_str(", ");
                self.operand_text(out, *b);
                out.push_str(", ");
                self.operand_text(out, *c);
                out.push(')');
            }
        }
        out.push(';');
    }

    /// The `let` statements of the instructions `range`: with markers one
    /// [`STATEMENTS_MARKER`] statement holding their text in a raw string literal (parsing
    /// thousands of statements with syn would dominate the generation time; a raw literal needs
    /// no escaping), otherwise plain tokens.
    fn statements(
        &self,
        instrs: &[Instr],
        range: std::ops::Range<usize>,
        markers: bool,
    ) -> Result<Vec<TokenStream>, EmitError> {
        if !markers {
            return Ok(range.map(|i| self.statement(i, &instrs[i])).collect());
        }
        if range.is_empty() {
            return Ok(Vec::new());
        }
        let mut text = String::with_capacity(range.len() * 32 + 3);
        text.push_str("r\"");
        for i in range {
            if text.len() > 2 {
                text.push('\n');
            }
            self.statement_text(&mut text, i, &instrs[i]);
        }
        text.push('"');
        // Statements are names, numbers and operators: never a `"` that would end the literal.
        debug_assert_eq!(text.matches('"').count(), 2);
        let lit: proc_macro2::Literal = text
            .parse()
            .map_err(|e| syn::Error::new(Span::call_site(), e))?;
        let m = format_ident!("{}", STATEMENTS_MARKER);
        Ok(vec![quote!(#m!(#lit);)])
    }
}

/// Appends the decimal digits of `n`.
fn push_usize(out: &mut String, n: usize) {
    use std::fmt::Write;
    write!(out, "{n}").expect("writing to a String");
}

fn signature_params(spec: &FunctionSpec) -> Result<Vec<TokenStream>, EmitError> {
    spec.params
        .iter()
        .map(|p| {
            let n = ident(&p.name)?;
            let ty = type_tokens(&p.ty)?;
            Ok(match (&p.ty, p.output) {
                (_, true) => quote!(#n: &mut #ty),
                (ParamType::Scalar, false) => quote!(#n: #ty),
                (_, false) => quote!(#n: &#ty),
            })
        })
        .collect()
}

/// Emits one function (or a public function and its private parts) for `program`; with
/// [`RustOptions::fma`] the function, its arguments as a `cayley_runtime::fma::Kernel` and the
/// generic body.
pub fn emit_function(
    program: &Program,
    spec: &FunctionSpec,
    opts: &RustOptions,
) -> Result<TokenStream, EmitError> {
    emit_prepared(program, fma_program(program, opts).as_ref(), spec, opts)
}

/// [`emit_function`] with the fused program already made (what [`fma_program`] returns for
/// `program` and `opts`), for callers that also report its operation counts.
pub fn emit_prepared(
    program: &Program,
    fused: Option<&Program>,
    spec: &FunctionSpec,
    opts: &RustOptions,
) -> Result<TokenStream, EmitError> {
    match fused {
        Some(fused) => emit_fma_function(program, fused, spec, opts),
        None => emit_body(program, spec, opts, false),
    }
}

/// The program [`emit_function`] emits in FMA form: with [`RustOptions::fma`], `program` with
/// its multiply-adds fused, when there are any and it fits in one part (`None` otherwise: emitted
/// as it is).
pub fn fma_program(program: &Program, opts: &RustOptions) -> Option<Program> {
    opts.fma.then(|| program.fuse_multiply_adds()).filter(|f| {
        f.op_counts().fma > 0
            && f.instrs().len() + f.outputs().len() <= opts.max_instrs_per_fn.max(1)
    })
}

/// The spec's doc lines as `#[doc = " …"]` attributes.
fn doc_attrs(spec: &FunctionSpec) -> Vec<TokenStream> {
    spec.doc
        .iter()
        .map(|d| {
            let d = format!(" {d}");
            quote!(#[doc = #d])
        })
        .collect()
}

/// `snake_case` → `CamelCase`.
fn camel(s: &str) -> String {
    s.split('_')
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect()
}

/// The FMA form of [`emit_function`]: `name` (the spec's signature) packs its arguments into a
/// `NameArgs` struct that implements `cayley_runtime::fma::Kernel` and hands it to
/// `cayley_runtime::fma::run`, which runs the fused body `name_fused::<F>` when `F` fuses and the
/// body of the unfused `program`, `name_unfused`, otherwise.
fn emit_fma_function(
    program: &Program,
    fused: &Program,
    spec: &FunctionSpec,
    opts: &RustOptions,
) -> Result<TokenStream, EmitError> {
    let name = ident(&spec.name)?;
    let with = format_ident!("{}_fused", spec.name);
    let without = format_ident!("{}_unfused", spec.name);
    let args = format_ident!("{}Args", camel(&spec.name));
    let body_spec = |name: &syn::Ident, note: String| {
        let mut doc = spec.doc.clone();
        doc.push(String::new());
        doc.push(note);
        FunctionSpec {
            name: name.to_string(),
            doc,
            ..spec.clone()
        }
    };
    let fused_body = emit_body(
        fused,
        &body_spec(
            &with,
            format!(
                " With multiply-adds `F::fma(a, b, c)`: [`{}`] runs it with hardware FMA when \
                 the CPU has it (`cayley_runtime::fma`).",
                spec.name
            ),
        ),
        opts,
        true,
    )?;
    let unfused_body = emit_body(
        program,
        &body_spec(
            &without,
            format!(
                " Without multiply-adds: what [`{}`] runs on a CPU without FMA.",
                spec.name
            ),
        ),
        opts,
        false,
    )?;
    let vis = if opts.public { quote!(pub) } else { quote!() };
    let doc = doc_attrs(spec);
    let params = signature_params(spec)?;
    let has_refs = spec
        .params
        .iter()
        .any(|p| p.output || p.ty != ParamType::Scalar);
    let (lt, lt_anon) = if has_refs {
        (quote!(<'a>), quote!(<'_>))
    } else {
        (quote!(), quote!())
    };
    let mut fields = Vec::new();
    let mut names = Vec::new();
    for p in &spec.params {
        let n = ident(&p.name)?;
        let ty = type_tokens(&p.ty)?;
        fields.push(match (&p.ty, p.output) {
            (_, true) => quote!(#n: &'a mut #ty),
            (ParamType::Scalar, false) => quote!(#n: #ty),
            (_, false) => quote!(#n: &'a #ty),
        });
        names.push(n);
    }
    let ret_ty = match &spec.ret {
        Some(t) => type_tokens(t)?,
        None => quote!(()),
    };
    let ret_sig = match &spec.ret {
        Some(_) => quote!(-> #ret_ty),
        None => quote!(),
    };
    let args_doc = format!(
        " The arguments of [`{}`], as a kernel for `cayley_runtime::fma::run`.",
        spec.name
    );
    let allow = quote!(#[allow(clippy::too_many_arguments)]);
    Ok(quote! {
        #(#doc)*
        #allow
        #vis fn #name(#(#params),*) #ret_sig {
            ::cayley_runtime::fma::run(#args { #(#names),* })
        }
        #[doc = #args_doc]
        struct #args #lt { #(#fields),* }
        impl ::cayley_runtime::fma::Kernel for #args #lt_anon {
            type Output = #ret_ty;
            #[inline(always)]
            fn run<F: ::cayley_runtime::fma::Fma>(self) -> #ret_ty {
                let #args { #(#names),* } = self;
                if F::FUSED {
                    #with::<F>(#(#names),*)
                } else {
                    #without(#(#names),*)
                }
            }
        }
        #fused_body
        #unfused_body
    })
}

/// Emits `program` as one function (or a public function and its private parts); `fma_generic`
/// makes it `#[inline(always)] fn name<F: ::cayley_runtime::fma::Fma>` (one part only).
fn emit_body(
    program: &Program,
    spec: &FunctionSpec,
    opts: &RustOptions,
    fma_generic: bool,
) -> Result<TokenStream, EmitError> {
    let accesses = input_accesses(spec, program.inputs())?;
    let targets = output_targets(spec, program.outputs().len())?;
    let inputs = accesses
        .iter()
        .map(|a| access_tokens(a, false))
        .collect::<Result<Vec<_>, _>>()?;
    let input_text = accesses
        .iter()
        .map(|a| access_text(a, false))
        .collect::<Result<Vec<_>, _>>()?;
    let ctx = Ctx { inputs, input_text };
    let name = ident(&spec.name)?;
    let vis = if opts.public { quote!(pub) } else { quote!() };
    let doc = doc_attrs(spec);
    let params = signature_params(spec)?;
    let allow = quote!(#[allow(
        clippy::approx_constant,
        clippy::too_many_arguments,
        clippy::too_many_lines,
        clippy::unreadable_literal
    )]);
    let ret_ty = spec.ret.as_ref().map(type_tokens).transpose()?;
    let ret_sig = match &ret_ty {
        Some(t) => quote!(-> #t),
        None => quote!(),
    };
    let instrs = program.instrs();
    let k = opts.max_instrs_per_fn.max(1);

    // The output stores that are needed (the returned array starts zeroed: zero entries need no
    // store), in program output order.
    let zeroed_return = matches!(
        spec.ret,
        Some(ParamType::Array(_) | ParamType::Matrix(..) | ParamType::Tensor3(..))
    );
    let needed: Vec<(usize, &Access, Operand)> = targets
        .iter()
        .zip(program.outputs())
        .filter(|(&(_, acc), &o)| {
            !(zeroed_return && acc.base() == FunctionSpec::RETURN && o == Operand::Const(0.0))
        })
        .map(|(&(blk, acc), &o)| (blk, acc, o))
        .collect();

    // Parts of bounded size: an instruction weighs 1 plus the stores of its value; stores of
    // inputs and constants go into the last part while it has room, then into store-only parts.
    let mut stores_of = vec![0usize; instrs.len()];
    let mut other = 0usize;
    for &(_, _, o) in &needed {
        match o {
            Operand::Temp(t) => stores_of[t as usize] += 1,
            _ => other += 1,
        }
    }
    let mut chunk_of_instr = vec![0usize; instrs.len()];
    let mut ranges: Vec<(usize, usize)> = Vec::new();
    let (mut start, mut acc) = (0usize, 0usize);
    for (i, &st) in stores_of.iter().enumerate() {
        let w = 1 + st;
        if acc > 0 && acc + w > k {
            ranges.push((start, i));
            start = i;
            acc = 0;
        }
        chunk_of_instr[i] = ranges.len();
        acc += w;
    }
    ranges.push((start, instrs.len()));
    let first_other_chunk = ranges.len() - 1;
    let room = k.saturating_sub(acc);
    if other > room {
        let extra = (other - room).div_ceil(k);
        ranges.extend(std::iter::repeat_n((instrs.len(), instrs.len()), extra));
    }
    let n_chunks = ranges.len();
    let chunk_of = |t: usize| chunk_of_instr[t];

    // Output writes, grouped by the part in which their value is available.
    let mut writes: Vec<Vec<(usize, &Access, Operand)>> = vec![Vec::new(); n_chunks];
    let mut other_seen = 0usize;
    for &(blk, acc, o) in &needed {
        let c = match o {
            Operand::Temp(t) => chunk_of(t as usize),
            _ => {
                let c = if other_seen < room {
                    first_other_chunk
                } else {
                    first_other_chunk + 1 + (other_seen - room) / k
                };
                other_seen += 1;
                c
            }
        };
        writes[c].push((blk, acc, o));
    }
    // Output stores are simple `access = operand;` lines: they are passed through the formatter as
    // one verbatim-lines marker per block (parsing tens of thousands of stores with syn would
    // dominate the generation time), in exactly the form prettyplease gives them.
    let write_stmts =
        |ws: &[(usize, &Access, Operand)], deref: bool| -> Result<TokenStream, EmitError> {
            let mut out = TokenStream::new();
            let mut last_blk = None;
            let mut lines: Vec<String> = Vec::new();
            for &(blk, acc, o) in ws {
                if last_blk != Some(blk) {
                    lines.push(format!(
                        "// {}",
                        spec.blocks[blk].equation.replace(['\n', '\r'], " ")
                    ));
                    last_blk = Some(blk);
                }
                // Scalar output parameters are `&mut f64` and written through `*`.
                let scalar_out = matches!(acc, Access::Scalar(n) if spec
                .params
                .iter()
                .any(|p| p.output && p.ty == ParamType::Scalar && &p.name == n));
                if !opts.markers {
                    // Plain tokens (no comments): for token consumers such as proc-macros.
                    let a = access_tokens(acc, deref || scalar_out)?;
                    let v = ctx.operand(o);
                    out.extend(quote!(#a = #v;));
                    continue;
                }
                let a = access_text(acc, deref || scalar_out)?;
                let v = match o {
                    Operand::Temp(t) => format!("t{t}"),
                    Operand::Input(i) => access_text(&accesses[i as usize], false)?,
                    Operand::Const(c) => float_text(c),
                };
                lines.push(format!("{a} = {v};"));
            }
            if opts.markers && !lines.is_empty() {
                out.extend(verbatim_lines(&lines.join("\n")));
            }
            Ok(out)
        };

    // Input parameters a body does not read are consumed explicitly (no unused warnings).
    let unused_inputs = |used: &std::collections::HashSet<&str>| -> Result<TokenStream, EmitError> {
        let mut t = TokenStream::new();
        for p in spec
            .params
            .iter()
            .filter(|p| !p.output && !used.contains(p.name.as_str()))
        {
            let n = ident(&p.name)?;
            t.extend(quote!(let _ = #n;));
        }
        Ok(t)
    };
    if n_chunks == 1 {
        let used: std::collections::HashSet<&str> = accesses.iter().map(|a| a.base()).collect();
        let consume = unused_inputs(&used)?;
        let stmts: Vec<TokenStream> = std::iter::once(consume)
            .chain(ctx.statements(instrs, 0..instrs.len(), opts.markers)?)
            .collect();
        let body = match &spec.ret {
            Some(ParamType::Scalar) => {
                // A scalar return is the value of its single target.
                let rest: Vec<(usize, &Access, Operand)> = writes[0]
                    .iter()
                    .filter(|w| w.1.base() != FunctionSpec::RETURN)
                    .cloned()
                    .collect();
                let ret = writes[0]
                    .iter()
                    .find(|w| w.1.base() == FunctionSpec::RETURN)
                    .map(|w| (w.0, w.2));
                let ws = write_stmts(&rest, false)?;
                let (tag, v) = match ret {
                    Some((b, o)) if opts.markers => {
                        (comment(&spec.blocks[b].equation), ctx.operand(o))
                    }
                    Some((_, o)) => (quote!(), ctx.operand(o)),
                    None => (quote!(), quote!(0.0)),
                };
                quote!(#(#stmts)* #ws #tag #v)
            }
            Some(t) => {
                let z = zero_value(t);
                let ws = write_stmts(&writes[0], false)?;
                if writes[0].iter().any(|w| w.1.base() == FunctionSpec::RETURN) {
                    quote!(let mut out = #z; #(#stmts)* #ws out)
                } else {
                    quote!(let out = #z; #(#stmts)* #ws out)
                }
            }
            None => {
                let ws = write_stmts(&writes[0], false)?;
                quote!(#(#stmts)* #ws)
            }
        };
        let (inline, generics) = if fma_generic {
            (
                quote!(#[inline(always)]),
                quote!(<#FMA_PARAM: ::cayley_runtime::fma::Fma>),
            )
        } else {
            (quote!(), quote!())
        };
        return Ok(quote! {
            #(#doc)*
            #inline
            #allow
            #vis fn #name #generics (#(#params),*) #ret_sig { #body }
        });
    }
    debug_assert!(!fma_generic, "an FMA kernel is emitted in one part");

    // Split: find temps used outside their defining chunk, give them workspace slots.
    let mut last_chunk = vec![None::<usize>; instrs.len()];
    for (i, ins) in instrs.iter().enumerate() {
        ins.for_each_operand(|o| {
            if let Operand::Temp(t) = o {
                let t = t as usize;
                if chunk_of(t) != chunk_of(i) {
                    let c = chunk_of(i);
                    last_chunk[t] = Some(last_chunk[t].map_or(c, |p: usize| p.max(c)));
                }
            }
        });
    }
    let mut slot = vec![None::<usize>; instrs.len()];
    let mut free: Vec<usize> = Vec::new();
    let mut n_slots = 0usize;
    let mut release: Vec<Vec<usize>> = vec![Vec::new(); n_chunks];
    for c in 0..n_chunks {
        // Slots whose last reader is chunk c are free for values defined in chunk c (loads happen at
        // the start of a chunk, stores at its end).
        free.append(&mut release[c]);
        free.sort_unstable_by(|a, b| b.cmp(a));
        for t in ranges[c].0..ranges[c].1 {
            if let Some(u) = last_chunk[t] {
                let s = free.pop().unwrap_or_else(|| {
                    n_slots += 1;
                    n_slots - 1
                });
                slot[t] = Some(s);
                release[u].push(s);
            }
        }
    }
    let w_len = proc_macro2::Literal::usize_unsuffixed(n_slots.max(1));
    let mut items = Vec::new();
    let mut calls = Vec::new();
    let out_params: Vec<TokenStream> = {
        let mut v = params.clone();
        if let Some(t) = &ret_ty {
            v.push(quote!(out: &mut #t));
        }
        v.push(quote!(w: &mut [f64; #w_len]));
        v
    };
    let mut call_args: Vec<TokenStream> = spec
        .params
        .iter()
        .map(|p| ident(&p.name).map(|n| quote!(#n)))
        .collect::<Result<_, _>>()?;
    if spec.ret.is_some() {
        call_args.push(quote!(&mut out));
    }
    call_args.push(quote!(&mut w));
    for (c, writes_c) in writes.iter().enumerate() {
        let range = ranges[c].0..ranges[c].1;
        // Loads of values from earlier chunks.
        let mut loads = std::collections::BTreeSet::new();
        for i in range.clone() {
            instrs[i].for_each_operand(|o| {
                if let Operand::Temp(t) = o {
                    if chunk_of(t as usize) != c {
                        loads.insert(t as usize);
                    }
                }
            });
        }
        let load_stmts: Vec<TokenStream> = loads
            .iter()
            .map(|&t| {
                let id = format_ident!("t{}", t);
                let s = proc_macro2::Literal::usize_unsuffixed(slot[t].expect("spilled temp"));
                quote!(let #id = w[#s];)
            })
            .collect();
        // Parameters this part does not touch are consumed explicitly (no unused warnings).
        let mut used: std::collections::HashSet<&str> = std::collections::HashSet::new();
        for i in range.clone() {
            instrs[i].for_each_operand(|o| {
                if let Operand::Input(j) = o {
                    used.insert(accesses[j as usize].base());
                }
            });
        }
        for &(_, acc, o) in writes_c {
            used.insert(acc.base());
            if let Operand::Input(j) = o {
                used.insert(accesses[j as usize].base());
            }
        }
        let uses_w = !loads.is_empty() || range.clone().any(|t| slot[t].is_some());
        let mut consume = TokenStream::new();
        let mut names: Vec<&str> = spec.params.iter().map(|p| p.name.as_str()).collect();
        if spec.ret.is_some() {
            names.push(FunctionSpec::RETURN);
        }
        for nm in names {
            if !used.contains(nm) {
                let n = ident(nm)?;
                consume.extend(quote!(let _ = #n;));
            }
        }
        if !uses_w {
            consume.extend(quote!(let _ = w;));
        }
        let stmts: Vec<TokenStream> = std::iter::once(consume)
            .chain(ctx.statements(instrs, range.clone(), opts.markers)?)
            .collect();
        let stores: Vec<TokenStream> = range
            .clone()
            .filter_map(|t| {
                slot[t].map(|s| {
                    let id = format_ident!("t{}", t);
                    let s = proc_macro2::Literal::usize_unsuffixed(s);
                    quote!(w[#s] = #id;)
                })
            })
            .collect();
        let ws = write_stmts(writes_c, true)?;
        let part = format_ident!("{}_part{}", spec.name, c);
        let pdoc = format!(" Part {c} of [`{}`].", spec.name);
        items.push(quote! {
            #[doc = #pdoc]
            #allow
            fn #part(#(#out_params),*) {
                #(#load_stmts)*
                #(#stmts)*
                #(#stores)*
                #ws
            }
        });
        calls.push(quote!(#part(#(#call_args),*);));
    }
    let body = match &spec.ret {
        Some(t) => {
            let z = zero_value(t);
            quote!(let mut out = #z; let mut w = [0.0; #w_len]; #(#calls)* out)
        }
        None => quote!(let mut w = [0.0; #w_len]; #(#calls)*),
    };
    Ok(quote! {
        #(#doc)*
        #allow
        #vis fn #name(#(#params),*) #ret_sig { #body }
        #(#items)*
    })
}

/// The `@generated` header line naming the generator version and `inputs`, then `preamble` lines
/// as comments, then an empty line.
pub fn header(inputs: &str, preamble: &[&str]) -> String {
    let mut out = format!(
        "// @generated by cayley-codegen {} from {}. Do not edit.\n",
        env!("CARGO_PKG_VERSION"),
        inputs.replace('\n', " ")
    );
    for line in preamble {
        out.push_str("// ");
        out.push_str(&line.replace('\n', " "));
        out.push('\n');
    }
    out.push('\n');
    out
}

/// prettyplease's line width (`MARGIN`) and the least room it leaves after an indentation
/// (`MIN_SPACE`).
const PRETTYPLEASE_MARGIN: usize = 89;
const PRETTYPLEASE_MIN_SPACE: usize = 60;

/// True when prettyplease surely prints a statement of `len` bytes at `indent` on one line:
/// it has `max(MARGIN − indent, MIN_SPACE)` bytes of room, two are kept in reserve.
fn fits_one_line(indent: usize, len: usize) -> bool {
    len + 2
        <= PRETTYPLEASE_MARGIN
            .saturating_sub(indent)
            .max(PRETTYPLEASE_MIN_SPACE)
}

/// Appends `stmt` as prettyplease formats it inside a function body at `indent` spaces.
fn push_formatted_statement(out: &mut String, indent: &str, stmt: &str) -> Result<(), EmitError> {
    // A statement is formatted the same wherever its line starts at the same indentation: nest
    // it in as many modules as needed to get there.
    let depth = (indent.len() / 4).max(1);
    let mut src = "mod m {".repeat(depth - 1);
    src.push_str("fn f() {");
    src.push_str(stmt);
    src.push_str(&"}".repeat(depth));
    let file: syn::File = syn::parse_str(&src)?;
    let text = prettyplease::unparse(&file);
    let lines: Vec<&str> = text.lines().collect();
    let inner = lines
        .get(depth..lines.len().saturating_sub(depth))
        .unwrap_or_default();
    for l in inner {
        out.push_str(indent);
        out.push_str(l.get(depth * 4..).unwrap_or_else(|| l.trim_start()));
        out.push('\n');
    }
    Ok(())
}

/// The text of the raw string literal `r"…"` that `s` starts with (after white space), and
/// what follows its closing quote.
fn raw_literal(s: &str) -> Option<(&str, &str)> {
    let body = s.trim_start().strip_prefix("r\"")?;
    let end = body.find('"')?;
    Some((&body[..end], &body[end + 1..]))
}

/// The first line of `s` and the text after it.
fn first_line(s: &str) -> (&str, &str) {
    s.split_once('\n').unwrap_or((s, ""))
}

/// Formats items with prettyplease and turns the equation markers into comments and the
/// statement markers into statements.
pub fn format_items(items: TokenStream) -> Result<String, EmitError> {
    let file: syn::File = syn::parse2(items)?;
    let text = prettyplease::unparse(&file);
    let mut out = String::with_capacity(text.len());
    let marker = format!("{COMMENT_MARKER}!(");
    let stmts_marker = format!("{STATEMENTS_MARKER}!(");
    let mut rest = text.as_str();
    while !rest.is_empty() {
        let (line, mut next) = first_line(rest);
        let trimmed = line.trim_start();
        let indent = &line[..line.len() - trimmed.len()];
        if trimmed.starts_with(&stmts_marker) {
            // `marker!(r"…");`: the literal spans lines (its statements are separated by line
            // breaks) and prettyplease may break the call around it.
            let call = &rest[indent.len() + stmts_marker.len()..];
            let (body, after) = raw_literal(call).ok_or_else(|| {
                syn::Error::new(Span::call_site(), "statement marker without its literal")
            })?;
            for v in body.lines() {
                if fits_one_line(indent.len(), v.len()) {
                    out.push_str(indent);
                    out.push_str(v);
                    out.push('\n');
                } else {
                    push_formatted_statement(&mut out, indent, v)?;
                }
            }
            // Past the line holding the marker statement's `;`.
            let after = &after[after.find(';').map_or(after.len(), |i| i + 1)..];
            rest = first_line(after).1;
        } else if let Some(r) = trimmed.strip_prefix(&marker) {
            // prettyplease may wrap a long marker over several lines; collect up to `);`.
            let mut lit = r.trim().to_string();
            while !lit.ends_with(");") && !next.is_empty() {
                let (l, n) = first_line(next);
                lit.push_str(l.trim());
                next = n;
            }
            let lit = lit.trim_end_matches(';').trim_end_matches(')');
            let lit = lit.trim_end_matches(',');
            let value = syn::parse_str::<syn::LitStr>(lit)
                .map(|l| l.value())
                .unwrap_or_else(|_| lit.to_string());
            for v in value.lines() {
                out.push_str(indent);
                out.push_str(v);
                out.push('\n');
            }
            rest = next;
        } else {
            out.push_str(line);
            out.push('\n');
            rest = next;
        }
    }
    Ok(out)
}

/// A complete generated file: [`header`] followed by the formatted `items`.
pub fn format_file(
    inputs: &str,
    preamble: &[&str],
    items: TokenStream,
) -> Result<String, EmitError> {
    Ok(header(inputs, preamble) + &format_items(items)?)
}

/// Emits and formats each function on its own (in parallel on the available cores), in order;
/// each with its fused program from [`fma_program`] when there is one ([`emit_prepared`]).
/// Concatenating the results gives the same text as formatting all functions as one file.
pub fn render_functions(
    functions: &[(&Program, Option<&Program>, &FunctionSpec)],
    opts: &RustOptions,
) -> Result<Vec<String>, EmitError> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, functions.len().max(1));
    // Largest programs first, dealt round-robin, to balance the threads.
    let mut order: Vec<usize> = (0..functions.len()).collect();
    order.sort_by_key(|&i| {
        std::cmp::Reverse(functions[i].0.instrs().len() + functions[i].0.outputs().len())
    });
    let mut results: Vec<Option<Result<String, EmitError>>> =
        (0..functions.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let mine: Vec<usize> = order.iter().copied().skip(t).step_by(threads).collect();
                scope.spawn(move || {
                    mine.into_iter()
                        .map(|i| {
                            let (p, f, s) = functions[i];
                            (i, emit_prepared(p, f, s, opts).and_then(format_items))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            match h.join() {
                Ok(v) => {
                    for (i, r) in v {
                        results[i] = Some(r);
                    }
                }
                Err(e) => std::panic::resume_unwind(e),
            }
        }
    });
    results
        .into_iter()
        .map(|r| r.expect("every function rendered"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emit::{OutputBlock, Param};
    use crate::expr::{Graph, Id, Symbol, SymbolKind};
    use rand::{Rng, SeedableRng};

    /// Random sums, products and calls of inputs with names of several lengths, so that the
    /// statements come in every length around prettyplease's line width.
    fn random_program(seed: u64) -> (Program, FunctionSpec) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut g = Graph::new();
        let names = ["x", "par_mass", "inp_torque_long"];
        let mut inputs = Vec::new();
        let mut leaves: Vec<Id> = Vec::new();
        for (k, name) in names.iter().enumerate() {
            for i in 0..8u32 {
                let kind = [SymbolKind::Coord, SymbolKind::Param, SymbolKind::Input][k];
                leaves.push(g.sym(kind, name, i));
                inputs.push((
                    Symbol::new(kind, name, i),
                    Access::Index {
                        base: name.to_string(),
                        index: i as usize,
                    },
                ));
            }
        }
        let coefs = [1.0, -1.0, 0.5, -2.0, 0.123456789, -1e-7, 3.0];
        let mut outs = Vec::new();
        for _ in 0..40 {
            let n = rng.gen_range(1..14);
            let terms: Vec<(Id, f64)> = (0..n)
                .map(|_| {
                    let a = leaves[rng.gen_range(0..leaves.len())];
                    let t = match rng.gen_range(0..4) {
                        0 => a,
                        1 => {
                            let b = leaves[rng.gen_range(0..leaves.len())];
                            g.mul(a, b)
                        }
                        2 => {
                            let b = leaves[rng.gen_range(0..leaves.len())];
                            g.div(a, b)
                        }
                        _ => g.sin(a),
                    };
                    (t, coefs[rng.gen_range(0..coefs.len())])
                })
                .collect();
            let c = if rng.gen_bool(0.3) { 1.5 } else { 0.0 };
            outs.push(g.linear_combination(c, &terms));
        }
        let p = Program::build(&g, &outs);
        let spec = FunctionSpec {
            name: "f".into(),
            doc: vec![],
            params: names
                .iter()
                .map(|n| Param::input(n, ParamType::Array(8)))
                .collect(),
            ret: Some(ParamType::Array(outs.len())),
            blocks: vec![OutputBlock {
                equation: "Eq. (0)".into(),
                targets: (0..outs.len())
                    .map(|i| Access::Index {
                        base: FunctionSpec::RETURN.into(),
                        index: i,
                    })
                    .collect(),
            }],
            inputs,
        };
        (p, spec)
    }

    /// The preformatted statements come out exactly as prettyplease formats the same statements
    /// as tokens, at several indentations (the long ones included).
    #[test]
    fn statement_markers_format_like_prettyplease() {
        let (mut long, mut fmas) = (0, 0);
        for seed in 0..12 {
            let (p, spec) = random_program(seed);
            for (depth, fma) in (0..4).flat_map(|d| [(d, false), (d, true)]) {
                let wrap = |f: TokenStream| (0..depth).fold(f, |f, _| quote!(mod m { #f }));
                // With FMA the function stays in one part (multiply-adds `F::fma(…)` included).
                let fast_opts = RustOptions {
                    max_instrs_per_fn: if fma { 100_000 } else { 30 },
                    fma,
                    ..RustOptions::default()
                };
                let plain_opts = RustOptions {
                    markers: false,
                    ..fast_opts.clone()
                };
                let fast =
                    format_items(wrap(emit_function(&p, &spec, &fast_opts).unwrap())).unwrap();
                let plain =
                    format_items(wrap(emit_function(&p, &spec, &plain_opts).unwrap())).unwrap();
                // Without markers the equation comments are dropped.
                let fast: String = fast
                    .lines()
                    .filter(|l| !l.trim_start().starts_with("// "))
                    .flat_map(|l| [l, "\n"])
                    .collect();
                assert_eq!(fast, plain, "seed {seed}, depth {depth}, fma {fma}");
                fmas += plain.matches("F::fma(").count() * usize::from(fma);
                long += plain
                    .lines()
                    .filter(|l| l.starts_with(&" ".repeat(4 * depth + 8)))
                    .count();
            }
        }
        assert!(
            long > 10,
            "only {long} wrapped lines: the long path is not exercised"
        );
        assert!(fmas > 100, "only {fmas} multiply-adds emitted");
    }
}
