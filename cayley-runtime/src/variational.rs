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
