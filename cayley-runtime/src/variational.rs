//! Variational equations: the [`OdeJacobian`] trait (a system that also gives ∂F/∂y) and the
//! generic, loop-based [`Variational`] system that propagates the state transition matrix
//! Φ(t, t0) = ∂y(t)/∂y(t0) alongside the state, Φ̇ = F(t, y) Φ with F = ∂F/∂y and Φ(t0, t0) = I.
//!
//! The augmented state is z = [y; vec(Φ)] with E = D + D² components and Φ stored **row-major**:
//! `z[D + i*D + j] = Φ_ij`. [`Variational::initial`], [`Variational::state`] and
//! [`Variational::stm`] convert between the two descriptions.
//!
//! [`Variational`] is the reference: generated models emit their own `…WithStm` systems with the
//! same layout, the product F·Φ unrolled and F's structural zeros skipped, and are tested against
//! it. To control the step size on the state alone, set
//! [`Options::error_control`](crate::ode::Options::error_control) to
//! [`ErrorControl::First(D)`](crate::ode::ErrorControl::First).
//!
//! ```
//! use cayley_runtime::ode::{ode45, ErrorControl, Options};
//! use cayley_runtime::{OdeJacobian, OdeSystem, RhsError, Variational};
//! // ẏ = −y: Φ(t, 0) = exp(−t).
//! struct Decay;
//! impl OdeSystem<1> for Decay {
//!     fn rhs(&self, _t: f64, y: &[f64; 1], dy: &mut [f64; 1]) -> Result<(), RhsError> {
//!         dy[0] = -y[0];
//!         Ok(())
//!     }
//! }
//! impl OdeJacobian<1> for Decay {
//!     fn jacobian(&self, _t: f64, _y: &[f64; 1], jac: &mut [[f64; 1]; 1]) -> Result<(), RhsError> {
//!         jac[0][0] = -1.0;
//!         Ok(())
//!     }
//! }
//! let sys = Variational::<_, 1, 2>::new(Decay);
//! let mut opts = Options::with_tolerances(1e-10, 1e-12);
//! opts.error_control = ErrorControl::First(1);
//! let z0 = Variational::<Decay, 1, 2>::initial(&[2.0]);
//! let sol = ode45(&sys, 0.0, 1.0, z0, &opts).unwrap();
//! let phi = Variational::<Decay, 1, 2>::stm(sol.y.last().unwrap());
//! assert!((phi[0][0] - (-1f64).exp()).abs() < 1e-9);
//! ```

use crate::system::{OdeSystem, RhsError};

/// A system ẏ = F(t, y) that also evaluates its Jacobian ∂F/∂y.
///
/// Like [`OdeSystem::rhs`], implementations write every entry and must not allocate. Every
/// generated model implements it through its `rhs_jacobian`.
pub trait OdeJacobian<const D: usize>: OdeSystem<D> {
    /// ∂F/∂y at (t, y), row i = ∂F_i/∂y.
    fn jacobian(&self, t: f64, y: &[f64; D], jac: &mut [[f64; D]; D]) -> Result<(), RhsError>;
}

impl<const D: usize, S: OdeJacobian<D> + ?Sized> OdeJacobian<D> for &S {
    fn jacobian(&self, t: f64, y: &[f64; D], jac: &mut [[f64; D]; D]) -> Result<(), RhsError> {
        (**self).jacobian(t, y, jac)
    }
}

/// The generic (loop-based, reference) variational system of `system` on z = [y; vec(Φ)],
/// E = D + D², Φ row-major (`z[D + i*D + j] = Φ_ij`), Φ̇ = F(t, y) Φ.
///
/// The ẏ part is `system.rhs` itself, so the state part of the augmented right-hand side is
/// bit-identical to the plain system's. Its [state map](OdeSystem::map_state) maps **nothing**:
/// the generic system does not know the Jacobian of `system`'s map, and carrying Φ through a
/// map unchanged would be wrong (a run of a mapped system should compare with
/// [`Unmapped`](crate::Unmapped) of the plain system). A wrong `E` is a compile-time error at
/// the first use of [`Variational::new`], [`initial`](Variational::initial),
/// [`state`](Variational::state) or [`stm`](Variational::stm).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Variational<S, const D: usize, const E: usize> {
    /// The state-only system.
    pub system: S,
}

impl<S, const D: usize, const E: usize> Variational<S, D, E> {
    /// Post-monomorphization check that `E == D + D*D`.
    const LAYOUT: () = assert!(E == D + D * D, "Variational<S, D, E> needs E == D + D*D");

    /// The variational system of `system`.
    pub fn new(system: S) -> Self {
        let () = Self::LAYOUT;
        Variational { system }
    }

    /// The augmented initial state [y0; vec(I)]: Φ(t0, t0) = I.
    pub fn initial(y0: &[f64; D]) -> [f64; E] {
        let () = Self::LAYOUT;
        let mut z = [0.0; E];
        z[..D].copy_from_slice(y0);
        for i in 0..D {
            z[D + i * D + i] = 1.0;
        }
        z
    }

    /// The state part y of an augmented state.
    pub fn state(z: &[f64; E]) -> [f64; D] {
        let () = Self::LAYOUT;
        core::array::from_fn(|i| z[i])
    }

    /// The state transition matrix Φ of an augmented state (row i = ∂y_i(t)/∂y(t0)).
    pub fn stm(z: &[f64; E]) -> [[f64; D]; D] {
        let () = Self::LAYOUT;
        core::array::from_fn(|i| core::array::from_fn(|j| z[D + i * D + j]))
    }
}

impl<S: OdeJacobian<D>, const D: usize, const E: usize> OdeSystem<E> for Variational<S, D, E> {
    fn rhs(&self, t: f64, z: &[f64; E], dzdt: &mut [f64; E]) -> Result<(), RhsError> {
        let () = Self::LAYOUT;
        let y = Self::state(z);
        let mut dy = [0.0; D];
        self.system.rhs(t, &y, &mut dy)?;
        dzdt[..D].copy_from_slice(&dy);
        let mut jac = [[0.0; D]; D];
        self.system.jacobian(t, &y, &mut jac)?;
        for i in 0..D {
            for j in 0..D {
                let mut acc = 0.0;
                for (k, f_ik) in jac[i].iter().enumerate() {
                    acc += f_ik * z[D + k * D + j];
                }
                dzdt[D + i * D + j] = acc;
            }
        }
        Ok(())
    }
}

/// The augmented state [y; vec(Φ)] (Φ row-major) of a state `y` and a matrix `phi`; `E` must be
/// `D + D*D` (a compile-time error otherwise).
pub fn pack<const D: usize, const E: usize>(y: &[f64; D], phi: &[[f64; D]; D]) -> [f64; E] {
    let () = Variational::<(), D, E>::LAYOUT;
    let mut z = [0.0; E];
    z[..D].copy_from_slice(y);
    for (i, row) in phi.iter().enumerate() {
        z[D + i * D..D + (i + 1) * D].copy_from_slice(row);
    }
    z
}

/// Writes the state derivative `dy` into the first `D` components of an augmented derivative
/// (the generated `…WithStm` systems call it; `E` checked as in [`pack`]).
pub fn write_state<const D: usize, const E: usize>(dy: &[f64; D], dzdt: &mut [f64; E]) {
    let () = Variational::<(), D, E>::LAYOUT;
    dzdt[..D].copy_from_slice(dy);
}

/// Φ of the Cayley state [q; ω] turned into Φ of the Lagrange state [q; q̇] at the same point:
/// rows M..2M become ∂q̇/∂y0 = [∂(A(q)ω)/∂q | A(q)] Φ, where `kinematic` holds that block in its
/// rows 0..M (rows 0..M of the model's `rhs_jacobian`; the other rows are not read). Part of the
/// state-map Jacobian of the generated `…WithStm` systems.
pub fn cayley_to_lagrange_stm<const M: usize, const D: usize>(
    kinematic: &[[f64; D]; D],
    phi: &mut [[f64; D]; D],
) {
    let () = assert_twice::<M, D>();
    let mut rows = [[0.0; D]; M];
    for (row, f) in rows.iter_mut().zip(kinematic.iter()) {
        for (j, r) in row.iter_mut().enumerate() {
            *r = (0..D).map(|k| f[k] * phi[k][j]).sum();
        }
    }
    phi[M..].copy_from_slice(&rows);
}

/// The inverse of [`cayley_to_lagrange_stm`] at a (possibly other) point: Φ of [q; q̇] turned
/// into Φ of [q; ω], rows M..2M solved from A(q) Φ_ω = Φ_q̇ − ∂(A(q)ω)/∂q Φ_q, with `kinematic`
/// the kinematic rows of `rhs_jacobian` at that point and `a_inverse(v) = A(q)⁻¹ v` (the
/// model's `omega_from_qdot` at its q).
// Column j runs through several rows of Φ at once; iterators would obscure it.
#[allow(clippy::needless_range_loop)]
pub fn lagrange_to_cayley_stm<const M: usize, const D: usize>(
    kinematic: &[[f64; D]; D],
    a_inverse: impl Fn(&[f64; M]) -> [f64; M],
    phi: &mut [[f64; D]; D],
) {
    let () = assert_twice::<M, D>();
    for j in 0..D {
        let v: [f64; M] = core::array::from_fn(|i| {
            phi[M + i][j] - (0..M).map(|k| kinematic[i][k] * phi[k][j]).sum::<f64>()
        });
        let w = a_inverse(&v);
        for (i, wi) in w.iter().enumerate() {
            phi[M + i][j] = *wi;
        }
    }
}

/// Φ of a Lagrange state [q; q̇] carried through the MRP shadow switch of the block of
/// coordinates `block` ([`mrp_shadow`](crate::maps::mrp_shadow)): when (and only when) that
/// switch applies to `s` (|s| > 1, finite), the rows of s and ṡ (`block[a]` and `M + block[a]`)
/// are multiplied by the switch's Jacobian ∂(s′, ṡ′)/∂(s, ṡ) = [[P, 0], [R, P]] with
/// P = 2ssᵀ/|s|⁴ − I/|s|² and R_ab = 2(ṡ_a s_b + s_a ṡ_b + δ_ab s·ṡ)/|s|⁴ − 8 s_a s_b (s·ṡ)/|s|⁶,
/// `s`, `sdot` taken before the switch. Returns whether it applied.
// Column j runs through several rows of Φ at once; iterators would obscure it.
#[allow(clippy::needless_range_loop)]
pub fn mrp_shadow_stm<const M: usize, const D: usize>(
    s: &[f64; 3],
    sdot: &[f64; 3],
    block: [usize; 3],
    phi: &mut [[f64; D]; D],
) -> bool {
    let () = assert_twice::<M, D>();
    let n = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
    if !(n > 1.0 && n.is_finite()) {
        return false;
    }
    let sd = s[0] * sdot[0] + s[1] * sdot[1] + s[2] * sdot[2];
    let (n2, n3) = (n * n, n * n * n);
    let p: [[f64; 3]; 3] = core::array::from_fn(|a| {
        core::array::from_fn(|b| 2.0 * s[a] * s[b] / n2 - if a == b { 1.0 / n } else { 0.0 })
    });
    let r: [[f64; 3]; 3] = core::array::from_fn(|a| {
        core::array::from_fn(|b| {
            let diag = if a == b { sd } else { 0.0 };
            2.0 * (sdot[a] * s[b] + s[a] * sdot[b] + diag) / n2 - 8.0 * s[a] * s[b] * sd / n3
        })
    });
    let rows_s = block.map(|i| phi[i]);
    let rows_sd = block.map(|i| phi[M + i]);
    for a in 0..3 {
        for j in 0..D {
            let (mut ps, mut psd) = (0.0, 0.0);
            for b in 0..3 {
                ps += p[a][b] * rows_s[b][j];
                psd += r[a][b] * rows_s[b][j] + p[a][b] * rows_sd[b][j];
            }
            phi[block[a]][j] = ps;
            phi[M + block[a]][j] = psd;
        }
    }
    true
}

/// Compile-time check that `D == 2 * M`.
const fn assert_twice<const M: usize, const D: usize>() {
    struct Check<const M: usize, const D: usize>;
    impl<const M: usize, const D: usize> Check<M, D> {
        const OK: () = assert!(D == 2 * M, "the state has D = 2M components");
    }
    Check::<M, D>::OK
}
