//! Hamel coefficients of N-dimensional rotation, Eq. (11):
//! γ^m_vr = ½ χ^m_ik (χ^v_ic χ^r_ck − χ^v_ck χ^r_ic), independent of the coordinates.
//!
//! With them the gyroscopic term of Table 2 reads γ^r_ks ω_s p_r (rename m → r, v → k, r → s and
//! the lower indices k → j in Eq. (11) to obtain ½ χ^r_ij (χ^k_ic Ω_cj − χ^k_cj Ω_ic) p_r with
//! Ω_cj = χ^s_cj ω_s). Indices are 0-based (paper index = ours + 1).

use nalgebra::DVector;

use super::chi::{check_len, Chi};
use super::error::ReferenceError;

/// The table γ^m_vr (0-based m, v, r in 0..M) for one dimension N.
#[derive(Debug, Clone, PartialEq)]
pub struct Hamel {
    m: usize,
    /// `data[(m * M + v) * M + r] = γ^m_vr`.
    data: Vec<f64>,
}

impl Hamel {
    /// Evaluates Eq. (11) for dimension `n` ≥ 2 by the literal χ contraction.
    pub fn new(n: usize) -> Result<Self, ReferenceError> {
        let chi = Chi::new(n)?;
        let m = chi.dof();
        let mut data = vec![0.0; m * m * m];
        for e in chi.nonzeros() {
            // e = χ^m_ik.
            let (mm, i, k) = (e.j, e.i, e.k);
            for c in 0..n {
                // + χ^v_ic χ^r_ck
                if let (Some((v, a)), Some((r, b))) = (chi.entry(i, c), chi.entry(c, k)) {
                    data[(mm * m + v) * m + r] += 0.5 * e.value * a * b;
                }
                // − χ^v_ck χ^r_ic
                if let (Some((v, a)), Some((r, b))) = (chi.entry(c, k), chi.entry(i, c)) {
                    data[(mm * m + v) * m + r] -= 0.5 * e.value * a * b;
                }
            }
        }
        Ok(Self { m, data })
    }

    /// M = N(N−1)/2.
    pub fn dof(&self) -> usize {
        self.m
    }

    /// γ^m_vr (0-based); 0 for out-of-range indices.
    pub fn get(&self, m: usize, v: usize, r: usize) -> f64 {
        if m >= self.m || v >= self.m || r >= self.m {
            return 0.0;
        }
        self.data[(m * self.m + v) * self.m + r]
    }

    /// The gyroscopic term of Table 2 in Hamel form: (γ^r_ks ω_s p_r)_k.
    pub fn gyroscopic(&self, omega: &[f64], p: &[f64]) -> Result<DVector<f64>, ReferenceError> {
        check_len("omega", self.m, omega.len())?;
        check_len("p", self.m, p.len())?;
        Ok(DVector::from_fn(self.m, |k, _| {
            let mut s = 0.0;
            for (r, pr) in p.iter().enumerate() {
                for (sidx, w) in omega.iter().enumerate() {
                    s += self.get(r, k, sidx) * w * pr;
                }
            }
            s
        }))
    }
}

/// Eq. (11) for dimension `n`: shorthand for [`Hamel::new`].
pub fn hamel(n: usize) -> Result<Hamel, ReferenceError> {
    Hamel::new(n)
}
