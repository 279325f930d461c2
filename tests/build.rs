//! Generates the Cayley-form code of the test models into `OUT_DIR`, built by hand on the
//! expression DAG (independent of the model front ends): the one-DOF example (N = 2), a random
//! 3-DOF model (N = 3) with q-dependent J, K, T0, and the paper's spacecraft and momentum-wheel
//! models (N = 4). `tests/tests/dynamics_*.rs` include the generated files and compare them with
//! the runtime's automatic-differentiation reference. Also writes `dynamics_ops.rs` (operation
//! counts of every generated function, for the op-count test) and `dynamics_report.txt`; and the
//! N = 4 kinematics with fused multiply-adds through the `Builder` into `fma/kinematics_n4.rs`.
//!
//! The model corpus (issue 11, `tests/tests/corpus.rs`): the model files of `tests/corpus/` and
//! the planar pendulum chains (model text written here, see [`chain_toml`]) compiled through the
//! `Builder` into `OUT_DIR/corpus/`, with `corpus/chains.rs` (one `chain!` line per chain) and
//! `corpus/report.rs` (flops and generation time per model).

use std::fmt::Write as _;
use std::path::PathBuf;

use cayley_codegen::dynamics::generate_with;
use cayley_codegen::emit::rust::RustOptions;
use cayley_codegen::expr::{Graph, Id, SymbolKind};
use cayley_codegen::linalg::Matrix;
use cayley_codegen::model::{Decl, Shape, SymbolicModel, Visibility};

#[path = "build/fuzz.rs"]
mod fuzz;

/// The symbols every model needs, and the graph.
struct Ctx {
    g: Graph,
    q: Vec<Id>,
    qd: Vec<Id>,
    t: Id,
    params: Vec<Decl>,
    inputs: Vec<Decl>,
}

impl Ctx {
    fn new(m: usize) -> Self {
        let mut g = Graph::new();
        let q = (0..m)
            .map(|i| g.sym(SymbolKind::Coord, "q", i as u32))
            .collect();
        let qd = (0..m)
            .map(|i| g.sym(SymbolKind::Velocity, "qd", i as u32))
            .collect();
        let t = g.sym(SymbolKind::Time, "t", 0);
        Ctx {
            g,
            q,
            qd,
            t,
            params: Vec::new(),
            inputs: Vec::new(),
        }
    }

    fn decl(&mut self, kind: SymbolKind, name: &str, shape: Shape) -> Matrix {
        let d = Decl {
            name: name.to_string(),
            shape,
        };
        if kind == SymbolKind::Param {
            self.params.push(d);
        } else {
            self.inputs.push(d);
        }
        let (r, c) = shape.dims();
        Matrix::symbol_matrix(&mut self.g, kind, name, r, c)
    }

    fn param(&mut self, name: &str, shape: Shape) -> Matrix {
        self.decl(SymbolKind::Param, name, shape)
    }

    fn input(&mut self, name: &str, shape: Shape) -> Matrix {
        self.decl(SymbolKind::Input, name, shape)
    }

    fn qvec(&self, start: usize, len: usize) -> Matrix {
        Matrix::column(self.q[start..start + len].to_vec())
    }

    fn qdvec(&self, start: usize, len: usize) -> Matrix {
        Matrix::column(self.qd[start..start + len].to_vec())
    }

    #[allow(clippy::too_many_arguments)]
    fn finish(
        self,
        name: &str,
        doc: &str,
        n: usize,
        coords: &[&str],
        j: Matrix,
        k: Matrix,
        t0: Id,
        f: Matrix,
    ) -> SymbolicModel {
        SymbolicModel {
            name: name.to_string(),
            vis: Visibility::Public,
            docs: vec![doc.to_string()],
            m: coords.len(),
            n,
            coords: coords.iter().map(|s| s.to_string()).collect(),
            params: self.params,
            inputs: self.inputs,
            graph: self.g,
            q: self.q,
            qdot: self.qd,
            t: self.t,
            j,
            k,
            t0,
            energy: None,
            f,
            lets: Vec::new(),
            notes: Vec::new(),
            angles: Vec::new(),
            mrp_blocks: Vec::new(),
        }
    }
}

/// m q̈ = f: J = [m], K = 0, T0 = 0, f = input.
fn one_dof() -> SymbolicModel {
    let mut c = Ctx::new(1);
    let m = c.param("mass", Shape::Scalar);
    let f = c.input("force", Shape::Scalar);
    let z = c.g.zero();
    let k = Matrix::column(vec![z]);
    c.finish(
        "OneDof",
        "A particle on a line, m q̈ = f (the paper's N = 2 example).",
        2,
        &["x"],
        m,
        k,
        z,
        f,
    )
}

/// J = G Gᵀ + d I with G_ij = a_ij + b_ij sin(q_j + c_i) (SPD for d > 0),
/// K_i = Σ_j kk_ij cos(q_j) + e_i q_i², T0 = Σ_i e_i sin(q_i) q_{i+1} + ½ d q·q,
/// f_i = −s_i q_i − Σ_j damp_ij q̇_j + e_i sin(t) + u_i + q̇_i q̇_{i+1}.
fn random3() -> SymbolicModel {
    let mut c = Ctx::new(3);
    let a = c.param("a", Shape::Matrix(3, 3));
    let b = c.param("b", Shape::Matrix(3, 3));
    let cc = c.param("c", Shape::Vector(3));
    let d = c.param("d", Shape::Scalar);
    let kk = c.param("kk", Shape::Matrix(3, 3));
    let e = c.param("e", Shape::Vector(3));
    let damp = c.param("damp", Shape::Matrix(3, 3));
    let s = c.param("s", Shape::Vector(3));
    let u = c.input("u", Shape::Vector(3));
    let g = &mut c.g;
    let q = c.q.clone();
    let qd = c.qd.clone();
    let gm = Matrix::from_fn(3, 3, |i, j| {
        let arg = g.add(q[j], cc.at(i));
        let sn = g.sin(arg);
        let bs = g.mul(b.get(i, j), sn);
        g.add(a.get(i, j), bs)
    });
    let ggt = gm.matmul(g, &gm.transpose());
    let eye = Matrix::identity(g, 3);
    let di = eye.scale(g, d.at(0));
    let j = ggt.add(g, &di);
    let mut k = Vec::new();
    for i in 0..3 {
        let mut terms = Vec::new();
        for (jj, &qj) in q.iter().enumerate() {
            let cs = g.cos(qj);
            terms.push(g.mul(kk.get(i, jj), cs));
        }
        let q2 = g.powi(q[i], 2);
        terms.push(g.mul(e.at(i), q2));
        k.push(g.sum(&terms));
    }
    let mut t0_terms = Vec::new();
    for i in 0..3 {
        let sn = g.sin(q[i]);
        t0_terms.push(g.product(&[e.at(i), sn, q[(i + 1) % 3]]));
    }
    let qv = Matrix::column(q.clone());
    let qq = qv.dot(g, &qv);
    let half_d = g.scale(0.5, d.at(0));
    t0_terms.push(g.mul(half_d, qq));
    let t0 = g.sum(&t0_terms);
    let st = g.sin(c.t);
    let mut f = Vec::new();
    for i in 0..3 {
        let mut terms = vec![];
        let sq = g.mul(s.at(i), q[i]);
        terms.push(g.neg(sq));
        for (jj, &v) in qd.iter().enumerate() {
            let dv = g.mul(damp.get(i, jj), v);
            terms.push(g.neg(dv));
        }
        terms.push(g.mul(e.at(i), st));
        terms.push(u.at(i));
        terms.push(g.mul(qd[i], qd[(i + 1) % 3]));
        f.push(g.sum(&terms));
    }
    c.finish(
        "Random3",
        "A random 3-DOF model with q-dependent J, K and T0 and q̇-, t- and input-dependent forces.",
        3,
        &["q1", "q2", "q3"],
        j,
        Matrix::column(k),
        t0,
        Matrix::column(f),
    )
}

/// The paper's spacecraft (Eqs. 13–36, CONVENTIONS.md): MRPs s' relative to LVLH and the
/// inertial position x.
fn spacecraft() -> SymbolicModel {
    let mut c = Ctx::new(6);
    let jp = c.param("jp", Shape::Matrix(3, 3));
    let mass = c.param("mass", Shape::Scalar).at(0);
    let mu = c.param("mu", Shape::Scalar).at(0);
    let nm = c.param("n", Shape::Scalar).at(0);
    let kd = c.param("kd", Shape::Scalar).at(0);
    let s = c.qvec(0, 3);
    let x = c.qvec(3, 3);
    let sd = c.qdvec(0, 3);
    let v = c.qdvec(3, 3);
    let g = &mut c.g;
    let eye = Matrix::identity(g, 3);
    let ss = s.dot(g, &s);
    let sk = s.skew3(g);
    let sk2 = sk.matmul(g, &sk);
    // C1 = I + (8S² − 4(1 − s·s)S)/(1 + s·s)².
    let one = g.one();
    let one_m = g.sub(one, ss);
    let one_p = g.add(one, ss);
    let den = g.powi(one_p, -2);
    let t1 = sk2.scale_num(g, 8.0);
    let four_om = g.scale(4.0, one_m);
    let t2 = sk.scale(g, four_om);
    let num = t1.sub(g, &t2);
    let frac = num.scale(g, den);
    let c1 = eye.add(g, &frac);
    // ω̄' = n C1 e3.
    let wbar = c1.submatrix(0, 2, 3, 1).scale(g, nm);
    // B' = 4/(1+s·s)² ((1 − s·s)I − 2[s×] + 2ssᵀ).
    let sst = s.outer(g, &s).scale_num(g, 2.0);
    let sk2x = sk.scale_num(g, 2.0);
    let b_in = eye.scale(g, one_m).sub(g, &sk2x).add(g, &sst);
    let four_den = g.scale(4.0, den);
    let bp = b_in.scale(g, four_den);
    let bpt = bp.transpose();
    let jb = jp.matmul(g, &bp);
    let jrot = bpt.matmul(g, &jb);
    let z3 = Matrix::zeros(g, 3, 3);
    let mi = eye.scale(g, mass);
    let j = Matrix::block(&[&[&jrot, &z3], &[&z3, &mi]]);
    let jw = jp.mul_vec(g, &wbar);
    let krot = bpt.mul_vec(g, &jw);
    let z31 = Matrix::zeros(g, 3, 1);
    let k = Matrix::concat(&[&krot, &z31]);
    let wjw = wbar.dot(g, &jw);
    let t0 = g.scale(0.5, wjw);
    // Forces, Eqs. (32)–(36).
    let r2 = x.dot(g, &x);
    let r = g.sqrt(r2);
    let rinv = g.recip(r);
    let a1 = x.scale(g, rinv);
    let rxv = x.cross(g, &v);
    let nrxv = rxv.norm(g);
    let inv_h = g.recip(nrxv);
    let a3 = rxv.scale(g, inv_h);
    let a2 = a3.cross(g, &a1);
    let c2 = Matrix::block(&[&[&a1.transpose()], &[&a2.transpose()], &[&a3.transpose()]]);
    let c2x = c2.mul_vec(g, &a1);
    let a = c1.mul_vec(g, &c2x);
    let r3 = g.powi(r, 3);
    let mu_r3 = g.div(mu, r3);
    let ja = jp.mul_vec(g, &a);
    let axja = a.cross(g, &ja);
    let three_mu_r3 = g.scale(3.0, mu_r3);
    let gg = axja.scale(g, three_mu_r3);
    let bsd = bp.mul_vec(g, &sd);
    let wp = bsd.add(g, &wbar);
    let damp = wp.scale(g, kd);
    let torque = gg.sub(g, &damp);
    let fm = bpt.mul_vec(g, &torque);
    let mu_m = g.mul(mu_r3, mass);
    let nmu = g.neg(mu_m);
    let force = x.scale(g, nmu);
    let f = Matrix::concat(&[&fm, &force]);
    c.finish(
        "Spacecraft",
        "The paper's spacecraft: attitude (MRPs relative to LVLH) and orbit as one 4-D rotation.",
        4,
        &["s1", "s2", "s3", "x1", "x2", "x3"],
        j,
        k,
        t0,
        f,
    )
}

/// The paper's satellite with three momentum wheels (Eqs. 37–44): CRPs q' and wheel angles θ.
fn wheels() -> SymbolicModel {
    let mut c = Ctx::new(6);
    let jbody = c.param("jb", Shape::Matrix(3, 3));
    let ja = c.param("ja", Shape::Scalar).at(0);
    let jt = c.param("jt", Shape::Scalar).at(0);
    let m_ext = c.input("m_ext", Shape::Vector(3));
    let u = c.input("u", Shape::Vector(3));
    let qp = c.qvec(0, 3);
    let g = &mut c.g;
    let eye = Matrix::identity(g, 3);
    let qq = qp.dot(g, &qp);
    let one = g.one();
    let den = g.add(one, qq);
    let two_den = {
        let r = g.recip(den);
        g.scale(2.0, r)
    };
    let sk = qp.skew3(g);
    let bp = eye.sub(g, &sk).scale(g, two_den);
    let bpt = bp.transpose();
    let ja2 = {
        let t = g.scale(2.0, jt);
        g.add(ja, t)
    };
    let ja2i = eye.scale(g, ja2);
    let jprime = jbody.add(g, &ja2i);
    let jb = jprime.matmul(g, &bp);
    let j11 = bpt.matmul(g, &jb);
    let j12 = bpt.scale(g, ja);
    let j21 = bp.scale(g, ja);
    let j22 = eye.scale(g, ja);
    let j = Matrix::block(&[&[&j11, &j12], &[&j21, &j22]]);
    let z = g.zero();
    let k = Matrix::column(vec![z; 6]);
    let fm = bpt.mul_vec(g, &m_ext);
    let f = Matrix::concat(&[&fm, &u]);
    c.finish(
        "Wheels",
        "The paper's satellite with three momentum wheels (CRPs of the body and wheel angles).",
        4,
        &["q1", "q2", "q3", "th1", "th2", "th3"],
        j,
        k,
        z,
        f,
    )
}

/// A 2-DOF model padded to N = 3 (one fictitious coordinate, the paper's suggestion):
/// J = [[m₁ + c q₂², c q₁q₂], [c q₁q₂, m₂ + c q₁²]] ⊕ [1], K = [k q₂, 0, 0], T0 = ½ k q₁²,
/// f = [−s q₁ − q̇₁, −s q₂ + u, 0].
fn padded2() -> SymbolicModel {
    let mut c = Ctx::new(3);
    let m1 = c.param("m1", Shape::Scalar).at(0);
    let m2 = c.param("m2", Shape::Scalar).at(0);
    let cc = c.param("c", Shape::Scalar).at(0);
    let k = c.param("k", Shape::Scalar).at(0);
    let s = c.param("s", Shape::Scalar).at(0);
    let u = c.input("u", Shape::Scalar).at(0);
    let (q, qd) = (c.q.clone(), c.qd.clone());
    let g = &mut c.g;
    let q1s = g.powi(q[0], 2);
    let q2s = g.powi(q[1], 2);
    let cq2 = g.mul(cc, q2s);
    let cq1 = g.mul(cc, q1s);
    let j00 = g.add(m1, cq2);
    let j11 = g.add(m2, cq1);
    let j01 = g.product(&[cc, q[0], q[1]]);
    let (z, o) = (g.zero(), g.one());
    let j = Matrix::from_vec(3, 3, vec![j00, j01, z, j01, j11, z, z, z, o]);
    let k0 = g.mul(k, q[1]);
    let kv = Matrix::column(vec![k0, z, z]);
    let t0 = {
        let kq = g.mul(k, q1s);
        g.scale(0.5, kq)
    };
    let sq1 = g.mul(s, q[0]);
    let f0 = g.linear_combination(0.0, &[(sq1, -1.0), (qd[0], -1.0)]);
    let sq2 = g.mul(s, q[1]);
    let f1 = g.sub(u, sq2);
    let f = Matrix::column(vec![f0, f1, z]);
    let mut m = c.finish(
        "Padded2",
        "A 2-DOF model padded to N = 3 with one fictitious coordinate.",
        3,
        &["a", "b"],
        j,
        kv,
        t0,
        f,
    );
    m.notes
        .push("padded with one fictitious coordinate".to_string());
    m
}

/// Ten uncoupled oscillators as an N = 5 body (M = 10): J = diag(m), f = −k q. Exercises the
/// N ≥ 5 kinematics (A⁻¹ through (I + Q)⁻¹ by elimination).
fn free5() -> SymbolicModel {
    let mut c = Ctx::new(10);
    let m = c.param("m", Shape::Vector(10));
    let k = c.param("k", Shape::Scalar).at(0);
    let q = c.q.clone();
    let g = &mut c.g;
    let z = g.zero();
    let j = Matrix::from_fn(10, 10, |i, jj| if i == jj { m.at(i) } else { z });
    let kv = Matrix::column(vec![z; 10]);
    let f = Matrix::column(
        q.iter()
            .map(|&x| {
                let t = g.mul(k, x);
                g.neg(t)
            })
            .collect(),
    );
    let names = ["c0", "c1", "c2", "c3", "c4", "c5", "c6", "c7", "c8", "c9"];
    c.finish(
        "Free5",
        "Ten oscillators as one 5-D rotation.",
        5,
        &names,
        j,
        kv,
        z,
        f,
    )
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=build/fuzz.rs");
    corpus();
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    let mut ops = String::from(
        "/// `(model, function, flops)` of every generated function (counted at generation).\n\
         pub const OPS: &[(&str, &str, usize)] = &[\n",
    );
    let mut report = String::new();
    for (file, model) in [
        ("one_dof", one_dof()),
        ("random3", random3()),
        ("spacecraft", spacecraft()),
        ("wheels", wheels()),
        ("padded2", padded2()),
        ("free5", free5()),
    ] {
        // free5 (N = 5) checks the right-hand side only: its Jacobians and STM kernels, which
        // no test uses, would be a third of the generated lines to compile.
        let opts = RustOptions {
            jacobians: file != "free5",
            ..RustOptions::default()
        };
        let start = std::time::Instant::now();
        let gen = generate_with(&model, &opts).unwrap_or_else(|e| panic!("generating {file}: {e}"));
        let secs = start.elapsed().as_secs_f64();
        let code = &gen.code;
        std::fs::write(out.join(format!("{file}.rs")), code).expect("write generated code");
        for f in &gen.functions {
            writeln!(
                ops,
                "    ({:?}, {:?}, {}),",
                gen.name,
                f.name,
                f.ops.flops()
            )
            .unwrap();
        }
        writeln!(
            report,
            "{}  (generated in {:.3} s, debug build)",
            gen.report(),
            secs
        )
        .unwrap();
    }
    ops.push_str("];\n");
    std::fs::write(out.join("dynamics_ops.rs"), ops).expect("write ops");
    std::fs::write(out.join("dynamics_report.txt"), report).expect("write report");
    // The Builder's kinematics with fused multiply-adds (`Builder::fma`), for
    // `tests/kinematics_fma.rs`.
    let fma_dir = out.join("fma");
    std::fs::create_dir_all(&fma_dir).expect("create OUT_DIR/fma");
    cayley_codegen::builder::Builder::new()
        .out_dir(&fma_dir)
        .kinematics(4)
        .fma(true)
        .generate()
        .expect("kinematics with FMA");
}

/// The model files of `tests/corpus/` (file stems), compiled by [`corpus`].
const CORPUS_FILES: &[&str] = &[
    "double_pendulum_n3",
    "double_pendulum_n4",
    "spherical_pendulum",
    "cart_pole",
    "manipulator3",
    "gyrostat",
    "rotating_particle_t",
    "rotating_particle_jk",
];

/// The link counts of the generated planar pendulum chains: every count 1..=15 and 21 (M = 21,
/// N = 7).
const CHAIN_LINKS: &[usize] = &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 21];

/// Corpus models whose generated Rust does not compile (an emitter bug): they are still
/// generated and timed but neither included nor tested. Empty since the emitter fix of issue 11
/// (before it, every chain from 7 links on bound `w` twice in its split kernels).
const NEEDS_EMITTER_FIX: &[&str] = &[];

/// The longest chain generated and tested by default (see `CAYLEY_CORPUS_MAX_LINKS`): all of
/// them. The chains are generated without the Table 2 route (`Builder::table2(false)`: the
/// corpus tests `rhs` and `lagrange_rhs`; Table 2 is 83 % of a chain's code), which makes the
/// 16 chains together smaller than the chains of 1..=10 links were with it.
const DEFAULT_MAX_LINKS: usize = 21;

/// The model text of a planar chain of `n` point masses `m[k]` on massless links of length `l[k]`
/// hanging from a fixed pivot, gravity `g` along −y. Absolute angles: `thk` is link k's angle
/// from the downward vertical. Positions pk = p(k−1) + l[k−1] (sin thk, −cos thk), T = ½ Σ m |ṗ|²
/// (velocities by `der`), f_i = −∂V/∂θ_i = −g l_i sin θ_i Σ_(k ≥ i) m_k. Every θ_k is declared
/// an angle (`angles`, checked 2π-periodic by the generator; the type gets `map_state`).
fn chain_toml(n: usize) -> String {
    // `Vec1` is a scalar in the model language (indexing it with 0 works too).
    let at = |v: &str, i: usize| {
        if n == 1 {
            v.to_string()
        } else {
            format!("{v}[{i}]")
        }
    };
    // Every link angle is an angle (T and f are 2π-periodic in each).
    let names = (1..=n)
        .map(|k| format!("\"th{k}\""))
        .collect::<Vec<_>>()
        .join(", ");
    let mut s = format!(
        "# Generated by tests/build.rs: planar chain of {n} point masses (absolute angles).\n\
         name = \"Chain{n}\"\n\
         docs = [\"Planar pendulum chain of {n} point masses on massless links \
         (absolute angles from the downward vertical).\"]\n\
         coords = [{names}]\nangles = [{names}]\n\n\
         [params]\nm = \"Vec{n}\"\nl = \"Vec{n}\"\ng = \"f64\"\n\n[let]\n"
    );
    let (lets, t, f) = chain_expressions(n, &at);
    for (name, e) in lets {
        writeln!(s, "{name} = \"{e}\"").unwrap();
    }
    writeln!(
        s,
        "\n[dynamics]\nkinetic_energy = \"{t}\"\nforces = \"{f}\""
    )
    .unwrap();
    s
}

/// The chain's expressions in the model language, for both front ends: the `let` items
/// (positions pk and velocities vk), T and f, with `at(v, i)` the text of entry i of the
/// parameter v.
fn chain_expressions(
    n: usize,
    at: &dyn Fn(&str, usize) -> String,
) -> (Vec<(String, String)>, String, String) {
    let mut lets = Vec::new();
    for k in 1..=n {
        let prev = if k == 1 {
            String::new()
        } else {
            format!("p{} + ", k - 1)
        };
        let l = at("l", k - 1);
        lets.push((
            format!("p{k}"),
            format!("{prev}{l} * vec(sin(th{k}), -cos(th{k}))"),
        ));
        lets.push((format!("v{k}"), format!("der(p{k})")));
    }
    let t: Vec<String> = (1..=n)
        .map(|k| format!("{} * dot(v{k}, v{k})", at("m", k - 1)))
        .collect();
    let f: Vec<String> = (1..=n)
        .map(|i| {
            let masses: Vec<String> = (i..=n).map(|k| at("m", k - 1)).collect();
            format!(
                "-g * {} * sin(th{i}) * ({})",
                at("l", i - 1),
                masses.join(" + ")
            )
        })
        .collect();
    (
        lets,
        format!("0.5 * ({})", t.join(" + ")),
        format!("vec({})", f.join(", ")),
    )
}

/// The longest chain that also goes through `cayley_model!` (the macro twin written by
/// [`chain_macro`], compared with the file's code bit for bit; the 3- and 10-link twins are
/// written out in `tests/corpus.rs`).
const MACRO_TWIN_LINKS: usize = 21;

/// The `cayley_model!` twin of [`chain_toml`]`(n)` (the same model through the other front end)
/// and its test, as a module for `tests/corpus.rs` to include.
fn chain_macro(n: usize) -> String {
    let names = (1..=n)
        .map(|k| format!("th{k}"))
        .collect::<Vec<_>>()
        .join(", ");
    let mut s = format!(
        "/// The `cayley_model!` twin of the {n}-link chain file (generated by tests/build.rs).\n\
         mod chain{n}_macro {{\n    use cayley_macros::cayley_model;\n\n    cayley_model! {{\n        \
         /// Planar pendulum chain of {n} point masses on massless links (absolute angles from \
         the downward vertical).\n        pub struct Chain{n};\n        \
         coords: [{names}];\n        angles: [{names}];\n        \
         params: {{ m: Vec{n}, l: Vec{n}, g: f64 }}\n        \
         table2: false;\n        jacobians: false;\n"
    );
    let (lets, t, f) = chain_expressions(n, &|v: &str, i: usize| format!("{v}[{i}]"));
    for (name, e) in lets {
        writeln!(s, "        let {name} = {e};").unwrap();
    }
    writeln!(
        s,
        "        kinetic_energy: {t};\n        forces: {f};\n    }}\n\n    \
         #[test]\n    fn chain{n}_macro_equals_file() {{\n        \
         macro_equals_file!(chain{n}, Chain{n}, Chain{n}Params, {n});\n    }}\n}}"
    )
    .unwrap();
    s
}

/// Compiles one corpus model file through the `Builder` into `dir`; returns the line of
/// `report.rs` (model, flops of `rhs`, its FMA instructions, flops of `lagrange_rhs`,
/// milliseconds).
/// `full`: with Table 2 and the Jacobians (the corpus files), else the dynamics only (the
/// chains and the fuzz models: without Jacobians their code is about a third the size, which
/// keeps the test build fast). No corpus model gets the STM systems (tested on `main`'s models).
fn corpus_model(path: &std::path::Path, dir: &std::path::Path, full: bool) -> String {
    let start = std::time::Instant::now();
    let report = cayley_codegen::builder::Builder::new()
        .out_dir(dir)
        .model(path)
        .jacobians(full)
        .stm(false)
        .table2(full)
        .quiet(true)
        .generate()
        .unwrap_or_else(|e| panic!("corpus model {}: {e}", path.display()));
    // Whole milliseconds: a float literal could look like a constant to clippy (0.318 ≈ 1/π).
    let ms = start.elapsed().as_millis();
    let find = |name: &str| {
        report
            .functions
            .iter()
            .find(|f| f.name == name)
            .unwrap_or_else(|| panic!("{}: no function {name}", path.display()))
    };
    let (rhs, lag) = (find("rhs"), find("lagrange_rhs"));
    let stem = path.file_stem().unwrap().to_string_lossy();
    format!(
        "    ({stem:?}, {}, {}, {}, {ms}),\n",
        rhs.ops.flops(),
        rhs.fused.as_ref().map_or(0, |o| o.instructions()),
        lag.ops.flops()
    )
}

/// Generates the corpus (see the crate docs) into `OUT_DIR/corpus/`, the models in parallel (one
/// worker per available core; each model is timed on its own).
fn corpus() {
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    let dir = out.join("corpus");
    let src = out.join("corpus_models");
    std::fs::create_dir_all(&dir).expect("create OUT_DIR/corpus");
    std::fs::create_dir_all(&src).expect("create OUT_DIR/corpus_models");
    let mut paths = Vec::new();
    for stem in CORPUS_FILES {
        let path = PathBuf::from(format!("corpus/{stem}.toml"));
        println!("cargo:rerun-if-changed={}", path.display());
        paths.push(path);
    }
    // The compiled fuzz models (see `build/fuzz.rs`), written to `corpus_models/` and so, like
    // the chains, without Table 2: the tests compare `rhs` and `lagrange_rhs`, and with Table 2
    // the models were 1.3 MB of code to compile.
    let fuzz_src = src.clone();
    let mut fuzz_lines = String::new();
    let mut fuzz_reference = String::from(
        "// Generated by tests/build.rs (build/fuzz.rs): the references of the random models.\n\n",
    );
    for (k, model) in fuzz::models().iter().enumerate() {
        let path = fuzz_src.join(format!("fuzz{k}.toml"));
        cayley_codegen::builder::write_if_changed(&path, &model.toml(k)).expect("write fuzz");
        paths.push(path);
        fuzz_reference.push_str(&model.reference(k));
        writeln!(
            fuzz_lines,
            "fuzz_model!(fuzz{k}, Fuzz{k}, Fuzz{k}Params, FuzzRef{k}, {});",
            model.dof()
        )
        .unwrap();
    }
    cayley_codegen::builder::write_if_changed(&dir.join("fuzz_models.rs"), &fuzz_lines)
        .expect("fuzz models");
    cayley_codegen::builder::write_if_changed(&dir.join("fuzz_reference.rs"), &fuzz_reference)
        .expect("fuzz reference");
    // `CAYLEY_CORPUS_MAX_LINKS=k` generates and tests only the chains of at most k links (for a
    // quick local run); the default, DEFAULT_MAX_LINKS, is every chain.
    println!("cargo:rerun-if-env-changed=CAYLEY_CORPUS_MAX_LINKS");
    let max_links = std::env::var("CAYLEY_CORPUS_MAX_LINKS")
        .ok()
        .map(|v| {
            v.trim()
                .parse::<usize>()
                .unwrap_or_else(|_| panic!("CAYLEY_CORPUS_MAX_LINKS={v:?}: not a link count"))
        })
        .unwrap_or(DEFAULT_MAX_LINKS);
    let mut chains = String::new();
    for &n in CHAIN_LINKS.iter().filter(|&&n| n <= max_links) {
        let path = src.join(format!("chain{n}.toml"));
        cayley_codegen::builder::write_if_changed(&path, &chain_toml(n)).expect("write chain");
        paths.push(path);
        let stem = format!("chain{n}");
        if !NEEDS_EMITTER_FIX.contains(&stem.as_str()) {
            writeln!(chains, "chain!({stem}, Chain{n}, Chain{n}Params, {n});").unwrap();
        }
    }
    let start = std::time::Instant::now();
    // The largest models first, so that the workers finish together.
    let order: Vec<usize> = (0..paths.len()).rev().collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let lines = std::sync::Mutex::new(vec![String::new(); paths.len()]);
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&i) = order.get(k) else { break };
                // The chains and the fuzz models (written to `corpus_models/`) without Table 2
                // and Jacobians, see DEFAULT_MAX_LINKS.
                let line = corpus_model(&paths[i], &dir, !paths[i].starts_with(&src));
                lines.lock().expect("corpus lines")[i] = line;
            });
        }
    });
    let mut report = String::from(
        "/// `(model, rhs flops, rhs FMA instructions, lagrange_rhs flops, generation milliseconds)`\n\
         /// of every corpus model (generated by build.rs, debug build script).\n\
         pub const REPORT: &[(&str, usize, usize, usize, u128)] = &[\n",
    );
    report.extend(lines.into_inner().expect("corpus lines"));
    writeln!(
        report,
        "];\n/// Wall-clock milliseconds of the whole corpus generation ({workers} workers).\n\
         pub const TOTAL_MILLISECONDS: u128 = {};",
        start.elapsed().as_millis()
    )
    .unwrap();
    cayley_codegen::builder::write_if_changed(&dir.join("report.rs"), &report).expect("report");
    cayley_codegen::builder::write_if_changed(&dir.join("chains.rs"), &chains).expect("chains");
    // The macro twins of the 10- and 21-link chains are compiled with the files'.
    println!("cargo::rustc-check-cfg=cfg(corpus_chain10)");
    if max_links >= 10 && !NEEDS_EMITTER_FIX.contains(&"chain10") {
        println!("cargo::rustc-cfg=corpus_chain10");
    }
    // The 21-link twin, like the file, without Table 2 and without the Jacobians: with them the
    // macro took about 7 minutes on it (the Jacobian and STM of 42 states), without them seconds.
    let twin = if max_links >= MACRO_TWIN_LINKS {
        chain_macro(MACRO_TWIN_LINKS)
    } else {
        String::new()
    };
    cayley_codegen::builder::write_if_changed(&dir.join("chain_macro.rs"), &twin).expect("twin");
}
