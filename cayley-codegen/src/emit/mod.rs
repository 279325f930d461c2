//! Emitters: a [`Program`](crate::program::Program) rendered as source code.
//!
//! - [`print`](mod@print): the one printer of instructions, stores and comments, over a small [`print::Syntax`]
//!   trait with a Rust and a C implementation;
//! - [`rust`]: Rust functions as text (the split into parts comes from
//!   [`Program::split`](crate::program::Program::split));
//! - [`c`]: a C header and source rendered through tera templates.
//!
//! Both read the same description of a function ([`FunctionSpec`]): its parameters, how every input
//! [`Symbol`] is read ([`Access`]) and where every output goes, grouped into [`OutputBlock`]s that are
//! tagged with the paper equation they implement.
//!
//! # Floating-point type
//!
//! Generated code is `f64` only. Derivatives are not obtained by pushing dual numbers through the
//! generated code: they are computed symbolically on the DAG ([`Graph::diff`](crate::expr::Graph::diff))
//! and emitted as functions of their own (for example `da_dq`), and tested against dual-number and
//! central-difference derivatives of the runtime reference.

pub mod c;
pub mod print;
pub mod rust;

use crate::expr::Symbol;

/// How a value is read or written in generated code.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Access {
    /// A scalar parameter or local: `name`.
    Scalar(String),
    /// An element of an array parameter: `base[index]`.
    Index {
        /// The parameter.
        base: String,
        /// The element.
        index: usize,
    },
    /// An element of a matrix parameter (array of rows): `base[row][col]`.
    Index2 {
        /// The parameter.
        base: String,
        /// The row.
        row: usize,
        /// The column.
        col: usize,
    },
    /// An element of a rank-3 array parameter: `base[a][b][c]`.
    Index3 {
        /// The parameter.
        base: String,
        /// The outer index.
        a: usize,
        /// The middle index.
        b: usize,
        /// The inner index.
        c: usize,
    },
    /// A field of a struct parameter: `base.field` (Rust), `base->field` (C).
    Field {
        /// The parameter.
        base: String,
        /// The field.
        field: String,
    },
}

impl Access {
    /// The parameter the access goes through.
    pub fn base(&self) -> &str {
        match self {
            Access::Scalar(b)
            | Access::Index { base: b, .. }
            | Access::Index2 { base: b, .. }
            | Access::Index3 { base: b, .. }
            | Access::Field { base: b, .. } => b,
        }
    }
}

/// The type of a parameter or of the return value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ParamType {
    /// `f64` (`double`).
    Scalar,
    /// `[f64; n]` (`double[n]`).
    Array(usize),
    /// `[[f64; cols]; rows]` (`double[rows][cols]`).
    Matrix(usize, usize),
    /// `[[[f64; c]; b]; a]` (`double[a][b][c]`).
    Tensor3(usize, usize, usize),
    /// A named struct type (Rust path / C type name), read through [`Access::Field`].
    Struct(String),
}

/// A parameter of a generated function. Inputs are passed by value (scalars) or by shared
/// reference (arrays, structs); outputs by mutable reference.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Param {
    /// The name.
    pub name: String,
    /// The type.
    pub ty: ParamType,
    /// True for an output parameter (`&mut`, `double *`).
    pub output: bool,
}

impl Param {
    /// An input parameter.
    pub fn input(name: &str, ty: ParamType) -> Self {
        Param {
            name: name.to_string(),
            ty,
            output: false,
        }
    }

    /// An output parameter.
    pub fn output(name: &str, ty: ParamType) -> Self {
        Param {
            name: name.to_string(),
            ty,
            output: true,
        }
    }
}

/// A group of outputs implementing one equation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OutputBlock {
    /// The tag written as a comment before the block, e.g. `"Eq. (10): A(q)"`.
    pub equation: String,
    /// Where each output goes (in program output order).
    pub targets: Vec<Access>,
}

/// Everything an emitter needs to know about one generated function besides its program.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FunctionSpec {
    /// The function name.
    pub name: String,
    /// Documentation lines.
    pub doc: Vec<String>,
    /// Parameters in order.
    pub params: Vec<Param>,
    /// The return type, written through the name [`FunctionSpec::RETURN`] in targets; `None`
    /// when the function writes only into output parameters.
    pub ret: Option<ParamType>,
    /// The outputs, in program output order.
    pub blocks: Vec<OutputBlock>,
    /// How each input symbol is read.
    pub inputs: Vec<(Symbol, Access)>,
}

impl FunctionSpec {
    /// The name of the returned value in [`OutputBlock::targets`].
    pub const RETURN: &'static str = "out";
}

/// A named view of an array parameter: its elements bound to named locals at the top of every
/// body that reads them (`let [q0, q1, _, w0, w1, _] = *y;`, unread elements `_`), so that the
/// statements read `q0`, not `y[0]`. The C emitter declares them as `const double q0 = y[0];`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct View {
    /// The array parameter.
    pub param: String,
    /// The local name of each element, in element order (identifiers outside the printer's own
    /// namespace and different from every parameter name).
    pub names: Vec<String>,
    /// Comment lines printed above the binding (what the elements are); may be empty.
    pub comment: Vec<String>,
}

/// What the emitters add to a function for a reader: named views of array parameters, and a
/// one-line comment above the statements that compute a named quantity (the Rust and the C
/// emitter alike; the C emitter prints the unfused program, so it reads `labels` only).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Annotations {
    /// The views of array parameters.
    pub views: Vec<View>,
    /// Per instruction of the program as given, the comment naming what it computes (`None` for
    /// none; a shorter list leaves the rest without).
    pub labels: Vec<Option<String>>,
    /// The same for the fused program of the FMA form.
    pub fused_labels: Vec<Option<String>>,
}

/// Rejects views of parameters that are not input arrays of the spec, and view names that are
/// not identifiers, are the printer's own or repeat a parameter or another view's name.
pub(crate) fn check_views(spec: &FunctionSpec, views: &[View]) -> Result<(), EmitError> {
    let mut seen: std::collections::HashSet<&str> =
        spec.params.iter().map(|p| p.name.as_str()).collect();
    for v in views {
        let array = spec
            .params
            .iter()
            .any(|p| p.name == v.param && matches!(p.ty, ParamType::Array(_)) && !p.output);
        if !array {
            return Err(EmitError::InvalidIdent(v.param.clone()));
        }
        for n in &v.names {
            print::identifier(n)?;
            if print::is_generated_name(n) || !seen.insert(n.as_str()) {
                return Err(EmitError::ReservedName {
                    function: spec.name.clone(),
                    name: n.clone(),
                });
            }
        }
    }
    Ok(())
}

/// The accesses as the statements print them: an element of a viewed array by its view name.
pub(crate) fn viewed_accesses(accesses: &[Access], views: &[View]) -> Vec<Access> {
    accesses
        .iter()
        .map(|a| match a {
            Access::Index { base, index } => views
                .iter()
                .find(|v| &v.param == base)
                .and_then(|v| v.names.get(*index))
                .map_or_else(|| a.clone(), |n| Access::Scalar(n.clone())),
            _ => a.clone(),
        })
        .collect()
}

/// Per view, the element indices that the program inputs `inputs` (indices into `accesses`) read.
pub(crate) fn view_reads(
    accesses: &[Access],
    view: &View,
    inputs: impl IntoIterator<Item = usize>,
) -> std::collections::BTreeSet<usize> {
    inputs
        .into_iter()
        .filter_map(|j| match &accesses[j] {
            Access::Index { base, index } if *base == view.param => Some(*index),
            _ => None,
        })
        .collect()
}

/// Errors of the emitters.
#[derive(Debug, thiserror::Error)]
pub enum EmitError {
    /// A program input has no [`Access`] in the spec.
    #[error("function `{function}`: no access given for input symbol {symbol}")]
    UnboundSymbol {
        /// The function.
        function: String,
        /// The symbol.
        symbol: Symbol,
    },
    /// The blocks do not name as many targets as the program has outputs.
    #[error("function `{function}`: {targets} output targets for {outputs} program outputs")]
    OutputCount {
        /// The function.
        function: String,
        /// Targets named by the blocks.
        targets: usize,
        /// Program outputs.
        outputs: usize,
    },
    /// A constant table's values do not fill its dimensions.
    #[error("constant `{name}`: {got} values for {expected} entries")]
    ConstantShape {
        /// The constant.
        name: String,
        /// Product of the dimensions.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A name is not a valid identifier.
    #[error("invalid identifier `{0}`")]
    InvalidIdent(String),
    /// A parameter name repeats or belongs to the generated code's own namespace (temporaries
    /// `t0, t1, …`, `spill`, `out`).
    #[error("function `{function}`: parameter name `{name}` is reserved or repeated")]
    ReservedName {
        /// The function.
        function: String,
        /// The parameter.
        name: String,
    },
    /// The generated tokens did not parse (a bug of the emitter).
    #[error("generated Rust does not parse: {0}")]
    Syntax(#[from] syn::Error),
    /// Template rendering failed.
    #[error("template error: {0}")]
    Template(#[from] tera::Error),
}

/// Looks up the access of every program input.
pub(crate) fn input_accesses(
    spec: &FunctionSpec,
    inputs: &[Symbol],
) -> Result<Vec<Access>, EmitError> {
    let map: std::collections::HashMap<&Symbol, &Access> =
        spec.inputs.iter().map(|(s, a)| (s, a)).collect();
    inputs
        .iter()
        .map(|s| {
            map.get(s)
                .map(|a| (*a).clone())
                .ok_or_else(|| EmitError::UnboundSymbol {
                    function: spec.name.clone(),
                    symbol: s.clone(),
                })
        })
        .collect()
}

/// The output targets in program order, checked against the program's output count.
pub(crate) fn output_targets(
    spec: &FunctionSpec,
    outputs: usize,
) -> Result<Vec<(usize, &Access)>, EmitError> {
    let t: Vec<(usize, &Access)> = spec
        .blocks
        .iter()
        .enumerate()
        .flat_map(|(b, blk)| blk.targets.iter().map(move |a| (b, a)))
        .collect();
    if t.len() != outputs {
        return Err(EmitError::OutputCount {
            function: spec.name.clone(),
            targets: t.len(),
            outputs,
        });
    }
    Ok(t)
}

/// Formats a number so that it reads back exactly (shortest round-trip form, always with a `.` or an
/// exponent). Non-finite numbers are not handled here.
pub(crate) fn float_repr(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}
