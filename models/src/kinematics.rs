//! Fixed-size kinematics shared by the hand-written models: three-dimensional attitude parameters
//! (modified and classical Rodrigues parameters) and the Cayley kinematics of N = 2 and N = 4.
//!
//! Conventions follow `CONVENTIONS.md`: the skew matrix of q ∈ R⁶ for N = 4 is
//! Q = [[0, −q6, q5, −q4], [q6, 0, −q3, q2], [−q5, q3, 0, −q1], [q4, −q2, q1, 0]], the Cayley
//! kinematics are Eq. (8) Q̇ = ½(I + Q)Ω(I − Q) and its inverse Eq. (7)
//! Ω = 2(I + Q)⁻¹Q̇(I − Q)⁻¹, so that q̇ = A(q)ω with A from Eq. (10).
//!
//! The attitude helpers are used in the hot right-hand sides and are allocation-free. The Cayley
//! maps of N = 4 ([`cayley_qdot`], [`cayley_omega`]) are used to convert between traditional and
//! Cayley states; they are not on a hot path.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector6};

/// The cross-product matrix [v×], so that [v×]w = v × w.
pub fn cross_matrix(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// MRP kinematics matrix A'(s) of Eq. (18): ṡ = A'(s) ω̌ for the rate ω̌ relative to the reference.
pub fn mrp_a(s: &Vector3<f64>) -> Matrix3<f64> {
    let ss = s.dot(s);
    ((1.0 - ss) * Matrix3::identity() + 2.0 * cross_matrix(s) + 2.0 * s * s.transpose()) * 0.25
}

/// The inverse B'(s) = A'(s)⁻¹ of Eq. (19) in closed form:
/// B' = 4/(1 + s·s)² ((1 − s·s)I − 2[s×] + 2ssᵀ).
pub fn mrp_b(s: &Vector3<f64>) -> Matrix3<f64> {
    let ss = s.dot(s);
    let d = 1.0 + ss;
    ((1.0 - ss) * Matrix3::identity() - 2.0 * cross_matrix(s) + 2.0 * s * s.transpose())
        * (4.0 / (d * d))
}

/// Direction-cosine matrix of MRPs s (reference → body):
/// C = I + (8S² − 4(1 − s·s)S)/(1 + s·s)², S = [s×].
pub fn mrp_dcm(s: &Vector3<f64>) -> Matrix3<f64> {
    let ss = s.dot(s);
    let sm = cross_matrix(s);
    let d = 1.0 + ss;
    Matrix3::identity() + (8.0 * sm * sm - 4.0 * (1.0 - ss) * sm) / (d * d)
}

/// Column `j` of [`mrp_dcm`] without forming the matrix: with u = s × e_j,
/// C e_j = e_j + (8 s × u − 4(1 − s·s) u)/(1 + s·s)².
pub fn mrp_dcm_column(s: &Vector3<f64>, j: usize) -> Vector3<f64> {
    let ss = s.dot(s);
    let d = 1.0 + ss;
    let e = Vector3::ith(j, 1.0);
    let u = s.cross(&e);
    e + (s.cross(&u) * 8.0 - u * (4.0 * (1.0 - ss))) / (d * d)
}

/// Principal rotation angle (rad, in [0, π]) of the rotation described by MRPs s: 4·atan(|s|)
/// for |s| ≤ 1, else that of the shadow set s/|s|², 4·atan(1/|s|) (MRPs with |s| > 1 describe
/// rotations by more than 180° the short way round).
pub fn mrp_angle(s: &Vector3<f64>) -> f64 {
    let n = s.norm();
    let short = if n > 1.0 { 1.0 / n } else { n };
    4.0 * short.atan()
}

/// Classical Rodrigues kinematics matrix ½(I + [q×] + qqᵀ): q̇ = A'(q) ω.
pub fn crp_a(q: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() + cross_matrix(q) + q * q.transpose()) * 0.5
}

/// Direction-cosine matrix of classical Rodrigues parameters q (reference → body, the same
/// convention as [`mrp_dcm`]): C = I + 2([q×]² − [q×])/(1 + q·q).
pub fn crp_dcm(q: &Vector3<f64>) -> Matrix3<f64> {
    let qm = cross_matrix(q);
    Matrix3::identity() + (qm * qm - qm) * (2.0 / (1.0 + q.dot(q)))
}

/// Principal rotation angle (rad, in [0, π]) of the rotation described by CRPs q: 2·atan(|q|).
pub fn crp_angle(q: &Vector3<f64>) -> f64 {
    2.0 * q.norm().atan()
}

/// Its inverse B'(q) = 2/(1 + q·q)(I − [q×]).
pub fn crp_b(q: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() - cross_matrix(q)) * (2.0 / (1.0 + q.dot(q)))
}

/// Cayley kinematics of N = 2: A(q) = (1 + q²)/2, q̇ = A ω.
pub fn cayley2_a(q: f64) -> f64 {
    0.5 * (1.0 + q * q)
}

/// The N = 4 skew matrix Q of the generating vector q (layout of Eq. (2), `CONVENTIONS.md`).
pub fn skew4(q: &Vector6<f64>) -> Matrix4<f64> {
    Matrix4::new(
        0.0, -q[5], q[4], -q[3], //
        q[5], 0.0, -q[2], q[1], //
        -q[4], q[2], 0.0, -q[0], //
        q[3], -q[1], q[0], 0.0,
    )
}

/// The generating vector of an N = 4 matrix's skew part (u = ½χU, the inverse of [`skew4`]).
pub fn vec4(u: &Matrix4<f64>) -> Vector6<f64> {
    Vector6::new(
        0.5 * (u[(3, 2)] - u[(2, 3)]),
        0.5 * (u[(1, 3)] - u[(3, 1)]),
        0.5 * (u[(2, 1)] - u[(1, 2)]),
        0.5 * (u[(3, 0)] - u[(0, 3)]),
        0.5 * (u[(0, 2)] - u[(2, 0)]),
        0.5 * (u[(1, 0)] - u[(0, 1)]),
    )
}

/// q̇ = A(q)ω for N = 4 through the matrix form Eq. (8): Q̇ = ½(I + Q)Ω(I − Q).
pub fn cayley_qdot(q: &Vector6<f64>, omega: &Vector6<f64>) -> Vector6<f64> {
    let qm = skew4(q);
    let i = Matrix4::identity();
    vec4(&((i + qm) * skew4(omega) * (i - qm) * 0.5))
}

/// ω = A(q)⁻¹q̇ for N = 4 through the matrix form Eq. (7): Ω = 2(I + Q)⁻¹Q̇(I − Q)⁻¹.
///
/// I ± Q is invertible for every skew Q (its eigenvalues are 1 ± iλ), so this cannot fail for
/// finite q; a non-finite q yields non-finite ω.
pub fn cayley_omega(q: &Vector6<f64>, qdot: &Vector6<f64>) -> Vector6<f64> {
    let qm = skew4(q);
    let lu = (Matrix4::identity() + qm).lu();
    let nan = || Matrix4::from_element(f64::NAN);
    // X = (I + Q)⁻¹Q̇; Ω = 2X(I − Q)⁻¹ ⇔ Ωᵀ = 2(I − Q)⁻ᵀXᵀ = 2(I + Q)⁻¹Xᵀ, as (I − Q)ᵀ = I + Q.
    let x = lu.solve(&skew4(qdot)).unwrap_or_else(nan);
    let omega_t = lu.solve(&x.transpose()).unwrap_or_else(nan);
    vec4(&(omega_t.transpose() * 2.0))
}

/// The full N = 4 matrix A(q) (columns A e_j), assembled through [`cayley_qdot`].
pub fn cayley_a(q: &Vector6<f64>) -> nalgebra::Matrix6<f64> {
    let mut a = nalgebra::Matrix6::zeros();
    for j in 0..6 {
        let col = cayley_qdot(q, &Vector6::ith(j, 1.0));
        a.set_column(j, &col);
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mrp_angle_is_the_principal_angle_of_the_dcm() {
        // Independently: the rotation angle of a DCM is acos((tr C − 1)/2), in [0, π]. MRPs with
        // |s| > 1 (rotations past 180° the long way) must give the short angle, never above π.
        for (s, expect_above_half_pi) in [
            (Vector3::new(0.1, -0.2, 0.05), false),
            (Vector3::new(0.0, 0.0, 1.0), true),
            (Vector3::new(0.9, 1.2, -0.4), true),
            (Vector3::new(-3.0, 2.0, 5.0), false),
            (Vector3::new(40.0, 0.0, 0.0), false),
        ] {
            let c = mrp_dcm(&s);
            let from_dcm = ((c.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
            let a = mrp_angle(&s);
            assert!((0.0..=std::f64::consts::PI).contains(&a), "{a}");
            assert!((a - from_dcm).abs() < 1e-7, "s = {s:?}: {a} vs {from_dcm}");
            assert_eq!(
                a > std::f64::consts::FRAC_PI_2,
                expect_above_half_pi,
                "{s:?}"
            );
        }
    }

    fn q_test() -> Vector6<f64> {
        Vector6::new(0.3, -0.7, 0.2, 1.1, -0.4, 0.9)
    }

    #[test]
    fn skew_vec_round_trip_and_layout() {
        let q = q_test();
        let m = skew4(&q);
        assert_eq!(m + m.transpose(), Matrix4::zeros());
        assert_eq!(vec4(&m), q);
        // lower-right block is [q1..q3 ×]
        let v = Vector3::new(q[0], q[1], q[2]);
        assert_eq!(m.fixed_view::<3, 3>(1, 1).into_owned(), cross_matrix(&v));
    }

    #[test]
    fn omega_inverts_qdot() {
        let q = q_test();
        let w = Vector6::new(0.5, 0.1, -0.2, 0.05, 0.3, -0.6);
        let qd = cayley_qdot(&q, &w);
        let back = cayley_omega(&q, &qd);
        assert!((back - w).norm() < 1e-14 * w.norm().max(1.0) * 10.0);
    }

    #[test]
    fn cayley_qdot_is_the_derivative_of_the_cayley_rotation() {
        // Ω = −Ċ Cᵀ with C = (I − Q)(I + Q)⁻¹ (CONVENTIONS.md): central differences along q + t q̇.
        let q = q_test();
        let w = Vector6::new(0.5, 0.1, -0.2, 0.05, 0.3, -0.6);
        let qd = cayley_qdot(&q, &w);
        let c = |qq: &Vector6<f64>| {
            let i = Matrix4::identity();
            (i - skew4(qq)) * (i + skew4(qq)).try_inverse().unwrap()
        };
        let h = 1e-6;
        let cd = (c(&(q + qd * h)) - c(&(q - qd * h))) / (2.0 * h);
        let omega = -cd * c(&q).transpose();
        assert!((vec4(&omega) - w).norm() < 1e-8);
    }

    #[test]
    fn mrp_b_inverts_a_and_dcm_is_orthogonal() {
        let s = Vector3::new(0.1, -0.3, 0.25);
        assert!((mrp_a(&s) * mrp_b(&s) - Matrix3::identity()).norm() < 1e-15);
        let c = mrp_dcm(&s);
        assert!((c * c.transpose() - Matrix3::identity()).norm() < 1e-15);
        for j in 0..3 {
            assert!((mrp_dcm_column(&s, j) - c.column(j)).norm() < 1e-16);
        }
        assert!((c.determinant() - 1.0).abs() < 1e-15);
        let q = Vector3::new(0.4, 1.3, -0.8);
        assert!((crp_a(&q) * crp_b(&q) - Matrix3::identity()).norm() < 1e-14);
    }

    #[test]
    fn crp_and_mrp_of_one_rotation_give_one_dcm() {
        // Independently: the rotation by φ about the unit axis e has CRPs tan(φ/2) e and MRPs
        // tan(φ/4) e, and the DCM (reference → body) cos φ I + (1 − cos φ) e eᵀ − sin φ [e×].
        let e = Vector3::new(0.3, -0.5, 0.8).normalize();
        for phi in [0.3f64, 2.0, 3.1, -1.2] {
            let rodrigues = Matrix3::identity() * phi.cos() + e * e.transpose() * (1.0 - phi.cos())
                - cross_matrix(&e) * phi.sin();
            let c = crp_dcm(&(e * (phi / 2.0).tan()));
            let m = mrp_dcm(&(e * (phi / 4.0).tan()));
            assert!((c - rodrigues).norm() < 1e-14, "{phi}");
            assert!((m - rodrigues).norm() < 1e-14, "{phi}");
            assert!((crp_angle(&(e * (phi / 2.0).tan())) - phi.abs()).abs() < 1e-14);
        }
    }

    #[test]
    fn mrp_dcm_of_a_rotation_about_a3() {
        // s = tan(φ/4) e3 is the rotation φ about e3; reference→body DCM has C[0][1] = sin φ.
        let phi: f64 = -10f64.to_radians();
        let c = mrp_dcm(&Vector3::new(0.0, 0.0, (phi / 4.0).tan()));
        assert!((c[(0, 0)] - phi.cos()).abs() < 1e-15);
        assert!((c[(0, 1)] - phi.sin()).abs() < 1e-15);
        assert!((mrp_angle(&Vector3::new(0.0, 0.0, (phi / 4.0).tan())) - phi.abs()).abs() < 1e-15);
    }
}
