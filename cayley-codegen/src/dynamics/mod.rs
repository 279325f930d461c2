//! Model → Cayley-form right-hand side: the equations of motion of a [`SymbolicModel`] derived on
//! the expression DAG and emitted as specialized, allocation-free, loop-free Rust.
//!
//! [`generate`] takes a lowered model (kinetic energy T = ½ q̇ᵀJ(q)q̇ + q̇ᵀK(q) + T0(q), generalized
//! forces f(q, q̇, t, params, inputs), N with M = N(N−1)/2 coordinates after padding) and returns
//! [`Generated`]: the Rust tokens, the formatted source, and the operation count of every
//! generated function.
//!
//! # What is generated
//!
//! For a model `Foo` (all arrays fixed-size, all scalars `f64`, paths into the runtime written as
//! `::cayley_runtime::…`):
//!
//! - `FooParams` (one public field per declared parameter: `f64`, `[f64; n]`, `[[f64; c]; r]`),
//!   `FooInputs` (one field per declared input) and `Foo { params, inputs }`. The inputs are a
//!   field of the model value: `OdeSystem::rhs` (of `cayley_runtime`) has no room for controls, so a
//!   caller sets `foo.inputs` between integration calls (zero-order hold) and every function reads
//!   them from `self`.
//! - `impl Foo`: `qdot_from_omega` (q̇ = Aω, Eqs. 9–10), `omega_from_qdot` (ω = A⁻¹q̇, Eq. 7),
//!   `kinetic_energy` (T(q, q̇), Eq. 20), `kinetic_energy_cayley` (T1(q, ω), Eq. 22), `momentum`
//!   (p, Eq. 24), `generalized_force` (g, Eq. 12), `gyroscopic` (−vec([P, Ω]), Table 2),
//!   `rhs_table2` (Table 2 assembled faithfully), `rhs` (the fast route) and `lagrange_rhs` (the
//!   ordinary Lagrange equations, state (q, q̇)), and their Jacobians `rhs_jacobian`,
//!   `lagrange_jacobian` and `rhs_param_jacobian` (below, "Jacobians").
//! - Associated constants `COORDINATES` (the name of every coordinate, the padding's as
//!   `"q<i> (fictitious)"`), `ANGLES`, `MRP_BLOCKS`, `CYCLIC` (0-based coordinate indices of the
//!   `angles` and `mrp` declarations and of the cyclic coordinates, which the type's docs name)
//!   and, when the model declares angles or MRP blocks, the state maps `map_state` (state
//!   [q; ω]: angles wrapped into (−π, π], MRP blocks with |s| > 1 switched to the shadow set, ω
//!   recomputed from the mapped q and the same physical velocity q̇) and `lagrange_map_state`
//!   (state [q; q̇]), straight-line code (`dynamics/maps.rs`).
//! - `impl ::cayley_runtime::OdeSystem<{2M}> for Foo`, state y = [q; ω], calling `rhs` (and
//!   `map_state` when generated).
//!
//! The numerical kernels are private free functions in a module `foo_kernels`, one per public
//! function, produced by [`crate::emit::rust`] from a [`crate::program::Program`] (CSE, DCE,
//! power chains, shared reciprocals); long kernels are split into helpers by the emitter. Each
//! kernel reads its state through named views (`let [q0, …, w0, …] = *y;` under comment lines
//! that name the model's coordinate of each slot and mark the fictitious ones) and has a comment
//! above each statement that computes a named quantity of its route (J, h, the LDLᵀ pivots, q̈,
//! vec(ΩQΩ), p, …; found by value, `dynamics/labels.rs`): comments and locals only, the
//! operations are unchanged. The mass-matrix pivots are kernel outputs; the public wrapper checks
//! them in order and returns
//! `Err(RhsError::NotPositiveDefinite { pivot, value, coordinate })` for the first one that is
//! not a positive finite number, naming the coordinate it belongs to, before anything is written
//! to `dydt` (so no NaN ever leaks out).
//!
//! # The mathematics (project conventions, CONVENTIONS.md)
//!
//! Q = skew(q), Ω = skew(ω) (χ of Eq. 3, [`crate::kinematics`]); for the Cayley state (q, ω),
//! q̇ = A(q)ω. Every derivative below is symbolic on the DAG, never numeric.
//!
//! **Kinematics.** `qdot_from_omega` and the fast route use Eq. (8) in matrix form,
//! q̇ = ½ vec((I+Q) Ω (I−Q)), forming only the entries above the diagonal of the skew product;
//! the Table 2 route uses A(q) of Eq. (10) ([`crate::kinematics::a_matrix`], quadratic in q).
//! The inverse is never obtained by eliminating A. For N ≤ 4 it has a closed form, the mirror
//! image of Eq. (8) (derived from Eq. 7 and checked against the runtime reference):
//!
//! A(q)⁻¹ v = (2/d) · vec(V − QV + VQ − Q*VQ*),   V = skew(v),   d = 1 + q·q + Pf(Q)²,
//!
//! with Q* the Hodge dual ((Q*)_ij = ½ ε_ijkl Q_kl) and Pf(Q) = Q₀₁Q₂₃ − Q₀₂Q₁₃ + Q₀₃Q₁₂ the
//! Pfaffian, both present only for N = 4 (N = 3 gives the classical 2/(1 + q·q)(I − [q×]), N = 2
//! gives 2/(1 + q²)). d·A⁻¹/2 is a quadratic polynomial in q, just like A. For N ≥ 5,
//! A⁻¹v = vec(2 R V Rᵀ) with R = (I + Q)⁻¹ by unrolled elimination (Eq. 7, (I − Q)⁻¹ = Rᵀ).
//!
//! **Lagrange equations** (`lagrange_rhs`, state (q, q̇)): with π = Jq̇ + K,
//!
//! J q̈ = h(q, q̇) := f + ∂T/∂q|_q̇ − (J̇q̇ + K̇),   J̇q̇ + K̇ = Σ_s (∂π/∂q_s) q̇_s,
//!
//! ∂T/∂q by one **reverse-mode** sweep over T (all M partials at once, ≈ 3× the cost of T instead
//! of M×), and J̇q̇ + K̇ by one **forward-mode** tangent sweep over π along q̇ (q → q + εq̇,
//! ∂/∂ε, ε = 0). T is the model's own expression when it gives one
//! ([`SymbolicModel::energy`], `kinetic_energy` of the model language: ½ ω'ᵀJ'ω' + ½ m ẋᵀẋ for
//! the spacecraft), and then the same reverse sweep gives π = ∂T/∂q̇ as well, so the whole of h
//! is differentiated from the structure the model wrote (ω' = B'ṡ + ω̄' computed once, its
//! derivatives sharing B' and ω̄'); otherwise T = ½ q̇ᵀJq̇ + q̇ᵀK + T0 and π = Jq̇ + K. q̈ by an unrolled LDLᵀ of J (no square roots; structural zeros pruned, so a
//! block-diagonal J costs only its blocks).
//!
//! **Table 2, faithful** (`rhs_table2`, state (q, ω)): p = Aᵀ(JAω + K) (Eq. 24);
//! ∂T1/∂q_r at fixed ω = (∂A/∂q_r ω)ᵀ(JAω + K) + ½ (Aω)ᵀ ∂J/∂q_r (Aω) + (Aω)ᵀ ∂K/∂q_r + ∂T0/∂q_r
//! (Eq. 23 regrouped, one partial derivative of A, J, K per coordinate); g = Aᵀ(f + ∂T1/∂q)
//! (Eq. 12); the gyroscopic term ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r = −vec([P, Ω])
//! ([`crate::kinematics::gyroscopic`]); ṗ by the chain rule,
//! ṗ = AᵀJA ω̇ + Ȧᵀ(JAω + K) + Aᵀ(J̇Aω + JȦω + K̇) (Eq. 25 with CONVENTIONS.md's index fix), with
//! Ȧ = Σ_s ∂A/∂q_s q̇_s (Eq. 26), J̇ = Σ_s ∂J/∂q_s q̇_s (Eq. 28), K̇ likewise (Eq. 31), q̇ = Aω,
//! entry by entry as printed; then (AᵀJA) ω̇ = g − gyroscopic − [ṗ − AᵀJAω̇] by an unrolled LDLᵀ
//! of the dense M×M matrix AᵀJA. `momentum`, `generalized_force` and `gyroscopic` expose p, g
//! and the gyroscopic term of this route.
//!
//! **Fast route** (`rhs`, issue 6). Table 2 is the Lagrange equations written in the quasi
//! velocities ω = A⁻¹q̇ (CONVENTIONS.md), and q̈ = Ȧω + Aω̇, so
//!
//! q̈ = J⁻¹ h(q, Aω),   ω̇ = A⁻¹(q̈ − Ȧω) = A⁻¹q̈ + vec(ΩQΩ).
//!
//! The last form needs no derivative of A: differentiating Q̇ = ½(I+Q)Ω(I−Q) (Eq. 8) gives
//! Q̈ = ½[Q̇Ω(I−Q) + (I+Q)Ω̇(I−Q) − (I+Q)ΩQ̇], and with (I+Q)⁻¹Q̇ = ½Ω(I−Q),
//! Q̇(I−Q)⁻¹ = ½(I+Q)Ω (Eq. 8 again) this is Ω̇ = 2(I+Q)⁻¹Q̈(I−Q)⁻¹ + ΩQΩ, where the first term
//! is A⁻¹q̈ (Eq. 7) and ΩQΩ is skew. So −A⁻¹Ȧω = vec(ΩQΩ) for every N (N = 2: −ω²q).
//!
//! It never forms AᵀJA (a dense M×M triple product and a dense factorization): it factors J
//! itself, whose block sparsity survives (spacecraft: J = diag(B'ᵀJ'B', mI), one 3×3 block and
//! three divisions); Ȧω is never formed (vec(ΩQΩ), one skew product, replaces A⁻¹Ȧω);
//! A⁻¹ is applied in the closed form above. Everything shared between the terms (Q, q̇, J and its
//! pivots, the forces) is computed once: the route is a single straight-line program.
//!
//! Tests (`tests/tests/dynamics_*.rs` of the workspace, models hand-built on the DAG in
//! `tests/build.rs`) check `rhs` ≡ `rhs_table2` ≡ the runtime's dual-number reference ≡ the
//! reference Lagrange RHS converted through A, at 100 random states per model, to 1e-12 relative
//! (max norm), plus p, g, the gyroscopic term, T, T1 and ω ↔ q̇.
//!
//! **Jacobians** (`dynamics/jacobian.rs`, issue 12). `rhs_jacobian(&self, t, y, jac: &mut [[f64;
//! 2M]; 2M])` is ∂ẏ/∂y of `rhs`, state y = [q; ω], `jac[i][j]` = ∂ẏ_i/∂y_j: rows 0..M are
//! ∂q̇/∂y = [∂(A(q)ω)/∂q | A(q)] (A of Eq. 10, exactly; ∂q̇/∂q differentiated from Eq. 8), rows
//! M..2M are ∂ω̇/∂y = [∂ω̇/∂q | ∂ω̇/∂ω]. `lagrange_jacobian` is ∂ẏ/∂y of `lagrange_rhs`, state
//! y = [q; q̇]: rows 0..M are [0 | I] (constants), rows M..2M are ∂q̈/∂y. Both are derived on the
//! DAG from the very expressions the right-hand sides are emitted from, by the cheapest of three
//! modes (each built, CSE'd and its flops counted at generation time; the doc of each generated
//! method names the mode kept and all three counts):
//!
//! - forward mode: one memoized tangent sweep ([`crate::expr::Graph::diff`]) per state
//!   component, shared by all rows;
//! - reverse mode: one adjoint sweep per row;
//! - implicit: the unrolled LDLᵀ is not differentiated; J q̈ = h gives
//!   ∂q̈/∂y_j = J⁻¹(∂h/∂y_j − (∂J/∂y_j) q̈), solved with the same factors (the same DAG nodes as
//!   the right-hand side's), and for ω̇ = A⁻¹q̈ + vec(ΩQΩ) the chain rule through q̈ on top
//!   (A⁻¹z + vec(ΩQΩ) differentiated at fixed z = q̈, plus A⁻¹ ∂q̈/∂y_j).
//!
//! Entries that are structurally zero on the DAG are not computed (constant outputs); the
//! kernels are fused and split into parts like the right-hand sides, and they compute and check
//! the same pivots (`RhsError::NotPositiveDefinite`, `jac` untouched). [`Generated::c_files`]
//! emits them as C like every other kernel (`double out[rows][cols]`).
//!
//! When the implicit mode is kept for `rhs_jacobian`, the Rust method runs it in its **column
//! form** (`dynamics/columns.rs`): every column's pipeline b = E_j + H_v K_j, x = J⁻¹b,
//! ∂ω̇/∂y_j = P_j + A⁻¹(x − U_j) is one column body emitted on `Lanes<4>` (four columns per
//! evaluation, AVX2 under the FMA dispatch), fed by the scalar kernel `rhs_jacobian_inputs`
//! (the column-specific E, K, U, P rows, the uniform values H_v, the factors and A⁻¹, the
//! kinematic rows and the pivots). The scalar program of the same Jacobian is what the C
//! emitter prints and what the report counts; both are checked against dual numbers and
//! central differences.
//!
//! `rhs_param_jacobian(&self, t, y, jac: &mut [[f64; P]; 2M])` is ∂ẏ/∂p of `rhs` with respect
//! to every scalar component of the parameters and then of the inputs: declaration order, a
//! vector component by component, a matrix row-major (the spacecraft file: `jp[0][0]`,
//! `jp[0][1]`, …, `jp[2][2]`, `mass`, `mu`, `n`, `kd`, P = 13); the constant
//! `PARAM_JACOBIAN_COLUMNS: [&str; P]` names the columns. Rows 0..M are ∂q̇/∂p = 0 (constant
//! outputs), rows M..2M are ∂ω̇/∂p. The parameters enter only through q̈ = J⁻¹h, so the implicit
//! mode gives ∂ω̇/∂p_j = A⁻¹J⁻¹(∂h/∂p_j − (∂J/∂p_j) q̈) with the right-hand side's own factors;
//! the cheaper of it and reverse mode (one adjoint sweep per row) is kept; forward mode, which
//! differentiates the unrolled solve on top of what the implicit mode differentiates, is not
//! built. It is the derivative of the generated function with respect to its inputs as they are
//! read: J is read from its lower triangle, so a component of a full inertia matrix J' in
//! B'ᵀJ'B' is differentiated through that lower triangle (what `rhs` computes), and a `SymK`
//! parameter of the model language reads only its upper triangle (the columns of its entries
//! below the diagonal are zero, an entry above it stands for both); a symmetric perturbation of
//! a full matrix is the sum of its two columns. Models without parameters and inputs (P = 0) get
//! no `rhs_param_jacobian`. [`RustOptions::jacobians`] `false` leaves out all
//! three Jacobians.
//! Tests (`tests/tests/jacobian_support/`, part of the `dynamics_reference` binary) compare them
//! with a dual-number evaluation of the reference models' Lagrange equations (1e-12) and with
//! central differences of the generated right-hand sides (1e-7).
//!
//! **Variational equations** (`dynamics/stm.rs`, issue 12; with the Jacobians and
//! [`RustOptions::stm`], on by default). `impl ::cayley_runtime::OdeJacobian<2M> for Foo`
//! (through `rhs_jacobian`), and `FooWithStm` / `FooLagrangeWithStm` implementing
//! `OdeSystem<2M + 4M²>` on z = [y; vec(Φ)] (Φ row-major, the layout of
//! `cayley_runtime::Variational`): ẏ by `rhs` / `lagrange_rhs` themselves (bit-identical to the
//! plain system), Φ̇ = FΦ by one unrolled kernel (`rhs_stm_product`, `lagrange_stm_product`;
//! F's structural zeros skipped, constant entries folded; four columns of Φ per `Lanes<4>`),
//! and a `map_state` that carries Φ through ∂map/∂y. Tests: `tests/tests/stm_support/` (differences of the flow, composition,
//! Liouville, the generic `Variational`, `ErrorControl::First(D)` bit-identical),
//! `tests/tests/state_maps.rs` (∂map/∂y against differences), `alloc_one_orbit.rs`.
//!
//! **Symmetry of J.** J must be symmetric; the generator reads its lower triangle everywhere (the
//! upper one is mirrored from it), so a model whose J is built as BᵀJ'B pays for half of it.
//!
//! **Common factors.** Before anything is derived, every sum in the model's J, K, T0 and f has
//! the factors shared by all of its terms pulled out (Σᵢ kᵢ·f^e·xᵢ → f^e·Σᵢ kᵢ·xᵢ, exact algebra),
//! and so has h before the solve: the DAG's products are flat, so without this a factor such as
//! 1/(1 + s·s)² in every entry of the MRP matrix B' is multiplied again into every term of B'ᵀJ'B'
//! and of everything differentiated from it (−25 % flops on the spacecraft).
//!
//! # Operation counts
//!
//! Flops of the generated programs ([`OpCounts::flops`]: add + mul + div + sqrt + trig + other,
//! negations free, pivot checks not counted), from `tests/build.rs` (written to
//! `dynamics_report.txt` in its `OUT_DIR`, and checked by the workspace test `dynamics_text`); the
//! spacecraft and wheel models are the paper's, written literally as in CONVENTIONS.md (the
//! spacecraft with the full C2 and the damper):
//!
//! | model | `rhs` (fast) | `rhs_table2` | `lagrange_rhs` | `qdot_from_omega` | `omega_from_qdot` |
//! |---|---|---|---|---|---|
//! | one-DOF (N = 2) | 11 | 17 | 1 | 4 | 4 |
//! | random 3-DOF (N = 3) | 382 | 684 | 321 | 28 | 25 |
//! | spacecraft (N = 4) | 1 258 | 2 490 | 1 021 | 90 | 123 |
//! | momentum wheels (N = 4) | 868 | 2 292 | 605 | 90 | 123 |
//!
//! The model files `models/models/{spacecraft,wheels}.toml` (the spacecraft with C2 x/|x| = â1
//! already simplified, both giving T as the paper writes it: `kinetic_energy`) give `rhs` **868**
//! and **685** flops (`rhs_table2` 2 687 and 2 334). Before issue 6's work the spacecraft's `rhs`
//! needed 1 718 flops and the wheels' 1 329; the steps that made the difference, and where the
//! flops go, are in BENCHMARKS.md ("What made the difference", "Op counts").
//!
//! The Jacobians of the same models (flops, `tests/build.rs`; `rhs_jacobian` with the implicit
//! right-hand sides chained through q̇ = Aω where that is cheaper, see `dynamics/jacobian.rs`):
//!
//! | model | `rhs` | `rhs_jacobian` | `lagrange_rhs` | `lagrange_jacobian` | `rhs_param_jacobian` |
//! |---|---|---|---|---|---|
//! | one-DOF (N = 2) | 11 | 13 | 1 | 0 | 10 |
//! | random 3-DOF (N = 3) | 382 | 1 272 | 321 | 899 | 1 706 (P = 49) |
//! | spacecraft (N = 4) | 1 258 | 8 229 | 1 021 | 6 589 | 4 151 (P = 13) |
//! | momentum wheels (N = 4) | 847 | 4 904 | 580 | 2 563 | 3 521 (P = 17) |
//! | padded 2-DOF (N = 3) | 101 | 364 | 46 | 99 | 202 (P = 6) |
//! | ten oscillators (N = 5) | 1 226 | 15 549 | 20 | 10 | 1 394 (P = 11) |
//!
//! and `models/models/spacecraft.toml`: `rhs` 868, `rhs_jacobian` 5 533, `lagrange_rhs` 631,
//! `lagrange_jacobian` 4 109, `rhs_param_jacobian` 2 422 flops (6.4×, 6.5× and 2.8× the
//! right-hand side; `rhs_jacobian` was 8 739 before the chaining).
//!
//! **LDLᵀ order and pivots.** The fast route and `lagrange_rhs` factor J in a minimum-degree order
//! of its structural sparsity (`0..M` for a structurally dense J, the last three
//! coordinates first for the spacecraft and the wheels); the `pivot` index of
//! `RhsError::NotPositiveDefinite` counts the pivots in that elimination order, and its
//! `coordinate` names the coordinate that pivot belongs to (the model's name, from the
//! generated `Foo::COORDINATES`; the kernel module's `J_PIVOTS` lists them in elimination
//! order). `rhs_table2` factors the dense AᵀJA in the order `0..M`; its pivots are named by the
//! quasi velocities `w0, w1, …`.
//!
//! Generation time (optimized generator, the whole 10-function spacecraft file from
//! `models/models/spacecraft.toml`): see BENCHMARKS.md ("Code generation"). Kernels are printed as
//! text by [`crate::emit::print`]; only the outer items (structs, methods) go through prettyplease,
//! and the proc-macro's tokens ([`Generated::tokens`]) are the finished text lexed once.

mod code;
mod columns;
mod equations;
mod factor;
mod jacobian;
mod labels;
mod lanes;
mod ldlt;
mod maps;
mod stm;

use std::collections::HashSet;

use proc_macro2::TokenStream;

use crate::emit::rust::RustOptions;
use crate::expr::{Id, Symbol, SymbolKind};
use crate::model::SymbolicModel;
use crate::program::OpCounts;

pub use code::FunctionReport;
pub use jacobian::Mode;

/// Why a model could not be turned into code.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DynamicsError {
    /// N is smaller than 2 or the coordinate vectors do not have length N(N−1)/2.
    #[error("model `{model}`: N = {n} needs {expected} coordinates (after padding), the model has {found}")]
    Dimension {
        /// The model.
        model: String,
        /// N.
        n: usize,
        /// N(N−1)/2 (or 1 when N < 2).
        expected: usize,
        /// The number of coordinate / velocity symbols found.
        found: usize,
    },
    /// J, K or f has the wrong shape.
    #[error("model `{model}`: {what} is {rows}×{cols}, expected {expected_rows}×{expected_cols}")]
    Shape {
        /// The model.
        model: String,
        /// Which matrix.
        what: &'static str,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// Expected rows.
        expected_rows: usize,
        /// Expected columns.
        expected_cols: usize,
    },
    /// An expression depends on a symbol it may not depend on (J, K, T0 on anything but q and the
    /// parameters; f on anything but q, q̇, t, parameters and inputs).
    #[error("model `{model}`: {what} depends on `{symbol}`, which it may not")]
    ForbiddenDependency {
        /// The model.
        model: String,
        /// Which expression.
        what: &'static str,
        /// The symbol (`kind:name:index`).
        symbol: String,
    },
    /// The model's T(q, q̇) differs from ½ q̇ᵀJq̇ + q̇ᵀK + T0 (checked at pseudo-random points).
    #[error(
        "model `{model}`: T(q, q̇) = {energy} but ½ q̇ᵀJq̇ + q̇ᵀK + T0 = {assembled} at a test point"
    )]
    InconsistentEnergy {
        /// The model.
        model: String,
        /// T as given (formatted).
        energy: String,
        /// T from J, K and T0 (formatted).
        assembled: String,
    },
    /// A parameter or input symbol that is not a declared element.
    #[error("model `{model}`: `{symbol}` is not an element of a declared parameter or input")]
    UnknownSymbol {
        /// The model.
        model: String,
        /// The symbol (`kind:name:index`).
        symbol: String,
    },
    /// A name that cannot be used as a Rust identifier in the generated code.
    #[error("model `{model}`: `{name}` is not a usable identifier")]
    InvalidName {
        /// The model.
        model: String,
        /// The name.
        name: String,
    },
    /// An `angles` / `mrp` declaration that is malformed (index out of range, duplicate, a
    /// coordinate both an angle and an MRP) or that the model does not satisfy (checked
    /// numerically: T and f not 2π-periodic, or not invariant / covariant under the shadow set).
    #[error("model `{model}`: {message}")]
    Declaration {
        /// The model.
        model: String,
        /// What is wrong.
        message: String,
    },
    /// The emitter rejected a kernel (a bug of the generator; reported, never a panic).
    #[error("model `{model}`: emitting `{function}` failed: {message}")]
    Emit {
        /// The model.
        model: String,
        /// The function.
        function: String,
        /// The emitter's message.
        message: String,
    },
}

/// The generated code of one model.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The model's type name.
    pub name: String,
    /// The code as text, with the `@generated` header, the per-function operation counts and the
    /// equation comments (what build.rs writes to a file).
    pub code: String,
    /// One entry per generated function: name, route, paper equations, operation counts.
    pub functions: Vec<FunctionReport>,
    /// The straight-line kernel of every function (unfused) with its annotations, for
    /// [`Generated::c_files`].
    pub(crate) kernels: Vec<(
        crate::program::Program,
        crate::emit::FunctionSpec,
        crate::emit::Annotations,
    )>,
    /// What the file header says the code was generated from.
    pub(crate) header: String,
}

impl Generated {
    /// The code as tokens, ready for a proc-macro: [`Generated::code`] lexed once (comments
    /// dropped, doc comments kept as attributes). Made on demand (build.rs only needs the text).
    pub fn tokens(&self) -> TokenStream {
        self.code
            .parse()
            .expect("generated code is valid Rust (a bug of the emitter otherwise)")
    }

    /// Every kernel of the model as C99 (for flight software): a header `<stem>.h` and a source
    /// `<stem>.c` from the tera templates, functions named `cayley_<stem>_<function>` with the
    /// kernels' arguments (the state arrays `q`, `w` / `qd` or `y`, `t` when used, the parameters
    /// `par_…` and inputs `inp_…` the kernel reads, the pivots `double pivots[M]` of the right-hand
    /// sides, then the returned array `double out[…]`; scalars return `double`). The operations
    /// are the unfused program's: compiled with `-ffp-contract=off` the results equal the Rust
    /// kernels' under `FmaPolicy::Never` (tested). The positive-definiteness check of the pivots
    /// is the caller's (every pivot must be positive and finite). The Jacobians (`rhs_jacobian`,
    /// `lagrange_jacobian`, `rhs_param_jacobian`, when generated) are C functions like the others,
    /// their matrix written to `double out[rows][cols]` row by row, structural zeros included.
    /// With the STM systems, `rhs_stm_product(f, z, dzdt)` and `lagrange_stm_product` write the
    /// variational part dzdt[D..] = F Φ of z = [y; vec(Φ)] (Φ row-major) from F (the constant
    /// entries of F are folded in, so only its non-constant entries are read); dzdt[..D] is the
    /// caller's (`rhs` / `lagrange_rhs` at y).
    pub fn c_files(&self, stem: &str) -> Result<crate::emit::c::CFiles, crate::emit::EmitError> {
        let kernels: Vec<_> = self.kernels.iter().map(|(p, s, n)| (p, s, n)).collect();
        crate::emit::c::emit_files_annotated(
            &kernels,
            &format!("{stem}.h"),
            &self.header,
            &[
                "Kernels of the Cayley form; state layouts and argument conventions as in the",
                "generated Rust file of the same model (cayley_codegen::dynamics::Generated::c_files).",
            ],
            &crate::emit::c::COptions {
                prefix: format!("cayley_{stem}_"),
            },
        )
    }

    /// [`Generated::tokens`], consuming `self`.
    pub fn into_tokens(self) -> TokenStream {
        self.tokens()
    }

    /// The operation counts of the generated function `name` (e.g. `"rhs"`).
    pub fn ops(&self, name: &str) -> Option<OpCounts> {
        self.functions
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.ops)
    }

    /// A human-readable table of the functions, their routes and operation counts.
    pub fn report(&self) -> String {
        let mut s = format!("model `{}`\n", self.name);
        for f in &self.functions {
            s.push_str(&format!(
                "  {:<24} {:>6} flops  ({})  [{}]\n",
                f.name,
                f.ops.flops(),
                f.ops,
                f.route
            ));
        }
        s
    }
}

/// Derives the Cayley-form equations of `model` and generates their Rust code (see the module
/// docs for what is generated and how).
pub fn generate(model: &SymbolicModel) -> Result<Generated, DynamicsError> {
    generate_with(model, &RustOptions::default())
}

/// [`generate`] with emitter options: [`RustOptions::max_instrs_per_fn`] bounds every generated
/// function (longer kernels are split into parts, fused ones included), and
/// [`RustOptions::jacobians`] `false` leaves out `rhs_jacobian`, `lagrange_jacobian` and
/// `rhs_param_jacobian`, [`RustOptions::lanes`] adds the lane kernel of `rhs` (`FooLanes<L>`, see
/// `dynamics/lanes.rs`) and [`RustOptions::lanes_only`] emits nothing else; the other fields are
/// set per kernel (the right-hand sides are fused, the rest not).
pub fn generate_with(
    model: &SymbolicModel,
    opts: &RustOptions,
) -> Result<Generated, DynamicsError> {
    let model = validate(model)?;
    let mut eqs = equations::Equations::derive(&model);
    if opts.lanes_only {
        return lanes::emit_only(&model, &eqs, opts);
    }
    // One labeler for the scalar and the lane kernels (it evaluates the model's quantities at
    // sample points; the Jacobians add nodes to the graph but change none of them).
    let labeler = labels::Labeler::new(&model, &eqs);
    let lane_items = opts
        .lanes
        .then(|| lanes::emit(&model, &eqs, &labeler))
        .transpose()?;
    let jac = opts.jacobians.then(|| jacobian::derive(&mut eqs, &model));
    let mut generated = code::emit(&model, eqs, jac, opts, &labeler)?;
    if let Some(items) = lane_items {
        generated.code.push('\n');
        generated.code.push_str(&items);
    }
    Ok(generated)
}

/// Checks the model's contract and returns a copy whose J is mirrored from its lower triangle.
fn validate(model: &SymbolicModel) -> Result<SymbolicModel, DynamicsError> {
    let name = &model.name;
    let n = model.n;
    let mp = if n >= 2 { n * (n - 1) / 2 } else { 1 };
    for found in [model.q.len(), model.qdot.len()] {
        if n < 2 || found != mp || model.m > mp || model.m == 0 {
            return Err(DynamicsError::Dimension {
                model: name.clone(),
                n,
                expected: mp,
                found,
            });
        }
    }
    for (what, mat, er, ec) in [
        ("J", &model.j, mp, mp),
        ("K", &model.k, mp, 1),
        ("f", &model.f, mp, 1),
    ] {
        if mat.rows() != er || mat.cols() != ec {
            return Err(DynamicsError::Shape {
                model: name.clone(),
                what,
                rows: mat.rows(),
                cols: mat.cols(),
                expected_rows: er,
                expected_cols: ec,
            });
        }
    }
    let g = &model.graph;
    let sym_set = |ids: &[Id]| -> HashSet<Symbol> {
        ids.iter()
            .filter_map(|&id| g.as_symbol(id).cloned())
            .collect()
    };
    let coords = sym_set(&model.q);
    let vels = sym_set(&model.qdot);
    let time = sym_set(&[model.t]);
    for (i, (&q, &v)) in model.q.iter().zip(&model.qdot).enumerate() {
        let ok = |id: Id, kind: SymbolKind| {
            g.as_symbol(id)
                .is_some_and(|s| s.kind == kind && s.index as usize == i)
        };
        if !ok(q, SymbolKind::Coord) || !ok(v, SymbolKind::Velocity) {
            return Err(DynamicsError::Dimension {
                model: name.clone(),
                n,
                expected: mp,
                found: i,
            });
        }
    }
    let declared = |s: &Symbol, decls: &[crate::model::Decl]| {
        decls
            .iter()
            .any(|d| d.name == s.name && (s.index as usize) < d.shape.len())
    };
    // `allow_velocity`: T may use q̇; `allow_dynamic`: f may use q̇, t and the inputs.
    let check = |what: &'static str, roots: &[Id], allow_velocity: bool, allow_dynamic: bool| {
        for s in g.symbols(roots) {
            let allowed = match s.kind {
                SymbolKind::Coord => coords.contains(&s),
                SymbolKind::Velocity => (allow_velocity || allow_dynamic) && vels.contains(&s),
                SymbolKind::Time => allow_dynamic && time.contains(&s),
                SymbolKind::Param => {
                    if !declared(&s, &model.params) {
                        return Err(DynamicsError::UnknownSymbol {
                            model: name.clone(),
                            symbol: s.to_string(),
                        });
                    }
                    true
                }
                SymbolKind::Input => {
                    if !allow_dynamic {
                        false
                    } else if !declared(&s, &model.inputs) {
                        return Err(DynamicsError::UnknownSymbol {
                            model: name.clone(),
                            symbol: s.to_string(),
                        });
                    } else {
                        true
                    }
                }
                SymbolKind::QuasiVelocity | SymbolKind::Aux => false,
            };
            if !allowed {
                return Err(DynamicsError::ForbiddenDependency {
                    model: name.clone(),
                    what,
                    symbol: s.to_string(),
                });
            }
        }
        Ok(())
    };
    check("J", model.j.data(), false, false)?;
    check("K", model.k.data(), false, false)?;
    check("T0", &[model.t0], false, false)?;
    check("f", model.f.data(), true, true)?;
    if let Some(t) = model.energy {
        check("T", &[t], true, false)?;
        check_energy(model, t)?;
    }
    check_declarations(model)?;
    let mut out = model.clone();
    for i in 0..mp {
        for k in i + 1..mp {
            out.j.set(i, k, model.j.get(k, i));
        }
    }
    Ok(out)
}

/// Checks that the model's T equals ½ q̇ᵀJq̇ + q̇ᵀK + T0 at three pseudo-random points (relative
/// 1e-9: a wrong T differs at order one, rounding at order 1e-15).
fn check_energy(model: &SymbolicModel, t: Id) -> Result<(), DynamicsError> {
    let g = &model.graph;
    let mut roots: Vec<Id> = vec![t, model.t0];
    roots.extend_from_slice(model.j.data());
    roots.extend_from_slice(model.k.data());
    for vals in g.sample_points(&roots, 3, 0x2545_F491_4F6C_DD1D) {
        let env = |s: &Symbol| vals.get(s).copied().unwrap_or(0.5);
        let qd: Vec<f64> = model.qdot.iter().map(|&v| g.eval(v, &env)).collect();
        let mp = qd.len();
        let mut assembled = g.eval(model.t0, &env);
        let mut scale = assembled.abs();
        for r in 0..mp {
            let kr = g.eval(model.k.at(r), &env) * qd[r];
            assembled += kr;
            scale += kr.abs();
            for c in 0..mp {
                let jrc = 0.5 * qd[r] * g.eval(model.j.get(r, c), &env) * qd[c];
                assembled += jrc;
                scale += jrc.abs();
            }
        }
        let energy = g.eval(t, &env);
        if !(energy.is_finite() && assembled.is_finite()) {
            continue;
        }
        if (energy - assembled).abs() > 1e-9 * scale.max(f64::MIN_POSITIVE) {
            return Err(DynamicsError::InconsistentEnergy {
                model: model.name.clone(),
                energy: format!("{energy:e}"),
                assembled: format!("{assembled:e}"),
            });
        }
    }
    Ok(())
}

/// Checks the `angles` and `mrp` declarations: indices of real coordinates, each declared once,
/// and the numerical periodicity / shadow-set checks of [`crate::model::check_declarations`].
fn check_declarations(model: &SymbolicModel) -> Result<(), DynamicsError> {
    let err = |message: String| DynamicsError::Declaration {
        model: model.name.clone(),
        message,
    };
    let mut seen = HashSet::new();
    for &i in model.angles.iter().chain(model.mrp_blocks.iter().flatten()) {
        if i >= model.m {
            return Err(err(format!(
                "declared coordinate index {i} is not a real coordinate (M = {})",
                model.m
            )));
        }
        if !seen.insert(i) {
            return Err(err(format!("coordinate index {i} is declared twice")));
        }
    }
    match crate::model::check_declarations(model).into_iter().next() {
        Some((_, message)) => Err(err(message)),
        None => Ok(()),
    }
}
#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// The fixture `tests/model_fixtures/<name>.toml`, lowered, and its generated code (with the
    /// lane kernels).
    pub(in crate::dynamics) fn fixture(name: &str) -> (SymbolicModel, Generated) {
        let path = format!(
            "{}/tests/model_fixtures/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let text = std::fs::read_to_string(&path).expect("a fixture");
        let model = crate::model::lower_model_str(&text, &path).expect("lowers");
        let opts = RustOptions {
            lanes: true,
            ..RustOptions::default()
        };
        let gen = generate_with(&model, &opts).expect("generates");
        (model, gen)
    }

    /// `code` without whitespace, so that a check does not depend on how prettyplease breaks
    /// lines.
    pub(in crate::dynamics) fn squashed(code: &str) -> String {
        code.chars().filter(|c| !c.is_whitespace()).collect()
    }

    /// The code of a model given as text (defaults, no lanes).
    fn generated(text: &str) -> Generated {
        let model = crate::model::lower_model_str(text, "inline.toml").expect("lowers");
        generate(&model).expect("generates")
    }

    /// A model of three free coordinates with these names.
    fn free3(names: [&str; 3]) -> String {
        let [a, b, c] = names;
        format!(
            "name = \"Free3\"\ncoords = [\"{a}\", \"{b}\", \"{c}\"]\n[dynamics]\n\
             kinetic_energy = \"0.5 * (der({a}) * der({a}) + der({b}) * der({b}) \
             + der({c}) * der({c}))\"\nforces = \"vec(-{a}, -{b}, -{c})\"\n"
        )
    }

    /// The coordinate comment holds up to 90 characters per line: names making it exactly 90
    /// stay on one line, one character more wraps the last item onto an indented line.
    #[test]
    fn the_coordinate_comment_wraps_after_90_characters() {
        let (a, b) = ("a".repeat(20), "b".repeat(20));
        let c = "c".repeat(18);
        let line = format!("Coordinates: q0 = {a}, q1 = {b}, q2 = {c}");
        assert_eq!(line.len(), 90);
        let gen = generated(&free3([&a, &b, &c]));
        assert!(
            gen.code.contains(&format!("// {line}\n")),
            "not on one line"
        );
        let c = "c".repeat(19);
        let gen = generated(&free3([&a, &b, &c]));
        let first = format!("// Coordinates: q0 = {a}, q1 = {b},\n");
        assert!(gen.code.contains(&first), "no wrapped first line");
        assert!(gen.code.contains(&format!("//     q2 = {c}\n")));
    }

    /// A padded model (M = 2 real coordinates in N = 3, M = 3 slots) names its fictitious slots.
    #[test]
    fn padded_models_name_their_fictitious_slots() {
        let text = "name = \"Padded\"\ncoords = [\"a\", \"b\"]\n[dynamics]\n\
                    kinetic_energy = \"0.5 * (der(a) * der(a) + der(b) * der(b))\"\n\
                    forces = \"vec(-a, -b)\"\n";
        let code = generated(text).code;
        assert!(code.contains("// Fictitious (padding, held at zero): q2\n"));
        assert!(code.contains("// qd = dq/dt (qd2 fictitious, zero)\n"));
        let code = generated(&free3(["a", "b", "c"])).code;
        assert!(!code.contains("Fictitious"));
        assert!(code.contains("// qd = dq/dt\n"));
    }

    /// A kernel takes the parameters it reads and no others (T of the rigid body reads jb, not
    /// tau or c), and the model type's `rhs` wraps its kernel with the pivot check.
    #[test]
    fn kernels_take_what_they_read_and_rhs_checks_the_pivots() {
        let (_, gen) = fixture("rigid_mrp");
        let code = squashed(&gen.code);
        assert!(
            code.contains("pubfnkinetic_energy(q:&[f64;3],qd:&[f64;3],par_jb:&[[f64;3];3])->f64{")
        );
        assert!(code.contains(
            "pubfnrhs(&self,_t:f64,y:&[f64;6],dydt:&mut[f64;6],)->::core::result::Result<(),\
             ::cayley_runtime::RhsError>{letmutpivots=[0.0;3];letout=rigid_mrp_kernels::rhs("
        ));
        assert!(code.contains("rigid_mrp_kernels::check_pivots(&pivots,&rigid_mrp_kernels::"));
    }

    /// N = 4: the closed form of A⁻¹ (`omega_from_qdot`, through the Hodge dual and the
    /// Pfaffian) inverts `qdot_from_omega` (Eq. 8) at a generic q (interpreted, 1e-13).
    #[test]
    fn omega_from_qdot_inverts_qdot_from_omega_for_n4() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../models/models/spacecraft.toml"
        );
        let text = std::fs::read_to_string(path).expect("spacecraft.toml");
        let model = crate::model::lower_model_str(&text, path).expect("lowers");
        assert_eq!(model.n, 4);
        let opts = RustOptions {
            jacobians: false,
            stm: false,
            table2: false,
            ..RustOptions::default()
        };
        let gen = generate_with(&model, &opts).expect("generates");
        let call = |name: &str, q: &[f64], v: &[f64]| -> Vec<f64> {
            let (p, spec, _) = gen
                .kernels
                .iter()
                .find(|(_, s, _)| s.name == name)
                .expect(name);
            let inputs: Vec<f64> = p
                .inputs()
                .iter()
                .map(|s| {
                    let (_, access) = spec.inputs.iter().find(|(x, _)| x == s).expect("input");
                    match access {
                        crate::emit::Access::Index { base, index } if base == "q" => q[*index],
                        crate::emit::Access::Index { index, .. } => v[*index],
                        a => panic!("{a:?}"),
                    }
                })
                .collect();
            p.eval_inputs_with(&inputs, false)
        };
        let q = [0.31, -0.17, 0.23, 0.12, -0.41, 0.27];
        let w = [0.5, -0.3, 0.8, -0.6, 0.2, 0.7];
        let qd = call("qdot_from_omega", &q, &w);
        let back = call("omega_from_qdot", &q, &qd);
        for (x, y) in back.iter().zip(&w) {
            assert!((x - y).abs() <= 1e-13, "{back:?} vs {w:?}");
        }
    }

    /// The generator sets the kernels' own emitter options whatever the caller's: the
    /// right-hand sides fused and the other kernels not, every kernel `pub` (the model type
    /// calls them from outside the kernel module), and no `allow` of their own (one on the
    /// module covers them).
    #[test]
    fn kernel_options_are_the_generators_own() {
        let (model, gen) = fixture("rigid_mrp");
        let other = RustOptions {
            fma: true,
            public: false,
            allow_lints: false,
            lanes: true,
            ..RustOptions::default()
        };
        let other = generate_with(&model, &other).expect("generates");
        for code in [&gen.code, &other.code] {
            assert!(code.contains("fn rhs_fused<F: ::cayley_runtime::fma::Fma>("));
            assert!(!code.contains("fn kinetic_energy_fused"));
            assert!(squashed(code)
                .contains("pubfnkinetic_energy(q:&[f64;3],qd:&[f64;3],par_jb:&[[f64;3];3])->f64{"));
        }
        let allows = |code: &str| code.matches("#[allow(").count();
        assert_eq!(allows(&gen.code), allows(&other.code));
        assert!(allows(&gen.code) <= 4, "{} allows", allows(&gen.code));
    }

    /// The tokens a proc-macro returns are the file's items, all of them.
    #[test]
    fn tokens_are_the_files_items() {
        let (_, gen) = fixture("rigid_mrp");
        let from_tokens = syn::parse2::<syn::File>(gen.tokens()).expect("tokens parse");
        let from_text = syn::parse_file(&gen.code).expect("code parses");
        assert!(from_text.items.len() > 5, "{} items", from_text.items.len());
        assert_eq!(from_tokens.items.len(), from_text.items.len());
        let consumed = syn::parse2::<syn::File>(gen.clone().into_tokens()).expect("parses");
        assert_eq!(consumed.items.len(), from_text.items.len());
    }

    /// The coordinate and velocity slots must hold the model's own symbols in order: swapped
    /// coordinates, or a coordinate in a velocity slot, are a dimension error.
    #[test]
    fn validate_checks_the_kind_and_the_index_of_every_slot() {
        let (model, _) = fixture("rigid_mrp");
        assert!(validate(&model).is_ok());
        let mut swapped = model.clone();
        swapped.q.swap(0, 1);
        assert!(
            matches!(validate(&swapped), Err(DynamicsError::Dimension { .. })),
            "swapped coordinates accepted"
        );
        let mut kind = model.clone();
        kind.qdot[0] = kind.q[0];
        assert!(
            matches!(validate(&kind), Err(DynamicsError::Dimension { .. })),
            "a coordinate as a velocity accepted"
        );
        // M real coordinates: at least one, at most the N(N−1)/2 slots.
        for m in [0, 4] {
            let mut bad = model.clone();
            bad.m = m;
            assert!(
                matches!(validate(&bad), Err(DynamicsError::Dimension { .. })),
                "M = {m} accepted"
            );
        }
    }

    /// What the file says of the model's coordinates, and the signatures that take time: the
    /// coordinates on one comment line when they fit, and `generalized_force(&self, t, q, …)`
    /// takes (here an unused) time like the right-hand sides.
    #[test]
    fn coordinates_line_and_the_time_argument() {
        let (_, gen) = fixture("rigid_mrp");
        assert!(
            gen.code
                .contains("// Coordinates: q0 = s1, q1 = s2, q2 = s3\n"),
            "no one-line coordinate comment"
        );
        assert!(squashed(&gen.code).contains("pubfngeneralized_force(&self,_t:f64,q:&[f64;3],"));
    }
}
