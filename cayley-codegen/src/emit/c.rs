//! The C emitter: a header and a source file rendered through tera templates
//! (`templates/header.h.tera`, `templates/source.c.tera`, embedded at compile time) from the same
//! [`Program`] and [`FunctionSpec`] as the Rust emitter.
//!
//! Conventions of the generated C (C99):
//! - arrays are passed as `const double q[M]`, `const double c[N][N]`; a struct parameter as
//!   `const T *p` read by `p->field`; outputs as `double out[..]`;
//! - a function with an array return value in the spec gets it as a last output parameter `out`
//!   (a scalar return value stays a `double` return);
//! - function names get a prefix ([`COptions::prefix`]) to stay unique in a C program;
//! - every instruction is one `const double tN = …;` printed by the same
//!   `Printer` as the Rust (with its C [`Syntax`](super::print::Syntax)),
//!   with the operation order of the [`program`](crate::program) module, so that the numbers equal the Rust ones when compiled
//!   without floating-point contraction (`-ffp-contract=off`, no `-ffast-math`);
//! - with [`Annotations`] ([`emit_files_annotated`]), the elements of viewed arrays are read
//!   through named locals (`const double q0 = q[0];` at the top of the body, only those read) and
//!   a comment names what the statements below it compute, as in the Rust.

use super::print::{self, Printer, Syntax as _};
use super::{
    check_views, input_accesses, output_targets, view_reads, viewed_accesses, Access, Annotations,
    EmitError, FunctionSpec, ParamType,
};
use crate::program::Program;
use serde::Serialize;

const HEADER_TEMPLATE: &str = include_str!("../../templates/header.h.tera");
const SOURCE_TEMPLATE: &str = include_str!("../../templates/source.c.tera");

/// Options of the C emitter.
#[derive(Clone, Debug, Default)]
pub struct COptions {
    /// Prepended to every function name (e.g. `"cayley_n4_"`).
    pub prefix: String,
}

/// A rendered C header and source.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CFiles {
    /// The header text.
    pub header: String,
    /// The source text (includes the header by `header_name`).
    pub source: String,
}

/// A constant table emitted as `const double name[d0][d1]…` (declared `extern` in the header).
#[derive(Clone, Debug, PartialEq)]
pub struct CConstant {
    /// The name (without prefix; [`COptions::prefix`] is prepended).
    pub name: String,
    /// Documentation line.
    pub doc: String,
    /// The dimensions (row-major).
    pub dims: Vec<usize>,
    /// The values, row-major; `values.len()` is the product of `dims`.
    pub values: Vec<f64>,
}

#[derive(Serialize)]
struct CConstantText {
    declaration: String,
    doc: String,
    lines: Vec<String>,
}

fn constant_text(k: &CConstant, opts: &COptions) -> Result<CConstantText, EmitError> {
    let name = format!("{}{}", opts.prefix, check_ident(&k.name)?);
    let dims: String = k.dims.iter().map(|d| format!("[{d}]")).collect();
    let declaration = format!("const double {name}{dims}");
    // Innermost rows on one line each, nested in braces.
    let mut lines = Vec::new();
    fn rec(dims: &[usize], vals: &[f64], depth: usize, lines: &mut Vec<String>) {
        let pad = "    ".repeat(depth);
        if dims.len() <= 1 {
            let row: Vec<String> = vals
                .iter()
                .map(|&v| {
                    num(v)
                        .trim_start_matches('(')
                        .trim_end_matches(')')
                        .to_string()
                })
                .collect();
            lines.push(format!("{pad}{{{}}},", row.join(", ")));
            return;
        }
        let stride = vals.len() / dims[0].max(1);
        lines.push(format!("{pad}{{"));
        for chunk in vals.chunks(stride.max(1)) {
            rec(&dims[1..], chunk, depth + 1, lines);
        }
        lines.push(format!("{pad}}},"));
    }
    let expected: usize = k.dims.iter().product();
    if k.values.len() != expected || k.dims.is_empty() {
        return Err(EmitError::ConstantShape {
            name: k.name.clone(),
            expected,
            got: k.values.len(),
        });
    }
    rec(&k.dims, &k.values, 0, &mut lines);
    // The outermost level is the initializer itself.
    if let Some(last) = lines.last_mut() {
        *last = last.trim_end_matches(',').to_string();
    }
    Ok(CConstantText {
        declaration,
        doc: k.doc.clone(),
        lines,
    })
}

#[derive(Serialize)]
struct CFunction {
    signature: String,
    doc: Vec<String>,
    body: Vec<String>,
}

fn check_ident(s: &str) -> Result<&str, EmitError> {
    print::identifier(s)
}

fn num(v: f64) -> String {
    print::Syntax::number(&print::C, v)
}

fn declarator(name: &str, ty: &ParamType, output: bool) -> Result<String, EmitError> {
    let name = check_ident(name)?;
    let cst = if output { "" } else { "const " };
    Ok(match ty {
        ParamType::Scalar if output => format!("double *{name}"),
        ParamType::Scalar => format!("double {name}"),
        ParamType::Array(n) => format!("{cst}double {name}[{n}]"),
        ParamType::Matrix(r, c) => format!("{cst}double {name}[{r}][{c}]"),
        ParamType::Tensor3(a, b, c) => format!("{cst}double {name}[{a}][{b}][{c}]"),
        ParamType::Struct(t) => format!("{cst}{} *{name}", check_ident(t)?),
    })
}

fn function(
    program: &Program,
    spec: &FunctionSpec,
    notes: &Annotations,
    opts: &COptions,
) -> Result<CFunction, EmitError> {
    print::check_params(spec)?;
    check_views(spec, &notes.views)?;
    let accesses = input_accesses(spec, program.inputs())?;
    let targets = output_targets(spec, program.outputs().len())?;
    let p = Printer::new(&print::C, &viewed_accesses(&accesses, &notes.views))?;
    let mut params = spec
        .params
        .iter()
        .map(|p| declarator(&p.name, &p.ty, p.output))
        .collect::<Result<Vec<_>, _>>()?;
    let scalar_ret = matches!(spec.ret, Some(ParamType::Scalar));
    if let Some(t) = &spec.ret {
        if !scalar_ret {
            params.push(declarator(FunctionSpec::RETURN, t, true)?);
        }
    }
    let name = format!("{}{}", opts.prefix, check_ident(&spec.name)?);
    let ret = if scalar_ret { "double" } else { "void" };
    let params = if params.is_empty() {
        "void".to_string()
    } else {
        params.join(", ")
    };
    let signature = format!("{ret} {name}({params})");
    // Input parameters the program does not read are consumed explicitly (no unused warnings).
    let used: std::collections::HashSet<&str> = accesses.iter().map(|a| a.base()).collect();
    let mut body = String::new();
    for prm in spec
        .params
        .iter()
        .filter(|q| !q.output && !used.contains(q.name.as_str()))
    {
        print::push_line(&mut body, 0, &format!("(void){};", prm.name));
    }
    for v in &notes.views {
        let read = view_reads(&accesses, v, 0..accesses.len());
        if read.is_empty() {
            continue;
        }
        for c in &v.comment {
            p.comment(&mut body, 0, c);
        }
        for i in read {
            let element = Access::Index {
                base: v.param.clone(),
                index: i,
            };
            let line = format!(
                "const double {} = {};",
                v.names[i],
                print::C.access(&element, false)?
            );
            print::push_line(&mut body, 0, &line);
        }
    }
    for (i, ins) in program.instrs().iter().enumerate() {
        if let Some(Some(label)) = notes.labels.get(i) {
            p.comment(&mut body, 0, label);
        }
        p.statement(&mut body, 0, i, ins);
    }
    let mut last_blk = None;
    let mut ret_value = None;
    let syn = p.syntax();
    for (&(blk, acc), &o) in targets.iter().zip(program.outputs()) {
        // Constant outputs are written too (C output arrays are not pre-zeroed).
        if last_blk != Some(blk) {
            p.comment(&mut body, 0, &spec.blocks[blk].equation);
            last_blk = Some(blk);
        }
        let v = p.operand(o);
        let is_param = |n: &str| spec.params.iter().any(|q| q.name == n && q.output);
        match acc {
            Access::Scalar(n) if scalar_ret && n == FunctionSpec::RETURN => ret_value = Some(v),
            Access::Scalar(n) if is_param(n) => p.store(&mut body, 0, &syn.access(acc, true)?, &v),
            a => p.store(&mut body, 0, &syn.access(a, false)?, &v),
        }
    }
    if scalar_ret {
        let v = ret_value.unwrap_or_else(|| "0.0".into());
        print::push_line(&mut body, 0, &format!("return {v};"));
    }
    Ok(CFunction {
        signature,
        doc: spec
            .doc
            .iter()
            .map(|d| print::one_line(d).replace("*/", "* /"))
            .collect(),
        body: body.lines().map(str::to_string).collect(),
    })
}

/// Renders a header `header_name` and its source for the given functions.
pub fn emit_files(
    functions: &[(&Program, &FunctionSpec)],
    header_name: &str,
    inputs: &str,
    preamble: &[&str],
    opts: &COptions,
) -> Result<CFiles, EmitError> {
    emit_files_with_constants(functions, &[], header_name, inputs, preamble, opts)
}

/// [`emit_files`] with the [`Annotations`] of each function (named views of the state arrays,
/// comments naming quantities).
pub fn emit_files_annotated(
    functions: &[(&Program, &FunctionSpec, &Annotations)],
    header_name: &str,
    inputs: &str,
    preamble: &[&str],
    opts: &COptions,
) -> Result<CFiles, EmitError> {
    render(functions, &[], header_name, inputs, preamble, opts)
}

/// [`emit_files`] with constant tables.
pub fn emit_files_with_constants(
    functions: &[(&Program, &FunctionSpec)],
    constants: &[CConstant],
    header_name: &str,
    inputs: &str,
    preamble: &[&str],
    opts: &COptions,
) -> Result<CFiles, EmitError> {
    let none = Annotations::default();
    let annotated: Vec<_> = functions.iter().map(|&(p, s)| (p, s, &none)).collect();
    render(&annotated, constants, header_name, inputs, preamble, opts)
}

/// The header and source of annotated functions and constant tables.
fn render(
    functions: &[(&Program, &FunctionSpec, &Annotations)],
    constants: &[CConstant],
    header_name: &str,
    inputs: &str,
    preamble: &[&str],
    opts: &COptions,
) -> Result<CFiles, EmitError> {
    let ks = constants
        .iter()
        .map(|k| constant_text(k, opts))
        .collect::<Result<Vec<_>, _>>()?;
    let fs = functions
        .iter()
        .map(|&(p, s, n)| function(p, s, n, opts))
        .collect::<Result<Vec<_>, _>>()?;
    let guard: String = header_name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    let mut ctx = tera::Context::new();
    ctx.insert("version", env!("CARGO_PKG_VERSION"));
    ctx.insert("inputs", &inputs.replace("*/", "* /"));
    ctx.insert(
        "preamble",
        &preamble
            .iter()
            .map(|l| l.replace("*/", "* /"))
            .collect::<Vec<_>>(),
    );
    ctx.insert("guard", &format!("CAYLEY_GENERATED_{guard}"));
    ctx.insert("header", header_name);
    ctx.insert("functions", &fs);
    ctx.insert("constants", &ks);
    let header = tera::Tera::one_off(HEADER_TEMPLATE, &ctx, false)?;
    let source = tera::Tera::one_off(SOURCE_TEMPLATE, &ctx, false)?;
    Ok(CFiles { header, source })
}
