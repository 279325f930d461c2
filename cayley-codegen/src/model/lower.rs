//! Validation and lowering: a [`ModelSource`] (either front end) becomes a [`SymbolicModel`] on
//! the expression DAG, or a list of every mistake with its location.
//!
//! Every value carries its shape (rows × columns; a scalar is 1 × 1, a vector n × 1) and what it
//! depends on (coordinates, velocities, inputs, time — with the location of the first use), so
//! shape errors point at the operation and dependency errors (a velocity in the mass matrix, an
//! input in K) point at the offending name, even through `let` bindings.

use std::collections::HashMap;

use crate::expr::{Graph, Id, Node, Symbol, SymbolKind};
use crate::linalg::Matrix;

use super::ast::{BinOp, Expr, ExprKind, Link, ModelSource, Name};
use super::builtins::{self, Arity, Builtin, Op};
use super::error::{line_col, Loc, ModelError};
use super::symbolic::{Decl, SymbolicModel};

/// Largest N accepted (M = 45 coordinates).
pub const MAX_N: usize = 10;

/// Primitive type names, which the generated code uses (a model type cannot take them).
const PRIMITIVES: &[&str] = &[
    "bool", "char", "str", "f32", "f64", "i8", "i16", "i32", "i64", "i128", "isize", "u8", "u16",
    "u32", "u64", "u128", "usize",
];

/// Names that cannot be declared (`t` is time, `pi` is π).
pub const RESERVED: &[&str] = &["t", "pi"];

/// The message for a `block` argument that is not rows of blocks.
const BLOCK_SHAPE: &str = "`block` takes rows of blocks: `block([[a, b], [c, d]])`";

/// What a value depends on (first use of each kind, for error messages).
#[derive(Clone, Copy, Debug, Default)]
struct Deps {
    coord: bool,
    velocity: Option<Loc>,
    input: Option<Loc>,
    time: Option<Loc>,
}

impl Deps {
    fn merge(self, o: Deps) -> Deps {
        Deps {
            coord: self.coord || o.coord,
            velocity: self.velocity.or(o.velocity),
            input: self.input.or(o.input),
            time: self.time.or(o.time),
        }
    }
}

/// A lowered value: a matrix of expressions (scalar = 1 × 1) and its dependencies.
#[derive(Clone, Debug)]
struct Val {
    m: Matrix,
    deps: Deps,
    /// `true` for a bare literal `0` (a zero block of inferred size inside `block`).
    bare_zero: bool,
}

impl Val {
    fn new(m: Matrix, deps: Deps) -> Self {
        Val {
            m,
            deps,
            bare_zero: false,
        }
    }
    fn is_scalar(&self) -> bool {
        self.m.rows() == 1 && self.m.cols() == 1
    }
    fn is_vector(&self) -> bool {
        self.m.cols() == 1
    }
    fn scalar(&self) -> Id {
        self.m.at(0)
    }
}

/// Human name of a shape, as in declarations: `f64`, `Vec3`, `Mat3`, `Mat2x3`.
fn shape_name(rows: usize, cols: usize) -> String {
    match (rows, cols) {
        (1, 1) => "a scalar".into(),
        (n, 1) => format!("Vec{n}"),
        (r, c) if r == c => format!("Mat{r}"),
        (r, c) => format!("Mat{r}x{c}"),
    }
}

fn shape_of(v: &Val) -> String {
    shape_name(v.m.rows(), v.m.cols())
}

#[derive(Clone, Debug)]
enum Binding {
    Coord(usize),
    /// A parameter: index into `params`, and whether it is a symmetric `SymK` matrix.
    Param(usize, bool),
    Input(usize, bool),
    Let(Val),
    /// A name whose definition failed (already reported): uses are silently invalid.
    Poisoned,
}

/// The receiver of a method call, lowered (`None` after an error) before the call.
struct Recv {
    val: Option<Val>,
    loc: Loc,
}

/// The lowered value arguments of a call (the receiver first), for the checks of its function.
struct Args<'a> {
    /// The function's name.
    f: &'static str,
    /// The whole call.
    eloc: Loc,
    /// The arguments.
    vals: &'a [Val],
    /// Their locations.
    locs: &'a [Loc],
}

/// The lowered outputs of a model (`None` where missing or wrong, already reported).
struct Outputs {
    /// T(q, q̇), when given as `kinetic_energy`.
    energy: Option<Id>,
    /// J(q), M × M.
    j: Option<Matrix>,
    /// K(q), M × 1.
    k: Option<Matrix>,
    /// T0(q), 1 × 1.
    t0: Option<Matrix>,
    /// f, M × 1.
    f: Option<Matrix>,
}

/// What the model's type is besides its equations.
struct Header {
    name: String,
    n: usize,
    m: usize,
    angles: Vec<usize>,
    mrp_blocks: Vec<[usize; 3]>,
}

struct Lowerer<'s> {
    g: Graph,
    src: &'s ModelSource,
    /// The model file's text, for the positions named in messages (`None` for the macro).
    text: Option<&'s str>,
    /// The `let` being lowered (index into `src.lets`), `None` outside the `let`s.
    current_let: Option<usize>,
    /// The `let` values lowered so far, in definition order (for [`SymbolicModel::lets`]).
    let_values: Vec<(String, Matrix)>,
    errors: Vec<ModelError>,
    env: HashMap<String, (Binding, Loc)>,
    params: Vec<Decl>,
    inputs: Vec<Decl>,
    q: Vec<Id>,
    qdot: Vec<Id>,
    t: Id,
}

/// Lower a model, collecting every error (after the front end's own errors `prior`); `text` is
/// the model file's text (`None` for the macro), which positions in messages refer to.
pub fn lower(
    src: &ModelSource,
    prior: Vec<ModelError>,
    text: Option<&str>,
) -> Result<SymbolicModel, Vec<ModelError>> {
    let mut g = Graph::new();
    let t = g.sym(SymbolKind::Time, "t", 0);
    let mut lw = Lowerer {
        g,
        src,
        text,
        current_let: None,
        let_values: Vec::new(),
        errors: prior,
        env: HashMap::new(),
        params: Vec::new(),
        inputs: Vec::new(),
        q: Vec::new(),
        qdot: Vec::new(),
        t,
    };
    let out = lw.run();
    if let (true, Some(model)) = (lw.errors.is_empty(), &out) {
        lw.errors = super::decl::check_located(model, src);
    }
    if lw.errors.is_empty() {
        out.ok_or_else(Vec::new)
    } else {
        Err(lw.errors)
    }
}

/// The model's docs followed by the note on `SymK` parameters, if any.
fn model_docs(src: &ModelSource) -> Vec<String> {
    let mut docs = src.docs.clone();
    let symmetric: Vec<String> = src
        .params
        .iter()
        .chain(&src.inputs)
        .filter(|d| d.symmetric)
        .map(|d| format!("`{}`", d.name.text))
        .collect();
    if !symmetric.is_empty() {
        if !docs.is_empty() {
            docs.push(String::new());
        }
        let (s, verb) = if symmetric.len() == 1 {
            ("", "is a symmetric matrix")
        } else {
            ("s", "are symmetric matrices")
        };
        docs.push(format!(
            "Parameter{s} {} {verb} (declared `SymK`): only the upper triangle is read.",
            symmetric.join(", ")
        ));
    }
    docs
}

fn tri(n: usize) -> usize {
    n * n.saturating_sub(1) / 2
}

impl Lowerer<'_> {
    fn err(&mut self, loc: Loc, msg: impl Into<String>) {
        self.errors.push(ModelError::new(loc, msg));
    }

    /// Validate a declared name and add it to the environment.
    fn declare(&mut self, name: &Name, what: &str, b: Binding) {
        if !self.valid_name(name, what) {
            self.env
                .insert(name.text.clone(), (Binding::Poisoned, name.loc));
            return;
        }
        if let Some((prev, _)) = self.env.get(&name.text) {
            let kind = match prev {
                Binding::Coord(_) => "a coordinate",
                Binding::Param(..) => "a parameter",
                Binding::Input(..) => "an input",
                Binding::Let(_) | Binding::Poisoned => "a `let` binding",
            };
            self.err(
                name.loc,
                format!("duplicate name `{}`: it is already {kind}", name.text),
            );
            return;
        }
        self.env.insert(name.text.clone(), (b, name.loc));
    }

    fn valid_name(&mut self, name: &Name, what: &str) -> bool {
        let t = &name.text;
        if t.starts_with("r#") {
            self.err(
                name.loc,
                format!("raw identifiers are not allowed as {what} names"),
            );
            false
        } else if t == "_" || t.starts_with("__") {
            self.err(name.loc, format!("`{t}` is not allowed as a {what} name"));
            false
        } else if RESERVED.contains(&t.as_str()) {
            let why = if t == "t" { "time" } else { "π" };
            self.err(
                name.loc,
                format!("`{t}` is reserved (it is {why}); choose another {what} name"),
            );
            false
        } else {
            true
        }
    }

    fn run(&mut self) -> Option<SymbolicModel> {
        let name = self.model_name();
        let m = self.coordinates();
        let (angles, mrp_blocks) = super::decl::resolve(self.src, &mut self.errors);
        let n = self.dimension(m);
        let mp = n.map_or(m, tri);
        self.q = (0..mp)
            .map(|i| self.g.sym(SymbolKind::Coord, "q", i as u32))
            .collect();
        self.qdot = (0..mp)
            .map(|i| self.g.sym(SymbolKind::Velocity, "qd", i as u32))
            .collect();
        self.declarations();
        self.lets();
        let mut out = self.outputs(m);
        if !self.errors.is_empty() {
            return None;
        }
        let (name, n, j, f) = (name?, n?, out.j.take()?, out.f.take()?);
        let header = Header {
            name,
            n,
            m,
            angles,
            mrp_blocks,
        };
        Some(self.assemble(header, j, f, out))
    }

    /// The type name (checked), `None` when missing.
    fn model_name(&mut self) -> Option<String> {
        let src = self.src;
        match &src.name {
            Some(n) => {
                if n.text.starts_with("r#") || n.text == "_" {
                    self.err(n.loc, "the model type needs a plain identifier as its name");
                } else if PRIMITIVES.contains(&n.text.as_str()) {
                    self.err(
                        n.loc,
                        format!(
                            "`{}` is a primitive type: a model type of that name would shadow it",
                            n.text
                        ),
                    );
                }
                Some(n.text.clone())
            }
            None => {
                if !matches!(src.loc, Loc::File(..)) {
                    self.err(src.loc, "missing `pub struct Name;` (the type to generate)");
                }
                None
            }
        }
    }

    /// Declares the coordinates; returns M (0 when they are missing or empty).
    fn coordinates(&mut self) -> usize {
        let src = self.src;
        match &src.coords {
            None if src.failed.iter().any(|f| f == "coords") => 0,
            None => {
                self.err(
                    src.loc,
                    "missing `coords: [...]` (the generalized coordinates)",
                );
                0
            }
            Some((names, loc)) if names.is_empty() => {
                self.err(
                    *loc,
                    "`coords` is empty: a model needs at least one coordinate",
                );
                0
            }
            Some((names, _)) => {
                for (i, c) in names.iter().enumerate() {
                    self.declare(c, "coordinate", Binding::Coord(i));
                }
                names.len()
            }
        }
    }

    /// N: the declared `n` (checked against M) or the smallest with N(N−1)/2 ≥ M.
    fn dimension(&mut self, m: usize) -> Option<usize> {
        let src = self.src;
        let smallest = (2..=MAX_N).find(|&k| tri(k) >= m);
        let Some((v, loc)) = src.n else {
            if m == 0 {
                return None;
            }
            if smallest.is_none() {
                let loc = src.coords.as_ref().map_or(src.loc, |c| c.1);
                self.err(
                    loc,
                    format!(
                        "too many coordinates: {m} > {} (N at most {MAX_N})",
                        tri(MAX_N)
                    ),
                );
            }
            return smallest;
        };
        if v < 2 {
            self.err(loc, format!("`n` must be at least 2, found {v}"));
            None
        } else if v > MAX_N as i128 {
            self.err(loc, format!("`n` = {v} is too large (at most {MAX_N})"));
            None
        } else if m > 0 && tri(v as usize) < m {
            let hint = smallest.map_or(String::new(), |k| {
                format!("; the smallest N for M = {m} is {k}")
            });
            self.err(
                loc,
                format!(
                    "N = {v} is too small: N(N−1)/2 = {} < M = {m} coordinates{hint}",
                    tri(v as usize)
                ),
            );
            None
        } else {
            Some(v as usize)
        }
    }

    /// Declares the parameters and inputs, in order.
    fn declarations(&mut self) {
        let src = self.src;
        for (is_param, list) in [(true, &src.params), (false, &src.inputs)] {
            for d in list {
                let (what, b) = if is_param {
                    ("parameter", Binding::Param(self.params.len(), d.symmetric))
                } else {
                    ("input", Binding::Input(self.inputs.len(), d.symmetric))
                };
                let before = self.env.len();
                self.declare(&d.name, what, b);
                let added = self.env.len() > before;
                if let (true, Some(shape)) = (added, d.shape) {
                    let decl = Decl {
                        name: d.name.text.clone(),
                        shape,
                    };
                    if is_param {
                        self.params.push(decl);
                    } else {
                        self.inputs.push(decl);
                    }
                } else if added {
                    // Invalid shape (already reported): uses are silently invalid.
                    self.env
                        .insert(d.name.text.clone(), (Binding::Poisoned, d.name.loc));
                }
            }
        }
    }

    /// Lowers the `let` bindings, in order. Names whose definition failed to parse are poisoned
    /// up front (marked by an unknown location) so that their uses are not reported again.
    fn lets(&mut self) {
        let src = self.src;
        for name in &src.failed {
            if !self.env.contains_key(name) {
                self.env
                    .insert(name.clone(), (Binding::Poisoned, Loc::Unknown));
            }
        }
        for (i, (name, e)) in src.lets.iter().enumerate() {
            self.current_let = Some(i);
            let v = self.expr(e);
            if matches!(
                self.env.get(&name.text),
                Some((Binding::Poisoned, Loc::Unknown))
            ) {
                self.env.remove(&name.text);
            }
            if let Some(v) = &v {
                self.let_values.push((name.text.clone(), v.m.clone()));
            }
            let b = v.map_or(Binding::Poisoned, Binding::Let);
            self.declare(name, "`let`", b);
        }
        self.current_let = None;
    }

    /// The outputs: T, or J, K and T0 (J, K and T0 derived from T when it is given), and f.
    fn outputs(&mut self, m: usize) -> Outputs {
        let src = self.src;
        let missing = |k: &str| !src.failed.iter().any(|f| f == k);
        let energy = self.energy();
        let j = match &src.mass_matrix {
            Some(e) => self.output(e, "mass_matrix", m, m, Output::Configuration),
            None if src.kinetic_energy.is_some() => None,
            None => {
                if missing("mass_matrix") && missing("kinetic_energy") {
                    self.err(
                        src.loc,
                        "missing `mass_matrix: ...` (J(q), one row and column per coordinate) or \
                         `kinetic_energy: ...` (T(q, q̇))",
                    );
                }
                None
            }
        };
        let k = src
            .gyroscopic
            .as_ref()
            .and_then(|e| self.output(e, "gyroscopic", m, 1, Output::Configuration));
        let t0 = src
            .t0
            .as_ref()
            .and_then(|e| self.output(e, "t0", 1, 1, Output::Configuration));
        let f = match &src.forces {
            Some(e) => self.output(e, "forces", m, 1, Output::Forces),
            None => {
                if missing("forces") {
                    self.err(
                        src.loc,
                        "missing `forces: ...` (the generalized forces, one per coordinate)",
                    );
                }
                None
            }
        };
        // J, K and T0 from T: the Hessian, the gradient at q̇ = 0 and the value at q̇ = 0 (exact,
        // T being quadratic in q̇).
        let (j, k, t0) = match energy {
            Some(t) if self.errors.is_empty() && m > 0 => {
                let (j, k, t0) = split_energy(&mut self.g, t, &self.qdot[..m]);
                (Some(j), Some(k), Some(Matrix::from_vec(1, 1, vec![t0])))
            }
            _ => (j, k, t0),
        };
        // (Without coordinates J's size was not checked: only a square J is tested for symmetry.)
        let jloc = src.mass_matrix.as_ref().map_or(src.loc, |e| e.loc);
        let j = j
            .filter(|j| j.rows() == j.cols())
            .and_then(|j| self.symmetric(j, jloc));
        Outputs {
            energy,
            j,
            k,
            t0,
            f,
        }
    }

    /// The kinetic energy T(q, q̇), if given: a scalar, quadratic in the velocities, and not
    /// given together with J, K or T0.
    fn energy(&mut self) -> Option<Id> {
        let src = self.src;
        let e = src.kinetic_energy.as_ref()?;
        let energy = self
            .output(e, "kinetic_energy", 1, 1, Output::Energy)
            .map(|v| v.at(0));
        for (key, given) in [
            ("mass_matrix", src.mass_matrix.as_ref()),
            ("gyroscopic", src.gyroscopic.as_ref()),
            ("t0", src.t0.as_ref()),
        ] {
            if let Some(other) = given {
                self.err(
                    other.loc,
                    format!(
                        "`{key}` given together with `kinetic_energy`: give either T(q, q̇) as \
                         `kinetic_energy`, or J, K and T0 as `mass_matrix`, `gyroscopic`, `t0`"
                    ),
                );
            }
        }
        if let Some(Err(l)) = energy.map(|t| velocity_degree(&self.g, t)) {
            let what = match l {
                NotQuadratic::Degree(d) => format!("it has terms of degree {d}"),
                NotQuadratic::Function => {
                    "a velocity appears inside a function, a division or a negative power"
                        .to_string()
                }
            };
            self.err(
                e.loc,
                format!(
                    "`kinetic_energy` must be a polynomial of degree at most 2 in the \
                     velocities (T = ½ q̇ᵀJ(q)q̇ + q̇ᵀK(q) + T0(q)), but {what}"
                ),
            );
        }
        energy
    }

    /// The lowered model: defaults for K and T0, the fictitious coordinates padded in, the docs
    /// and notes.
    fn assemble(&mut self, h: Header, j: Matrix, f: Matrix, out: Outputs) -> SymbolicModel {
        let src = self.src;
        let (m, n) = (h.m, h.n);
        let mp = tri(n);
        let g = &mut self.g;
        let k = out.k.unwrap_or_else(|| Matrix::zeros(g, m, 1));
        let t0 = out.t0.map_or_else(|| g.zero(), |v| v.at(0));
        // The fictitious coordinates have unit mass: ½ q̇ᵢ² each in T.
        let energy = out.energy.map(|t| {
            let mut terms = vec![(t, 1.0)];
            for &qd in &self.qdot[m..mp] {
                let sq = g.powi(qd, 2);
                terms.push((sq, 0.5));
            }
            g.linear_combination(0.0, &terms)
        });
        let (j, k, f) = pad(g, m, mp, j, k, f);
        let mut docs = model_docs(src);
        let mut notes = Vec::new();
        if mp > m {
            let note = padding_note(m, n, mp);
            if !docs.is_empty() {
                docs.push(String::new());
            }
            docs.push(note.clone());
            notes.push(note);
        }
        SymbolicModel {
            name: h.name,
            vis: src.vis,
            docs,
            m,
            n,
            coords: src
                .coords
                .as_ref()
                .map(|c| c.0.iter().map(|n| n.text.clone()).collect())
                .unwrap_or_default(),
            params: std::mem::take(&mut self.params),
            inputs: std::mem::take(&mut self.inputs),
            graph: std::mem::take(&mut self.g),
            q: std::mem::take(&mut self.q),
            qdot: std::mem::take(&mut self.qdot),
            t: self.t,
            j,
            k,
            t0,
            energy,
            f,
            lets: std::mem::take(&mut self.let_values),
            notes,
            angles: h.angles,
            mrp_blocks: h.mrp_blocks,
        }
    }

    /// Lower an output item, checking its shape and dependencies.
    fn output(
        &mut self,
        e: &Expr,
        key: &str,
        rows: usize,
        cols: usize,
        kind: Output,
    ) -> Option<Matrix> {
        let v = self.expr(e)?;
        let mut ok = true;
        // Without coordinates (already reported) the expected size is unknown.
        if rows > 0 && (v.m.rows() != rows || v.m.cols() != cols) {
            let want = match key {
                "mass_matrix" => {
                    format!("{rows}×{rows} (one row and column per coordinate, M = {rows})")
                }
                "t0" | "kinetic_energy" => "a scalar".to_string(),
                _ => format!("a vector of length M = {rows} (one entry per coordinate)"),
            };
            self.err(
                e.loc,
                format!("`{key}` must be {want}, found {}", shape_of(&v)),
            );
            ok = false;
        }
        if kind != Output::Forces {
            let what = match key {
                "mass_matrix" => "the mass matrix J",
                "t0" => "T0",
                "kinetic_energy" => "the kinetic energy T",
                _ => "K",
            };
            let deps = if kind == Output::Energy {
                "the coordinates, velocities and parameters"
            } else {
                "the coordinates and parameters"
            };
            if let (Output::Configuration, Some(l)) = (kind, v.deps.velocity) {
                self.err(
                    l,
                    format!("`{key}` uses a velocity, but {what} must depend on {deps} only"),
                );
                ok = false;
            }
            if let Some(l) = v.deps.input {
                self.err(l, format!("`{key}` uses an input, but {what} must depend on {deps} only (inputs belong in `forces`)"));
                ok = false;
            }
            if let Some(l) = v.deps.time {
                self.err(
                    l,
                    format!("`{key}` uses the time `t`, but {what} must depend on {deps} only"),
                );
                ok = false;
            }
        }
        ok.then_some(v.m)
    }

    /// Check that J is symmetric (numerically, at pseudo-random points) and make it exactly
    /// symmetric by using its upper triangle for both halves.
    fn symmetric(&mut self, j: Matrix, loc: Loc) -> Option<Matrix> {
        let n = j.rows();
        for vals in self.g.sample_points(j.data(), 3, 0x9E37_79B9_7F4A_7C15) {
            let env = |s: &Symbol| vals.get(s).copied().unwrap_or(0.5);
            for r in 0..n {
                for c in r + 1..n {
                    let (a, b) = (
                        self.g.eval(j.get(r, c), &env),
                        self.g.eval(j.get(c, r), &env),
                    );
                    if a.is_finite()
                        && b.is_finite()
                        && (a - b).abs() > 1e-9 * (1.0 + a.abs().max(b.abs()))
                    {
                        self.err(
                            loc,
                            format!(
                                "`mass_matrix` is not symmetric: entry ({r}, {c}) differs from ({c}, {r}); \
                                 declare symmetric matrix parameters (inertias) as `SymK`, e.g. `Sym3`"
                            ),
                        );
                        return None;
                    }
                }
            }
        }
        Some(Matrix::from_fn(n, n, |r, c| j.get(r.min(c), r.max(c))))
    }

    fn num(&mut self, v: f64) -> Val {
        let id = self.g.num(v);
        Val::new(Matrix::from_vec(1, 1, vec![id]), Deps::default())
    }

    fn scalar(&mut self, id: Id, deps: Deps) -> Val {
        Val::new(Matrix::from_vec(1, 1, vec![id]), deps)
    }

    /// Lower an expression; `None` after reporting an error.
    ///
    /// Chains (sums, products, runs of minus signs, postfix chains) are folded in loops, left to
    /// right, exactly as their nested binary form would be: the recursion depth is the AST's
    /// depth, which the parser bounds by the nesting of groups.
    fn expr(&mut self, e: &Expr) -> Option<Val> {
        match &e.kind {
            ExprKind::Lit { value, .. } => {
                let mut v = self.num(*value);
                v.bare_zero = *value == 0.0;
                Some(v)
            }
            ExprKind::Name(n) => self.name(n, e.loc),
            ExprKind::Neg(count, a) => {
                let a = self.expr(a)?;
                let mut m = a.m;
                for _ in 0..*count {
                    m = m.neg(&mut self.g);
                }
                Some(Val::new(m, a.deps))
            }
            ExprKind::Chain(first, rest) => {
                let mut acc = self.expr(first);
                for (op, x) in rest {
                    let b = self.expr(x);
                    acc = match (acc, b) {
                        (Some(a), Some(b)) => self.binary(*op, a, b, first.loc.to(x.loc)),
                        _ => None,
                    };
                }
                acc
            }
            ExprKind::Call(f, args) => self.call(&f.text, f.loc, args, None, e.loc),
            ExprKind::Postfix(base, links) => self.postfix(base, links),
            ExprKind::Array(_) => {
                self.err(
                    e.loc,
                    "arrays are only allowed inside `block([[...], [...]])`",
                );
                None
            }
        }
    }

    /// A postfix chain, left to right. As in the nested form `((base.f()).g())`, an unsupported
    /// method hides everything before it (only links after the last such one are checked).
    fn postfix(&mut self, base: &Expr, links: &[Link]) -> Option<Val> {
        let supported = |l: &Link| match l {
            Link::Method(f, ..) => builtins::method(&f.text).is_some(),
            Link::Index(..) => true,
        };
        let bad = links.iter().rposition(|l| !supported(l));
        let (mut cur, from) = match bad {
            Some(i) => {
                if let Link::Method(f, ..) = &links[i] {
                    let hint = builtins::hint(builtins::method_alias(&f.text));
                    self.err(f.loc, format!("unsupported method `.{}()`{hint}", f.text));
                }
                (None, i + 1)
            }
            None => (self.expr(base), 0),
        };
        let mut prev = if from == 0 {
            base.loc
        } else {
            base.loc.to(links[from - 1].end())
        };
        for l in &links[from..] {
            let loc = base.loc.to(l.end());
            cur = match l {
                Link::Index(idx, _) => match cur {
                    Some(v) => self.index(v, idx, loc),
                    None => None,
                },
                Link::Method(f, args, _) => {
                    let recv = Recv {
                        val: cur,
                        loc: prev,
                    };
                    let name = builtins::method(&f.text).map_or("", |b| b.name);
                    self.call(name, f.loc, args, Some(recv), loc)
                }
            };
            prev = loc;
        }
        cur
    }

    fn name(&mut self, n: &str, loc: Loc) -> Option<Val> {
        if n == "t" {
            let t = self.t;
            return Some(self.scalar(
                t,
                Deps {
                    time: Some(loc),
                    ..Deps::default()
                },
            ));
        }
        if n == "pi" {
            return Some(self.num(std::f64::consts::PI));
        }
        let Some((b, _)) = self.env.get(n).cloned() else {
            self.unknown_name(n, loc);
            return None;
        };
        match b {
            Binding::Coord(i) => {
                let id = self.q[i];
                Some(self.scalar(
                    id,
                    Deps {
                        coord: true,
                        ..Deps::default()
                    },
                ))
            }
            Binding::Param(i, sym) | Binding::Input(i, sym) => {
                let is_param = matches!(b, Binding::Param(..));
                let d = if is_param {
                    self.params[i].clone()
                } else {
                    self.inputs[i].clone()
                };
                let kind = if is_param {
                    SymbolKind::Param
                } else {
                    SymbolKind::Input
                };
                let (r, c) = d.shape.dims();
                let g = &mut self.g;
                // A symmetric matrix reads its upper triangle only.
                let m = Matrix::from_fn(r, c, |i, j| {
                    let (i, j) = if sym { (i.min(j), i.max(j)) } else { (i, j) };
                    g.sym(kind, &d.name, (i * c + j) as u32)
                });
                let deps = if is_param {
                    Deps::default()
                } else {
                    Deps {
                        input: Some(loc),
                        ..Deps::default()
                    }
                };
                Some(Val::new(m, deps))
            }
            Binding::Let(v) => Some(Val {
                bare_zero: false,
                ..v
            }),
            Binding::Poisoned => None,
        }
    }

    /// Reports the unknown name `n` at `loc`, saying why when it is a `let` defined later (or the
    /// one being defined) or a function, or suggesting a close name.
    fn unknown_name(&mut self, n: &str, loc: Loc) {
        // After a declaration list failed to parse, an unknown name is likely one of its.
        let src = self.src;
        if src.failed.iter().any(|f| f == "params" || f == "inputs") {
            return;
        }
        let rule = "a `let` can only use the names defined before it";
        let later = self.current_let.and_then(|cur| {
            (cur..src.lets.len())
                .find(|&i| src.lets[i].0.text == n)
                .map(|i| (i == cur, src.lets[i].0.loc))
        });
        let why = match later {
            Some((true, _)) => format!(": it is the `let` being defined; {rule}"),
            Some((false, at)) => match self.position(at) {
                Some(p) => format!(": it is a `let` defined later, at {p}; {rule}"),
                None => format!(": it is a `let` defined later; {rule}"),
            },
            None if builtins::lookup(n).is_some() => {
                format!("; `{n}` is a function: call it as `{n}(...)`")
            }
            None => closest(n, self.env.keys().map(String::as_str))
                .map_or(String::new(), |c| format!("; did you mean `{c}`?")),
        };
        self.err(loc, format!("unknown name `{n}`{why}"));
    }

    /// `line:column` of a location (1-based, as compilers print them), when known.
    fn position(&self, loc: Loc) -> Option<String> {
        match loc {
            Loc::Tokens(a, _) => {
                let s = a.start();
                (s.line > 0).then(|| format!("{}:{}", s.line, s.column + 1))
            }
            Loc::File(start, _) => self.text.map(|t| {
                let lc = line_col(t, start);
                format!("{}:{}", lc.line, lc.column)
            }),
            Loc::Unknown => None,
        }
    }

    fn binary(&mut self, op: BinOp, a: Val, b: Val, eloc: Loc) -> Option<Val> {
        let deps = a.deps.merge(b.deps);
        let g = &mut self.g;
        let (ar, ac, br, bc) = (a.m.rows(), a.m.cols(), b.m.rows(), b.m.cols());
        let m = match op {
            BinOp::Add | BinOp::Sub => {
                if (ar, ac) != (br, bc) {
                    let verb = if op == BinOp::Add { "add" } else { "subtract" };
                    let (x, y) = (shape_of(&a), shape_of(&b));
                    let prep = if op == BinOp::Add { "to" } else { "from" };
                    self.err(
                        eloc,
                        format!(
                            "cannot {verb} {y} {prep} {x}: both sides must have the same shape"
                        ),
                    );
                    return None;
                }
                if op == BinOp::Add {
                    a.m.add(g, &b.m)
                } else {
                    a.m.sub(g, &b.m)
                }
            }
            BinOp::Mul => {
                if a.is_scalar() {
                    b.m.scale(g, a.scalar())
                } else if b.is_scalar() {
                    a.m.scale(g, b.scalar())
                } else if ac == br {
                    a.m.matmul(g, &b.m)
                } else {
                    let hint = if ac == 1 && bc == 1 && ar == br {
                        "; for vectors use `dot(a, b)`, `cross(a, b)` or `outer(a, b)`"
                    } else {
                        ""
                    };
                    self.err(
                        eloc,
                        format!(
                            "cannot multiply {} by {}: the inner dimensions {ac} and {br} differ{hint}",
                            shape_of(&a),
                            shape_of(&b)
                        ),
                    );
                    return None;
                }
            }
            BinOp::Div => {
                if !b.is_scalar() {
                    self.err(eloc, format!("cannot divide by {}: the divisor must be a scalar (use `inv(m)` for matrices)", shape_of(&b)));
                    return None;
                }
                if g.is_zero(b.scalar()) {
                    self.err(eloc, "division by zero");
                    return None;
                }
                let r = g.recip(b.scalar());
                a.m.scale(g, r)
            }
        };
        Some(Val::new(m, deps))
    }

    fn index(&mut self, v: Val, idx: &[Expr], eloc: Loc) -> Option<Val> {
        let mut ix = Vec::new();
        for i in idx {
            match &i.kind {
                ExprKind::Lit { int: Some(d), .. } => match d.parse::<usize>() {
                    Ok(k) => ix.push(k),
                    Err(_) => {
                        self.err(i.loc, "index out of range");
                        return None;
                    }
                },
                _ => {
                    self.err(
                        i.loc,
                        "indices must be integer literals (0-based), like `v[0]` or `m[(1, 2)]`",
                    );
                    return None;
                }
            }
        }
        let (r, c) = (v.m.rows(), v.m.cols());
        // A scalar is a `Vec1` and a `Mat1` too: `x[0]` and `x[(0, 0)]` are `x`.
        let id = match ix.as_slice() {
            [k] if c == 1 => {
                if *k >= r {
                    let what = if r == 1 {
                        "a scalar or Vec1".to_string()
                    } else {
                        shape_of(&v)
                    };
                    self.err(
                        idx[0].loc,
                        format!(
                            "index {k} is out of range for {what} (0-based, at most {})",
                            r - 1
                        ),
                    );
                    return None;
                }
                v.m.at(*k)
            }
            [_] => {
                self.err(
                    eloc,
                    format!(
                        "index a matrix with a pair: `m[(i, j)]` ({} is not a vector)",
                        shape_of(&v)
                    ),
                );
                return None;
            }
            [i, j] => {
                if *i >= r || *j >= c {
                    self.err(
                        eloc,
                        format!(
                            "index ({i}, {j}) is out of range for {} (0-based)",
                            shape_of(&v)
                        ),
                    );
                    return None;
                }
                v.m.get(*i, *j)
            }
            _ => {
                self.err(
                    eloc,
                    "use one index for a vector (`v[i]`) or a pair for a matrix (`m[(i, j)]`)",
                );
                return None;
            }
        };
        Some(self.scalar(id, v.deps))
    }

    fn int_arg(&mut self, a: &Expr, what: &str) -> Option<i128> {
        match &a.kind {
            ExprKind::Lit { int: Some(d), .. } => match d.parse::<i128>() {
                Ok(v) => Some(v),
                Err(_) => {
                    self.err(a.loc, format!("{what}: integer overflow"));
                    None
                }
            },
            ExprKind::Neg(1, inner) => match &inner.kind {
                ExprKind::Lit { int: Some(d), .. } => match d.parse::<i128>() {
                    Ok(v) => Some(-v),
                    Err(_) => {
                        self.err(a.loc, format!("{what}: integer overflow"));
                        None
                    }
                },
                _ => {
                    self.err(a.loc, format!("{what} must be an integer literal"));
                    None
                }
            },
            _ => {
                self.err(a.loc, format!("{what} must be an integer literal"));
                None
            }
        }
    }

    fn dim_arg(&mut self, a: &Expr, f: &str) -> Option<usize> {
        let v = self.int_arg(a, &format!("the size in `{f}`"))?;
        if !(1..=64).contains(&v) {
            self.err(
                a.loc,
                format!("the size in `{f}` must be between 1 and 64, found {v}"),
            );
            return None;
        }
        Some(v as usize)
    }

    /// Whether `got` arguments suit the built-in `b` (a method's receiver counted in `got`, but
    /// not in the message); reports the mismatch at `floc`.
    fn arity(&mut self, b: &Builtin, floc: Loc, got: usize, method: bool) -> bool {
        let f = b.name;
        let want = match b.arity {
            Arity::Exactly(want) if want.contains(&got) => return true,
            Arity::Exactly(want) => want,
            Arity::AtLeastOne(_) if got > 0 => return true,
            Arity::AtLeastOne(noun) => {
                self.err(floc, format!("`{f}` needs at least one {noun}"));
                return false;
            }
        };
        let skip = usize::from(method);
        let w: Vec<String> = want.iter().map(|w| (w - skip).to_string()).collect();
        let plural = if w.len() == 1 && w[0] == "1" { "" } else { "s" };
        self.err(
            floc,
            format!(
                "`{f}` takes {} argument{plural}, found {}",
                w.join(" or "),
                got - skip
            ),
        );
        false
    }

    /// A call of `f` (at `floc`) on `args`, after the receiver `recv` for a method call;
    /// `eloc` is the whole call's location.
    fn call(
        &mut self,
        f: &str,
        floc: Loc,
        args: &[Expr],
        recv: Option<Recv>,
        eloc: Loc,
    ) -> Option<Val> {
        let Some(b) = builtins::lookup(f) else {
            let h = match builtins::hint(f) {
                "" => closest(f, builtins::names())
                    .map_or(String::new(), |c| format!("; did you mean `{c}`?")),
                h => h.to_string(),
            };
            self.err(floc, format!("unknown function `{f}`{h}"));
            return None;
        };
        let method = recv.is_some();
        let n = args.len() + usize::from(method);
        // The location of every argument, the receiver first.
        let locs: Vec<Loc> = recv
            .as_ref()
            .map(|r| r.loc)
            .into_iter()
            .chain(args.iter().map(|a| a.loc))
            .collect();
        if !b.op.takes_values() {
            if !self.arity(b, floc, n, method) {
                return None;
            }
            return self.special(b.op, args, recv, &locs, eloc);
        }
        let vals = self.values(recv, args)?;
        if !self.arity(b, floc, n, method) {
            return None;
        }
        let deps = vals.iter().fold(Deps::default(), |d, v| d.merge(v.deps));
        let a = Args {
            f: b.name,
            eloc,
            vals: &vals,
            locs: &locs,
        };
        let m = self.apply(b.op, &a)?;
        Some(Val::new(m, deps))
    }

    /// A built-in whose arguments are not all values (sizes, an integer exponent, rows of
    /// blocks, an expression to differentiate), its argument count checked.
    fn special(
        &mut self,
        op: Op,
        args: &[Expr],
        recv: Option<Recv>,
        locs: &[Loc],
        eloc: Loc,
    ) -> Option<Val> {
        let m = match op {
            Op::Eye3 => Matrix::identity(&mut self.g, 3),
            Op::Eye => {
                let k = self.dim_arg(&args[0], "eye")?;
                Matrix::identity(&mut self.g, k)
            }
            Op::Zeros => {
                let r = self.dim_arg(&args[0], "zeros");
                let c = match args.get(1) {
                    Some(a) => self.dim_arg(a, "zeros"),
                    None => Some(1),
                };
                Matrix::zeros(&mut self.g, r?, c?)
            }
            Op::Powi => return self.powi(args, recv, locs, eloc),
            Op::Block => return self.block(&args[0], eloc),
            Op::Der => return self.der(&args[0], eloc),
            // The value functions are lowered by `apply`.
            _ => return None,
        };
        Some(Val::new(m, Deps::default()))
    }

    /// `powi(x, k)` / `x.powi(k)`: `k` an integer literal that fits an i32, `x` a scalar.
    fn powi(&mut self, args: &[Expr], recv: Option<Recv>, locs: &[Loc], eloc: Loc) -> Option<Val> {
        let method = recv.is_some();
        let x = match recv {
            Some(r) => r.val,
            None => self.expr(&args[0]),
        };
        let k = self.int_arg(&args[usize::from(!method)], "the exponent of `powi`");
        let (x, k) = (x?, k?);
        let Ok(k) = i32::try_from(k) else {
            self.err(locs[1], format!("the exponent {k} of `powi` overflows i32"));
            return None;
        };
        if !x.is_scalar() {
            self.err(
                locs[0],
                format!("`powi` needs a scalar, found {}", shape_of(&x)),
            );
            return None;
        }
        if k < 0 && self.g.is_zero(x.scalar()) {
            self.err(eloc, "division by zero");
            return None;
        }
        let id = self.g.powi(x.scalar(), k);
        Some(self.scalar(id, x.deps))
    }

    /// The value arguments of a call, the receiver first; `None` when any failed (each one
    /// reported).
    fn values(&mut self, recv: Option<Recv>, args: &[Expr]) -> Option<Vec<Val>> {
        let mut vals = Vec::with_capacity(args.len() + 1);
        let mut ok = true;
        if let Some(r) = recv {
            match r.val {
                Some(v) => vals.push(v),
                None => ok = false,
            }
        }
        for a in args {
            match self.expr(a) {
                Some(v) => vals.push(v),
                None => ok = false,
            }
        }
        ok.then_some(vals)
    }

    /// Whether every value argument satisfies `pred`; reports the first that does not.
    fn need_all(&mut self, a: &Args, pred: impl Fn(&Val) -> bool, what: &str) -> bool {
        match a.locs.iter().zip(a.vals).find(|&(_, v)| !pred(v)) {
            Some((l, v)) => {
                let msg = format!("`{}` needs {what}, found {}", a.f, shape_of(v));
                self.err(*l, msg);
                false
            }
            None => true,
        }
    }

    /// A value function on its lowered arguments (their number checked).
    fn apply(&mut self, op: Op, a: &Args) -> Option<Matrix> {
        let v = a.vals;
        let one = |id: Id| Matrix::from_vec(1, 1, vec![id]);
        match op {
            Op::Vec3 | Op::Vec | Op::Diag => {
                if !self.need_all(a, Val::is_scalar, "scalar entries") {
                    return None;
                }
                if op == Op::Diag {
                    let (z, n) = (self.g.zero(), v.len());
                    return Some(Matrix::from_fn(n, n, |r, c| {
                        if r == c {
                            v[r].scalar()
                        } else {
                            z
                        }
                    }));
                }
                Some(Matrix::column(v.iter().map(Val::scalar).collect()))
            }
            Op::Concat => {
                if !self.need_all(a, Val::is_vector, "vectors or scalars") {
                    return None;
                }
                let parts: Vec<&Matrix> = v.iter().map(|x| &x.m).collect();
                Some(Matrix::concat(&parts))
            }
            Op::Dot | Op::Cross | Op::Outer => self.products(op, a),
            Op::Skew => {
                if !self.need_all(a, |x| x.is_vector() && x.m.rows() == 3, "a 3-vector") {
                    return None;
                }
                Some(v[0].m.skew3(&mut self.g))
            }
            Op::Transpose => Some(v[0].m.transpose()),
            Op::Norm => {
                if !self.need_all(a, |x| x.is_vector() && !x.is_scalar(), "a vector") {
                    return None;
                }
                Some(one(v[0].m.norm(&mut self.g)))
            }
            Op::Trace | Op::Det | Op::Inv => self.square(op, a),
            Op::Atan2 => {
                if !self.need_all(a, Val::is_scalar, "scalars") {
                    return None;
                }
                Some(one(self.g.atan2(v[0].scalar(), v[1].scalar())))
            }
            Op::Scalar(func) => {
                if !self.need_all(a, Val::is_scalar, "a scalar") {
                    return None;
                }
                Some(one(self.g.unary(func, v[0].scalar())))
            }
            // The other built-ins are lowered by `special`.
            _ => None,
        }
    }

    /// `dot`, `cross`, `outer` of two vectors (3-vectors for `cross`, equal lengths for `dot`).
    fn products(&mut self, op: Op, a: &Args) -> Option<Matrix> {
        let cross = op == Op::Cross;
        let what = if cross { "3-vectors" } else { "vectors" };
        let pred = |v: &Val| v.is_vector() && !v.is_scalar() && (!cross || v.m.rows() == 3);
        if !self.need_all(a, pred, what) {
            return None;
        }
        let v = a.vals;
        if op == Op::Dot && v[0].m.rows() != v[1].m.rows() {
            self.err(
                a.eloc,
                format!(
                    "`dot` needs vectors of the same length, found {} and {}",
                    shape_of(&v[0]),
                    shape_of(&v[1])
                ),
            );
            return None;
        }
        let g = &mut self.g;
        Some(match op {
            Op::Dot => {
                let d = v[0].m.dot(g, &v[1].m);
                Matrix::from_vec(1, 1, vec![d])
            }
            Op::Cross => v[0].m.cross(g, &v[1].m),
            _ => v[0].m.outer(g, &v[1].m),
        })
    }

    /// `trace`, `det`, `inv` of a square matrix (`det` and `inv` up to 3 × 3, in closed form;
    /// `inv` of a constant singular matrix is an error).
    fn square(&mut self, op: Op, a: &Args) -> Option<Matrix> {
        let m = &a.vals[0].m;
        let (r, c) = (m.rows(), m.cols());
        let max = if op == Op::Trace { 64 } else { 3 };
        if r != c || r > max {
            let what = if op == Op::Trace {
                "a square matrix".to_string()
            } else {
                format!("a square matrix of size at most {max}×{max}")
            };
            self.need_all(a, |_| false, &what);
            return None;
        }
        let g = &mut self.g;
        match op {
            Op::Trace => {
                let d: Vec<Id> = (0..r).map(|i| m.get(i, i)).collect();
                Some(Matrix::from_vec(1, 1, vec![g.sum(&d)]))
            }
            Op::Det => Some(Matrix::from_vec(1, 1, vec![m.det(g)])),
            _ => {
                let d = m.det(g);
                if g.is_zero(d) {
                    self.err(
                        a.locs[0],
                        "`inv` of a singular matrix (its determinant is zero)",
                    );
                    return None;
                }
                Some(m.adjugate_inverse(g))
            }
        }
    }

    fn der(&mut self, a: &Expr, eloc: Loc) -> Option<Val> {
        if let ExprKind::Name(n) = &a.kind {
            match self.env.get(n).map(|b| &b.0) {
                Some(Binding::Param(..)) => {
                    self.err(a.loc, format!("`{n}` is a parameter, not a coordinate: `der` takes coordinates (or expressions of them)"));
                    return None;
                }
                Some(Binding::Input(..)) => {
                    self.err(a.loc, format!("`{n}` is an input, not a coordinate: `der` takes coordinates (or expressions of them)"));
                    return None;
                }
                _ => {}
            }
        }
        let v = self.expr(a)?;
        if let Some(l) = v.deps.velocity {
            self.err(l, "`der` of a velocity: second derivatives are not part of a model (the generator derives accelerations)");
            return None;
        }
        if let Some(l) = v.deps.input {
            self.err(
                l,
                "`der` of an expression with an input: the rates of inputs are unknown",
            );
            return None;
        }
        if !v.deps.coord && v.deps.time.is_none() {
            self.err(a.loc, "`der` of an expression that depends on no coordinate (parameters and numbers are constant)");
            return None;
        }
        let g = &mut self.g;
        let (q, qd, t) = (self.q.clone(), self.qdot.clone(), self.t);
        let m = v.m.map(g, |g, x| {
            let mut terms = Vec::new();
            for (&qi, &qdi) in q.iter().zip(&qd) {
                let d = g.diff(x, qi);
                if !g.is_zero(d) {
                    terms.push(g.mul(d, qdi));
                }
            }
            let dt = g.diff(x, t);
            terms.push(dt);
            g.sum(&terms)
        });
        let deps = Deps {
            velocity: Some(eloc),
            coord: v.deps.coord,
            time: v.deps.time,
            input: None,
        };
        Some(Val::new(m, deps))
    }

    /// `block([[A, B], [C, D]])`: rows of blocks; in a grid (rows of equal length) a bare `0`
    /// is a zero block of its row's height and its column's width.
    fn block(&mut self, arg: &Expr, eloc: Loc) -> Option<Val> {
        let ExprKind::Array(rows) = &arg.kind else {
            self.err(arg.loc, BLOCK_SHAPE);
            return None;
        };
        if rows.is_empty() {
            self.err(arg.loc, "`block` needs at least one row");
            return None;
        }
        let grid = self.block_grid(rows)?;
        let deps = grid
            .iter()
            .flatten()
            .fold(Deps::default(), |d, v| d.merge(v.deps));
        let (heights, widths) = self.block_sizes(rows, &grid, eloc)?;
        let built = self.block_fill(rows, &grid, &heights, &widths)?;
        let width0: usize = built[0].iter().map(|b| b.cols()).sum();
        for (ri, brow) in built.iter().enumerate() {
            let w: usize = brow.iter().map(|b| b.cols()).sum();
            if w != width0 {
                self.err(
                    rows[ri].loc,
                    format!("this `block` row is {w} wide, but the first row is {width0} wide"),
                );
                return None;
            }
        }
        let refs: Vec<Vec<&Matrix>> = built.iter().map(|r| r.iter().collect()).collect();
        let refs2: Vec<&[&Matrix]> = refs.iter().map(|r| r.as_slice()).collect();
        Some(Val::new(Matrix::block(&refs2), deps))
    }

    /// The blocks of `block`'s rows, lowered (`None` after an error).
    fn block_grid(&mut self, rows: &[Expr]) -> Option<Vec<Vec<Val>>> {
        let mut grid: Vec<Vec<Val>> = Vec::new();
        let mut ok = true;
        for r in rows {
            let ExprKind::Array(items) = &r.kind else {
                self.err(r.loc, BLOCK_SHAPE);
                return None;
            };
            if items.is_empty() {
                self.err(r.loc, "a row of `block` needs at least one block");
                return None;
            }
            let mut row = Vec::new();
            for it in items {
                match self.expr(it) {
                    Some(v) => row.push(v),
                    None => ok = false,
                }
            }
            grid.push(row);
        }
        ok.then_some(grid)
    }

    /// The row heights and, for a grid (every row as long as the first), the column widths, from
    /// the blocks that are not bare zeros (no widths: not a grid).
    fn block_sizes(
        &mut self,
        rows: &[Expr],
        grid: &[Vec<Val>],
        eloc: Loc,
    ) -> Option<(Vec<usize>, Vec<usize>)> {
        let is_grid = grid.iter().all(|r| r.len() == grid[0].len());
        // A row of bare zeros has an unknown height (0 here, reported below); outside a grid a
        // bare zero is an ordinary 1 × 1 block.
        let heights: Vec<usize> = grid
            .iter()
            .map(|row| {
                row.iter()
                    .find(|v| !v.bare_zero)
                    .map_or(if is_grid { 0 } else { 1 }, |v| v.m.rows())
            })
            .collect();
        let widths: Vec<usize> = if is_grid {
            (0..grid[0].len())
                .map(|c| {
                    grid.iter()
                        .map(|r| &r[c])
                        .find(|v| !v.bare_zero)
                        .map_or(0, |v| v.m.cols())
                })
                .collect()
        } else {
            Vec::new()
        };
        if let Some(ri) = heights.iter().position(|&h| h == 0) {
            self.err(rows[ri].loc, "cannot infer the height of this `block` row: all its blocks are `0`; use `zeros(r, c)`");
            return None;
        }
        if let Some(ci) = widths.iter().position(|&w| w == 0) {
            self.err(eloc, format!("cannot infer the width of `block` column {ci}: all its blocks are `0`; use `zeros(r, c)`"));
            return None;
        }
        Some((heights, widths))
    }

    /// The blocks at their sizes: the bare zeros of a grid as zero blocks, every other block
    /// checked against its row's height and (in a grid) its column's width.
    fn block_fill(
        &mut self,
        rows: &[Expr],
        grid: &[Vec<Val>],
        heights: &[usize],
        widths: &[usize],
    ) -> Option<Vec<Vec<Matrix>>> {
        let is_grid = !widths.is_empty();
        let mut built: Vec<Vec<Matrix>> = Vec::new();
        for (ri, row) in grid.iter().enumerate() {
            let ExprKind::Array(items) = &rows[ri].kind else {
                return None;
            };
            let mut brow = Vec::new();
            for (ci, v) in row.iter().enumerate() {
                let (h, w) = (heights[ri], if is_grid { widths[ci] } else { v.m.cols() });
                if v.bare_zero && is_grid {
                    brow.push(Matrix::zeros(&mut self.g, h, w));
                    continue;
                }
                if v.m.rows() != h {
                    self.err(
                        items[ci].loc,
                        format!(
                            "this block has {} rows, but the other blocks of its row have {h}",
                            v.m.rows()
                        ),
                    );
                    return None;
                }
                if v.m.cols() != w {
                    self.err(items[ci].loc, format!("this block has {} columns, but the other blocks of its column have {w}", v.m.cols()));
                    return None;
                }
                brow.push(v.m.clone());
            }
            built.push(brow);
        }
        Some(built)
    }
}

/// The candidate closest to `name` by edit distance, if it is close (names of 3+ characters,
/// at most one edit per three characters); ties go to the alphabetically first.
fn closest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let n = name.chars().count();
    if n < 3 {
        return None;
    }
    let max = n / 3;
    candidates
        .filter(|c| *c != name)
        .map(|c| (levenshtein(name, c), c))
        .filter(|&(d, _)| d <= max)
        .min()
        .map(|(_, c)| c)
}

/// Edit distance (insertions, deletions, substitutions) between two strings.
fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let next = (diag + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

/// Which output item is lowered: what it may depend on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    /// J, K, T0: coordinates and parameters only.
    Configuration,
    /// T: coordinates, velocities and parameters.
    Energy,
    /// f: anything.
    Forces,
}

/// Why an expression is not a polynomial of degree ≤ 2 in the velocities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NotQuadratic {
    /// A polynomial of this (higher) degree.
    Degree(u32),
    /// A velocity under a function, a division or a negative power.
    Function,
}

/// The degree of `e` as a polynomial in the velocity symbols, or why it is not one of degree ≤ 2.
///
/// Structural and exact on the DAG: a sum has the largest degree of its terms, a product the sum
/// of its factors' degrees times their exponents; a velocity under a function, `atan2` or a
/// negative power makes it no polynomial at all. (So `ṡ·ṡ/(1 + s²)` is accepted and
/// `1/(1 + ṡ²)` is not.)
fn velocity_degree(g: &Graph, e: Id) -> Result<u32, NotQuadratic> {
    let mut degree: HashMap<Id, u32> = HashMap::new();
    for id in g.reachable(&[e]) {
        let d = match g.node(id) {
            Node::Const(_) => 0,
            Node::Sym(s) => u32::from(s.kind == SymbolKind::Velocity),
            Node::Add { terms, .. } => terms.iter().map(|(t, _)| degree[t]).max().unwrap_or(0),
            Node::Mul { factors } => {
                let mut d = 0u32;
                for &(b, p) in factors {
                    let db = degree[&b];
                    if db > 0 && p < 0 {
                        return Err(NotQuadratic::Function);
                    }
                    d = d.saturating_add(db.saturating_mul(p.unsigned_abs()));
                }
                d
            }
            Node::Unary(_, x) => {
                if degree[x] > 0 {
                    return Err(NotQuadratic::Function);
                }
                0
            }
            Node::Atan2(y, x) => {
                if degree[y] > 0 || degree[x] > 0 {
                    return Err(NotQuadratic::Function);
                }
                0
            }
        };
        degree.insert(id, d);
    }
    match degree[&e] {
        d if d > 2 => Err(NotQuadratic::Degree(d)),
        d => Ok(d),
    }
}

/// J, K and T0 of a kinetic energy `t` quadratic in the velocities `qdot`: J = ∂²T/∂q̇² (lower
/// triangle derived, upper mirrored), K = ∂T/∂q̇ at q̇ = 0, T0 = T at q̇ = 0. Exact for a
/// quadratic T (its Taylor series in q̇ stops at the second term).
fn split_energy(g: &mut Graph, t: Id, qdot: &[Id]) -> (Matrix, Matrix, Id) {
    let m = qdot.len();
    let zero = g.zero();
    let at_rest: HashMap<Id, Id> = qdot.iter().map(|&v| (v, zero)).collect();
    let grad: Vec<Id> = qdot.iter().map(|&v| g.diff(t, v)).collect();
    let mut j = Matrix::zeros(g, m, m);
    for (r, &gr) in grad.iter().enumerate() {
        for (c, &qc) in qdot.iter().enumerate().take(r + 1) {
            let h = g.diff(gr, qc);
            let h = g.substitute(h, &at_rest);
            j.set(r, c, h);
            j.set(c, r, h);
        }
    }
    let k = Matrix::column(g.substitute_many(&grad, &at_rest));
    let t0 = g.substitute(t, &at_rest);
    (j, k, t0)
}

/// J, K and f padded to the `mp` coordinates of N (see the `symbolic` module docs): the
/// fictitious coordinates have unit mass, no coupling and no forces.
fn pad(
    g: &mut Graph,
    m: usize,
    mp: usize,
    j: Matrix,
    k: Matrix,
    f: Matrix,
) -> (Matrix, Matrix, Matrix) {
    if mp == m {
        return (j, k, f);
    }
    let (z, o) = (g.zero(), g.one());
    let jp = Matrix::from_fn(mp, mp, |r, c| {
        if r < m && c < m {
            j.get(r, c)
        } else if r == c {
            o
        } else {
            z
        }
    });
    let pad = |v: &Matrix| Matrix::from_fn(mp, 1, |r, _| if r < m { v.at(r) } else { z });
    (jp, pad(&k), pad(&f))
}

/// The note telling the user that a model of M = `m` coordinates is padded to N(N−1)/2 = `mp`.
fn padding_note(m: usize, n: usize, mp: usize) -> String {
    let slots = if mp - m == 1 {
        format!("index {m}")
    } else {
        format!("indices {m} to {}", mp - 1)
    };
    format!(
        "This model has M = {m} coordinates; N = {n} needs N(N−1)/2 = {mp}, so it is padded with {} \
         fictitious coordinate{} ({slots} of q, unit mass, no forces) held at zero: start them \
         at rest at zero, and take the initial ω of the Cayley state [q; ω] from \
         `omega_from_qdot(q, q̇)` with q̇ zero in those slots.",
        mp - m,
        if mp - m == 1 { "" } else { "s" }
    )
}
