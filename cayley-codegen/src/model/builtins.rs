//! The built-in functions of the model language, in one table ([`BUILTINS`]): each name with the
//! number of arguments it takes, whether it can be called as a method, and the lowering it uses
//! ([`Op`]). The lowering (`lower.rs`) dispatches on the table, and every message about a call
//! reads it too: wrong argument counts, unknown functions (with the closest built-in name), a
//! function used as a plain name, unsupported methods.

use crate::expr::Func;

/// How many arguments a built-in takes (in a method call the receiver is the first).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Arity {
    /// One of these counts.
    Exactly(&'static [usize]),
    /// At least one: a list of entries, named by the noun in the message ("`vec` needs at least
    /// one entry").
    AtLeastOne(&'static str),
}

/// The lowering of a built-in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Op {
    /// `eye3()`: the 3 × 3 identity.
    Eye3,
    /// `eye(n)`: the n × n identity (`n` a size literal).
    Eye,
    /// `zeros(n)`, `zeros(r, c)`: a zero vector or matrix (size literals).
    Zeros,
    /// `powi(x, k)`: an integer power (`k` an integer literal).
    Powi,
    /// `block([[a, b], [c, d]])`: a block matrix (rows of blocks, bare `0`s inferred).
    Block,
    /// `der(x)`: the total time derivative.
    Der,
    /// `vec3(a, b, c)`: a 3-vector of scalars.
    Vec3,
    /// `vec(a, …)`: a vector of scalars.
    Vec,
    /// `diag(a, …)`: a diagonal matrix of scalars.
    Diag,
    /// `concat(a, …)`: vectors and scalars stacked.
    Concat,
    /// `dot(a, b)`.
    Dot,
    /// `cross(a, b)` of 3-vectors.
    Cross,
    /// `outer(a, b)` = a bᵀ.
    Outer,
    /// `skew(v)` = [v×] of a 3-vector.
    Skew,
    /// `transpose(x)`, `x.t()`.
    Transpose,
    /// `norm(v)`, the Euclidean norm of a vector.
    Norm,
    /// `trace(m)` of a square matrix.
    Trace,
    /// `det(m)`, up to 3 × 3 in closed form.
    Det,
    /// `inv(m)`, `m.inverse()`: up to 3 × 3 in closed form (adjugate / determinant).
    Inv,
    /// `atan2(y, x)`.
    Atan2,
    /// An elementary function of one scalar.
    Scalar(Func),
}

impl Op {
    /// Whether every argument is a value, lowered before the call itself is checked (so the
    /// mistakes inside the arguments are reported too). The others take sizes, an integer
    /// exponent, rows of blocks or an expression to differentiate, and check their argument
    /// count first.
    pub(super) fn takes_values(self) -> bool {
        !matches!(
            self,
            Op::Eye3 | Op::Eye | Op::Zeros | Op::Powi | Op::Block | Op::Der
        )
    }
}

/// A built-in function of the language.
#[derive(Clone, Copy, Debug)]
pub(super) struct Builtin {
    /// Its name.
    pub(super) name: &'static str,
    /// The number of arguments it takes.
    pub(super) arity: Arity,
    /// Whether `x.name(…)` may call it (meaning `name(x, …)`).
    pub(super) method: bool,
    /// How it lowers.
    pub(super) op: Op,
}

const fn f(name: &'static str, arity: &'static [usize], method: bool, op: Op) -> Builtin {
    Builtin {
        name,
        arity: Arity::Exactly(arity),
        method,
        op,
    }
}

const fn list(name: &'static str, noun: &'static str, op: Op) -> Builtin {
    Builtin {
        name,
        arity: Arity::AtLeastOne(noun),
        method: false,
        op,
    }
}

const fn scalar(name: &'static str, func: Func) -> Builtin {
    f(name, &[1], true, Op::Scalar(func))
}

/// Every built-in function (the reference table of the language docs in `model`).
pub(super) const BUILTINS: &[Builtin] = &[
    f("vec3", &[3], false, Op::Vec3),
    list("vec", "entry", Op::Vec),
    f("eye3", &[0], false, Op::Eye3),
    f("eye", &[1], false, Op::Eye),
    f("zeros", &[1, 2], false, Op::Zeros),
    list("diag", "entry", Op::Diag),
    f("block", &[1], false, Op::Block),
    list("concat", "vector", Op::Concat),
    f("dot", &[2], true, Op::Dot),
    f("cross", &[2], true, Op::Cross),
    f("skew", &[1], true, Op::Skew),
    f("outer", &[2], true, Op::Outer),
    f("transpose", &[1], true, Op::Transpose),
    f("norm", &[1], true, Op::Norm),
    f("trace", &[1], true, Op::Trace),
    f("det", &[1], true, Op::Det),
    f("inv", &[1], true, Op::Inv),
    f("atan2", &[2], true, Op::Atan2),
    f("powi", &[2], true, Op::Powi),
    f("der", &[1], false, Op::Der),
    scalar("sqrt", Func::Sqrt),
    scalar("sin", Func::Sin),
    scalar("cos", Func::Cos),
    scalar("tan", Func::Tan),
    scalar("asin", Func::Asin),
    scalar("acos", Func::Acos),
    scalar("atan", Func::Atan),
    scalar("sinh", Func::Sinh),
    scalar("cosh", Func::Cosh),
    scalar("tanh", Func::Tanh),
    scalar("exp", Func::Exp),
    scalar("ln", Func::Ln),
];

/// The built-in called `name`.
pub(super) fn lookup(name: &str) -> Option<&'static Builtin> {
    BUILTINS.iter().find(|b| b.name == name)
}

/// The names of every built-in (for suggestions).
pub(super) fn names() -> impl Iterator<Item = &'static str> {
    BUILTINS.iter().map(|b| b.name)
}

/// The function a method name stands for: `t` is `transpose`, `inverse` is `inv`, any other
/// name itself.
pub(super) fn method_alias(name: &str) -> &str {
    match name {
        "t" => "transpose",
        "inverse" => "inv",
        other => other,
    }
}

/// The built-in a method `x.name(…)` calls, `None` for an unsupported method.
pub(super) fn method(name: &str) -> Option<&'static Builtin> {
    lookup(method_alias(name)).filter(|b| b.method)
}

/// A hint for an unsupported function or method name (empty when there is none).
pub(super) fn hint(f: &str) -> &'static str {
    match f {
        "abs" | "min" | "max" | "signum" | "floor" | "ceil" | "round" => {
            " (model expressions must be smooth)"
        }
        "powf" | "pow" => " (use `powi(x, k)` with an integer literal, or `exp`/`ln`/`sqrt`)",
        "d" | "dt" | "diff" | "rate" | "vel" => " (the velocity of a coordinate is `der(q)`)",
        "mat3" | "mat" | "matrix" => " (build matrices with `block([[a, b], [c, d]])`)",
        "identity" | "eye4" => " (identities are `eye3()` and `eye(n)`)",
        _ => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_every_elementary_function_is_listed() {
        for (i, b) in BUILTINS.iter().enumerate() {
            assert!(
                BUILTINS[..i].iter().all(|a| a.name != b.name),
                "`{}` twice",
                b.name
            );
        }
        for func in Func::ALL {
            let b = lookup(func.name()).unwrap_or_else(|| panic!("`{}` missing", func.name()));
            assert_eq!(b.op, Op::Scalar(func));
        }
    }

    #[test]
    fn methods_follow_the_table() {
        assert_eq!(method("t").map(|b| b.op), Some(Op::Transpose));
        assert_eq!(method("inverse").map(|b| b.op), Some(Op::Inv));
        assert_eq!(method("powi").map(|b| b.op), Some(Op::Powi));
        assert!(method("vec").is_none() && method("der").is_none() && method("abs").is_none());
    }
}
