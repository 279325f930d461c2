//! The model trait: a Lagrangian system with M generalized coordinates q, kinetic energy
//! T = ½ q̇ᵀ J(q) q̇ + q̇ᵀ K(q) + T0(q) and generalized forces f(q, q̇, t) (which include the
//! potential forces), as in Eqs. (20)–(21) of the paper.
//!
//! J, K and T0 are written once, generically over a num-dual scalar, so that every q-derivative the
//! equations of motion need comes from forward-mode automatic differentiation (no hand-written
//! derivatives, no finite differences).
//!
//! # Padding (M < N(N−1)/2)
//! The Cayley form needs M = N(N−1)/2. A model with fewer coordinates is embedded by [`Padded`]:
//! the coordinates M..N(N−1)/2 are fictitious free particles of unit mass, uncoupled (J is block
//! diagonal with an identity block, K and the forces vanish there, J, K, T0 do not depend on
//! them). Started at rest at zero they stay at zero, and the first M coordinates move exactly as
//! the original model. All Cayley-form functions of this module tree take padded states of
//! length N(N−1)/2 and pad the model themselves.

use nalgebra::{DMatrix, DVector};
use num_dual::DualNum;

use super::chi::{check_len, dof, n_for_dof};
use super::error::ReferenceError;

/// A Lagrangian system T = ½ q̇ᵀ J(q) q̇ + q̇ᵀ K(q) + T0(q) with generalized forces f(q, q̇, t).
///
/// Coordinates are 0-based: `q[0]` is the paper's q_1.
pub trait LagrangianModel {
    /// M, the number of generalized coordinates.
    fn dof(&self) -> usize;

    /// N, the dimension of the equivalent rigid body; by default the smallest N with
    /// N(N−1)/2 ≥ M (coordinates beyond M are padded, see the module docs).
    fn n(&self) -> usize {
        n_for_dof(self.dof())
    }

    /// J(q), the symmetric positive-definite M×M mass matrix.
    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D>;

    /// K(q), the M-vector of the term linear in the velocities (gyric term).
    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D>;

    /// T0(q), the velocity-independent part of the kinetic energy (enters the equations of motion
    /// through −∂T0/∂q like a potential of the opposite sign).
    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D;

    /// f(q, q̇, t), the M generalized forces (potential and non-potential).
    fn forces(&self, t: f64, q: &[f64], qdot: &[f64]) -> DVector<f64>;
}

impl<Mdl: LagrangianModel + ?Sized> LagrangianModel for &Mdl {
    fn dof(&self) -> usize {
        (**self).dof()
    }

    fn n(&self) -> usize {
        (**self).n()
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        (**self).mass_matrix(q)
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        (**self).gyric(q)
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        (**self).kinetic_t0(q)
    }

    fn forces(&self, t: f64, q: &[f64], qdot: &[f64]) -> DVector<f64> {
        (**self).forces(t, q, qdot)
    }
}

/// Checks that a model's M and N are consistent: M ≥ 1, N ≥ 2, N(N−1)/2 ≥ M.
pub fn validate<Mdl: LagrangianModel + ?Sized>(model: &Mdl) -> Result<(), ReferenceError> {
    let (m, n) = (model.dof(), model.n());
    if n < 2 {
        return Err(ReferenceError::DimensionTooSmall(n));
    }
    if m == 0 || dof(n) < m {
        return Err(ReferenceError::ModelDimension {
            dof: m,
            n,
            capacity: dof(n),
        });
    }
    Ok(())
}

/// J(q), K(q) and T0(q) of `model`, with their sizes checked.
pub fn energy_terms<Mdl: LagrangianModel + ?Sized, D: DualNum<f64> + Copy>(
    model: &Mdl,
    q: &[D],
) -> Result<(DMatrix<D>, DVector<D>, D), ReferenceError> {
    let m = model.dof();
    check_len("q", m, q.len())?;
    let j = model.mass_matrix(q);
    check_len("mass matrix rows", m, j.nrows())?;
    check_len("mass matrix columns", m, j.ncols())?;
    let k = model.gyric(q);
    check_len("gyric vector", m, k.len())?;
    Ok((j, k, model.kinetic_t0(q)))
}

/// The model's forces f(q, q̇, t) with their length checked.
pub fn checked_forces<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    t: f64,
    q: &[f64],
    qdot: &[f64],
) -> Result<DVector<f64>, ReferenceError> {
    let f = model.forces(t, q, qdot);
    check_len("generalized forces", model.dof(), f.len())?;
    Ok(f)
}

/// T(q, q̇) = ½ q̇ᵀ J q̇ + q̇ᵀ K + T0 over any num-dual scalar.
pub fn kinetic_energy_generic<Mdl: LagrangianModel + ?Sized, D: DualNum<f64> + Copy>(
    model: &Mdl,
    q: &[D],
    qdot: &[D],
) -> Result<D, ReferenceError> {
    check_len("qdot", model.dof(), qdot.len())?;
    let (j, k, t0) = energy_terms(model, q)?;
    let v = DVector::from_column_slice(qdot);
    Ok((v.transpose() * &j * &v)[(0, 0)] * 0.5 + v.dot(&k) + t0)
}

/// T(q, q̇) = ½ q̇ᵀ J q̇ + q̇ᵀ K + T0.
pub fn kinetic_energy<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    qdot: &[f64],
) -> Result<f64, ReferenceError> {
    kinetic_energy_generic(model, q, qdot)
}

/// The Jacobi integral h = q̇ · ∂T/∂q̇ − T = ½ q̇ᵀ J q̇ − T0, conserved when the forces vanish.
pub fn jacobi_integral<Mdl: LagrangianModel + ?Sized>(
    model: &Mdl,
    q: &[f64],
    qdot: &[f64],
) -> Result<f64, ReferenceError> {
    check_len("qdot", model.dof(), qdot.len())?;
    let (j, _, t0) = energy_terms(model, q)?;
    let v = DVector::from_column_slice(qdot);
    Ok(0.5 * (v.transpose() * j * &v)[(0, 0)] - t0)
}

/// A model embedded into M_c = N(N−1)/2 coordinates by fictitious, uncoupled unit-mass
/// coordinates (see the module docs). For a model with M = N(N−1)/2 it is the model itself.
#[derive(Debug)]
pub struct Padded<'a, Mdl: ?Sized> {
    inner: &'a Mdl,
}

impl<Mdl: ?Sized> Clone for Padded<'_, Mdl> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<Mdl: ?Sized> Copy for Padded<'_, Mdl> {}

impl<'a, Mdl: LagrangianModel + ?Sized> Padded<'a, Mdl> {
    /// Wraps `model` after checking its dimensions with [`validate`].
    pub fn new(model: &'a Mdl) -> Result<Self, ReferenceError> {
        validate(model)?;
        Ok(Self { inner: model })
    }

    /// The wrapped model.
    pub fn inner(&self) -> &'a Mdl {
        self.inner
    }

    /// Pads a vector of the model's M coordinates with zeros to length N(N−1)/2.
    pub fn pad(&self, x: &[f64]) -> Result<DVector<f64>, ReferenceError> {
        check_len("unpadded vector", self.inner.dof(), x.len())?;
        let mut v = DVector::zeros(self.dof());
        v.rows_mut(0, x.len()).copy_from_slice(x);
        Ok(v)
    }
}

impl<Mdl: LagrangianModel + ?Sized> LagrangianModel for Padded<'_, Mdl> {
    fn dof(&self) -> usize {
        dof(self.inner.n())
    }

    fn n(&self) -> usize {
        self.inner.n()
    }

    fn mass_matrix<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DMatrix<D> {
        let (mc, m) = (self.dof(), self.inner.dof());
        let mut j = DMatrix::<D>::identity(mc, mc);
        let ji = self.inner.mass_matrix(&q[..m.min(q.len())]);
        if ji.nrows() == m && ji.ncols() == m {
            j.view_mut((0, 0), (m, m)).copy_from(&ji);
            j
        } else {
            // Propagate the inner model's size error: energy_terms reports it.
            ji
        }
    }

    fn gyric<D: DualNum<f64> + Copy>(&self, q: &[D]) -> DVector<D> {
        let (mc, m) = (self.dof(), self.inner.dof());
        let ki = self.inner.gyric(&q[..m.min(q.len())]);
        if ki.len() == m {
            let mut k = DVector::from_element(mc, D::from(0.0));
            k.rows_mut(0, m).copy_from(&ki);
            k
        } else {
            ki
        }
    }

    fn kinetic_t0<D: DualNum<f64> + Copy>(&self, q: &[D]) -> D {
        self.inner.kinetic_t0(&q[..self.inner.dof().min(q.len())])
    }

    fn forces(&self, t: f64, q: &[f64], qdot: &[f64]) -> DVector<f64> {
        let (mc, m) = (self.dof(), self.inner.dof());
        let fi = self
            .inner
            .forces(t, &q[..m.min(q.len())], &qdot[..m.min(qdot.len())]);
        if fi.len() == m {
            let mut f = DVector::zeros(mc);
            f.rows_mut(0, m).copy_from(&fi);
            f
        } else {
            fi
        }
    }
}
