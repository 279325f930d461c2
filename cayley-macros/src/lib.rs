//! The `cayley_model!` proc-macro (entry points only; the work happens in `cayley-codegen`).
//!
//! The macro parses its body as a model (see the language reference in
//! `cayley_codegen::model`), validates it — collecting every mistake, each reported as a
//! `compile_error!` at the offending span before any code is generated — lowers it onto the
//! expression DAG and expands to the model's generated Cayley-form code.

use proc_macro::TokenStream;

/// Declares a mechanical model and expands to its specialized Cayley-form equations of motion.
///
/// ```ignore
/// cayley_model! {
///     /// Satellite with three momentum wheels (the paper's second example).
///     pub struct Wheels;
///     coords: [q1, q2, q3, th1, th2, th3];
///     params: { jb: Sym3, ja: f64, jt: f64 }
///     inputs: { u: Vec3, m_ext: Vec3 }
///     let q = vec3(q1, q2, q3);
///     let b = 2.0 / (1.0 + dot(q, q)) * (eye3() - skew(q));
///     let jp = jb + (ja + 2.0 * jt) * eye3();
///     mass_matrix: block([[b.t() * jp * b, ja * b.t()], [ja * b, ja * eye3()]]);
///     forces: concat(b.t() * m_ext, u);
/// }
/// ```
///
/// The items are those of the model language (`cayley_codegen::model`), plus four settings of
/// the generator that a build script would pass to the `Builder`:
///
/// - `max_instrs_per_fn: k;` (optional): the part size, the macro's
///   `Builder::max_instrs_per_fn`. A generated function longer than `k` statements is emitted as
///   parts of at most `k` statements (results identical bit for bit); `k` is an integer literal
///   from 1 to `cayley_codegen::model::MAX_PART_SIZE` (2000: longer functions crash rustc's
///   debug-info writer), default 1500. Anything else is an
///   error at the literal.
/// - `table2: false;` (optional, default `true`): the macro's `Builder::table2(false)`, leave
///   out the Table 2 route (`rhs_table2`, `momentum`, `generalized_force`, `gyroscopic`), most
///   of a large model's code. The value is a `bool` literal.
/// - `jacobians: false;` (optional, default `true`): `Builder::jacobians(false)`, no
///   `rhs_jacobian`, `lagrange_jacobian`, `rhs_param_jacobian` and no STM systems. For a large
///   model these are most of the expansion time (a 21-link chain: minutes with them, seconds
///   without).
/// - `stm: false;` (optional, default `true`): `Builder::stm(false)`, no `FooWithStm` and
///   `FooLagrangeWithStm` (the Jacobians stay).
///
/// The generated code refers to `::cayley_runtime`, so the calling crate depends on
/// `cayley-runtime`.
#[proc_macro]
pub fn cayley_model(input: TokenStream) -> TokenStream {
    cayley_codegen::compile::expand_macro(input.into()).into()
}
