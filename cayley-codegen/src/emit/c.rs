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
//! - every instruction is one `const double tN = …;`, with the operation order of the
//!   [`program`](crate::program) module, so that the numbers equal the Rust ones when compiled
//!   without floating-point contraction (`-ffp-contract=off`, no `-ffast-math`).

use super::{input_accesses, output_targets, Access, EmitError, FunctionSpec, ParamType};
use crate::program::{Instr, Operand, Program};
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
    let ok = !s.is_empty()
        && s.chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(s)
    } else {
        Err(EmitError::InvalidIdent(s.to_string()))
    }
}

fn num(v: f64) -> String {
    if v.is_nan() {
        "NAN".to_string()
    } else if v.is_infinite() {
        if v > 0.0 {
            "INFINITY".to_string()
        } else {
            "(-INFINITY)".to_string()
        }
    } else if v < 0.0 {
        format!("(-{})", super::float_repr(-v))
    } else {
        super::float_repr(v)
    }
}

fn access(a: &Access) -> Result<String, EmitError> {
    Ok(match a {
        Access::Scalar(n) => check_ident(n)?.to_string(),
        Access::Index { base, index } => format!("{}[{index}]", check_ident(base)?),
        Access::Index2 { base, row, col } => format!("{}[{row}][{col}]", check_ident(base)?),
        Access::Index3 { base, a, b, c } => format!("{}[{a}][{b}][{c}]", check_ident(base)?),
        Access::Field { base, field } => {
            format!("{}->{}", check_ident(base)?, check_ident(field)?)
        }
    })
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

struct Ctx {
    inputs: Vec<String>,
}

impl Ctx {
    fn operand(&self, o: Operand) -> String {
        match o {
            Operand::Temp(t) => format!("t{t}"),
            Operand::Input(i) => self.inputs[i as usize].clone(),
            Operand::Const(c) => num(c),
        }
    }

    fn expr(&self, ins: &Instr) -> String {
        match ins {
            Instr::Sum { constant, terms } => {
                let mut s = String::new();
                let mut it = terms.iter();
                if *constant != 0.0 {
                    s.push_str(&num(*constant));
                } else {
                    let &(o, k) = it.next().expect("sum without terms");
                    let x = self.operand(o);
                    s.push_str(&if k == 1.0 {
                        x
                    } else if k == -1.0 {
                        format!("-{x}")
                    } else if k < 0.0 {
                        format!("-{} * {x}", super::float_repr(-k))
                    } else {
                        format!("{} * {x}", super::float_repr(k))
                    });
                }
                for &(o, k) in it {
                    let x = self.operand(o);
                    let sign = if k > 0.0 { '+' } else { '-' };
                    let m = k.abs();
                    if m == 1.0 {
                        s.push_str(&format!(" {sign} {x}"));
                    } else {
                        s.push_str(&format!(" {sign} {} * {x}", super::float_repr(m)));
                    }
                }
                s
            }
            Instr::Product { num: n, den } => {
                let n: Vec<String> = n.iter().map(|&o| self.operand(o)).collect();
                let d: Vec<String> = den.iter().map(|&o| self.operand(o)).collect();
                let nt = if n.is_empty() {
                    "1.0".to_string()
                } else {
                    n.join(" * ")
                };
                match d.len() {
                    0 => nt,
                    1 => format!("{nt} / {}", d[0]),
                    _ => format!("{nt} / ({})", d.join(" * ")),
                }
            }
            Instr::Call(f, a) => {
                let name = match f {
                    crate::expr::Func::Ln => "log",
                    other => other.name(),
                };
                format!("{name}({})", self.operand(*a))
            }
            Instr::Atan2(y, x) => format!("atan2({}, {})", self.operand(*y), self.operand(*x)),
            // C99 `fma` rounds once, like the Rust kernels with hardware FMA.
            Instr::MulAdd { a, b, c, negate } => format!(
                "fma({}{}, {}, {})",
                if *negate { "-" } else { "" },
                self.operand(*a),
                self.operand(*b),
                self.operand(*c)
            ),
        }
    }
}

fn function(
    program: &Program,
    spec: &FunctionSpec,
    opts: &COptions,
) -> Result<CFunction, EmitError> {
    let accesses = input_accesses(spec, program.inputs())?;
    let inputs = accesses.iter().map(access).collect::<Result<Vec<_>, _>>()?;
    let targets = output_targets(spec, program.outputs().len())?;
    let ctx = Ctx { inputs };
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
    let mut body: Vec<String> = spec
        .params
        .iter()
        .filter(|p| !p.output && !used.contains(p.name.as_str()))
        .map(|p| format!("(void){};", p.name))
        .collect();
    body.extend(
        program
            .instrs()
            .iter()
            .enumerate()
            .map(|(i, ins)| format!("const double t{i} = {};", ctx.expr(ins))),
    );
    let mut last_blk = None;
    let mut ret_value = None;
    for (&(blk, acc), &o) in targets.iter().zip(program.outputs()) {
        // Constant outputs are written too (C output arrays are not pre-zeroed).
        if last_blk != Some(blk) {
            body.push(format!(
                "/* {} */",
                spec.blocks[blk].equation.replace("*/", "* /")
            ));
            last_blk = Some(blk);
        }
        let v = ctx.operand(o);
        let is_param = |n: &str| spec.params.iter().any(|p| p.name == n && p.output);
        match acc {
            Access::Scalar(n) if scalar_ret && n == FunctionSpec::RETURN => ret_value = Some(v),
            Access::Scalar(n) if is_param(n) => body.push(format!("*{} = {v};", check_ident(n)?)),
            a => body.push(format!("{} = {v};", access(a)?)),
        }
    }
    if scalar_ret {
        body.push(format!(
            "return {};",
            ret_value.unwrap_or_else(|| "0.0".into())
        ));
    }
    Ok(CFunction {
        signature,
        doc: spec.doc.clone(),
        body,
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

/// [`emit_files`] with constant tables.
pub fn emit_files_with_constants(
    functions: &[(&Program, &FunctionSpec)],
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
        .map(|(p, s)| function(p, s, opts))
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
