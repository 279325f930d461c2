//! The one printer: a program's instructions as statements, for Rust and C alike.
//!
//! Both languages write an instruction as `<binding>tI = <expression>;` with the same operators,
//! the same operand order and the same evaluation order (that of the [`program`](crate::program)
//! module docs), so the Rust and the C of one program compute the same floating-point operations.
//! What differs is a handful of spellings, the [`Syntax`] trait: number literals, the names of
//! the elementary functions and of the multiply-add, the binding keyword, comments and element
//! accesses. [`Printer`] holds the syntax and the program's input reads and prints statements,
//! stores and comments as lines, breaking a statement longer than [`WIDTH`] before an operator
//! (continuation lines indented four more spaces).
//!
//! Generated names live in their own namespace: temporaries are `t0, t1, …`, the spill array of a
//! split function is `spill`, a returned array is `out` (see [`check_params`]); user names reach a
//! function only with the prefixes its generator gives them (`par_…`, `inp_…`). The locals of
//! named views ([`View`](super::View): the dynamics' `q0, …`, `w0, …`, `qd0, …`) are checked to
//! be outside this namespace and distinct from every parameter.

use super::{float_repr, Access, EmitError, FunctionSpec};
use crate::expr::Func;
use crate::program::{Instr, Operand};

/// The longest line the printer writes before breaking a statement.
pub const WIDTH: usize = 100;

/// The name of the spill array through which the parts of a split function share values.
pub const SPILL: &str = "spill";

/// The spellings that differ between the languages.
pub trait Syntax {
    /// A number literal (non-finite values included).
    fn number(&self, v: f64) -> String;
    /// The callee of an elementary function.
    fn func(&self, f: Func) -> &'static str;
    /// The callee of `atan2(y, x)`.
    fn atan2(&self) -> &'static str;
    /// The callee of the multiply-add `fma(a, b, c)`.
    fn fma(&self) -> &'static str;
    /// What starts a statement binding a temporary (`let `, `const double `).
    fn binding(&self) -> &'static str;
    /// A comment line holding `text` (one line).
    fn comment(&self, text: &str) -> String;
    /// An element access; `deref` for a scalar output parameter (`*x`).
    fn access(&self, a: &Access, deref: bool) -> Result<String, EmitError>;
}

/// Rust: `f64::sin`, `F::fma`, `let`, `//`.
pub struct Rust;

/// C99: `sin`, `fma`, `const double`, `/* */`.
pub struct C;

/// Checks that `s` is an ASCII identifier (letters, digits, `_`, not starting with a digit).
pub fn identifier(s: &str) -> Result<&str, EmitError> {
    let ok = s
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok && !RUST_KEYWORDS.contains(&s) {
        Ok(s)
    } else {
        Err(EmitError::InvalidIdent(s.to_string()))
    }
}

/// Rust's strict and reserved keywords (never an identifier of generated code).
const RUST_KEYWORDS: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen", "union",
];

/// Whether `s` is a name of the printer's own namespace: a temporary `t<digits>`, the spill array,
/// or the returned value `out`.
pub fn is_generated_name(s: &str) -> bool {
    let temp = s
        .strip_prefix('t')
        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
    temp || s == SPILL || s == FunctionSpec::RETURN
}

/// Rejects a spec whose parameter names are not identifiers, repeat, or fall into the printer's
/// namespace ([`is_generated_name`]), so no generated local can shadow a parameter.
pub fn check_params(spec: &FunctionSpec) -> Result<(), EmitError> {
    identifier(&spec.name)?;
    let mut seen = std::collections::HashSet::new();
    for p in &spec.params {
        identifier(&p.name)?;
        if is_generated_name(&p.name) || !seen.insert(p.name.as_str()) {
            return Err(EmitError::ReservedName {
                function: spec.name.clone(),
                name: p.name.clone(),
            });
        }
    }
    Ok(())
}

impl Syntax for Rust {
    fn number(&self, v: f64) -> String {
        if v.is_nan() {
            "f64::NAN".into()
        } else if v == f64::INFINITY {
            "f64::INFINITY".into()
        } else if v == f64::NEG_INFINITY {
            "f64::NEG_INFINITY".into()
        } else if v < 0.0 {
            format!("-{}", float_repr(-v))
        } else {
            float_repr(v)
        }
    }

    fn func(&self, f: Func) -> &'static str {
        match f {
            Func::Sqrt => "f64::sqrt",
            Func::Sin => "f64::sin",
            Func::Cos => "f64::cos",
            Func::Tan => "f64::tan",
            Func::Asin => "f64::asin",
            Func::Acos => "f64::acos",
            Func::Atan => "f64::atan",
            Func::Sinh => "f64::sinh",
            Func::Cosh => "f64::cosh",
            Func::Tanh => "f64::tanh",
            Func::Exp => "f64::exp",
            Func::Ln => "f64::ln",
        }
    }

    fn atan2(&self) -> &'static str {
        "f64::atan2"
    }

    fn fma(&self) -> &'static str {
        "F::fma"
    }

    fn binding(&self) -> &'static str {
        "let "
    }

    fn comment(&self, text: &str) -> String {
        format!("// {}", one_line(text))
    }

    fn access(&self, a: &Access, deref: bool) -> Result<String, EmitError> {
        access_text(a, deref, ".")
    }
}

impl Syntax for C {
    fn number(&self, v: f64) -> String {
        if v.is_nan() {
            "NAN".to_string()
        } else if v == f64::INFINITY {
            "INFINITY".to_string()
        } else if v == f64::NEG_INFINITY {
            "(-INFINITY)".to_string()
        } else if v < 0.0 {
            format!("(-{})", float_repr(-v))
        } else {
            float_repr(v)
        }
    }

    fn func(&self, f: Func) -> &'static str {
        match f {
            Func::Ln => "log",
            other => other.name(),
        }
    }

    fn atan2(&self) -> &'static str {
        "atan2"
    }

    fn fma(&self) -> &'static str {
        "fma"
    }

    fn binding(&self) -> &'static str {
        "const double "
    }

    fn comment(&self, text: &str) -> String {
        format!("/* {} */", one_line(text).replace("*/", "* /"))
    }

    fn access(&self, a: &Access, deref: bool) -> Result<String, EmitError> {
        access_text(a, deref, "->")
    }
}

/// An element access in either language; struct fields through `field_sep` (`.` or `->`).
fn access_text(a: &Access, deref: bool, field_sep: &str) -> Result<String, EmitError> {
    let id = identifier;
    Ok(match a {
        Access::Scalar(n) if deref => format!("*{}", id(n)?),
        Access::Scalar(n) => id(n)?.to_string(),
        Access::Index { base, index } => format!("{}[{index}]", id(base)?),
        Access::Index2 { base, row, col } => format!("{}[{row}][{col}]", id(base)?),
        Access::Index3 { base, a, b, c } => format!("{}[{a}][{b}][{c}]", id(base)?),
        Access::Field { base, field } => format!("{}{field_sep}{}", id(base)?, id(field)?),
    })
}

/// `text` on one line: line breaks and other control characters become spaces.
pub fn one_line(text: &str) -> String {
    text.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// Prints statements of one program in one syntax.
pub struct Printer<'s, S: Syntax> {
    syntax: &'s S,
    /// How each program input is read.
    inputs: Vec<String>,
}

impl<'s, S: Syntax> Printer<'s, S> {
    /// A printer reading the program's inputs through `accesses` (in program input order).
    pub fn new(syntax: &'s S, accesses: &[Access]) -> Result<Self, EmitError> {
        let inputs = accesses
            .iter()
            .map(|a| syntax.access(a, false))
            .collect::<Result<_, _>>()?;
        Ok(Printer { syntax, inputs })
    }

    /// The syntax.
    pub fn syntax(&self) -> &S {
        self.syntax
    }

    /// The text of an operand.
    pub fn operand(&self, o: Operand) -> String {
        match o {
            Operand::Temp(t) => format!("t{t}"),
            Operand::Input(i) => self.inputs[i as usize].clone(),
            Operand::Const(c) => self.syntax.number(c),
        }
    }

    /// The expression of an instruction as pieces: the first, then each further operator with its
    /// operand (` + x`, ` * y`); a line may break before any piece but the first.
    fn pieces(&self, ins: &Instr) -> Vec<String> {
        let s = self.syntax;
        match ins {
            Instr::Sum { constant, terms } => {
                let mut out = Vec::with_capacity(terms.len() + 1);
                let mut it = terms.iter();
                if *constant != 0.0 {
                    out.push(s.number(*constant));
                } else {
                    let &(o, k) = it.next().expect("a sum has terms");
                    let x = self.operand(o);
                    out.push(if k == 1.0 {
                        x
                    } else if k == -1.0 {
                        format!("-{x}")
                    } else if k < 0.0 {
                        format!("-{} * {x}", float_repr(-k))
                    } else {
                        format!("{} * {x}", float_repr(k))
                    });
                }
                for &(o, k) in it {
                    let sign = if k > 0.0 { '+' } else { '-' };
                    let x = self.operand(o);
                    out.push(if k.abs() == 1.0 {
                        format!(" {sign} {x}")
                    } else {
                        format!(" {sign} {} * {x}", float_repr(k.abs()))
                    });
                }
                out
            }
            Instr::Product { num, den } => {
                let mut out = Vec::with_capacity(num.len() + den.len() + 1);
                if num.is_empty() {
                    out.push("1.0".to_string());
                }
                for (j, &o) in num.iter().enumerate() {
                    let x = self.operand(o);
                    out.push(if j == 0 { x } else { format!(" * {x}") });
                }
                match den.len() {
                    0 => {}
                    1 => out.push(format!(" / {}", self.operand(den[0]))),
                    _ => {
                        let d: Vec<String> = den.iter().map(|&o| self.operand(o)).collect();
                        out.push(format!(" / ({})", d.join(" * ")));
                    }
                }
                out
            }
            Instr::Call(f, a) => vec![format!("{}({})", s.func(*f), self.operand(*a))],
            Instr::Atan2(y, x) => vec![format!(
                "{}({}, {})",
                s.atan2(),
                self.operand(*y),
                self.operand(*x)
            )],
            Instr::MulAdd { a, b, c, negate } => {
                let a = match (*a, *negate) {
                    (Operand::Const(k), true) => s.number(-k),
                    (a, true) => format!("-{}", self.operand(a)),
                    (a, false) => self.operand(a),
                };
                vec![format!(
                    "{}({a}, {}, {})",
                    s.fma(),
                    self.operand(*b),
                    self.operand(*c)
                )]
            }
        }
    }

    /// Appends `<binding>tI = …;` at `indent` spaces (broken before operators past [`WIDTH`]).
    pub fn statement(&self, out: &mut String, indent: usize, i: usize, ins: &Instr) {
        let mut pieces = self.pieces(ins);
        pieces[0] = format!("{}t{i} = {}", self.syntax.binding(), pieces[0]);
        push_broken(out, indent, &pieces);
    }

    /// Appends `target = value;` (an output store or a spill) at `indent` spaces.
    pub fn store(&self, out: &mut String, indent: usize, target: &str, value: &str) {
        push_line(out, indent, &format!("{target} = {value};"));
    }

    /// Appends a comment line at `indent` spaces.
    pub fn comment(&self, out: &mut String, indent: usize, text: &str) {
        push_line(out, indent, &self.syntax.comment(text));
    }
}

/// Appends one line at `indent` spaces.
pub fn push_line(out: &mut String, indent: usize, line: &str) {
    out.extend(std::iter::repeat_n(' ', indent));
    out.push_str(line);
    out.push('\n');
}

/// Appends `pieces` followed by `;`, breaking before a piece that would pass [`WIDTH`].
fn push_broken(out: &mut String, indent: usize, pieces: &[String]) {
    let mut line = String::new();
    let mut line_indent = indent;
    for (j, p) in pieces.iter().enumerate() {
        let room = WIDTH.saturating_sub(line_indent + 1);
        if j > 0 && !line.is_empty() && line.len() + p.len() > room {
            push_line(out, line_indent, &line);
            line.clear();
            line_indent = indent + 4;
            line.push_str(p.trim_start());
        } else {
            line.push_str(p);
        }
    }
    line.push(';');
    push_line(out, line_indent, &line);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn printer<S: Syntax>(s: &S) -> Printer<'_, S> {
        let accesses = vec![
            Access::Index {
                base: "q".into(),
                index: 0,
            },
            Access::Field {
                base: "p".into(),
                field: "m".into(),
            },
        ];
        Printer::new(s, &accesses).unwrap()
    }

    #[test]
    fn one_statement_in_both_syntaxes() {
        let ins = Instr::Sum {
            constant: 0.0,
            terms: vec![
                (Operand::Input(0), -2.0),
                (Operand::Temp(3), 1.0),
                (Operand::Input(1), -0.5),
            ],
        };
        let (mut r, mut c) = (String::new(), String::new());
        printer(&Rust).statement(&mut r, 4, 7, &ins);
        printer(&C).statement(&mut c, 4, 7, &ins);
        assert_eq!(r, "    let t7 = -2.0 * q[0] + t3 - 0.5 * p.m;\n");
        assert_eq!(c, "    const double t7 = -2.0 * q[0] + t3 - 0.5 * p->m;\n");
        let fma = Instr::MulAdd {
            a: Operand::Const(2.0),
            b: Operand::Temp(1),
            c: Operand::Input(0),
            negate: true,
        };
        let mut r = String::new();
        printer(&Rust).statement(&mut r, 0, 2, &fma);
        assert_eq!(r, "let t2 = F::fma(-2.0, t1, q[0]);\n");
    }

    /// Long statements break before operators, every line within the width, and the text joined
    /// again is the one-line statement.
    #[test]
    fn long_statements_break_before_operators() {
        let terms: Vec<(Operand, f64)> = (0..60).map(|i| (Operand::Temp(i), 1.5)).collect();
        let ins = Instr::Sum {
            constant: 0.0,
            terms,
        };
        let mut out = String::new();
        printer(&Rust).statement(&mut out, 8, 100, &ins);
        let lines: Vec<&str> = out.lines().collect();
        assert!(lines.len() > 5);
        assert!(lines.iter().all(|l| l.len() <= WIDTH));
        assert!(lines[1..].iter().all(|l| l.starts_with("            + ")));
        let joined: String = lines.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ");
        assert!(joined.starts_with("let t100 = 1.5 * t0 + 1.5 * t1 + "));
        assert!(joined.ends_with("+ 1.5 * t59;"));
    }

    #[test]
    fn generated_names_are_reserved() {
        for n in ["t0", "t12", "spill", "out"] {
            assert!(is_generated_name(n), "{n}");
        }
        for n in ["t", "q", "w", "y", "par_t0", "tt", "t1a"] {
            assert!(!is_generated_name(n), "{n}");
        }
        assert!(identifier("fn").is_err());
        assert!(identifier("a-b").is_err());
        assert!(identifier("9a").is_err());
    }
}
