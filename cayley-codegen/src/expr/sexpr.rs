//! S-expression printing and parsing of expressions.
//!
//! Grammar (whitespace separated):
//! - numbers: anything `f64::from_str` accepts (`2`, `-0.5`, `1e-300`, `inf`, `NaN`);
//! - symbols: `kind:name:index`, e.g. `coord:q:3`, `param:m:0`;
//! - `(+ a b …)`, `(* a b …)`, `(- a)`, `(- a b)`, `(/ a b)`, `(^ a n)` with an integer `n`,
//!   `(f a)` for `f` in [`Func`](super::Func) (`sqrt`, `sin`, …), `(atan2 y x)`.
//!
//! Printing uses `+`, `*`, `^` and the function names only, so that parsing the printed form of a
//! node rebuilds the same node (same `Id`) in the same graph.

use super::{Func, Graph, Id, Node, SymbolKind};
use std::fmt;

/// Errors of [`Graph::parse_sexpr`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParseError {
    /// The input ended inside an expression.
    #[error("unexpected end of input")]
    UnexpectedEnd,
    /// A `)` without a matching `(`, or text after the expression.
    #[error("unexpected token `{token}` at byte {pos}")]
    UnexpectedToken {
        /// The token.
        token: String,
        /// Its byte offset.
        pos: usize,
    },
    /// An atom that is neither a number nor a `kind:name:index` symbol.
    #[error("invalid atom `{atom}` at byte {pos}")]
    InvalidAtom {
        /// The atom.
        atom: String,
        /// Its byte offset.
        pos: usize,
    },
    /// An operator that does not exist or has the wrong number of arguments.
    #[error("invalid operator `{op}` with {args} argument(s) at byte {pos}")]
    InvalidOperator {
        /// The operator.
        op: String,
        /// The number of arguments given.
        args: usize,
        /// Its byte offset.
        pos: usize,
    },
}

pub(super) struct Display<'a> {
    pub g: &'a Graph,
    pub e: Id,
}

fn num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

/// A piece of the printed s-expression: text, or a node still to print.
enum Piece {
    Text(String),
    Node(Id),
}

impl Display<'_> {
    /// The pieces of node `e`, in order (its children as [`Piece::Node`]).
    fn pieces(&self, e: Id) -> Vec<Piece> {
        let t = |s: &str| Piece::Text(s.to_string());
        let mut out = Vec::new();
        match self.g.node(e) {
            Node::Const(v) => out.push(Piece::Text(num(v.0))),
            Node::Sym(s) => out.push(Piece::Text(s.to_string())),
            Node::Add { constant, terms } => {
                out.push(t("(+"));
                if constant.0 != 0.0 {
                    out.push(Piece::Text(format!(" {}", num(constant.0))));
                }
                for &(term, k) in terms {
                    if k.0 == 1.0 {
                        out.extend([t(" "), Piece::Node(term)]);
                    } else {
                        out.push(Piece::Text(format!(" (* {} ", num(k.0))));
                        out.extend([Piece::Node(term), t(")")]);
                    }
                }
                out.push(t(")"));
            }
            Node::Mul { factors } if factors.len() == 1 => {
                out.extend([t("(^ "), Piece::Node(factors[0].0)]);
                out.push(Piece::Text(format!(" {})", factors[0].1)));
            }
            Node::Mul { factors } => {
                out.push(t("(*"));
                for &(b, n) in factors {
                    if n == 1 {
                        out.extend([t(" "), Piece::Node(b)]);
                    } else {
                        out.extend([t(" (^ "), Piece::Node(b)]);
                        out.push(Piece::Text(format!(" {n})")));
                    }
                }
                out.push(t(")"));
            }
            Node::Unary(func, a) => {
                out.push(Piece::Text(format!("({} ", func.name())));
                out.extend([Piece::Node(*a), t(")")]);
            }
            Node::Atan2(y, x) => {
                out.extend([
                    t("(atan2 "),
                    Piece::Node(*y),
                    t(" "),
                    Piece::Node(*x),
                    t(")"),
                ]);
            }
        }
        out
    }
}

impl fmt::Display for Display<'_> {
    /// Prints with an explicit stack, so that a DAG of any depth prints without recursion.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut stack = vec![Piece::Node(self.e)];
        while let Some(p) = stack.pop() {
            match p {
                Piece::Text(s) => f.write_str(&s)?,
                Piece::Node(e) => stack.extend(self.pieces(e).into_iter().rev()),
            }
        }
        Ok(())
    }
}

#[derive(Debug)]
enum Tok<'s> {
    Open(usize),
    Close(usize),
    Atom(&'s str, usize),
}

fn tokenize(s: &str) -> Vec<Tok<'_>> {
    let mut out = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'(' => {
                out.push(Tok::Open(i));
                i += 1;
            }
            b')' => {
                out.push(Tok::Close(i));
                i += 1;
            }
            c if c.is_ascii_whitespace() => i += 1,
            _ => {
                let start = i;
                while i < b.len() && !b[i].is_ascii_whitespace() && b[i] != b'(' && b[i] != b')' {
                    i += 1;
                }
                out.push(Tok::Atom(&s[start..i], start));
            }
        }
    }
    out
}

struct Parser<'s, 'g> {
    toks: Vec<Tok<'s>>,
    pos: usize,
    g: &'g mut Graph,
}

impl Parser<'_, '_> {
    fn atom(&mut self, a: &str, pos: usize) -> Result<Id, ParseError> {
        let bad = || ParseError::InvalidAtom {
            atom: a.to_string(),
            pos,
        };
        let mut parts = a.split(':');
        match (parts.next(), parts.next(), parts.next(), parts.next()) {
            (Some(k), Some(name), Some(idx), None) => {
                let kind = SymbolKind::from_str_opt(k).ok_or_else(bad)?;
                let index: u32 = idx.parse().map_err(|_| bad())?;
                if name.is_empty() {
                    return Err(bad());
                }
                Ok(self.g.sym(kind, name, index))
            }
            (Some(n), None, ..) => {
                let v: f64 = n.parse().map_err(|_| bad())?;
                Ok(self.g.num(v))
            }
            _ => Err(bad()),
        }
    }

    fn expr(&mut self) -> Result<Id, ParseError> {
        let tok = self.toks.get(self.pos).ok_or(ParseError::UnexpectedEnd)?;
        match *tok {
            Tok::Atom(a, p) => {
                self.pos += 1;
                self.atom(a, p)
            }
            Tok::Close(p) => Err(ParseError::UnexpectedToken {
                token: ")".into(),
                pos: p,
            }),
            Tok::Open(_) => {
                self.pos += 1;
                let (op, p) = match self.toks.get(self.pos) {
                    Some(Tok::Atom(a, p)) => (a.to_string(), *p),
                    Some(Tok::Open(p)) | Some(Tok::Close(p)) => {
                        return Err(ParseError::UnexpectedToken {
                            token: "(".into(),
                            pos: *p,
                        })
                    }
                    None => return Err(ParseError::UnexpectedEnd),
                };
                self.pos += 1;
                let mut args = Vec::new();
                let mut int_arg = None;
                loop {
                    match self.toks.get(self.pos) {
                        None => return Err(ParseError::UnexpectedEnd),
                        Some(Tok::Close(_)) => {
                            self.pos += 1;
                            break;
                        }
                        Some(Tok::Atom(a, _)) if op == "^" && args.len() == 1 => {
                            int_arg = a.parse::<i32>().ok();
                            self.pos += 1;
                            args.push(Id(0));
                        }
                        _ => args.push(self.expr()?),
                    }
                }
                let invalid = |n| ParseError::InvalidOperator {
                    op: op.clone(),
                    args: n,
                    pos: p,
                };
                let n = args.len();
                Ok(match (op.as_str(), n) {
                    ("+", _) => self.g.sum(&args),
                    ("*", _) => self.g.product(&args),
                    ("-", 1) => self.g.neg(args[0]),
                    ("-", 2) => self.g.sub(args[0], args[1]),
                    ("/", 2) => self.g.div(args[0], args[1]),
                    ("^", 2) => {
                        let e = int_arg.ok_or_else(|| invalid(n))?;
                        self.g.powi(args[0], e)
                    }
                    ("atan2", 2) => self.g.atan2(args[0], args[1]),
                    (name, 1) => match Func::from_name(name) {
                        Some(f) => self.g.unary(f, args[0]),
                        None => return Err(invalid(n)),
                    },
                    _ => return Err(invalid(n)),
                })
            }
        }
    }
}

pub(super) fn parse(g: &mut Graph, s: &str) -> Result<Id, ParseError> {
    let toks = tokenize(s);
    let mut p = Parser { toks, pos: 0, g };
    let e = p.expr()?;
    if let Some(t) = p.toks.get(p.pos) {
        let (token, pos) = match *t {
            Tok::Open(p) => ("(".to_string(), p),
            Tok::Close(p) => (")".to_string(), p),
            Tok::Atom(a, p) => (a.to_string(), p),
        };
        return Err(ParseError::UnexpectedToken { token, pos });
    }
    Ok(e)
}

#[cfg(test)]
mod tests {
    use crate::expr::{Graph, SymbolKind};

    #[test]
    fn roundtrip_same_id() {
        let mut g = Graph::new();
        let e = g
            .parse_sexpr("(+ 1 (* 2 coord:q:0) (/ (sin coord:q:1) param:m:0) (^ coord:q:0 3))")
            .unwrap();
        let text = g.display(e).to_string();
        assert_eq!(g.parse_sexpr(&text).unwrap(), e);
    }

    #[test]
    fn rewrite_x_plus_x() {
        let mut g = Graph::new();
        let a = g.parse_sexpr("(+ coord:q:0 coord:q:0)").unwrap();
        assert_eq!(g.display(a).to_string(), "(+ (* 2 coord:q:0))");
    }

    #[test]
    fn rewrite_nested_scaling() {
        let mut g = Graph::new();
        let a = g.parse_sexpr("(* 2 (* 3 coord:q:0))").unwrap();
        let b = g.parse_sexpr("(* 6 coord:q:0)").unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn errors_are_typed() {
        let mut g = Graph::new();
        assert!(g.parse_sexpr("(+ 1").is_err());
        assert!(g.parse_sexpr("(foo 1)").is_err());
        assert!(g.parse_sexpr("bogus:q:x").is_err());
        assert!(g.parse_sexpr("1 2").is_err());
        assert!(g.parse_sexpr("(^ coord:q:0 0.5)").is_err());
    }

    #[test]
    fn a_deep_dag_prints_without_recursion() {
        let text = std::thread::Builder::new()
            .stack_size(256 << 10)
            .spawn(|| {
                let mut g = Graph::new();
                let mut e = g.sym(SymbolKind::Coord, "q", 0);
                for _ in 0..100_000 {
                    e = g.sin(e);
                }
                let s = g.display(e).to_string();
                s
            })
            .unwrap()
            .join()
            .unwrap();
        assert_eq!(text.len(), 100_000 * "(sin )".len() + "coord:q:0".len());
        assert!(text.starts_with("(sin (sin (sin"));
        assert!(text.trim_end_matches(')').ends_with("(sin (sin coord:q:0"));
    }
}
