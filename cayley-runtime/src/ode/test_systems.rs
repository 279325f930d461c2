//! Test-only systems of the integrators' unit tests: a rigid body turning at a constant body rate
//! ω, its attitude in modified Rodrigues parameters with the shadow-set switch as state map, and
//! the closed-form attitude to compare with.

use crate::system::{OdeSystem, RhsError};

/// ṡ = ¼((1 − s·s)I + 2[s×] + 2ssᵀ)ω for a constant ω; the map switches s to −s/|s|² when
/// |s| > 1. The derivative differs across the switch, so a stale stage is visible.
#[derive(Debug, Clone)]
pub(crate) struct ConstantRateMrp {
    pub(crate) w: [f64; 3],
}

impl OdeSystem<3> for ConstantRateMrp {
    fn rhs(&self, _t: f64, s: &[f64; 3], ds: &mut [f64; 3]) -> Result<(), RhsError> {
        let w = &self.w;
        let ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        let sw = s[0] * w[0] + s[1] * w[1] + s[2] * w[2];
        let cross = [
            s[1] * w[2] - s[2] * w[1],
            s[2] * w[0] - s[0] * w[2],
            s[0] * w[1] - s[1] * w[0],
        ];
        for i in 0..3 {
            ds[i] = 0.25 * ((1.0 - ss) * w[i] + 2.0 * cross[i] + 2.0 * s[i] * sw);
        }
        Ok(())
    }

    fn map_state(&self, _t: f64, s: &mut [f64; 3]) -> bool {
        let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        if n <= 1.0 {
            return false;
        }
        s.iter_mut().for_each(|v| *v /= -n);
        true
    }
}

type Mat3 = [[f64; 3]; 3];

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// [v×].
fn cross_matrix(v: &[f64; 3]) -> Mat3 {
    [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]
}

/// The DCM of MRPs s (Schaub & Junkins, Eq. 3.153).
pub(crate) fn mrp_dcm(s: &[f64; 3]) -> Mat3 {
    let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    let sk = cross_matrix(s);
    let sk2 = mul(&sk, &sk);
    let d = (1.0 + n) * (1.0 + n);
    core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            let eye = if i == j { 1.0 } else { 0.0 };
            eye + (8.0 * sk2[i][j] - 4.0 * (1.0 - n) * sk[i][j]) / d
        })
    })
}

/// C(t) = exp(−[ω×]t) C(s0) by Rodrigues' formula.
pub(crate) fn exact_dcm(w: &[f64; 3], s0: &[f64; 3], t: f64) -> Mat3 {
    let norm = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let n = cross_matrix(&[w[0] / norm, w[1] / norm, w[2] / norm]);
    let n2 = mul(&n, &n);
    let phi = norm * t;
    let r: Mat3 = core::array::from_fn(|i| {
        core::array::from_fn(|j| {
            let eye = if i == j { 1.0 } else { 0.0 };
            eye - phi.sin() * n[i][j] + (1.0 - phi.cos()) * n2[i][j]
        })
    });
    mul(&r, &mrp_dcm(s0))
}

/// Max-abs difference of the DCM of `s` from the exact attitude at `t`.
pub(crate) fn attitude_error(sys: &ConstantRateMrp, s0: &[f64; 3], t: f64, s: &[f64; 3]) -> f64 {
    let (a, b) = (mrp_dcm(s), exact_dcm(&sys.w, s0, t));
    (0..9)
        .map(|k| (a[k / 3][k % 3] - b[k / 3][k % 3]).abs())
        .fold(0.0, f64::max)
}
