//! The free N-dimensional rigid body without limit: the Cayley form [q; ω] of a [`RigidBody`]
//! carried with a reference rotation C_ref, re-referenced by a [state map](OdeSystem::map_state)
//! whenever q grows past a threshold, so that q never reaches the singularity of the extended
//! Rodrigues parameters at a half turn.
//!
//! # State and attitude
//! y = [q; ω; vec(C_ref)] of length `D` = 2M + N² (M = N(N−1)/2; C_ref row by row). The attitude
//! is C = C(q) C_ref with C(q) = (I + Q)⁻¹(I − Q) (Eq. 4). The right-hand side is that of the
//! paper's Cayley form: Q̇ = ½ (I + Q) Ω (I − Q) (Eq. 8, i.e. q̇ = A(q) ω), L̇ = [L, Ω] with
//! L = ΩΛ + ΛΩ (Table 2, G = 0), and Ċ_ref = 0.
//!
//! # Re-referencing
//! After an accepted step with |q| > `threshold` (default [`DEFAULT_THRESHOLD`] = 1), the map sets
//! C_ref ← C(q) C_ref and q ← 0, leaving ω unchanged. The attitude is the same (C(0) = I), and so
//! is its rate: the body rate of C = C(q) C_ref is Ω = −Ċ Cᵀ = −Ċ(q) C_ref C_refᵀ C(q)ᵀ =
//! −Ċ(q) C(q)ᵀ, which does not depend on C_ref (convention Ω = −Ċ Cᵀ of CONVENTIONS.md); hence
//! ω is valid in either chart and q̇ = A(q) ω holds for every reference. |q|² = ½‖Q‖²_F =
//! Σ tan²(φ_k/2) over the principal angles φ_k of C(q), so |q| ≤ 1 keeps every principal angle
//! of C(q) at or below 90°, far from the half turn where |q| → ∞; A(q) (which grows like |q|²)
//! and the conditioning of q ↔ ω stay moderate. C_ref is a product of exactly computed rotations;
//! it is not re-orthogonalized (its drift is part of what the tests measure).
//!
//! Everything is on fixed-size arrays: evaluating the right-hand side or the map allocates
//! nothing.

use super::chi::{check_len, Chi};
use super::error::ReferenceError;
use super::rigid_body::RigidBody;
use crate::system::{OdeSystem, RhsError};

/// The default re-referencing threshold on |q|: every principal angle of C(q) is at most 90°.
pub const DEFAULT_THRESHOLD: f64 = 1.0;

/// A free N-D rigid body as [q; ω; vec(C_ref)] with re-referencing of the rotation (see the
/// module docs). `D` must be N(N−1) + N².
#[derive(Debug, Clone)]
pub struct RereferencedRigidBody<const N: usize, const D: usize> {
    body: RigidBody,
    lambda: [f64; N],
    /// `pairs[j] = (i, k, χ^j_ik)` with i < k, j = 0..M.
    pairs: Vec<(usize, usize, f64)>,
    /// I_j = λ_i + λ_k.
    inertia: Vec<f64>,
    threshold: f64,
}

type Mat<const N: usize> = [[f64; N]; N];

fn matmul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

/// Solves A X = B by Gaussian elimination with partial pivoting; `None` for a zero pivot.
// Row operations index two rows of two matrices at once; iterators would obscure them.
#[allow(clippy::needless_range_loop)]
fn solve<const N: usize>(mut a: Mat<N>, mut b: Mat<N>) -> Option<Mat<N>> {
    for col in 0..N {
        let p = (col..N).max_by(|&r, &s| a[r][col].abs().total_cmp(&a[s][col].abs()))?;
        if a[p][col] == 0.0 || !a[p][col].is_finite() {
            return None;
        }
        a.swap(col, p);
        b.swap(col, p);
        for r in col + 1..N {
            let f = a[r][col] / a[col][col];
            for c in col..N {
                a[r][c] -= f * a[col][c];
            }
            for c in 0..N {
                b[r][c] -= f * b[col][c];
            }
        }
    }
    for col in (0..N).rev() {
        for c in 0..N {
            let mut v = b[col][c];
            for k in col + 1..N {
                v -= a[col][k] * b[k][c];
            }
            b[col][c] = v / a[col][col];
        }
    }
    Some(b)
}

impl<const N: usize, const D: usize> RereferencedRigidBody<N, D> {
    /// Wraps `body` with the default threshold; fails unless `body.n()` = N and
    /// `D` = N(N−1) + N².
    pub fn new(body: RigidBody) -> Result<Self, ReferenceError> {
        check_len("rigid-body dimension N", N, body.n())?;
        let chi = Chi::new(N)?;
        let m = chi.dof();
        check_len(
            "re-referenced rigid-body state length 2M + N²",
            2 * m + N * N,
            D,
        )?;
        let pairs = (0..m)
            .map(|j| chi.pair(j).ok_or(ReferenceError::NotTriangular(m)))
            .collect::<Result<Vec<_>, _>>()?;
        let mut lambda = [0.0; N];
        lambda.copy_from_slice(body.lambda().as_slice());
        let inertia = body.inertia().as_slice().to_vec();
        Ok(Self {
            body,
            lambda,
            pairs,
            inertia,
            threshold: DEFAULT_THRESHOLD,
        })
    }

    /// The same system re-referencing when |q| > `threshold`, which must be finite and > 0
    /// (otherwise [`ReferenceError::NonFinite`] naming the threshold).
    pub fn with_threshold(mut self, threshold: f64) -> Result<Self, ReferenceError> {
        if !(threshold.is_finite() && threshold > 0.0) {
            return Err(ReferenceError::NonFinite(
                "re-referencing threshold (must be finite and > 0)",
            ));
        }
        self.threshold = threshold;
        Ok(self)
    }

    /// The re-referencing threshold on |q|.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// The body.
    pub fn body(&self) -> &RigidBody {
        &self.body
    }

    /// M = N(N−1)/2.
    pub fn dof(&self) -> usize {
        self.pairs.len()
    }

    /// The state [q; ω; vec(C_ref)] for the attitude C(q) `c_ref` and rates ω; fails on wrong
    /// lengths.
    pub fn state(
        &self,
        q: &[f64],
        omega: &[f64],
        c_ref: &Mat<N>,
    ) -> Result<[f64; D], ReferenceError> {
        let m = self.dof();
        check_len("q", m, q.len())?;
        check_len("omega", m, omega.len())?;
        let mut y = [0.0; D];
        y[..m].copy_from_slice(q);
        y[m..2 * m].copy_from_slice(omega);
        for (r, row) in c_ref.iter().enumerate() {
            y[2 * m + r * N..2 * m + (r + 1) * N].copy_from_slice(row);
        }
        Ok(y)
    }

    /// Q = skew(u) for a generating vector u (the first M entries of `u`).
    fn skew(&self, u: &[f64]) -> Mat<N> {
        let mut s = [[0.0; N]; N];
        for (&(i, k, v), &x) in self.pairs.iter().zip(u) {
            s[i][k] = v * x;
            s[k][i] = -v * x;
        }
        s
    }

    /// C_ref from the state.
    pub fn reference(&self, y: &[f64; D]) -> Mat<N> {
        let off = 2 * self.dof();
        let mut c = [[0.0; N]; N];
        for (r, row) in c.iter_mut().enumerate() {
            row.copy_from_slice(&y[off + r * N..off + (r + 1) * N]);
        }
        c
    }

    /// C(q) = (I + Q)⁻¹(I − Q) (Eq. 4); `None` only for a non-finite q.
    pub fn cayley(&self, q: &[f64]) -> Option<Mat<N>> {
        let qm = self.skew(q);
        let (mut ip, mut im) = (qm, qm);
        for i in 0..N {
            for j in 0..N {
                ip[i][j] = f64::from(i == j) + qm[i][j];
                im[i][j] = f64::from(i == j) - qm[i][j];
            }
        }
        solve(ip, im)
    }

    /// The attitude C = C(q) C_ref of state `y`; `None` only for a non-finite q.
    pub fn attitude(&self, y: &[f64; D]) -> Option<Mat<N>> {
        Some(matmul(&self.cayley(&y[..self.dof()])?, &self.reference(y)))
    }
}

impl<const N: usize, const D: usize> OdeSystem<D> for RereferencedRigidBody<N, D> {
    fn rhs(&self, _t: f64, y: &[f64; D], dydt: &mut [f64; D]) -> Result<(), RhsError> {
        let m = self.dof();
        if !y[..2 * m].iter().all(|v| v.is_finite()) {
            return Err(RhsError::Domain("non-finite rigid-body attitude or rate"));
        }
        let (qm, om) = (self.skew(&y[..m]), self.skew(&y[m..2 * m]));
        // Q̇ = ½ (I + Q) Ω (I − Q) = ½ (Ω + QΩ − ΩQ − QΩQ) with ΩQ = (QΩ)ᵀ (Q, Ω skew), and
        // L̇ = LΩ − ΩL with ΩL = (LΩ)ᵀ, L = ΩΛ + ΛΩ, L_ik = (λ_i + λ_k) Ω_ik. Plain loops: this
        // is the inner loop of long runs, also in unoptimized test builds.
        let mut l = [[0.0; N]; N];
        for i in 0..N {
            for k in 0..N {
                l[i][k] = (self.lambda[i] + self.lambda[k]) * om[i][k];
            }
        }
        let qo = matmul(&qm, &om);
        let lo = matmul(&l, &om);
        for (j, &(i, k, v)) in self.pairs.iter().enumerate() {
            let mut qoq_ik = 0.0;
            for r in 0..N {
                qoq_ik += qo[i][r] * qm[r][k];
            }
            let qdot_ik = 0.5 * (om[i][k] + qo[i][k] - qo[k][i] - qoq_ik);
            // vec(U)_j = ½ χ^j_ik U_ik summed over both orders = v U_ik for a skew U.
            dydt[j] = v * qdot_ik;
            dydt[m + j] = v * (lo[i][k] - lo[k][i]) / self.inertia[j];
        }
        for v in dydt[2 * m..].iter_mut() {
            *v = 0.0;
        }
        Ok(())
    }

    /// Re-references when |q| > threshold: C_ref ← C(q) C_ref, q ← 0, ω unchanged.
    fn map_state(&self, _t: f64, y: &mut [f64; D]) -> bool {
        let m = self.dof();
        let norm2: f64 = y[..m].iter().map(|v| v * v).sum();
        // The integrators only offer finite states; a NaN here is left to them as well.
        if norm2.is_nan() || norm2 <= self.threshold * self.threshold {
            return false;
        }
        let new_ref = match self.attitude(y) {
            Some(c) => c,
            // Only for a non-finite q (|q| = ∞): a non-finite image, which the integrator reports.
            None => [[f64::NAN; N]; N],
        };
        y[..m].iter_mut().for_each(|v| *v = 0.0);
        for (r, row) in new_ref.iter().enumerate() {
            y[2 * m + r * N..2 * m + (r + 1) * N].copy_from_slice(row);
        }
        true
    }
}
