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
    /// statements that [`format_items`] expands (default). Turn off for token consumers that do not
    /// format (proc-macros): stores become plain statements and the comments are dropped.
    pub markers: bool,
}

impl Default for RustOptions {
    fn default() -> Self {
        RustOptions {
            max_instrs_per_fn: 1500,
            public: true,
            markers: true,
        }
    }
}

const COMMENT_MARKER: &str = "cayley_codegen_lines";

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

/// Emits one function (or a public function and its private parts) for `program`.
pub fn emit_function(
    program: &Program,
    spec: &FunctionSpec,
    opts: &RustOptions,
) -> Result<TokenStream, EmitError> {
    let accesses = input_accesses(spec, program.inputs())?;
    let targets = output_targets(spec, program.outputs().len())?;
    let inputs = accesses
        .iter()
        .map(|a| access_tokens(a, false))
        .collect::<Result<Vec<_>, _>>()?;
    let ctx = Ctx { inputs };
    let name = ident(&spec.name)?;
    let vis = if opts.public { quote!(pub) } else { quote!() };
    let doc: Vec<TokenStream> = spec
        .doc
        .iter()
        .map(|d| {
            let d = format!(" {d}");
            quote!(#[doc = #d])
        })
        .collect();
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
            .chain(
                instrs
                    .iter()
                    .enumerate()
                    .map(|(i, ins)| ctx.statement(i, ins)),
            )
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
        return Ok(quote! {
            #(#doc)*
            #allow
            #vis fn #name(#(#params),*) #ret_sig { #body }
        });
    }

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
            .chain(range.clone().map(|i| ctx.statement(i, &instrs[i])))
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

/// Formats items with prettyplease and turns the equation markers into comments.
pub fn format_items(items: TokenStream) -> Result<String, EmitError> {
    let file: syn::File = syn::parse2(items)?;
    let text = prettyplease::unparse(&file);
    let mut out = String::with_capacity(text.len());
    let marker = format!("{COMMENT_MARKER}!(");
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        let trimmed = line.trim_start();
        if let Some(rest) = trimmed.strip_prefix(&marker) {
            // prettyplease may wrap a long marker over several lines; collect up to `);`.
            let indent = &line[..line.len() - trimmed.len()];
            let mut lit = rest.trim().to_string();
            while !lit.ends_with(");") {
                match lines.next() {
                    Some(l) => lit.push_str(l.trim()),
                    None => break,
                }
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
        } else {
            out.push_str(line);
            out.push('\n');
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

/// Emits and formats each function on its own (in parallel on the available cores), in order.
/// Concatenating the results gives the same text as formatting all functions as one file.
pub fn render_functions(
    functions: &[(&Program, &FunctionSpec)],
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
                            let (p, s) = functions[i];
                            (i, emit_function(p, s, opts).and_then(format_items))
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
