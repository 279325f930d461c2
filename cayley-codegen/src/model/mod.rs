//! Declarative models: the front ends (proc-macro tokens and TOML files), validation with spans,
//! and lowering onto the expression DAG.
//!
//! A model describes a mechanical system by its kinetic energy
//! T = ½ q̇ᵀ J(q) q̇ + q̇ᵀ K(q) + T0(q) and its generalized forces f(q, q̇, t, params, inputs).
//! T is given either as the expression T(q, q̇) itself (`kinetic_energy`, e.g. ½ ω'ᵀJ'ω' with
//! ω' = B'ṡ + ω̄', as the paper writes it) or by its three parts J, K and T0 (`mass_matrix`,
//! `gyroscopic`, `t0`). Both describe the same system; the first is usually shorter and gives
//! faster code (the generated `rhs` differentiates T as written, ½ ω'ᵀJ'ω' costs a few dozen
//! flops where ½ q̇ᵀ(B'ᵀJ'B')q̇ costs hundreds), and J, K, T0 are derived from it exactly.
//! It is written either as the body of the `cayley_model!` proc-macro or as a TOML file (whose
//! expressions are strings in the same syntax). Both front ends produce the same front-end
//! independent description, validated and lowered by the same code into a [`SymbolicModel`],
//! which [`crate::dynamics::generate`] turns into code: the same model gives byte-identical code
//! from both front ends.
//!
//! This module is the front end only: [`lower_tokens`] / [`lower_model_str`] /
//! [`lower_model_file`] (→ [`SymbolicModel`]). The pipeline driver [`crate::compile`] chains it
//! with the later stages (`generate_tokens`, `generate_model_str`, `compile_model_file`,
//! `expand_macro` for the macro; `compile_model` for [`crate::builder::Builder::model`]).
//!
//! # The language
//!
//! ## Macro form
//!
//! ```text
//! cayley_model! {
//!     /// Doc comment of the generated type (any number of lines).
//!     pub struct Wheels;                       // `pub`, `pub(crate)` or private
//!     n: 4;                                    // optional: N (default: smallest with N(N−1)/2 ≥ M)
//!     coords: [q1, q2, q3, th1, th2, th3];     // the M generalized coordinates
//!     angles: [th1, th2, th3];                 // optional: 2π-periodic coordinates (checked)
//!     params: { jb: Sym3, ja: f64, jt: f64 }   // optional: run-time constants
//!     inputs: { u: Vec3, m_ext: Vec3 }         // optional: controls, set per call
//!     let q = vec3(q1, q2, q3);                // named intermediate quantities, in order
//!     let b = 2.0 / (1.0 + dot(q, q)) * (eye3() - skew(q));
//!     let jp = jb + (ja + 2.0 * jt) * eye3();
//!     let w = b * der(q);                      // body rate ω = B'q̇'
//!     let thd = vec3(der(th1), der(th2), der(th3));
//!     kinetic_energy: 0.5 * dot(w, jp * w) + ja * dot(w, thd) + 0.5 * ja * dot(thd, thd);
//!     forces: concat(b.t() * m_ext, u);        // f, length M
//!     max_instrs_per_fn: 400;                  // optional: the part size (see below)
//!     table2: false;                           // optional: no Table 2 route (see below)
//!     jacobians: false;                        // optional: no Jacobians, no STM (see below)
//!     stm: false;                              // optional: no STM systems (see below)
//! }
//! ```
//!
//! or, with the same meaning, T by its parts instead of `kinetic_energy`:
//!
//! ```text
//!     mass_matrix: block([[b.t() * jp * b, ja * b.t()], [ja * b, ja * eye3()]]);   // J(q), M×M
//!     gyroscopic: zeros(6);                    // optional: K(q), length M
//!     t0: 0.0;                                 // optional: T0(q), a scalar
//! ```
//!
//! Items end with `;` (the `{ … }` of `params` / `inputs` needs none) and may come in any order,
//! except that a `let` can only use names declared before it (a use before the definition is an
//! error that names where the `let` is defined); the outputs may use every `let`.
//!
//! `max_instrs_per_fn: k;` (macro only; optional) is the part size of the generated code, what
//! [`crate::builder::Builder::max_instrs_per_fn`] sets for model files: a function longer than `k`
//! statements is emitted as parts of at most `k` statements each (fused right-hand sides
//! included), with the same results bit for bit. `k` is an integer literal from 1 to
//! [`MAX_PART_SIZE`]; the default is 1500. The values that cross parts go through spill slots
//! (a load and a store each).
//!
//! `table2: false;` (macro only; optional, default `true`) leaves out the Table 2 route —
//! `rhs_table2` and the quantities it assembles, `momentum`, `generalized_force` and
//! `gyroscopic` — what [`crate::builder::Builder::table2`] does for model files: most of a large
//! model's code, when only the fast `rhs` (and the rest) is wanted.
//!
//! `jacobians: false;` and `stm: false;` (macro only; optional, default `true`) are
//! [`crate::builder::Builder::jacobians`] and [`crate::builder::Builder::stm`]: without the
//! Jacobians (`rhs_jacobian`, `lagrange_jacobian`, `rhs_param_jacobian`) there are no STM
//! systems either (they call them); `stm: false;` keeps the Jacobians and leaves out
//! `FooWithStm` and `FooLagrangeWithStm`. The Jacobians and the STM are the largest part of a
//! big model's code and of its expansion time (D × D entries for D = 2M states: a 21-link
//! chain's expansion takes minutes with them, seconds without).
//!
//! ## File form (TOML)
//!
//! ```toml
//! name = "Wheels"                       # the type name
//! docs = ["Doc line 1.", "Doc line 2."] # optional
//! visibility = "pub"                    # optional: "pub" (default), "pub(crate)", "private"
//! n = 4                                 # optional
//! coords = ["q1", "q2", "q3", "th1", "th2", "th3"]
//! angles = ["th1", "th2", "th3"]        # optional: 2π-periodic coordinates (checked)
//! # mrp = ["s1", "s2", "s3"]            # optional: an MRP block, or a list of blocks
//! #                                     #   mrp = [["s1", "s2", "s3"], ["r1", "r2", "r3"]]
//!
//! [params]                              # optional; name = "shape", in order
//! jb = "Sym3"
//! ja = "f64"
//!
//! [inputs]                              # optional
//! u = "Vec3"
//!
//! [let]                                 # optional; in order, each may use those above it
//! q = "vec3(q1, q2, q3)"
//!
//! [dynamics]
//! kinetic_energy = "0.5 * dot(w, jp * w) + ja * dot(w, thd) + 0.5 * ja * dot(thd, thd)"
//! # or instead: mass_matrix = "...", gyroscopic = "..." (optional), t0 = "..." (optional)
//! forces = "concat(b.t() * m_ext, u)"
//! ```
//!
//! Expressions are lexed into tokens and read by the model's own parser (the same one as the
//! macro's) and must be formulas of the language below; everything else is rejected with its line
//! and column. Literal strings (`'…'`,
//! `'''…'''`) and basic strings without escapes get exact columns; a string with escapes is
//! reported at its start. The paper's models are in `models/models/{spacecraft,wheels}.toml`.
//!
//! ## Shapes
//!
//! | declaration | value |
//! |---|---|
//! | `f64` | scalar |
//! | `VecK` (`Vec3`) | column vector of length K |
//! | `MatK` (`Mat3`), `MatRxC` (`Mat2x3`) | K×K, R×C matrix (row-major elements) |
//! | `SymK` (`Sym3`) | symmetric K×K matrix: only its upper triangle is read (inertias) |
//!
//! K, R, C are 1 to 64. `let` bindings infer their shape. A scalar is also a 1×1 matrix and a
//! vector a K×1 matrix (so `v.t() * w` is a scalar).
//!
//! ## Expressions
//!
//! - Numbers (`2`, `0.5`, `1e-3`; suffix `f64` allowed), names, parentheses, `pi`, time `t`.
//! - `a + b`, `a - b` (same shape), `-a`, `a * b` (scalar times anything, or a matrix product with
//!   matching inner dimensions), `a / s` (by a scalar). `^` is rejected (it is XOR in Rust and
//!   binds more loosely than `+`): write `x.powi(2)`.
//! - Indexing, 0-based with integer literals: `v[0]`, `m[(1, 2)]` (a scalar is a `Vec1` and a
//!   `Mat1` as well, so `x[0]` and `x[(0, 0)]` are `x`).
//! - Velocities: `der(x)` is the total time derivative of `x`: for a coordinate its velocity q̇,
//!   for an expression of coordinates and `t` the chain rule Σ ∂x/∂qᵢ q̇ᵢ + ∂x/∂t (so
//!   `der(vec3(s1, s2, s3))` is ṡ). `der` may be used in a `let` (e.g. `let w = b * der(q);`);
//!   velocities, directly or through such a `let`, may reach only `kinetic_energy` and `forces`.
//! - Functions; a method call `x.f(args)` means `f(x, args)` for the value functions, `x.t()` is
//!   the transpose and `x.inverse()` is `inv(x)`:
//!
//! | function | meaning |
//! |---|---|
//! | `vec3(a, b, c)`, `vec(a, …)` | vector of scalars |
//! | `eye3()`, `eye(n)`, `zeros(n)`, `zeros(r, c)`, `diag(a, …)` | constant / diagonal matrices |
//! | `block([[A, B], [C, D]])` | block matrix; a bare `0` is a zero block of inferred size |
//! | `concat(a, b, …)` | stack vectors and scalars |
//! | `dot(a, b)`, `cross(a, b)`, `outer(a, b)`, `skew(v)` | vector products, [v×] |
//! | `transpose(x)` / `x.t()`, `norm(v)`, `trace(m)` | |
//! | `det(m)`, `inv(m)` | up to 3×3, closed form (adjugate / determinant) |
//! | `sqrt sin cos tan asin acos atan sinh cosh tanh exp ln` | scalar functions |
//! | `atan2(y, x)`, `powi(x, k)` / `x.powi(k)` | `k` an integer literal (i32) |
//! | `der(x)` | time derivative (see above) |
//!
//! ## Rules (every violation is an error at its span / line:column, all reported at once)
//!
//! - Size: expressions may be of any length (a sum, product, run of minus signs or chain of
//!   method calls of 100 000 operands is parsed and lowered in linear time, without deep
//!   recursion); parentheses, brackets and calls may nest at most [`MAX_NESTING`] (64) levels
//!   deep, in the macro as in files (use `let` bindings instead).
//! - Names: unknown names, duplicates across coordinates / parameters / inputs / `let`s, reserved
//!   `t` and `pi`, raw identifiers, keywords (files), `_`.
//! - Shapes: every operation (`Mat3 * Vec2`, `dot` of a scalar, adding different shapes,
//!   division by a non-scalar, indices out of range, ragged `block`s, …).
//! - Outputs: either `kinetic_energy` (a scalar, a polynomial of degree ≤ 2 in the velocities,
//!   checked structurally: no velocity under a function, a division or a negative power; J, K
//!   and T0 are then its Hessian in q̇, its gradient at q̇ = 0 and its value at q̇ = 0) or
//!   `mass_matrix` (M×M and symmetric, checked at pseudo-random points; J is then made exactly
//!   symmetric from its upper triangle) with the optional `gyroscopic` (length M) and `t0`
//!   (scalar), never both; `forces` of length M, required; `coords` required and non-empty.
//! - Dependencies: T depends on coordinates, velocities and parameters, J, K and T0 on
//!   coordinates and parameters only (no input or `t` in either); `der` of a parameter, an
//!   input, a velocity or a constant is an error.
//! - N: 2 ≤ N ≤ 10 and N(N−1)/2 ≥ M.
//! - Declarations: see "Declarations" below.
//! - Syntax: unsupported operators (`^ % == && …`), macros, paths (`std::f64::consts::PI`),
//!   blocks, closures, casts, references, field access, `if`/`match`, non-numeric literals,
//!   suffixes other than `f64`, unknown functions and methods (with hints: `abs` is not smooth,
//!   `powf` → `powi`, `d(x)` → `der(x)`), non-literal or overflowing `powi` exponents, division by
//!   a literal zero, `inv` of a singular constant matrix, unknown items and TOML keys, malformed
//!   TOML and wrong TOML types, attributes other than doc comments, unsupported visibilities.
//!
//! Nothing the user writes reaches the generated code as tokens: the AST holds only strings and
//! numbers; the generator re-creates identifiers from validated names and emits docs as string
//! literals.
//!
//! ## Declarations: `angles` and `mrp`
//!
//! `angles: [th1, th2];` (file: `angles = ["th1", "th2"]`) declares coordinates on which the
//! model is 2π-periodic; `mrp: [s1, s2, s3];` (the item may repeat, three coordinates each; file:
//! `mrp = ["s1", "s2", "s3"]` or `mrp = [["s1", "s2", "s3"], ["r1", "r2", "r3"]]`) declares
//! blocks of modified Rodrigues parameters. For example, a rigid body with a wheel:
//!
//! ```text
//! coords: [s1, s2, s3, th];
//! mrp: [s1, s2, s3];
//! angles: [th];
//! ```
//!
//! Errors (all reported, at the offending name or list): a name that is not a coordinate, a
//! coordinate declared twice, a block that is not exactly three coordinates, a coordinate both an
//! angle and an MRP. Then each declaration is **checked** with the interpreter at a few
//! pseudo-random points (fixed seed, 1e-9 relative): for an angle θᵢ, T and f at q and
//! q + 2π eᵢ agree; for an MRP block, the shadow set s′ = −s/|s|², ṡ′ = −ṡ/|s|² + 2s(s·ṡ)/|s|⁴
//! leaves T unchanged and maps f as a covector, f(s, ṡ) = Jᵀ f(s′, ṡ′) with J = ∂s′/∂s; a
//! failure is an error at the declaration ("`th1` is declared an angle but the kinetic energy at
//! th1 + 2π differs: … vs …"). The indices reach [`SymbolicModel::angles`] and
//! [`SymbolicModel::mrp_blocks`]; the generated type gets `ANGLES`, `MRP_BLOCKS`, `CYCLIC`
//! (coordinates T and f do not depend on, [`SymbolicModel::cyclic`]) and the state maps
//! `map_state` / `lagrange_map_state` (see [`crate::dynamics`]).
//!
//! ## Padding
//!
//! When N(N−1)/2 > M the model is padded with fictitious coordinates (unit mass, no coupling, no
//! forces, nothing depends on them): started at rest at zero they stay there. The front end says
//! so in the generated type's docs and in [`SymbolicModel::notes`] (printed by [`crate::builder::Builder`] as
//! `cargo:warning`). [`SymbolicModel`]'s docs give the exact layout.

mod ast;
mod builtins;
mod decl;
mod error;
mod file;
mod lower;
mod parse;
mod symbolic;
mod tokens;

pub use decl::{check as check_declarations, Declared};
pub use error::{line_col, LineCol, Loc, ModelError, ModelErrors};
pub use parse::{MAX_NESTING, SYN_FALLBACK_TOKENS};
pub use symbolic::{Decl, Shape, SymbolicModel, Visibility};
pub use tokens::MAX_PART_SIZE;

use std::path::Path;

use proc_macro2::TokenStream;

/// Settings of a `cayley_model!` invocation for the later stages (not part of the model).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MacroSettings {
    /// The item `max_instrs_per_fn: k;`: the part size of the generated code (the macro's
    /// [`crate::builder::Builder::max_instrs_per_fn`]); `None` for the default.
    pub max_instrs_per_fn: Option<usize>,
    /// The item `table2: false;`: leave out the Table 2 route (the macro's
    /// [`crate::builder::Builder::table2`]); `None` for the default (generated).
    pub table2: Option<bool>,
    /// The item `jacobians: false;`: leave out the Jacobians and, with them, the STM systems (the
    /// macro's [`crate::builder::Builder::jacobians`]); `None` for the default (generated).
    pub jacobians: Option<bool>,
    /// The item `stm: false;`: leave out the variational (STM) systems (the macro's
    /// [`crate::builder::Builder::stm`]); `None` for the default (generated).
    pub stm: Option<bool>,
}

/// Parse, validate and lower the body of a `cayley_model! { … }` invocation.
pub fn lower_tokens(body: TokenStream) -> Result<SymbolicModel, ModelErrors> {
    lower_macro(body).map(|(model, _)| model)
}

/// [`lower_tokens`], with the invocation's [`MacroSettings`].
pub fn lower_macro(body: TokenStream) -> Result<(SymbolicModel, MacroSettings), ModelErrors> {
    let (src, errors) = tokens::parse_tokens(body);
    let settings = MacroSettings {
        max_instrs_per_fn: src.part_size,
        table2: src.table2,
        jacobians: src.jacobians,
        stm: src.stm,
    };
    let model = lower::lower(&src, errors, None).map_err(|mut e| {
        // Source order where the compiler tells positions (a no-op where it does not).
        e.sort_by_key(|e| match e.loc {
            Loc::Tokens(a, _) => (a.start().line, a.start().column),
            _ => (usize::MAX, 0),
        });
        ModelErrors::new(e)
    })?;
    Ok((model, settings))
}

/// Parse, validate and lower the text of a TOML model file; `path` is only used in messages.
pub fn lower_model_str(text: &str, path: impl AsRef<Path>) -> Result<SymbolicModel, ModelErrors> {
    let (src, errors) = file::parse_file(text);
    let result = match src {
        Some(src) => lower::lower(&src, errors, Some(text)),
        None => Err(errors),
    };
    result.map_err(|e| ModelErrors::new(e).with_file(path.as_ref(), text))
}

/// Read, parse, validate and lower a TOML model file.
pub fn lower_model_file(path: impl AsRef<Path>) -> Result<SymbolicModel, ModelErrors> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| {
        ModelErrors::new(vec![ModelError::new(
            Loc::Unknown,
            format!("cannot read the model file: {e}"),
        )])
        .with_file(path, "")
    })?;
    lower_model_str(&text, path)
}
