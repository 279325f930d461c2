//! The lowered model: the contract between the model front ends (this module) and the Cayley-form
//! generator (`crate::dynamics`).
//!
//! A [`SymbolicModel`] is what every front end (the `cayley_model!` macro, TOML model files)
//! produces after validation and lowering: the kinetic energy
//! T = ½ q̇ᵀ J(q) q̇ + q̇ᵀ K(q) + T0(q) and the generalized forces f(q, q̇, t, params, inputs), all
//! as nodes of one hash-consed [`Graph`]. Nothing in it is user text except validated identifiers
//! (type name, coordinate, parameter and input names) and doc strings, which the generator must
//! only ever emit as identifiers (re-created with `format_ident!`) and doc-string literals.
//!
//! # Padding (M < N(N−1)/2)
//!
//! When the model has `m` real coordinates and `n(n−1)/2 > m`, the front end pads the model with
//! `n(n−1)/2 − m` **fictitious coordinates** (the paper's suggestion), appended after the real
//! ones. The padded model is already in every matrix of this struct:
//!
//! - `q`, `qdot` have length `M = n(n−1)/2`: the fictitious coordinates are ordinary `Coord` /
//!   `Velocity` symbols with indices `m..M`;
//! - `j` is `M × M`: the real block `J(q)` top-left, an **identity** block for the fictitious
//!   coordinates bottom-right, zero coupling blocks;
//! - `k` and `f` have length `M`, zero in the fictitious entries; `t0` is unchanged;
//! - no expression depends on a fictitious coordinate or its velocity.
//!
//! So each fictitious coordinate obeys q̈ᵢ = 0 and, started at rest at zero (the generator's and
//! runtime's job: initial q and q̇ of the fictitious entries are zero), stays at zero forever.
//! The front end also appends a note saying so to [`SymbolicModel::docs`] and to
//! [`SymbolicModel::notes`] (the build.rs hook prints notes as `cargo:warning`).

use crate::expr::{Graph, Id};
use crate::linalg::Matrix;

/// Shape of a declared parameter or input.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shape {
    /// A scalar (`f64` in the model language).
    Scalar,
    /// A column vector of the given length (`Vec3`, `VecK`).
    Vector(usize),
    /// A matrix with the given rows and columns (`Mat3`, `MatRxC`); elements are flattened
    /// row-major.
    Matrix(usize, usize),
}

impl Shape {
    /// Number of scalar elements.
    pub fn len(&self) -> usize {
        match *self {
            Shape::Scalar => 1,
            Shape::Vector(n) => n,
            Shape::Matrix(r, c) => r * c,
        }
    }

    /// `true` only for a zero-sized shape (which validation never lets through).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Rows and columns (a vector is a column, a scalar is 1 × 1).
    pub fn dims(&self) -> (usize, usize) {
        match *self {
            Shape::Scalar => (1, 1),
            Shape::Vector(n) => (n, 1),
            Shape::Matrix(r, c) => (r, c),
        }
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Shape::Scalar => write!(f, "f64"),
            Shape::Vector(n) => write!(f, "Vec{n}"),
            Shape::Matrix(r, c) if r == c => write!(f, "Mat{r}"),
            Shape::Matrix(r, c) => write!(f, "Mat{r}x{c}"),
        }
    }
}

/// A declared parameter or input: a validated Rust identifier and its shape.
///
/// Its elements are the graph symbols of kind `Param` / `Input` named `name` with index the
/// flattened row-major element number (`0` for a scalar). A parameter declared `SymK` in the
/// model is a `Matrix(K, K)` whose expressions use only the upper-triangle elements (index
/// `i·K + j` with `i ≤ j`); the front end adds a doc line saying so.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Decl {
    /// The declared name (a validated, non-raw, non-keyword Rust identifier).
    pub name: String,
    /// The declared shape.
    pub shape: Shape,
}

/// Visibility of the generated type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Visibility {
    /// `pub` (the default of model files).
    #[default]
    Public,
    /// `pub(crate)`.
    Crate,
    /// Private (no visibility keyword).
    Private,
}

/// A validated model lowered onto the expression DAG (see the module docs for padding).
///
/// Symbols: coordinate `i` is `sym(Coord, "q", i)`, its velocity `sym(Velocity, "qd", i)`, time
/// `sym(Time, "t", 0)`; parameter / input elements are `sym(Param | Input, name, element)`.
#[derive(Clone, Debug)]
pub struct SymbolicModel {
    /// The Rust type name (a validated identifier).
    pub name: String,
    /// Visibility of the generated type.
    pub vis: Visibility,
    /// Doc lines (to be emitted only as doc-string literals, never as tokens).
    pub docs: Vec<String>,
    /// Number of real coordinates.
    pub m: usize,
    /// The dimension N of the equivalent rigid body; `n(n−1)/2 ≥ m`.
    pub n: usize,
    /// Names of the `m` real coordinates (validated identifiers).
    pub coords: Vec<String>,
    /// Parameters, in declaration order.
    pub params: Vec<Decl>,
    /// Inputs, in declaration order.
    pub inputs: Vec<Decl>,
    /// The graph holding every expression below.
    pub graph: Graph,
    /// Coordinate symbols, length `n(n−1)/2` (fictitious ones last).
    pub q: Vec<Id>,
    /// Velocity symbols, length `n(n−1)/2`.
    pub qdot: Vec<Id>,
    /// The time symbol.
    pub t: Id,
    /// J(q), `M × M` with `M = n(n−1)/2` (identity block on the fictitious coordinates); exactly
    /// symmetric (the front end checks symmetry numerically and mirrors the upper triangle).
    pub j: Matrix,
    /// K(q), `M × 1` (zeros if the model gives none).
    pub k: Matrix,
    /// T0(q) (zero if the model gives none).
    pub t0: Id,
    /// T(q, q̇) exactly as the model wrote it (`kinetic_energy`), if it did; it equals
    /// ½ q̇ᵀJq̇ + q̇ᵀK + T0 (the front end derives J, K and T0 from it) and plays no other role than
    /// being a cheaper way to evaluate and differentiate T in the Lagrange equations. `None`: T is
    /// assembled from J, K and T0.
    pub energy: Option<Id>,
    /// Generalized forces f(q, q̇, t, params, inputs), `M × 1`.
    pub f: Matrix,
    /// The model's `let` quantities in definition order, each with its value on [`Self::graph`]
    /// (a scalar is 1 × 1): what the generated code's comments name where it computes them.
    pub lets: Vec<(String, Matrix)>,
    /// Notes for the user (e.g. the padding note); not errors.
    pub notes: Vec<String>,
    /// 0-based indices of the real coordinates declared `angles`: the model is 2π-periodic in
    /// each (checked by the front end at pseudo-random points), so the generated state maps wrap
    /// them into (−π, π].
    pub angles: Vec<usize>,
    /// 0-based coordinate indices of each `mrp` block: modified Rodrigues parameters whose shadow
    /// set s′ = −s/|s|² leaves T unchanged and maps f as a covector (checked), so the generated
    /// state maps switch a block with |s| > 1 to its shadow set.
    pub mrp_blocks: Vec<[usize; 3]>,
}

impl SymbolicModel {
    /// `M = n(n−1)/2`, the padded number of coordinates.
    pub fn m_padded(&self) -> usize {
        self.n * (self.n - 1) / 2
    }
}
