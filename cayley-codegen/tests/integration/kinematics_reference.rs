//! Every generated kinematics function, evaluated through its straight-line program, equals the
//! runtime's generic nalgebra reference at random points for N = 2..6, including |q| up to 1e3.

use cayley_codegen::expr::Symbol;
use cayley_codegen::kinematics::{self, GeneratedFunction, Item};
use cayley_runtime::reference as r;
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn function(n: usize, item: Item) -> GeneratedFunction {
    kinematics::functions(n, &[item]).unwrap().remove(0)
}

/// Evaluates the program with named inputs (`name` → flattened values).
fn run(f: &GeneratedFunction, inputs: &[(&str, &[f64])]) -> Vec<f64> {
    f.program.eval(&|s: &Symbol| {
        let (_, v) = inputs
            .iter()
            .find(|(n, _)| *n == s.name)
            .unwrap_or_else(|| panic!("no input {s}"));
        v[s.index as usize]
    })
}

fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let num: f64 = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let den: f64 = want.iter().map(|b| b * b).sum::<f64>().sqrt();
    num / den.max(f64::MIN_POSITIVE)
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.len());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

fn random_vec(rng: &mut ChaCha8Rng, m: usize, scale: f64) -> Vec<f64> {
    (0..m).map(|_| scale * rng.gen_range(-1.0..1.0)).collect()
}

const SCALES: [f64; 4] = [0.1, 1.0, 30.0, 1e3];

#[test]
fn skew_and_vec_match_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let fs = function(n, Item::Skew);
        let fv = function(n, Item::Vec);
        for _ in 0..20 {
            let u = random_vec(&mut rng, m, 10.0);
            let got = run(&fs, &[("u", &u)]);
            let want = row_major(&r::skew(&u).unwrap());
            assert_eq!(got, want, "skew N={n}");
            let mat: Vec<f64> = random_vec(&mut rng, n * n, 10.0);
            let got = run(&fv, &[("u", &mat)]);
            let want = r::vec(&DMatrix::from_row_slice(n, n, &mat)).unwrap();
            assert!(rel_err(&got, want.as_slice()) <= 1e-15, "vec N={n}");
        }
    }
}

/// An accurate Cayley transform for the oracle at large |q|: C = 2X − I with X = (I + Q)⁻¹ from a
/// pivoted LU refined twice with residuals I − (I + Q)X computed in double-double arithmetic
/// (TwoProduct by `mul_add`, TwoSum), so that X is accurate to a few ulps whatever cond(I + Q).
fn accurate_cayley(q: &[f64]) -> DMatrix<f64> {
    let n = r::Chi::for_dof(q.len()).unwrap().n();
    let a = DMatrix::identity(n, n) + r::skew(q).unwrap();
    let lu = a.clone().lu();
    let id = DMatrix::<f64>::identity(n, n);
    let mut x = lu.solve(&id).unwrap();
    for _ in 0..2 {
        let mut res = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                // s = δ_ij − Σ_k a_ik x_kj in double-double (hi, lo).
                let (mut hi, mut lo) = (if i == j { 1.0 } else { 0.0 }, 0.0f64);
                for k in 0..n {
                    let p = -a[(i, k)] * x[(k, j)];
                    let pe = (-a[(i, k)]).mul_add(x[(k, j)], -p);
                    let s = hi + p;
                    let bb = s - hi;
                    let e = (hi - (s - bb)) + (p - bb);
                    hi = s;
                    lo += e + pe;
                }
                res[(i, j)] = hi + lo;
            }
        }
        x += lu.solve(&res).unwrap();
    }
    x * 2.0 - id
}

#[test]
fn cayley_matches_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let f = function(n, Item::Cayley);
        for &scale in &SCALES {
            for _ in 0..10 {
                let q = random_vec(&mut rng, m, scale);
                let got = run(&f, &[("q", &q)]);
                let want = row_major(&r::cayley(&q).unwrap());
                let e = rel_err(&got, &want);
                // The reference LU is accurate to ~cond(I + Q)·ε; beyond |q| ~ 30 compare with the
                // refined oracle instead (and check the reference agrees with it to its own accuracy).
                if scale <= 30.0 {
                    assert!(e <= 1e-13, "cayley N={n} |q|~{scale}: rel err {e:e}");
                } else {
                    let acc = row_major(&accurate_cayley(&q));
                    let ea = rel_err(&got, &acc);
                    assert!(
                        ea <= 1e-13,
                        "cayley N={n} |q|~{scale}: rel err vs oracle {ea:e}"
                    );
                    let er = rel_err(&want, &acc);
                    assert!(er <= 1e-15 * scale, "reference N={n}: {er:e}");
                }
            }
        }
    }
}

#[test]
fn cayley_inverse_matches_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let f = function(n, Item::CayleyInverse);
        for &scale in &SCALES {
            for _ in 0..10 {
                let q = random_vec(&mut rng, m, scale);
                let c = r::cayley(&q).unwrap();
                let got = run(&f, &[("c", &row_major(&c))]);
                let want = r::cayley_inverse(&c).unwrap();
                let e = rel_err(&got, want.as_slice());
                // The inverse map amplifies the rounding of C by cond(I + C) ~ |q|: the error is
                // ~|q|·ε (measured 1.3e-13 at |q| ~ 1e3), so allow 1e-13 up to |q| = 100, then |q|·1e-15.
                let tol = 1e-13 * (scale / 100.0).max(1.0);
                assert!(e <= tol, "cayley_inverse N={n} |q|~{scale}: rel err {e:e}");
                // And it recovers q.
                let eq = rel_err(&got, &q);
                assert!(eq <= tol, "cayley_inverse round trip N={n}: {eq:e}");
            }
        }
    }
}

#[test]
fn a_matrix_matches_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let f = function(n, Item::AMatrix);
        for &scale in &SCALES {
            for _ in 0..10 {
                let q = random_vec(&mut rng, m, scale);
                let got = run(&f, &[("q", &q)]);
                let want = row_major(&r::a_matrix(&q).unwrap());
                let e = rel_err(&got, &want);
                assert!(e <= 1e-13, "a_matrix N={n} |q|~{scale}: rel err {e:e}");
                let want8 = row_major(&r::a_matrix_eq8(&q).unwrap());
                let e8 = rel_err(&got, &want8);
                assert!(e8 <= 1e-13, "a_matrix vs Eq. (8) N={n}: {e8:e}");
            }
        }
    }
}

#[test]
fn da_dq_matches_dual_number_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let f = function(n, Item::DaDq);
        for &scale in &SCALES {
            for _ in 0..5 {
                let q = random_vec(&mut rng, m, scale);
                let got = run(&f, &[("q", &q)]);
                let want: Vec<f64> = r::da_dq(&q).unwrap().iter().flat_map(row_major).collect();
                let e = rel_err(&got, &want);
                assert!(e <= 1e-13, "da_dq N={n} |q|~{scale}: rel err {e:e}");
            }
        }
    }
}

#[test]
fn da_dq_matches_central_differences() {
    // Independent of any AD: A is quadratic in q, so the central difference is exact up to rounding.
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for n in 2..=5 {
        let m = kinematics::dof(n);
        let fa = function(n, Item::AMatrix);
        let fd = function(n, Item::DaDq);
        let q = random_vec(&mut rng, m, 1.0);
        let d = run(&fd, &[("q", &q)]);
        let h = 1e-3;
        for rr in 0..m {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[rr] += h;
            qm[rr] -= h;
            let ap = run(&fa, &[("q", &qp)]);
            let am = run(&fa, &[("q", &qm)]);
            let fd_: Vec<f64> = ap
                .iter()
                .zip(&am)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            let got = &d[rr * m * m..(rr + 1) * m * m];
            let e = rel_err(got, &fd_);
            assert!(
                e <= 1e-10,
                "da_dq vs central difference N={n} r={rr}: {e:e}"
            );
        }
    }
}

#[test]
fn qdot_and_omega_match_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let fq = function(n, Item::QdotFromOmega);
        let fw = function(n, Item::OmegaFromQdot);
        for &scale in &SCALES {
            for _ in 0..10 {
                let q = random_vec(&mut rng, m, scale);
                let w = random_vec(&mut rng, m, 1.0);
                let got = run(&fq, &[("q", &q), ("omega", &w)]);
                let want = r::qdot_from_omega(&q, &w).unwrap();
                let e = rel_err(&got, want.as_slice());
                assert!(e <= 1e-13, "qdot N={n} |q|~{scale}: {e:e}");
                let qd = random_vec(&mut rng, m, scale * scale);
                let got = run(&fw, &[("q", &q), ("qdot", &qd)]);
                let want = r::omega_from_qdot(&q, &qd).unwrap();
                let e = rel_err(&got, want.as_slice());
                // Both sides solve with I + Q (condition number ~ |q|): error ~|q|·ε (measured
                // 1.5e-13 at |q| ~ 1e3), so 1e-13 up to |q| = 100, then |q|·1e-15.
                let tol = 1e-13 * (scale / 100.0).max(1.0);
                assert!(e <= tol, "omega N={n} |q|~{scale}: {e:e}");
            }
        }
    }
}

#[test]
fn omega_inverts_qdot() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let fq = function(n, Item::QdotFromOmega);
        let fw = function(n, Item::OmegaFromQdot);
        for &scale in &[0.1, 1.0, 10.0] {
            let q = random_vec(&mut rng, m, scale);
            let w = random_vec(&mut rng, m, 1.0);
            let qd = run(&fq, &[("q", &q), ("omega", &w)]);
            let back = run(&fw, &[("q", &q), ("qdot", &qd)]);
            let e = rel_err(&back, &w);
            // cond(A) ~ 1 + |q|²; measured ≤ 4e-15 at |q| ~ 10.
            assert!(e <= 1e-13, "round trip N={n} |q|~{scale}: {e:e}");
        }
    }
}

#[test]
fn gyroscopic_matches_reference_and_commutator() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let f = function(n, Item::Gyroscopic);
        for _ in 0..10 {
            let w = random_vec(&mut rng, m, 3.0);
            let p = random_vec(&mut rng, m, 3.0);
            let got = run(&f, &[("omega", &w), ("p", &p)]);
            let want = r::gyroscopic(&w, &p).unwrap();
            let comm = r::gyroscopic_commutator(&w, &p).unwrap();
            if want.norm() == 0.0 {
                assert!(got.iter().all(|&x| x.abs() <= 1e-14), "N={n}");
                continue;
            }
            assert!(rel_err(&got, want.as_slice()) <= 1e-13, "gyroscopic N={n}");
            assert!(rel_err(&got, comm.as_slice()) <= 1e-13, "commutator N={n}");
        }
    }
}

#[test]
fn hamel_table_matches_reference() {
    for n in 2..=6 {
        let m = kinematics::dof(n);
        let h = kinematics::hamel(n);
        let rh = r::hamel(n).unwrap();
        for a in 0..m {
            for b in 0..m {
                for c in 0..m {
                    assert_eq!(h[(a * m + b) * m + c], rh.get(a, b, c), "N={n}");
                }
            }
        }
    }
}

#[test]
fn chi_matches_reference() {
    for n in 2..=10 {
        let chi = r::Chi::new(n).unwrap();
        for i in 0..n {
            for k in 0..n {
                assert_eq!(kinematics::chi(n, i, k), chi.entry(i, k), "N={n} ({i},{k})");
            }
        }
    }
}

#[test]
fn unsupported_dimension_is_an_error() {
    assert!(kinematics::functions(1, &[Item::AMatrix]).is_err());
    assert!(kinematics::functions(11, &[Item::AMatrix]).is_err());
}
