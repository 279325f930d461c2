//! The paper's models as [`LagrangianModel`]s — T = ½q̇ᵀJ(q)q̇ + q̇ᵀK(q) + T0(q) and generalized
//! forces f(t, q, q̇) — for the runtime's generic, runtime-N Cayley path
//! ([`cayley_runtime::reference::CayleyRhs`]), whose q-derivatives come from forward-mode
//! automatic differentiation. This is the "generic" side of the benchmarks and an independent
//! cross-check of the hand-written traditional equations.
//!
//! - Spacecraft, Eq. (21): J = diag(B'ᵀJ'B', mI), K = [B'ᵀJ'ω̄'; 0], T0 = ½ω̄'ᵀJ'ω̄' with
//!   ω̄' = nC1â3; Eq. (36): f = [B'ᵀM; F], M from Eq. (32), F = −μm x/|x|³.
//! - Wheels, Eq. (40): J = [[B'ᵀJ'B', J_a B'ᵀ], [J_a B', J_a I]], K = 0, T0 = 0; Eq. (44):
//!   f = [B'ᵀM; u]; the MRP wheels the same with the MRP B(σ) in place of the CRP B'.
//! - Translation: J = (m), K = 0, T0 = 0, f = (f).

use cayley_runtime::reference::LagrangianModel;
use nalgebra::{DMatrix, DVector, Vector3};
use num_dual::DualNum;

use crate::kinematics::{crp_b, mrp_b};
use crate::spacecraft::Spacecraft;
use crate::translation::Translation;
use crate::wheels::Wheels;
use crate::wheels_mrp::WheelsMrp;

type M3<D> = [[D; 3]; 3];

fn zero<D: DualNum<f64> + Copy>() -> D {
    D::from(0.0)
}

/// 3×3 product of generic matrices.
fn mul3<D: DualNum<f64> + Copy>(a: &M3<D>, b: &M3<D>) -> M3<D> {
    let mut c = [[zero::<D>(); 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, cij) in row.iter_mut().enumerate() {
            *cij = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

fn transpose3<D: Copy>(a: &M3<D>) -> M3<D> {
    [
        [a[0][0], a[1][0], a[2][0]],
        [a[0][1], a[1][1], a[2][1]],
        [a[0][2], a[1][2], a[2][2]],
    ]
}

fn constant3<D: DualNum<f64> + Copy>(m: &nalgebra::Matrix3<f64>) -> M3<D> {
    let mut c = [[zero::<D>(); 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, cij) in row.iter_mut().enumerate() {
            *cij = D::from(m[(i, j)]);
        }
    }
    c
}

/// (1 − s·s)I ± 2[s×] + 2ssᵀ scaled by `scale`, generic (the MRP A' / B' pattern).
fn mrp_like<D: DualNum<f64> + Copy>(s: &[D], sign: f64, scale: D) -> M3<D> {
    let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let d = D::from(1.0) - ss;
    let x = [
        [zero::<D>(), -s[2], s[1]],
        [s[2], zero::<D>(), -s[0]],
        [-s[1], s[0], zero::<D>()],
    ];
    let mut m = [[zero::<D>(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let diag = if i == j { d } else { zero::<D>() };
            m[i][j] = (diag + x[i][j] * (2.0 * sign) + s[i] * s[j] * 2.0) * scale;
        }
    }
    m
}

/// B'(s) = 4/(1 + s·s)² ((1 − s·s)I − 2[s×] + 2ssᵀ) for MRPs, generic.
fn mrp_b_generic<D: DualNum<f64> + Copy>(s: &[D]) -> M3<D> {
    let den = D::from(1.0) + s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    mrp_like(s, -1.0, D::from(4.0) / (den * den))
}

/// The third column of the MRP direction-cosine matrix C1 (= C1 â3), generic:
/// C = I + (8S² − 4(1 − s·s)S)/(1 + s·s)².
fn mrp_dcm_col3<D: DualNum<f64> + Copy>(s: &[D]) -> [D; 3] {
    let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let den = D::from(1.0) + ss;
    let den2 = den * den;
    // S e3 = [s2, −s1, 0]; S² e3 = s s3 − (s·s) e3.
    let se3 = [s[1], -s[0], zero::<D>()];
    let s2e3 = [s[0] * s[2], s[1] * s[2], s[2] * s[2] - ss];
    let e3 = [zero::<D>(), zero::<D>(), D::from(1.0)];
    core::array::from_fn(|i| e3[i] + (s2e3[i] * 8.0 - se3[i] * (D::from(1.0) - ss) * 4.0) / den2)
}

impl Spacecraft {
    /// ω̄' = nC1â3 over a generic scalar.
    fn lvlh_rate_generic<D: DualNum<f64> + Copy>(&self, s: &[D]) -> [D; 3] {
        mrp_dcm_col3(s).map(|c| c * self.mean_motion)
    }
}

impl LagrangianModel for Spacecraft {
    fn dof(&self) -> usize {
        6
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let b = mrp_b_generic(&q[0..3]);
        let jbb = mul3(&transpose3(&b), &mul3(&constant3(&self.inertia), &b));
        let mut j = DMatrix::from_element(6, 6, zero::<D>());
        for r in 0..3 {
            for c in 0..3 {
                j[(r, c)] = jbb[r][c];
            }
            j[(3 + r, 3 + r)] = D::from(self.mass);
        }
        j
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        let b = mrp_b_generic(&q[0..3]);
        let wbar = self.lvlh_rate_generic(&q[0..3]);
        let jw: [D; 3] = core::array::from_fn(|i| {
            (0..3).fold(zero::<D>(), |acc, k| acc + wbar[k] * self.inertia[(i, k)])
        });
        let mut k = DVector::from_element(6, zero::<D>());
        for r in 0..3 {
            k[r] = b[0][r] * jw[0] + b[1][r] * jw[1] + b[2][r] * jw[2];
        }
        k
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        let w = self.lvlh_rate_generic(&q[0..3]);
        let mut t0 = zero::<D>();
        for i in 0..3 {
            for k in 0..3 {
                t0 += w[i] * w[k] * (0.5 * self.inertia[(i, k)]);
            }
        }
        t0
    }

    fn forces(&self, _t: f64, q: &[f64], qdot: &[f64]) -> DVector<f64> {
        let s = Vector3::new(q[0], q[1], q[2]);
        let x = Vector3::new(q[3], q[4], q[5]);
        let b = mrp_b(&s);
        let w = b * Vector3::new(qdot[0], qdot[1], qdot[2]) + self.lvlh_rate(&s);
        let torque = b.transpose() * self.torque(&s, &w, &x);
        let r2 = x.dot(&x);
        let force = x * (-self.mu * self.mass / (r2 * r2.sqrt()));
        DVector::from_column_slice(&[torque.x, torque.y, torque.z, force.x, force.y, force.z])
    }
}

/// B'(q) = 2/(1 + q·q)(I − [q×]) for classical Rodrigues parameters, generic.
fn crp_b_generic<D: DualNum<f64> + Copy>(q: &[D]) -> M3<D> {
    let scale = D::from(2.0) / (D::from(1.0) + q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    [
        [scale, q[2] * scale, -q[1] * scale],
        [-q[2] * scale, scale, q[0] * scale],
        [q[1] * scale, -q[0] * scale, scale],
    ]
}

/// J of Eq. (40) for the attitude kinematics' inverse `b` (B' of CRPs or MRPs):
/// [[BᵀJ'B, J_a Bᵀ], [J_a B, J_a I]].
fn wheels_mass_matrix<D: DualNum<f64> + Copy>(w: &Wheels, b: &M3<D>) -> DMatrix<D> {
    let jbb = mul3(&transpose3(b), &mul3(&constant3(&w.total_inertia), b));
    let mut j = DMatrix::from_element(6, 6, zero::<D>());
    for r in 0..3 {
        for c in 0..3 {
            j[(r, c)] = jbb[r][c];
            j[(r, 3 + c)] = b[c][r] * w.axial;
            j[(3 + r, c)] = b[r][c] * w.axial;
        }
        j[(3 + r, 3 + r)] = D::from(w.axial);
    }
    j
}

/// f of Eq. (44) for the attitude kinematics' inverse `b`: [BᵀM; u].
fn wheels_forces(w: &Wheels, b: &nalgebra::Matrix3<f64>) -> DVector<f64> {
    let f = b.transpose() * w.external_torque;
    let u = w.wheel_torque;
    DVector::from_column_slice(&[f.x, f.y, f.z, u.x, u.y, u.z])
}

impl LagrangianModel for Wheels {
    fn dof(&self) -> usize {
        6
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        wheels_mass_matrix(self, &crp_b_generic(&q[0..3]))
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(6, zero::<D>())
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        zero::<D>()
    }

    fn forces(&self, _t: f64, q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        wheels_forces(self, &crp_b(&Vector3::new(q[0], q[1], q[2])))
    }
}

/// The MRP wheel satellite: Eq. (40) and Eq. (44) with the MRP B(σ) in place of the CRP B'.
impl LagrangianModel for WheelsMrp {
    fn dof(&self) -> usize {
        6
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        wheels_mass_matrix(self.mechanics(), &mrp_b_generic(&q[0..3]))
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(6, zero::<D>())
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        zero::<D>()
    }

    fn forces(&self, _t: f64, q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        wheels_forces(self.mechanics(), &mrp_b(&Vector3::new(q[0], q[1], q[2])))
    }
}

impl LagrangianModel for Translation {
    fn dof(&self) -> usize {
        1
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DMatrix<D> {
        DMatrix::from_element(1, 1, D::from(self.mass))
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> DVector<D> {
        DVector::from_element(1, zero::<D>())
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, _q: &[D]) -> D {
        zero::<D>()
    }

    fn forces(&self, _t: f64, _q: &[f64], _qdot: &[f64]) -> DVector<f64> {
        DVector::from_element(1, self.force)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::mrp_dcm;
    use crate::spacecraft::SpacecraftParams;

    #[test]
    fn generic_helpers_match_the_f64_ones() {
        let s = [0.1, -0.3, 0.25];
        let sv = Vector3::from(s);
        let b = mrp_b_generic::<f64>(&s);
        let bf = mrp_b(&sv);
        let c3 = mrp_dcm_col3::<f64>(&s);
        let cf = mrp_dcm(&sv);
        let bc = crp_b_generic::<f64>(&s);
        let bcf = crp_b(&sv);
        for i in 0..3 {
            assert!((c3[i] - cf[(i, 2)]).abs() < 1e-15);
            for j in 0..3 {
                assert!((b[i][j] - bf[(i, j)]).abs() < 1e-14);
                assert!((bc[i][j] - bcf[(i, j)]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn spacecraft_kinetic_energy_matches_eq_13() {
        // T(q, q̇) from J, K, T0 must equal ½ω'ᵀJ'ω' + ½m|v|² of the same motion.
        let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
        let y = [
            0.1, -0.2, 0.05, 1e-3, -2e-3, 3e-3, 1.1, 0.3, -0.2, 1e-4, 1e-3, 5e-4,
        ];
        let qd = sc.qdot(&y);
        let q = [y[0], y[1], y[2], y[6], y[7], y[8]];
        let t = cayley_runtime::reference::kinetic_energy(&sc, &q, &qd).unwrap();
        let w = Vector3::new(y[3], y[4], y[5]);
        let v = Vector3::new(y[9], y[10], y[11]);
        let expect = 0.5 * w.dot(&(sc.inertia * w)) + 0.5 * sc.mass * v.dot(&v);
        assert!((t - expect).abs() < 1e-14 * expect);
    }

    /// The generic Cayley RHS must equal the time derivative of the Cayley state along the
    /// traditional flow (central differences of `to_cayley` along y + hẏ).
    fn check_against_traditional<S>(sys: &S, y: [f64; 12], to_c: impl Fn(&[f64; 12]) -> [f64; 12])
    where
        S: LagrangianModel + cayley_runtime::OdeSystem<12> + Clone,
    {
        use cayley_runtime::OdeSystem;
        let mut dy = [0.0; 12];
        sys.rhs(0.0, &y, &mut dy).unwrap();
        let h = 1e-4;
        let yp: [f64; 12] = core::array::from_fn(|i| y[i] + h * dy[i]);
        let ym: [f64; 12] = core::array::from_fn(|i| y[i] - h * dy[i]);
        let (zp, zm) = (to_c(&yp), to_c(&ym));
        let fd: [f64; 12] = core::array::from_fn(|i| (zp[i] - zm[i]) / (2.0 * h));
        let generic = cayley_runtime::reference::CayleyRhs::<S, 12>::new(sys.clone()).unwrap();
        let mut dz = [0.0; 12];
        generic.rhs(0.0, &to_c(&y), &mut dz).unwrap();
        let scale = dz.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..12 {
            assert!(
                (dz[i] - fd[i]).abs() < 1e-7 * scale,
                "component {i}: {} vs {}",
                dz[i],
                fd[i]
            );
        }
    }

    #[test]
    fn generic_cayley_rhs_is_the_derivative_along_the_traditional_flow() {
        let sc = Spacecraft::new(&SpacecraftParams::default()).unwrap();
        let y = [
            0.1, -0.2, 0.05, 1e-3, -2e-3, 3e-3, 1.1, 0.3, -0.2, 1e-4, 1e-3, 5e-4,
        ];
        check_against_traditional(&sc, y, |y| sc.to_cayley(y));
        let wh = Wheels::new(&crate::wheels::WheelsParams::default()).unwrap();
        let y = [
            0.2, -0.1, 0.4, 0.1, 0.03, -0.05, 0.5, 1.0, -0.3, 0.2, 0.7, -0.1,
        ];
        check_against_traditional(&wh, y, |y| wh.to_cayley(y));
    }
}
